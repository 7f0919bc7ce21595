/* The IMU's sequencing: see qg_imuseq.h. */
#include "qg_imuseq.h"
#include "qg_imuhealth.h"
#include "qg_loop.h"
#include "qg_schedule.h"
#include "qg_twi.h"

#include <avr/interrupt.h>
#include <util/atomic.h>

#define WHOAMI_DIV (ticks_for_ms(QG_WHOAMI_PERIOD_MS) ? ticks_for_ms(QG_WHOAMI_PERIOD_MS) : 1)
#define WHOAMI_CYC (2UL * 4UL * 9UL * (F_CPU / (QG_TWI_HZ)))   /* its 4 bytes on the wire, twice */

qg_imu_sample_t qg_imu_sample;
uint8_t qg_imu_fresh;
static qg_imuhealth_t health;            /* the fault counts (qg_imuhealth.c) */
static uint16_t whoami_div;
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
    if (st != QG_TWI_OK && qg_imuhealth_setup_failed(&health, st, !qg_imu_family(who)))
        qg_say_who_unknown(who);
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
    qg_imu_fresh = qg_imuhealth_period(&health, st, &qg_imu_sample, who, qg_imu_who_accepted());
    if (st == QG_TWI_BUS_STUCK)
        qg_twi_recover();                 /* here, not in compare B: it takes ~100 us */
    whoami_next = 0;
    if (++whoami_div >= WHOAMI_DIV) {     /* from the start: the rate check sees its bus load */
        whoami_div = 0;
        whoami_next = 1;
    }
}

void qg_imuseq_tick_done(void) { whoami_bg = whoami_next; }

uint32_t qg_imuseq_faults(void) { return qg_imuhealth_faults(&health); }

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
