/* The supervisor's fault decisions: see qg_faults.h. */
#include "qg_faults.h"

uint32_t qg_faults_now(const qg_fault_inputs_t *in)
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

uint32_t qg_faults_pass(uint32_t a, uint32_t *latched, uint32_t *reported)
{
    uint32_t fresh = a & ~*reported;
    *latched |= a;
    *reported = a;
    return fresh;
}

uint8_t qg_faults_disarm(uint8_t armed, uint32_t a)
{
    return armed && (a & DISARM_MASK);
}

/* calibrated, the rate check passed, level, thrust 0, no level calibration under way, no fault
   that disarms, no ESC calibration, a ground station's heartbeat (unless its timeout is off),
   flight mode: a trajectory point (a fix too: no fix is a fault that disarms) */
uint8_t qg_faults_armable(const qg_arm_inputs_t *in)
{
    uint8_t ok = in->running && in->rate_checked && in->tlm_available && in->thrust_zero && in->level &&
                 !in->level_measuring && !(in->active & DISARM_MASK) && in->esccal_off;
    if (in->hb_timeout_ms)
        ok = ok && in->hb_seen;
#if !QG_BENCH_MODE
    ok = ok && in->have_target;
#endif
    return ok;
}

uint8_t qg_faults_arm(const qg_arm_inputs_t *in, uint32_t *latched)
{
    if (!qg_faults_armable(in))
        return 0;
    *latched = in->active;
    return 1;
}
