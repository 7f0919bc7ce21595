/* MPU-6050 / MPU-6500 family driver on qg_twi: configuration (polled), the loop's 14-byte burst from ACCEL_XOUT_H
 * (0x3B) on TWI interrupts, the gyro's scale for the configured range (frozen data: qg_imuhealth.c). */
#ifndef QG_IMU_H
#define QG_IMU_H

#include <stdint.h>
#include "qg_twi.h"

typedef struct {
    uint8_t raw[14]; /* the burst: ax ay az temp gx gy gz, big-endian int16, turned from the chip's
                        axes into the body's by qg_imu_collect() ([imu] rotation) */
} qg_imu_sample_t;

/* raw word k of the burst: 0..2 accel x/y/z, 3 temperature, 4..6 gyro x/y/z (LSB) */
static inline int16_t qg_imu_raw(const qg_imu_sample_t *s, uint8_t k)
{
    return (int16_t)((s->raw[2 * k] << 8) | s->raw[2 * k + 1]);
}

/* The family by its WHO_AM_I: QG_IMU_MPU6050 (0x68; 0x72 clones), QG_IMU_MPU6500 (0x70 MPU-6500,
 * 0x71 MPU-9250, 0x73 MPU-9255, 0x75 9250s without a magnetometer), 0 for any other value. */
enum { QG_IMU_MPU6050 = 1, QG_IMU_MPU6500 = 2 };
uint8_t qg_imu_family(uint8_t who);
/* WHO_AM_I check, reset (the 6500 family: and its signal paths), wake, DLPF (the 6500's
 * accelerometer: ACCEL_CONFIG2), sample rate, ranges, read-back. Returns QG_TWI_OK, a bus
 * error, or QG_TWI_ERROR (*whoami = the byte read; qg_imu_family(*whoami) == 0: not one of
 * the family). */
qg_twi_status_t qg_imu_init(uint16_t rate_hz, uint8_t *whoami);
uint8_t qg_imu_who_accepted(void);   /* the WHO_AM_I of the chip set up (0: none): the loop's check */
/* The loop's read, interrupt-driven (qg_twi_async_*): qg_imu_request() starts the burst and
 * returns at once (QG_TWI_BUS_STUCK if the lines are not idle: no recovery here, it may run in
 * an interrupt); qg_imu_request_whoami() adds a WHO_AM_I read, chained to the burst if it is
 * still on the bus, else on its own; qg_imu_collect() takes the result, raw[] only
 * (QG_TWI_TIMEOUT if the transfer has not finished: it is then aborted). *who = the WHO_AM_I
 * read, or -1 when none was requested or it failed. */
qg_twi_status_t qg_imu_request(void);
void qg_imu_request_whoami(void);
qg_twi_status_t qg_imu_collect(qg_imu_sample_t *s, int16_t *who);
float qg_imu_gyro_scale(void);                        /* rad/s per gyro LSB (QG_MPU_GYRO_FS) */
qg_twi_status_t qg_imu_whoami(uint8_t *who);
/* the sample's (body-frame) accelerometer has gravity down the body z axis, within 60 degrees:
 * a board at rest that fails it has its chip mounted otherwise than [imu] rotation says */
uint8_t qg_imu_gravity_down(const qg_imu_sample_t *s);

#endif
