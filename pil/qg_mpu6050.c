/* qg_mpu6050: MPU-6050 TWI slave model for simavr. See qg_mpu6050.h. */
#include "qg_mpu6050.h"

#include <math.h>
#include <stddef.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "avr_ioport.h"
#include "avr_twi.h"
#include "sim_io.h"

#define R_SMPLRT_DIV 0x19
#define R_CONFIG 0x1A
#define R_GYRO_CONFIG 0x1B
#define R_ACCEL_CONFIG 0x1C
#define R_ACCEL_CONFIG2 0x1D           /* MPU-6500 family only: the accelerometer's own DLPF */
#define R_INT_STATUS 0x3A
#define R_DATA 0x3B
#define R_PWR_MGMT_1 0x6B
#define R_WHO_AM_I 0x75

static const char *irq_names[2] = {"8>mpu6050.out", "32<mpu6050.in"};
static const double dlpf_bw_hz[8] = {260, 184, 94, 44, 21, 10, 5, 260};
/* MPU-6500 / 9250 register map (RM-MPU-6500A, CONFIG and ACCEL_CONFIG 2): the gyro's DLPF in
 * CONFIG, the accelerometer's in ACCEL_CONFIG2 (A_DLPF_CFG; reset 0: 460 Hz) */
static const double gyro_bw_6500_hz[8] = {250, 184, 92, 41, 20, 10, 5, 3600};
static const double accel_bw_6500_hz[8] = {460, 184, 92, 41, 20, 10, 5, 460};

static double uniform(qg_mpu6050_t *m)
{   /* xorshift64* */
    m->rng ^= m->rng >> 12; m->rng ^= m->rng << 25; m->rng ^= m->rng >> 27;
    return ((m->rng * 2685821657736338717ULL) >> 11) * (1.0 / 9007199254740992.0);
}

static double gauss(qg_mpu6050_t *m)
{
    double u1 = uniform(m), u2 = uniform(m);
    if (u1 < 1e-300) u1 = 1e-300;
    return sqrt(-2.0 * log(u1)) * cos(6.283185307179586 * u2);
}

static void put16(uint8_t *p, double v)
{
    long x = lround(v);
    if (x > 32767) x = 32767;
    if (x < -32768) x = -32768;
    p[0] = (uint8_t)((uint16_t)x >> 8);
    p[1] = (uint8_t)((uint16_t)x & 0xff);
}

static void reset_regs(qg_mpu6050_t *m)
{
    memset(m->reg, 0, sizeof m->reg);
    /* after power-up: the MPU-6050 asleep; the MPU-6500 family awake on the auto-selected clock */
    m->reg[R_PWR_MGMT_1] = m->family_6500 ? 0x01 : 0x40;
    m->filt_init = 0;
}

static double sample_period_s(qg_mpu6050_t *m)
{
    int dlpf = m->reg[R_CONFIG] & 7;
    double gyro_rate = (dlpf == 0 || dlpf == 7) ? 8000.0 : 1000.0;
    return (1.0 + m->reg[R_SMPLRT_DIV]) / gyro_rate;
}

static void take_sample(qg_mpu6050_t *m, double dt)
{
    if ((m->reg[R_PWR_MGMT_1] & 0x40) || m->freeze)
        return;                       /* asleep or frozen: registers keep their value */
    double acc_lsb = 16384.0 / (double)(1 << ((m->reg[R_ACCEL_CONFIG] >> 3) & 3));   /* LSB per g */
    double gyro_lsb = 131.0 / (double)(1 << ((m->reg[R_GYRO_CONFIG] >> 3) & 3));     /* LSB per deg/s */
    double bw = m->family_6500 ? gyro_bw_6500_hz[m->reg[R_CONFIG] & 7] : dlpf_bw_hz[m->reg[R_CONFIG] & 7];
    double bw_acc = m->family_6500 ? accel_bw_6500_hz[m->reg[R_ACCEL_CONFIG2] & 7] : bw;
    double a = dt / (dt + 1.0 / (6.283185307179586 * bw));
    double a_acc = dt / (dt + 1.0 / (6.283185307179586 * bw_acc));
    for (int i = 0; i < 3; i++) {
        double acc = m->true_acc[i] + m->acc_bias[i];
        double gyr = m->true_gyro[i] + m->gyro_bias[i];
        if (!m->filt_init) { m->filt_acc[i] = acc; m->filt_gyro[i] = gyr; }
        m->filt_acc[i] += a_acc * (acc - m->filt_acc[i]);
        m->filt_gyro[i] += a * (gyr - m->filt_gyro[i]);
        double an = m->filt_acc[i] + m->acc_noise * gauss(m);
        double gn = m->filt_gyro[i] + m->gyro_noise * gauss(m);
        put16(&m->reg[R_DATA + 2 * i], an / 9.80665 * acc_lsb);
        put16(&m->reg[R_DATA + 8 + 2 * i], gn * (180.0 / 3.141592653589793) * gyro_lsb);
    }
    m->filt_init = 1;
    put16(&m->reg[R_DATA + 6], (m->temp_c - 36.53) * 340.0);
    m->reg[R_INT_STATUS] |= 0x01;     /* DATA_RDY */
    m->samples++;
}

