/* qg_mpu6050: an InvenSense MPU-6050 as a simavr TWI slave, fed with the true motion.
 *
 * Registers modelled: SMPLRT_DIV 0x19, CONFIG 0x1A (DLPF), GYRO_CONFIG 0x1B, ACCEL_CONFIG 0x1C,
 * INT_STATUS 0x3A, the 14 data bytes 0x3B..0x48 (accel xyz, temp, gyro xyz, big endian),
 * PWR_MGMT_1 0x6B (reset 0x40 = sleep; bit 7 device reset), WHO_AM_I 0x75 (0x68).
 * `set chip <whoami>` makes it another of the family: an MPU-6500/9250/9255 (0x70/0x71/0x73, and
 * 0x75 of 9250s without a magnetometer) wakes up awake and filters its accelerometer by
 * ACCEL_CONFIG2 0x1D (460 Hz until written), its gyro by CONFIG.
 * Register pointer auto-increments. Samples are taken at the configured sample rate
 * (gyro output rate 8 kHz with DLPF 0/7, else 1 kHz, divided by 1 + SMPLRT_DIV) from the last
 * true state, with per-axis bias, Gaussian noise and a first-order low-pass at the DLPF
 * bandwidth, scaled by the configured full-scale ranges and saturated to int16.
 * Faults: nack (never ACKs its address), sda_low (bus stuck: no ACK, SDA pin low),
 * freeze (data registers stop updating), glitch_nack (the next address phase is NACKed once),
 * whoami (value returned by WHO_AM_I).
 */
#ifndef QG_MPU6050_H
#define QG_MPU6050_H

#include <stdint.h>
#include "sim_avr.h"
#include "sim_irq.h"
#include "sim_io.h"

typedef struct qg_mpu6050_t {
    avr_t *avr;
    avr_irq_t *irq;              /* [0] to chip (TWI input), [1] from chip (TWI output) */
    uint8_t addr7;               /* 0x68 */
    uint8_t reg[128];
    uint8_t ptr;                 /* register pointer */
    uint8_t selected;            /* 0, or the 8-bit address byte of the current transfer */
    int first_write;             /* next written byte is the register pointer */
    uint8_t latch[14];           /* data registers as the master sees them (latched per burst) */
    /* true motion (SI, body frame): specific force m/s^2 and angular rate rad/s */
    double true_acc[3], true_gyro[3];
    double temp_c;
    /* sensor imperfections */
    double acc_bias[3], gyro_bias[3], acc_noise, gyro_noise;
    double filt_acc[3], filt_gyro[3];
    int filt_init;
    uint64_t rng;
    /* faults */
    int nack, sda_low, freeze, glitch_nack;
    uint8_t whoami;
    int family_6500;             /* MPU-6500/9250/9255 register behaviour (qg_mpu6050_set_chip) */
    int trace;                   /* QG_PIL_TRACE set: print every TWI message on stderr */
    /* counters */
    uint64_t samples, bursts, nacks_sent, reads, writes;
    avr_io_t reset_io;           /* pseudo peripheral: its reset() re-arms the sampler */
} qg_mpu6050_t;

void qg_mpu6050_init(qg_mpu6050_t *m, avr_t *avr, uint8_t addr7, uint64_t seed);
/* hook to the chip's TWI ('0'); also holds the SCL/SDA pins (PD0/PD1) high like pull-ups */
void qg_mpu6050_attach(qg_mpu6050_t *m, char twi_name);
void qg_mpu6050_set_sda_low(qg_mpu6050_t *m, int on);
/* which chip of the family it is, by its WHO_AM_I (power-up state, the 6500's register behaviour) */
void qg_mpu6050_set_chip(qg_mpu6050_t *m, uint8_t whoami);
/* after an AVR reset (its cycle timers are cleared); attach registers it as a reset hook */
void qg_mpu6050_chip_reset(qg_mpu6050_t *m);

#endif
