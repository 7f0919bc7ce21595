/* The EEPROM records' bytes (qg_record.c): the level calibration and the writable parameters,
 * each magic, version, a layout byte, the values (little-endian), CRC-8 (qg_crc.h) of the bytes
 * before it. Layouts: docs/telemetry.md ("The stored level calibration", "Parameters"). Pure
 * functions of the bytes; qg_store.c reads and writes them in the EEPROM. */
#ifndef QG_RECORD_H
#define QG_RECORD_H

#include <stdint.h>

#include "qg_platform_config.h"
#include "qg_mav_gen.h"

#define QG_STORE_SIZE 10           /* magic, version, full scale, x y z (int16 LE), CRC-8 */
#define QG_STORE_PARAM_SIZE (3 + 4 * QG_PW_STORED + 1)   /* magic, version, layout, floats (LE), CRC-8 */
/* the level calibration's limit: an offset beyond 1/8 g is a tilted rig, not a bias */
#define QG_LEVEL_MAX_COUNTS (2048L >> QG_MPU_ACCEL_FS)

uint8_t qg_record_crc8(const uint8_t *p, uint8_t n);
/* the level record of offsets off[] (counts) at this firmware's accelerometer full scale */
void qg_level_record(uint8_t r[QG_STORE_SIZE], const int16_t off[3]);
/* 1 and *off set if r is a valid level record: magic, version, this firmware's accelerometer
   full scale (QG_MPU_ACCEL_FS), CRC, each count within QG_LEVEL_MAX_COUNTS; else 0, *off untouched */
uint8_t qg_level_record_read(const uint8_t r[QG_STORE_SIZE], int16_t off[3]);
void qg_param_record(uint8_t r[QG_STORE_PARAM_SIZE], const float v[QG_PW_STORED]);
/* 1 and v[] set if r is a valid parameter record (magic, version, this firmware's table layout
   QG_PARAM_LAYOUT, CRC; the values are range-checked by the caller), else 0 */
uint8_t qg_param_record_read(const uint8_t r[QG_STORE_PARAM_SIZE], float v[QG_PW_STORED]);

#endif /* QG_RECORD_H */
