/* The IMU's sequencing: see qg_imuseq.h. */
#include "qg_imuseq.h"
#include "qg_loop.h"
#include "qg_schedule.h"
#include "qg_twi.h"

#include <avr/interrupt.h>
#include <util/atomic.h>

#define IMU_FAIL_N (ticks_for_ms(QG_IMU_FAULT_MS) ? ticks_for_ms(QG_IMU_FAULT_MS) : 1)
#define IMU_FROZEN_N (ticks_for_ms(QG_IMU_FROZEN_MS) > 2 ? ticks_for_ms(QG_IMU_FROZEN_MS) : 3)
#define WHOAMI_DIV (ticks_for_ms(QG_WHOAMI_PERIOD_MS) ? ticks_for_ms(QG_WHOAMI_PERIOD_MS) : 1)
#define WHOAMI_CYC (2UL * 4UL * 9UL * (F_CPU / (QG_TWI_HZ)))   /* its 4 bytes on the wire, twice */

qg_imu_sample_t qg_imu_sample;
uint8_t qg_imu_fresh;
static uint16_t imu_fail_n, frozen_n, whoami_bad_n, whoami_div;
static uint8_t imu_last_err;
static uint16_t imu_errors;
static uint8_t whoami_next;               /* this period's WHO_AM_I read is due */
static volatile uint8_t whoami_bg;        /* ... and left to the background (see qg_imuseq_job()) */
static volatile uint8_t burst_started;    /* compare B came in this period */

ISR(TIMER1_COMPB_vect) { qg_imuseq_start_burst(); }

void qg_imuseq_init(void)
{
    uint8_t who = 0, i;
    qg_twi_status_t st;
    for (i = 0; i < 3; i++) {          /* bounded: three attempts */
        st = qg_imu_init((uint16_t)QG_INNER_RATE_HZ, &who);
        if (st == QG_TWI_OK)
            break;
    }
    if (st != QG_TWI_OK) {
        if (st == QG_TWI_ERROR && !qg_imu_family(who)) {
            whoami_bad_n = 2;
            qg_say_who_unknown(who);
        } else {
            imu_fail_n = IMU_FAIL_N;
            imu_last_err = (uint8_t)st;
        }
    }
}

/* compare B, IMU_LEAD_CYC before the tick: the burst runs on TWI interrupts from here */
void qg_imuseq_start_burst(void)
{
    qg_imu_request();
    burst_started = 1;
}

/* the sample the burst started by compare B read (see IMU_LEAD_CYC) */
void qg_imuseq_read(void)
{
    int16_t who;
    qg_twi_status_t st = qg_imu_collect(&qg_imu_sample, &who);
    burst_started = 0;
    qg_imu_fresh = 0;
    if (st == QG_TWI_OK) {
        imu_fail_n = 0;
        if (qg_imu_same_as_last(&qg_imu_sample)) {
            if (frozen_n < 0xFFFF) frozen_n++;
        } else {
            frozen_n = 0;
        }
        qg_imu_fresh = frozen_n < IMU_FROZEN_N;
        if (who >= 0)
            whoami_bad_n = who == qg_imu_who_accepted() ? 0 : (uint16_t)(whoami_bad_n + 1);
    } else {
        imu_last_err = (uint8_t)st;
        imu_errors++;
        if (imu_fail_n < 0xFFFF) imu_fail_n++;
        if (st == QG_TWI_BUS_STUCK)
            qg_twi_recover();             /* here, not in compare B: it takes ~100 us */
    }
    whoami_next = 0;
    if (++whoami_div >= WHOAMI_DIV) {     /* from the start: the rate check sees its bus load */
        whoami_div = 0;
        whoami_next = 1;
    }
}

void qg_imuseq_tick_done(void) { whoami_bg = whoami_next; }

uint32_t qg_imuseq_faults(void)
{
    uint32_t a = 0;
    if (imu_fail_n >= IMU_FAIL_N)
        a |= imu_last_err == QG_TWI_NACK ? QG_FAULT_IMU_NACK : QG_FAULT_IMU_TIMEOUT;
    if (frozen_n >= IMU_FROZEN_N) a |= QG_FAULT_IMU_FROZEN;
    if (whoami_bad_n >= 2) a |= QG_FAULT_WHOAMI;
    return a;
}

uint8_t qg_imuseq_job(void)
{
    uint8_t go = 0;
    if (!whoami_bg)
        return 0;
    /* WHO_AM_I from here, so its ~6 bus interrupts fall in the background, not in a tick:
       after this period's burst (chained if it is still on the bus), and only with the
       wire time left before the next tick (an abort mid-byte could leave SDA held low) */
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE) {
        if (burst_started) {
            if (qg_loop_since_tick() + WHOAMI_CYC < PERIOD_CYC) {
                qg_imu_request_whoami();
                go = 1;
            }
            whoami_bg = 0;            /* read now, or too late: a later period reads it */
        }
    }
    return go;
}
