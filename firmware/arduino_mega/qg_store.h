/* The board's level calibration (the accelerometer offset, in counts) and its writable parameters
 * (PARAM_SET) kept in the chip's EEPROM, so they survive resets and power cycles. Record layouts:
 * docs/telemetry.md ("The stored level calibration", "Parameters").
 * Reading is fast (done once at boot); writing costs ~3.4 ms a byte on the chip, so a write is
 * started here and carried out one byte per background pass, only when the EEPROM is ready:
 * nothing here ever waits. Background (or set-up) context only. */
#ifndef QG_STORE_H
#define QG_STORE_H

#include <stdint.h>

#include "qg_record.h"

#define QG_STORE_ADDR 0            /* EEPROM byte address of the record */
#define QG_STORE_PARAM_ADDR (QG_STORE_ADDR + QG_STORE_SIZE)   /* the parameter record, next to it */

enum { QG_STORE_IDLE, QG_STORE_WROTE, QG_STORE_DONE, QG_STORE_PARAM_DONE };

/* 1 and *off set if the record is valid: magic, version, this firmware's accelerometer full
   scale (QG_MPU_ACCEL_FS), CRC, each count within QG_LEVEL_MAX_COUNTS; else 0, *off untouched */
uint8_t qg_store_load(int16_t off[3]);
void qg_store_save(const int16_t off[3]);   /* start writing the record (replaces a write under way) */
void qg_store_erase(void);                  /* start erasing both records (all 0xFF, as a new chip) */
/* the parameter record: 1 and v[] set if valid (magic, version, this firmware's table layout
   QG_PARAM_LAYOUT, CRC; the values are range-checked by the caller), else 0 */
uint8_t qg_store_load_params(float v[QG_PW_STORED]);
void qg_store_save_params(const float v[QG_PW_STORED]);   /* written after a level record under way */
/* one step if the EEPROM is ready: QG_STORE_WROTE (a byte), QG_STORE_DONE / QG_STORE_PARAM_DONE
   (once, when the level / parameter record's last byte's write has ended), else QG_STORE_IDLE
   (nothing to do, or the EEPROM busy) */
uint8_t qg_store_step(void);

#endif
