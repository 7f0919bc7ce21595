/* The EEPROM records: the level calibration and the parameters. See qg_store.h. */
#include "qg_store.h"

#include <avr/eeprom.h>
#include <string.h>
#include <util/crc16.h>

#define REC_MAGIC 0x51             /* 'Q': a new chip reads 0xFF */
#define REC_VERSION 1
#define REC_EE ((uint8_t *)QG_STORE_ADDR)
#define PAR_MAGIC 0x50             /* 'P' */
#define PAR_VERSION 1
#define PAR_EE ((uint8_t *)QG_STORE_PARAM_ADDR)

#define STEPS (QG_STORE_SIZE + 1)    /* the magic cleared, bytes 1.., the magic */
#define IDLE (STEPS + 1)                 /* after STEPS: the last byte's write has ended */
#define PAR_STEPS (QG_STORE_PARAM_SIZE + 1)
#define PAR_IDLE (PAR_STEPS + 1)

static uint8_t image[QG_STORE_SIZE];     /* the bytes being written */
static uint8_t ee_step = IDLE;           /* the next step (read by name in the PIL tests) */
static uint8_t par_image[QG_STORE_PARAM_SIZE];
static uint8_t par_step = PAR_IDLE;      /* the parameter record's, after the level record's */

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

uint8_t qg_store_load_params(float v[QG_PW_STORED])
{
    uint8_t r[QG_STORE_PARAM_SIZE];
    eeprom_read_block(r, PAR_EE, sizeof r);
    if (r[0] != PAR_MAGIC || r[1] != PAR_VERSION || r[2] != QG_PARAM_LAYOUT ||
        crc8(r, QG_STORE_PARAM_SIZE - 1) != r[QG_STORE_PARAM_SIZE - 1])
        return 0;
    memcpy(v, &r[3], QG_PW_STORED * sizeof(float));   /* AVR floats: IEEE 754, little-endian */
    return 1;
}

void qg_store_save_params(const float v[QG_PW_STORED])
{
    par_image[0] = PAR_MAGIC;
    par_image[1] = PAR_VERSION;
    par_image[2] = QG_PARAM_LAYOUT;
    memcpy(&par_image[3], v, QG_PW_STORED * sizeof(float));
    par_image[QG_STORE_PARAM_SIZE - 1] = crc8(par_image, QG_STORE_PARAM_SIZE - 1);
    par_step = 0;
}

void qg_store_erase(void)
{
    memset(image, 0xFF, sizeof image);
    memset(par_image, 0xFF, sizeof par_image);
    ee_step = 0;
    par_step = 0;
}

/* one step of a record's write: the magic is cleared first and written last, so a reset
   mid-write leaves no valid record; 1 when its last byte's write has ended */
static uint8_t write_step(uint8_t *ee, const uint8_t *img, uint8_t size, uint8_t *step)
{
    uint8_t k;
    if (*step == size + 1) {             /* done only once the chip has finished the last byte */
        *step = size + 2;
        return 1;
    }
    k = *step < size ? *step : 0;
    /* ready: update's own wait for EEPE ends at once; an unchanged byte is not rewritten */
    eeprom_update_byte(ee + k, *step == 0 ? 0xFF : img[k]);
    (*step)++;
    return 0;
}

uint8_t qg_store_step(void)
{
    if ((ee_step == IDLE && par_step == PAR_IDLE) || !eeprom_is_ready())
        return QG_STORE_IDLE;
    if (ee_step != IDLE)
        return write_step(REC_EE, image, QG_STORE_SIZE, &ee_step) ? QG_STORE_DONE : QG_STORE_WROTE;
    return write_step(PAR_EE, par_image, QG_STORE_PARAM_SIZE, &par_step) ? QG_STORE_PARAM_DONE : QG_STORE_WROTE;
}
