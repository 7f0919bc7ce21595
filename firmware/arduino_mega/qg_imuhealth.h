/* The IMU's fault logic (qg_imuhealth.c), one period at a time: the bus's outcome of the tick's
 * read (qg_twi_status_t), the sample, the WHO_AM_I byte when one was read, and the counts they
 * keep: consecutive failed reads (QG_IMU_FAULT_MS -> fault 1 or 2 by the last error), samples
 * bit-identical to the one before (QG_IMU_FROZEN_MS -> fault 8), consecutive WHO_AM_I
 * mismatches (QG_WHOAMI_MISSES -> fault 4). A count resets on its own good outcome, so a fault
 * clears when its condition does: the supervisor latches it (qg_faults_latched).
 *
 * Pure C (no AVR headers): qg_imuseq.c calls it from the tick, the unit tests compile it for the
 * host. */
#ifndef QG_IMUHEALTH_H
#define QG_IMUHEALTH_H

#include "qg_imu.h"
#include "qg_timebase.h"

#include <stdint.h>

/* the counts that raise a fault, in ticks of the loop (at least one; frozen: at least three) */
#define QG_IMU_FAIL_N (ticks_for_ms(QG_IMU_FAULT_MS) ? ticks_for_ms(QG_IMU_FAULT_MS) : 1)
#define QG_IMU_FROZEN_N (ticks_for_ms(QG_IMU_FROZEN_MS) > 2 ? ticks_for_ms(QG_IMU_FROZEN_MS) : 3)
#define QG_WHOAMI_MISSES 2        /* WHO_AM_I reads in a row that are not the chip set up */

typedef struct {
    uint16_t fail_n;              /* reads in a row that failed on the bus */
    uint16_t frozen_n;            /* good reads in a row bit-identical to the one before */
    uint16_t whoami_bad_n;        /* WHO_AM_I reads in a row that did not match */
    uint8_t last_err;             /* the bus's status of the last failed read */
    uint8_t last_raw[14];         /* the last good read's bytes (zero before the first) */
} qg_imuhealth_t;

/* the set-up failed with st after its attempts (`unknown`: the WHO_AM_I read names no chip of
   the family): the fault holds from the first tick. Returns 1 when it is the WHO_AM_I's. */
uint8_t qg_imuhealth_setup_failed(qg_imuhealth_t *h, qg_twi_status_t st, uint8_t unknown);
/* one period's read: its bus status st, the sample s (read only when st is QG_TWI_OK), who = the
   WHO_AM_I byte read with it or -1, who_ok = the chip's. Returns 1 when the sample is fresh
   (read, and not yet frozen). */
uint8_t qg_imuhealth_period(qg_imuhealth_t *h, qg_twi_status_t st, const qg_imu_sample_t *s, int16_t who,
                            uint8_t who_ok);
uint32_t qg_imuhealth_faults(const qg_imuhealth_t *h);   /* the IMU's QG_FAULT_* bits now */

#endif /* QG_IMUHEALTH_H */
