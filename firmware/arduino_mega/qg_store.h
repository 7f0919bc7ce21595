/* The board's level calibration (the accelerometer offset, in counts) kept in the chip's EEPROM,
 * so it survives resets and power cycles. Record layout: docs/telemetry.md ("The stored level calibration").
 * Reading is fast (done once at boot); writing costs ~3.4 ms a byte on the chip, so a write is
 * started here and carried out one byte per background pass, only when the EEPROM is ready:
 * nothing here ever waits. Background (or set-up) context only. */
#ifndef QG_STORE_H
#define QG_STORE_H

#include <stdint.h>

#include "qg_platform_config.h"

#define QG_STORE_ADDR 0            /* EEPROM byte address of the record */
#define QG_STORE_SIZE 10           /* magic, version, full scale, x y z (int16 LE), CRC-8 */
/* the level calibration's limit: an offset beyond 1/8 g is a tilted rig, not a bias */
#define QG_LEVEL_MAX_COUNTS (2048L >> QG_MPU_ACCEL_FS)

enum { QG_STORE_IDLE, QG_STORE_WROTE, QG_STORE_DONE };

/* 1 and *off set if the record is valid: magic, version, this firmware's accelerometer full
   scale (QG_MPU_ACCEL_FS), CRC, each count within QG_LEVEL_MAX_COUNTS; else 0, *off untouched */
uint8_t qg_store_load(int16_t off[3]);
void qg_store_save(const int16_t off[3]);   /* start writing the record (replaces a write under way) */
void qg_store_erase(void);                  /* start erasing it (all 0xFF, as a new chip) */
/* one step if the EEPROM is ready: QG_STORE_WROTE (a byte), QG_STORE_DONE (once, when the last
   byte's write has ended), else QG_STORE_IDLE (nothing to do, or the EEPROM busy) */
uint8_t qg_store_step(void);

#endif
