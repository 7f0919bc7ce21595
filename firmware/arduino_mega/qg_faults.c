/* The supervisor's fault decisions: see qg_faults.h. */
#include "qg_faults.h"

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