static avr_cycle_count_t sample_timer(avr_t *avr, avr_cycle_count_t when, void *param)
{
    qg_mpu6050_t *m = (qg_mpu6050_t *)param;
    double dt = sample_period_s(m);
    take_sample(m, dt);
    avr_cycle_count_t next = (avr_cycle_count_t)(dt * avr->frequency + 0.5);
    return when + (next ? next : 1);
}

static uint8_t read_reg(qg_mpu6050_t *m, uint8_t r)
{
    r &= 0x7f;
    if (r == R_WHO_AM_I)
        return m->whoami;
    if (r >= R_DATA && r < R_DATA + 14)
        return m->latch[r - R_DATA];
    if (r == R_INT_STATUS) {
        uint8_t v = m->reg[r];
        m->reg[r] &= ~0x01;           /* cleared on read */
        return v;
    }
    return m->reg[r];
}

static void write_reg(qg_mpu6050_t *m, uint8_t r, uint8_t v)
{
    r &= 0x7f;
    if (r == R_WHO_AM_I || (r >= R_DATA && r < R_DATA + 14))
        return;                       /* read-only */
    if (r == R_PWR_MGMT_1 && (v & 0x80)) {
        reset_regs(m);
        return;
    }
    m->reg[r] = v;
}

static void status_hook(avr_irq_t *irq, uint32_t value, void *param)
{
    (void)irq; (void)param;
    fprintf(stderr, "mpu6050: twi status %02x\n", value);
}

static avr_cycle_count_t probe_timer(avr_t *avr, avr_cycle_count_t when, void *param)
{
    (void)param;
    fprintf(stderr, "mpu6050:   +probe cyc %llu TWSR %02x TWCR %02x\n", (unsigned long long)when, avr->data[0xB9], avr->data[0xBC]);
    return 0;
}

static void twi_hook(avr_irq_t *irq, uint32_t value, void *param)
{
    qg_mpu6050_t *m = (qg_mpu6050_t *)param;
    avr_twi_msg_irq_t v;
    (void)irq;
    v.u.v = value;
    if (m->trace)
        fprintf(stderr, "mpu6050: cyc %llu msg %02x addr %02x data %02x TWSR %02x TWCR %02x\n",
                (unsigned long long)m->avr->cycle, v.u.twi.msg, v.u.twi.addr, v.u.twi.data,
                m->avr->data[0xB9], m->avr->data[0xBC]);
    if (m->trace > 1) {
        avr_cycle_timer_register(m->avr, 3, probe_timer, m);
    }

    if (v.u.twi.msg & TWI_COND_STOP)
        m->selected = 0;
    if (v.u.twi.msg & TWI_COND_START) {
        m->selected = 0;
        if ((v.u.twi.addr >> 1) == m->addr7) {
            if (m->nack || m->sda_low) {
                m->nacks_sent++;
                return;
            }
            if (m->glitch_nack) {
                m->glitch_nack = 0;
                m->nacks_sent++;
                return;
            }
            m->selected = v.u.twi.addr;
            m->first_write = 1;
            if (v.u.twi.addr & 1) {          /* read: latch a coherent sample */
                memcpy(m->latch, &m->reg[R_DATA], 14);
                m->bursts++;
            }
            avr_raise_irq(m->irq + TWI_IRQ_INPUT, avr_twi_irq_msg(TWI_COND_ACK, m->selected, 1));
        }
    }
    if (!m->selected)
        return;
    if (v.u.twi.msg & TWI_COND_WRITE) {
        avr_raise_irq(m->irq + TWI_IRQ_INPUT, avr_twi_irq_msg(TWI_COND_ACK, m->selected, 1));
        if (m->first_write) {
            m->ptr = v.u.twi.data & 0x7f;
            m->first_write = 0;
        } else {
            write_reg(m, m->ptr, v.u.twi.data);
            m->ptr = (m->ptr + 1) & 0x7f;
            m->writes++;
        }
    }
    if (v.u.twi.msg & TWI_COND_READ) {
        uint8_t d = read_reg(m, m->ptr);
        m->ptr = (m->ptr + 1) & 0x7f;
        m->reads++;
        avr_raise_irq(m->irq + TWI_IRQ_INPUT, avr_twi_irq_msg(TWI_COND_READ, m->selected, d));
    }
}

