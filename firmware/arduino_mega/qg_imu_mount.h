/* The IMU chip's mounting ([imu] rotation through qg_params.h, included before this): each
 * body axis as an expression of the chip's counts, applied in place to a big-endian vector of
 * the burst. Plain C (no AVR headers): the host tests compile it too.
 * QG_IMU_H scales by sqrt(1/2) (46341 / 2^16, rounded) for the 45-degree rotations. */
#ifndef QG_IMU_MOUNT_H
#define QG_IMU_MOUNT_H

#include <stdint.h>

#ifndef QG_IMU_ROTATION
#define QG_IMU_ROTATION 0
#define QG_IMU_BODY_X(x, y, z) (x)
#define QG_IMU_BODY_Y(x, y, z) (y)
#define QG_IMU_BODY_Z(x, y, z) (z)
#endif
#define QG_IMU_H(v) ((int32_t)(((int32_t)(v) * 46341L + 32768L) >> 16))

static inline int16_t qg_imu_sat16(int32_t v)
{
    return v > 32767 ? 32767 : v < -32768 ? -32768 : (int16_t)v;
}

static inline void qg_imu_put16(uint8_t *p, int16_t v)
{
    p[0] = (uint8_t)((uint16_t)v >> 8);
    p[1] = (uint8_t)v;
}

/* one vector of the burst (accel at byte 0, gyro at byte 8), chip axes -> body axes */
static inline void qg_imu_to_body(uint8_t *w)
{
    int32_t x = (int16_t)((w[0] << 8) | w[1]), y = (int16_t)((w[2] << 8) | w[3]), z = (int16_t)((w[4] << 8) | w[5]);
    (void)x; (void)y; (void)z;
    qg_imu_put16(w, qg_imu_sat16(QG_IMU_BODY_X(x, y, z)));
    qg_imu_put16(w + 2, qg_imu_sat16(QG_IMU_BODY_Y(x, y, z)));
    qg_imu_put16(w + 4, qg_imu_sat16(QG_IMU_BODY_Z(x, y, z)));
}

#endif
