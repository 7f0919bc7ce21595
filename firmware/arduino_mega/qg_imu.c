/* MPU-6050 register-level driver. See qg_imu.h. */
#include "qg_imu.h"
#include "qg_platform_config.h"

#include <avr/wdt.h>
#include <string.h>
#include <util/delay.h>

#define R_SMPLRT_DIV 0x19
#define R_CONFIG 0x1A
#define R_GYRO_CONFIG 0x1B
#define R_ACCEL_CONFIG 0x1C
#define R_ACCEL_XOUT_H 0x3B
#define R_PWR_MGMT_1 0x6B
#define R_WHO_AM_I 0x75

static uint8_t last_raw[14];

static float acc_scale(void)   /* m/s^2 per LSB */
{
    return 9.80665f / (16384.0f / (float)(1 << QG_MPU_ACCEL_FS));
}

static float gyro_scale(void)  /* rad/s per LSB */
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
    uint8_t div, back[4];
    *whoami = 0;
    s = qg_imu_whoami(whoami);
    if (s != QG_TWI_OK)
        return s;
    if (*whoami != 0x68)
        return QG_TWI_ERROR;
    if ((s = qg_twi_write_reg(QG_MPU_ADDR, R_PWR_MGMT_1, 0x80)) != QG_TWI_OK)   /* device reset */
        return s;
    wait_ms(100);
    if ((s = qg_twi_write_reg(QG_MPU_ADDR, R_PWR_MGMT_1, 0x01)) != QG_TWI_OK)   /* wake, PLL X gyro */
        return s;
    wait_ms(10);
    /* sample rate = 1 kHz / (1 + div) with the DLPF on; at least the loop rate */
    div = (uint8_t)(rate_hz >= 1000 ? 0 : (1000 / rate_hz) - 1);
    if ((s = qg_twi_write_reg(QG_MPU_ADDR, R_SMPLRT_DIV, div)) != QG_TWI_OK) return s;
    if ((s = qg_twi_write_reg(QG_MPU_ADDR, R_CONFIG, QG_MPU_DLPF & 7)) != QG_TWI_OK) return s;
    if ((s = qg_twi_write_reg(QG_MPU_ADDR, R_GYRO_CONFIG, (QG_MPU_GYRO_FS & 3) << 3)) != QG_TWI_OK) return s;
    if ((s = qg_twi_write_reg(QG_MPU_ADDR, R_ACCEL_CONFIG, (QG_MPU_ACCEL_FS & 3) << 3)) != QG_TWI_OK) return s;
    if ((s = qg_twi_read_regs(QG_MPU_ADDR, R_SMPLRT_DIV, back, 4)) != QG_TWI_OK)
        return s;
    if (back[0] != div || back[1] != (QG_MPU_DLPF & 7) || back[2] != ((QG_MPU_GYRO_FS & 3) << 3) ||
        back[3] != ((QG_MPU_ACCEL_FS & 3) << 3))
        return QG_TWI_ERROR;
    wait_ms(20);                                 /* first samples through the DLPF */
    memset(last_raw, 0, sizeof last_raw);
    return QG_TWI_OK;
}

qg_twi_status_t qg_imu_read(qg_imu_sample_t *s)
{
    qg_twi_status_t st = qg_twi_read_regs(QG_MPU_ADDR, R_ACCEL_XOUT_H, s->raw, 14);
    if (st != QG_TWI_OK)
        return st;
    {
        const float as = acc_scale(), gs = gyro_scale();
        uint8_t i;
        for (i = 0; i < 3; i++) {
            int16_t a = (int16_t)((s->raw[2 * i] << 8) | s->raw[2 * i + 1]);
            int16_t g = (int16_t)((s->raw[8 + 2 * i] << 8) | s->raw[8 + 2 * i + 1]);
            s->acc[i] = (float)a * as;
            s->gyro[i] = (float)g * gs;
        }
        s->temp_c = (float)(int16_t)((s->raw[6] << 8) | s->raw[7]) / 340.0f + 36.53f;
    }
    return QG_TWI_OK;
}

uint8_t qg_imu_same_as_last(const qg_imu_sample_t *s)
{
    uint8_t same = memcmp(s->raw, last_raw, 14) == 0;
    memcpy(last_raw, s->raw, 14);
    return same;
}