void qg_mpu6050_init(qg_mpu6050_t *m, avr_t *avr, uint8_t addr7, uint64_t seed)
{
    memset(m, 0, sizeof *m);
    m->avr = avr;
    m->addr7 = addr7;
    m->whoami = 0x68;
    m->trace = getenv("QG_PIL_TRACE") ? atoi(getenv("QG_PIL_TRACE")) : 0;
    m->temp_c = 25.0;
    m->rng = seed ? seed : 0x9E3779B97F4A7C15ULL;
    m->true_acc[2] = 9.80665;
    reset_regs(m);
    m->irq = avr_alloc_irq(&avr->irq_pool, 0, 2, irq_names);
    avr_irq_register_notify(m->irq + TWI_IRQ_OUTPUT, twi_hook, m);
}

/* The bus pull-ups as the port's "external" state: SCL/SDA read high as inputs unless the
 * stuck-SDA fault holds SDA low (simavr otherwise lets the AVR's own pull-up win). */
static void set_lines(qg_mpu6050_t *m)
{
    avr_ioport_external_t ext = {.name = 'D', .mask = 0x03, .value = m->sda_low ? 0x01 : 0x03};
    avr_ioctl(m->avr, AVR_IOCTL_IOPORT_SET_EXTERNAL('D'), &ext);
    avr_irq_t *scl = avr_io_getirq(m->avr, AVR_IOCTL_IOPORT_GETIRQ('D'), 0);
    avr_irq_t *sda = avr_io_getirq(m->avr, AVR_IOCTL_IOPORT_GETIRQ('D'), 1);
    if (scl) avr_raise_irq(scl, 1);
    if (sda) avr_raise_irq(sda, m->sda_low ? 0 : 1);
}

void qg_mpu6050_set_sda_low(qg_mpu6050_t *m, int on)
{
    m->sda_low = on;
    set_lines(m);
}

void qg_mpu6050_chip_reset(qg_mpu6050_t *m)
{
    /* the AVR was reset (the MPU-6050 was not): cycle timers are gone, re-arm the sampler */
    avr_cycle_timer_cancel(m->avr, sample_timer, m);
    avr_cycle_timer_register(m->avr, m->avr->frequency / 1000, sample_timer, m);
    set_lines(m);
}

static void reset_hook(avr_io_t *io)
{
    qg_mpu6050_chip_reset((qg_mpu6050_t *)((char *)io - offsetof(qg_mpu6050_t, reset_io)));
}

void qg_mpu6050_attach(qg_mpu6050_t *m, char twi_name)
{
    uint32_t base = AVR_IOCTL_TWI_GETIRQ(twi_name);
    if (!avr_io_getirq(m->avr, base, TWI_IRQ_INPUT))
        base = AVR_IOCTL_TWI_GETIRQ(twi_name - '0');   /* some cores name the TWI 0, not '0' */
    avr_connect_irq(m->irq + TWI_IRQ_INPUT, avr_io_getirq(m->avr, base, TWI_IRQ_INPUT));
    avr_connect_irq(avr_io_getirq(m->avr, base, TWI_IRQ_OUTPUT), m->irq + TWI_IRQ_OUTPUT);
    if (m->trace)
        avr_irq_register_notify(avr_io_getirq(m->avr, base, TWI_IRQ_STATUS), status_hook, m);
    /* pull-ups: SCL = PD0, SDA = PD1 on the MEGA 2560 */
    set_lines(m);
    avr_cycle_timer_register(m->avr, m->avr->frequency / 1000, sample_timer, m);
    m->reset_io.kind = "qg_mpu6050";
    m->reset_io.reset = reset_hook;
    avr_register_io(m->avr, &m->reset_io);
}

void qg_mpu6050_set_chip(qg_mpu6050_t *m, uint8_t whoami)
{
    m->whoami = whoami;
    /* 0x70 MPU-6500, 0x71 MPU-9250, 0x73 MPU-9255, 0x75 a 9250 without its magnetometer: the
       6500's accelerometer/gyro registers; anything else behaves as an MPU-6050 */
    m->family_6500 = whoami == 0x70 || whoami == 0x71 || whoami == 0x73 || whoami == 0x75;
    reset_regs(m);
}
