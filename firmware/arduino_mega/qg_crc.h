/* The two CRCs of the firmware, one byte at a time: MAVLink's CRC-16/MCRF4XX (the "X.25" CRC of
 * the MAVLink spec: polynomial 0x1021 reflected, initial 0xFFFF) and the EEPROM records' CRC-8
 * (polynomial 0x07, initial 0, not reflected). On the AVR they are avr-libc's inline-assembly
 * _crc_ccitt_update and _crc8_ccitt_update; elsewhere (the host-compiled tests) avr-libc's own
 * documented C equivalents of them. */
#ifndef QG_CRC_H
#define QG_CRC_H

#include <stdint.h>

#if defined(__AVR__)
#include <util/crc16.h>
#define qg_crc_x25_update _crc_ccitt_update
#define qg_crc8_update _crc8_ccitt_update
#else
static inline uint16_t qg_crc_x25_update(uint16_t crc, uint8_t data)
{
    data ^= (uint8_t)(crc & 0xFF);
    data ^= (uint8_t)(data << 4);
    return (uint16_t)((((uint16_t)data << 8) | (crc >> 8)) ^ (uint8_t)(data >> 4) ^ ((uint16_t)data << 3));
}
static inline uint8_t qg_crc8_update(uint8_t crc, uint8_t data)
{
    uint8_t i;
    data ^= crc;
    for (i = 0; i < 8; i++)
        data = (uint8_t)(data & 0x80 ? (data << 1) ^ 0x07 : data << 1);
    return data;
}
#endif

#endif /* QG_CRC_H */
