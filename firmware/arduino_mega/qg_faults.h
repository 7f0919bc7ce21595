/* The supervisor's fault decisions (this header, inline: the tick's; qg_faults.c: arming), as
 * functions of their inputs: the fault word now (qg_platform_config.h's QG_FAULT_* bits), one
 * supervisor pass's bookkeeping (latching, the faults to name, disarming) and the arming
 * predicate. The glue that reads the board's state, says the texts and queues the ACKs is
 * qg_supervisor.c.
 *
 * Pure C (no AVR headers): the tick calls it on the chip, the unit tests compile it for the host. */
#ifndef QG_FAULTS_H
#define QG_FAULTS_H

#include "qg_platform_config.h"

#include <stdint.h>

/* the faults that disarm, and refuse arming while active (the watchdog reset only informs) */
#define DISARM_MASK (QG_FAULT_IMU_TIMEOUT | QG_FAULT_IMU_NACK | QG_FAULT_WHOAMI | QG_FAULT_IMU_FROZEN | \
                     QG_FAULT_TILT | QG_FAULT_LAW_INVALID | QG_FAULT_HEARTBEAT | QG_FAULT_RATE_REFUSED | \
                     QG_FAULT_POSITION_LOST)

typedef struct {
    uint32_t boot;                /* set once: at boot, or by the rate check */
    uint32_t imu;                 /* the IMU's bits now (qg_imuhealth.c) */
    uint32_t now_ms;              /* the tick's millisecond count (wraps at 2^32) */
    uint32_t hb_last_ms;          /* now_ms of the ground station's last heartbeat */
    uint32_t fix_ms;              /* flight mode: now_ms of the last position fix */
    uint16_t hb_timeout_ms;       /* heartbeat loss after this long; 0: off */
    uint8_t running;              /* calibrated, the loop runs the law */
    uint8_t tilted;               /* roll or pitch beyond the tilt limit */
    uint8_t law_valid;            /* the law's last output finite and in range */
    uint8_t hb_seen;              /* a ground station's heartbeat was seen */
    uint8_t have_fix;             /* flight mode: a position fix was seen */
} qg_fault_inputs_t;

typedef struct {
    uint32_t active;              /* the active fault word */
    uint16_t hb_timeout_ms;       /* 0: no heartbeat needed */
    uint8_t running;              /* calibrated, the loop runs the law */
    uint8_t rate_checked;         /* the start-up rate check is done */
    uint8_t tlm_available;        /* the telemetry link is up */
    uint8_t thrust_zero;          /* the host's thrust setpoint is 0 */
    uint8_t level;                /* roll and pitch within the arming limit */
    uint8_t level_measuring;      /* a level calibration is measuring */
    uint8_t esccal_off;           /* no ESC calibration under way */
    uint8_t hb_seen;              /* a ground station's heartbeat was seen */
    uint8_t have_target;          /* flight mode: a trajectory target was received */
} qg_arm_inputs_t;

/* The tick's every pass (the active word, its bookkeeping, the disarm) is inline: out of line,
   with its input struct built and passed, the longest tick grew by ~400 cycles (fixed
   backstepping, flight mode, 640 Hz) and the background fell short of its idle share at the
   start-up rate check. */

/* the active fault word */
static inline uint32_t qg_faults_now(const qg_fault_inputs_t *in)
{
    uint32_t a = in->boot | in->imu;
    if (in->running && in->tilted)
        a |= QG_FAULT_TILT;
    if (!in->law_valid) a |= QG_FAULT_LAW_INVALID;
    /* unsigned differences: right across the wrap of the millisecond count */
    if (in->hb_timeout_ms && in->hb_seen && (uint32_t)(in->now_ms - in->hb_last_ms) > in->hb_timeout_ms)
        a |= QG_FAULT_HEARTBEAT;
#if !QG_BENCH_MODE
    if (!in->have_fix || (uint32_t)(in->now_ms - in->fix_ms) > QG_POSITION_TIMEOUT_MS)
        a |= QG_FAULT_POSITION_LOST;
#endif
    return a;
}

/* one supervisor pass with the active word a: latched |= a; returns the bits to name, the ones
   not active at the previous pass (a fault that clears and comes back is named again) */
static inline uint32_t qg_faults_pass(uint32_t a, uint32_t *latched, uint32_t *reported)
{
    uint32_t fresh = a & ~*reported;
    *latched |= a;
    *reported = a;
    return fresh;
}

/* armed and a fault that disarms: disarm */
static inline uint8_t qg_faults_disarm(uint8_t armed, uint32_t a)
{
    return armed && (a & DISARM_MASK);
}

uint8_t qg_faults_armable(const qg_arm_inputs_t *in);  /* arming would be accepted */
/* an arming request: 1 when accepted, and then the latched word starts again from the active one */
uint8_t qg_faults_arm(const qg_arm_inputs_t *in, uint32_t *latched);

#endif /* QG_FAULTS_H */
