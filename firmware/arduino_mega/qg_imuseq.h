/* The IMU's sequencing (qg_imuseq.c): the burst Timer1's compare B starts ahead of each tick, the
 * sample the tick collects, the periodic WHO_AM_I read (in the background); each period's outcome
 * goes to the fault counts of qg_imuhealth.c (timeout/NACK, frozen data, WHO_AM_I mismatch). */
#ifndef QG_IMUSEQ_H
#define QG_IMUSEQ_H

#include "qg_imu.h"
#include "qg_timebase.h"

#include <stdint.h>

/* The IMU burst (3 address/register bytes + 14 data, 9 bits each) and, every WHOAMI_DIV ticks,
   the WHO_AM_I read (4 more bytes; started when the tick's work is done, so its interrupts fall
   outside the tick), at QG_TWI_HZ on a real wire. Compare B starts the burst this long (plus
   25 % and the interrupt latency) before the tick, so the tick finds a sample about one transfer
   old, not a whole period old, and the CPU never waits on the bus. */
#define IMU_BUS_CYC ((17UL + 4UL) * 9UL * (F_CPU / (QG_TWI_HZ)))
#define IMU_LEAD_CYC (IMU_BUS_CYC + IMU_BUS_CYC / 4UL + 800UL)
#define T1_COMPB ((uint16_t)(IMU_LEAD_CYC < PERIOD_CYC ? (PERIOD_CYC - IMU_LEAD_CYC) / T1_PRESCALE : 0))

extern qg_imu_sample_t qg_imu_sample;     /* the tick's sample */
extern uint8_t qg_imu_fresh;              /* ... read this tick and not frozen */

void qg_imuseq_init(void);                /* set-up: the chip (three attempts), or its fault */
void qg_imuseq_start_burst(void);         /* compare B (and set-up): start the burst */
void qg_imuseq_read(void);                /* tick: collect the sample the burst read */
void qg_imuseq_tick_done(void);           /* tick, its work done: a WHO_AM_I read may go */
uint32_t qg_imuseq_faults(void);          /* tick: the IMU's fault bits now */
uint8_t qg_imuseq_job(void);              /* background: the WHO_AM_I read, when due and in time */

#endif /* QG_IMUSEQ_H */
