/* MPU-6050 driver on qg_twi: configuration, 14-byte burst from ACCEL_XOUT_H (0x3B),
 * conversion to SI with the configured full-scale ranges, frozen-data detection. */
#ifndef QG_IMU_H
#define QG_IMU_H

#include <stdint.h>
#include "qg_twi.h"

typedef struct {
    float acc[3];    /* m/s^2, body frame (specific force) */
    float gyro[3];   /* rad/s, body frame, raw (bias not removed) */
    float temp_c;
    uint8_t raw[14];
} qg_imu_sample_t;

/* WHO_AM_I check, reset, wake on the X-gyro PLL, DLPF, sample rate, ranges, read-back.
 * Returns QG_TWI_OK, a bus error, or QG_TWI_ERROR with *whoami != 0x68 on a mismatch. */
qg_twi_status_t qg_imu_init(uint16_t rate_hz, uint8_t *whoami);
qg_twi_status_t qg_imu_read(qg_imu_sample_t *s);      /* one 14-byte burst */
qg_twi_status_t qg_imu_whoami(uint8_t *who);
uint8_t qg_imu_same_as_last(const qg_imu_sample_t *s); /* bit-identical to the previous read */

#endif
