/* The EEPROM records' bytes: see qg_record.h. No AVR header (host-compiled in the tests). */
#include "qg_record.h"
#include "qg_crc.h"

#include <string.h>

#define REC_MAGIC 0x51             /* 'Q': a new chip reads 0xFF */
#define REC_VERSION 1
#define PAR_MAGIC 0x50             /* 'P' */
#define PAR_VERSION 1

uint8_t qg_record_crc8(const uint8_t *p, uint8_t n)
{
    uint8_t c = 0;
    while (n--)
        c = qg_crc8_update(c, *p++);
    return c;
}

void qg_level_record(uint8_t r[QG_STORE_SIZE], const int16_t off[3])
{
    uint8_t i;
    r[0] = REC_MAGIC;
    r[1] = REC_VERSION;
    r[2] = QG_MPU_ACCEL_FS;
    for (i = 0; i < 3; i++) {
        r[3 + 2 * i] = (uint8_t)((uint16_t)off[i] & 0xFF);
        r[4 + 2 * i] = (uint8_t)((uint16_t)off[i] >> 8);
    }
    r[QG_STORE_SIZE - 1] = qg_record_crc8(r, QG_STORE_SIZE - 1);
}

uint8_t qg_level_record_read(const uint8_t r[QG_STORE_SIZE], int16_t off[3])
{
    uint8_t i;
    int16_t v[3];
    if (r[0] != REC_MAGIC || r[1] != REC_VERSION || r[2] != QG_MPU_ACCEL_FS ||
        qg_record_crc8(r, QG_STORE_SIZE - 1) != r[QG_STORE_SIZE - 1])
        return 0;
    for (i = 0; i < 3; i++) {
        v[i] = (int16_t)((uint16_t)r[3 + 2 * i] | ((uint16_t)r[4 + 2 * i] << 8));
        if (v[i] > QG_LEVEL_MAX_COUNTS || v[i] < -QG_LEVEL_MAX_COUNTS)
            return 0;
    }
    memcpy(off, v, sizeof v);
    return 1;
}

void qg_param_record(uint8_t r[QG_STORE_PARAM_SIZE], const float v[QG_PW_STORED])
{
    r[0] = PAR_MAGIC;
    r[1] = PAR_VERSION;
    r[2] = QG_PARAM_LAYOUT;
    memcpy(&r[3], v, QG_PW_STORED * sizeof(float));   /* AVR floats: IEEE 754, little-endian */
    r[QG_STORE_PARAM_SIZE - 1] = qg_record_crc8(r, QG_STORE_PARAM_SIZE - 1);
}

uint8_t qg_param_record_read(const uint8_t r[QG_STORE_PARAM_SIZE], float v[QG_PW_STORED])
{
    if (r[0] != PAR_MAGIC || r[1] != PAR_VERSION || r[2] != QG_PARAM_LAYOUT ||
        qg_record_crc8(r, QG_STORE_PARAM_SIZE - 1) != r[QG_STORE_PARAM_SIZE - 1])
        return 0;
    memcpy(v, &r[3], QG_PW_STORED * sizeof(float));
    return 1;
}
