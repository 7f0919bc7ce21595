/* MPU-6050 / MPU-6500 family register-level driver. See qg_imu.h. */
#include "qg_imu.h"
#include "qg_platform_config.h"

#include <avr/wdt.h>
#include <string.h>
#include <util/delay.h>

#define R_SMPLRT_DIV 0x19
#define R_CONFIG 0x1A
#define R_GYRO_CONFIG 0x1B
#define R_ACCEL_CONFIG 0x1C
#define R_ACCEL_CONFIG2 0x1D            /* MPU-6500 family: the accelerometer's DLPF */
#define R_SIGNAL_PATH_RESET 0x68
#define R_ACCEL_XOUT_H 0x3B
#define R_PWR_MGMT_1 0x6B
#define R_WHO_AM_I 0x75

static uint8_t who_accepted;            /* the WHO_AM_I the set-up accepted (0: none) */

uint8_t qg_imu_family(uint8_t who)
{
    switch (who) {
    case 0x68:              /* MPU-6050 (and MPU-6000) */
    case 0x72:              /* GY-521 clones: MPU-6050 registers */
        return QG_IMU_MPU6050;
    case 0x70:              /* MPU-6500 */
    case 0x71:              /* MPU-9250 */
    case 0x73:              /* MPU-9255 */
    case 0x75:              /* MPU-9250 boards without the magnetometer: MPU-6500 registers */
        return QG_IMU_MPU6500;
    default:
        return 0;
    }
}

uint8_t qg_imu_who_accepted(void)
{
    return who_accepted;
}

#include "qg_imu_mount.h"

float qg_imu_gyro_scale(void)  /* rad/s per LSB */
{
    return (3.14159265f / 180.0f) / (131.0f / (float)(1 << QG_MPU_GYRO_FS));
}

qg_twi_status_t qg_imu_whoami(uint8_t *who)
{
    return qg_twi_read_regs(QG_MPU_ADDR, R_WHO_AM_I, who, 1);
}

static void wait_ms(uint16_t ms)
{
    while (ms--) {
        _delay_ms(1);
        wdt_reset();
    }
}

qg_twi_status_t qg_imu_init(uint16_t rate_hz, uint8_t *whoami)
{
    qg_twi_status_t s;
    uint8_t div, back[5], family, n;
    *whoami = 0;
    who_accepted = 0;
    s = qg_imu_whoami(whoami);
    if (s != QG_TWI_OK)
        return s;
    family = qg_imu_family(*whoami);
    if (!family)
        return QG_TWI_ERROR;
    if ((s = qg_twi_write_reg(QG_MPU_ADDR, R_PWR_MGMT_1, 0x80)) != QG_TWI_OK)   /* device reset */
        return s;
    wait_ms(100);
    if (family == QG_IMU_MPU6500) {
        /* the 6500's register map: reset the gyro, accelerometer and temperature signal paths
           after the device reset */
        if ((s = qg_twi_write_reg(QG_MPU_ADDR, R_SIGNAL_PATH_RESET, 0x07)) != QG_TWI_OK)
            return s;
        wait_ms(100);
    }
    /* wake on the X gyro's PLL (MPU-6050) / the best clock available (6500: CLKSEL 1) */
    if ((s = qg_twi_write_reg(QG_MPU_ADDR, R_PWR_MGMT_1, 0x01)) != QG_TWI_OK)
        return s;
    wait_ms(10);
    /* sample rate = 1 kHz / (1 + div) with the DLPF on; at least the loop rate */
    div = (uint8_t)(rate_hz >= 1000 ? 0 : (1000 / rate_hz) - 1);
    if ((s = qg_twi_write_reg(QG_MPU_ADDR, R_SMPLRT_DIV, div)) != QG_TWI_OK) return s;
    if ((s = qg_twi_write_reg(QG_MPU_ADDR, R_CONFIG, QG_MPU_DLPF & 7)) != QG_TWI_OK) return s;
    if ((s = qg_twi_write_reg(QG_MPU_ADDR, R_GYRO_CONFIG, (QG_MPU_GYRO_FS & 3) << 3)) != QG_TWI_OK) return s;
    if ((s = qg_twi_write_reg(QG_MPU_ADDR, R_ACCEL_CONFIG, (QG_MPU_ACCEL_FS & 3) << 3)) != QG_TWI_OK) return s;
    /* the 6500 filters its accelerometer by ACCEL_CONFIG2 (460 Hz after reset): the same
       bandwidth code as the gyro's (2: 92 Hz; the 6050's DLPF 2 is 94 Hz for both) */
    if (family == QG_IMU_MPU6500 &&
        (s = qg_twi_write_reg(QG_MPU_ADDR, R_ACCEL_CONFIG2, QG_MPU_DLPF & 7)) != QG_TWI_OK) return s;
    n = family == QG_IMU_MPU6500 ? 5 : 4;
    if ((s = qg_twi_read_regs(QG_MPU_ADDR, R_SMPLRT_DIV, back, n)) != QG_TWI_OK)
        return s;
    if (back[0] != div || back[1] != (QG_MPU_DLPF & 7) || back[2] != ((QG_MPU_GYRO_FS & 3) << 3) ||
        back[3] != ((QG_MPU_ACCEL_FS & 3) << 3) || (n == 5 && back[4] != (QG_MPU_DLPF & 7)))
        return QG_TWI_ERROR;
    wait_ms(20);                                 /* first samples through the DLPF */
    who_accepted = *whoami;
    return QG_TWI_OK;
}

/* the transfer in flight writes here, never into the caller's sample */
static uint8_t burst[14], who_byte;
static const qg_twi_read_t reads[2] = {{R_ACCEL_XOUT_H, 14, burst}, {R_WHO_AM_I, 1, &who_byte}};
static uint8_t who_mode;                  /* 0 none, 1 chained to the burst, 2 a transfer of its own */
static qg_twi_status_t burst_status;      /* the burst's, when WHO_AM_I ran on its own */

qg_twi_status_t qg_imu_request(void)
{
    who_mode = 0;
    return qg_twi_async_start(QG_MPU_ADDR, reads, 1);
}

void qg_imu_request_whoami(void)
{
    qg_twi_status_t prev;
    if (qg_twi_async_then(QG_MPU_ADDR, &reads[1], &prev)) {
        who_mode = 1;
    } else {
        who_mode = 2;
        burst_status = prev;
    }
}

qg_twi_status_t qg_imu_collect(qg_imu_sample_t *s, int16_t *who)
{
    qg_twi_status_t st = qg_twi_async_finish(), who_st = st;
    *who = -1;
    if (who_mode == 2)
        st = burst_status;                /* a failed WHO_AM_I read alone: the next burst says */
    if (st != QG_TWI_OK)
        return st;
    memcpy(s->raw, burst, sizeof burst);
#if QG_IMU_ROTATION != 0
    qg_imu_to_body(s->raw);                /* everything after this reads body-frame counts */
    qg_imu_to_body(s->raw + 8);
#endif
    if (who_mode && who_st == QG_TWI_OK)
        *who = who_byte;
    return QG_TWI_OK;
}

uint8_t qg_imu_gravity_down(const qg_imu_sample_t *s)
{
    /* at rest the accelerometer reads +1 g up the body z axis (the reaction to gravity); below
       half of it (tilted past 60 degrees, on its side, upside down) the mounting is wrong */
    return qg_imu_raw(s, 2) > (int16_t)((16384L >> QG_MPU_ACCEL_FS) / 2);
}
