/* The EEPROM records in the chip: the level calibration and the parameters. See qg_store.h;
 * their bytes: qg_record.c. */
#include "qg_store.h"

#include <avr/eeprom.h>
#include <string.h>

#define REC_EE ((uint8_t *)QG_STORE_ADDR)
#define PAR_EE ((uint8_t *)QG_STORE_PARAM_ADDR)

#define STEPS (QG_STORE_SIZE + 1)    /* the magic cleared, bytes 1.., the magic */
#define IDLE (STEPS + 1)                 /* after STEPS: the last byte's write has ended */
#define PAR_STEPS (QG_STORE_PARAM_SIZE + 1)
#define PAR_IDLE (PAR_STEPS + 1)

static uint8_t image[QG_STORE_SIZE];     /* the bytes being written */
static uint8_t ee_step = IDLE;           /* the next step (read by name in the PIL tests) */
static uint8_t par_image[QG_STORE_PARAM_SIZE];
static uint8_t par_step = PAR_IDLE;      /* the parameter record's, after the level record's */

uint8_t qg_store_load(int16_t off[3])
{
    uint8_t r[QG_STORE_SIZE];
    eeprom_read_block(r, REC_EE, sizeof r);
    return qg_level_record_read(r, off);
}

void qg_store_save(const int16_t off[3])
{
    qg_level_record(image, off);
    ee_step = 0;
}

uint8_t qg_store_load_params(float v[QG_PW_STORED])
{
    uint8_t r[QG_STORE_PARAM_SIZE];
    eeprom_read_block(r, PAR_EE, sizeof r);
    return qg_param_record_read(r, v);
}

void qg_store_save_params(const float v[QG_PW_STORED])
{
    qg_param_record(par_image, v);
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
