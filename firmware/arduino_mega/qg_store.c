/* The level calibration's EEPROM record. See qg_store.h. */
#include "qg_store.h"

#include <avr/eeprom.h>
#include <string.h>
#include <util/crc16.h>

#define REC_MAGIC 0x51             /* 'Q': a new chip reads 0xFF */
#define REC_VERSION 1
#define REC_EE ((uint8_t *)QG_STORE_ADDR)

#define STEPS (QG_STORE_SIZE + 1)    /* the magic cleared, bytes 1.., the magic */
#define IDLE (STEPS + 1)                 /* after STEPS: the last byte's write has ended */

static uint8_t image[QG_STORE_SIZE];     /* the bytes being written */
static uint8_t ee_step = IDLE;           /* the next step (read by name in the PIL tests) */

/* CRC-8, polynomial 0x07, initial 0 (avr-libc's _crc8_ccitt_update) */
static uint8_t crc8(const uint8_t *p, uint8_t n)
{
    uint8_t c = 0;
    while (n--)
        c = _crc8_ccitt_update(c, *p++);
    return c;
}

uint8_t qg_store_load(int16_t off[3])
{
    uint8_t r[QG_STORE_SIZE], i;
    int16_t v[3];
    eeprom_read_block(r, REC_EE, sizeof r);
    if (r[0] != REC_MAGIC || r[1] != REC_VERSION || r[2] != QG_MPU_ACCEL_FS ||
        crc8(r, QG_STORE_SIZE - 1) != r[QG_STORE_SIZE - 1])
        return 0;
    for (i = 0; i < 3; i++) {
        v[i] = (int16_t)((uint16_t)r[3 + 2 * i] | ((uint16_t)r[4 + 2 * i] << 8));
        if (v[i] > QG_LEVEL_MAX_COUNTS || v[i] < -QG_LEVEL_MAX_COUNTS)
            return 0;
    }
    memcpy(off, v, sizeof v);
    return 1;
}

void qg_store_save(const int16_t off[3])
{
    uint8_t i;
    image[0] = REC_MAGIC;
    image[1] = REC_VERSION;
    image[2] = QG_MPU_ACCEL_FS;
    for (i = 0; i < 3; i++) {
        image[3 + 2 * i] = (uint8_t)((uint16_t)off[i] & 0xFF);
        image[4 + 2 * i] = (uint8_t)((uint16_t)off[i] >> 8);
    }
    image[QG_STORE_SIZE - 1] = crc8(image, QG_STORE_SIZE - 1);
    ee_step = 0;
}

void qg_store_erase(void)
{
    memset(image, 0xFF, sizeof image);
    ee_step = 0;
}

uint8_t qg_store_step(void)
{
    uint8_t k;
    if (ee_step == IDLE || !eeprom_is_ready())
        return QG_STORE_IDLE;
    if (ee_step == STEPS) {              /* done only once the chip has finished the last byte */
        ee_step = IDLE;
        return QG_STORE_DONE;
    }
    /* the magic is cleared first and written last: a reset mid-write leaves no valid record */
    k = ee_step < QG_STORE_SIZE ? ee_step : 0;
    /* ready: update's own wait for EEPE ends at once; an unchanged byte is not rewritten */
    eeprom_update_byte(REC_EE + k, ee_step == 0 ? 0xFF : image[k]);
    ee_step++;
    return QG_STORE_WROTE;
}
