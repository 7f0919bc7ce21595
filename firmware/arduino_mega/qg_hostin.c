/* The host's setpoint and flight-mode samples as the law's inputs: see qg_hostin.h. */
#include "qg_hostin.h"

#include "qg_estimator.h"
#include "qg_loop.h"
#include "qg_mavparam.h"
#include "qg_supervisor.h"
#include "qg_telemetry.h"

#include <avr/interrupt.h>
#include <string.h>
#include <util/atomic.h>

/* lowest U1 the laws are built for: min_thrust_ratio x m g */
#ifdef QG_CTRL_MIN_THRUST_RATIO
#define U1_MIN ((QG_CTRL_MIN_THRUST_RATIO) * (QG_PARAM_m) * (QG_PARAM_g))
#else
#define U1_MIN 0.0f
#endif

/* The attitude reference: the background prepares it from the host's setpoint (clamped, thrust
   -> U1, converted to the law's format: four conversions, ~1k cycles, kept out of the tick) and
   the tick latches it at QG_OUTER_RATE_HZ; qg_ref_* are its floats (telemetry). */
typedef struct {
    float f[4];                           /* phi_d, theta_d, psi_d, U1 */
    qg_attitude_reference_t a;
    uint8_t takeoff;                      /* thrust >= [firmware] takeoff_thrust: spool up */
} setpoint_t;
static setpoint_t sp_next;                /* background-written, published with sp_ready */
static volatile uint8_t sp_ready, sp_wanted;
qg_attitude_reference_t qg_aref;
float qg_ref_phi, qg_ref_theta, qg_ref_psi;
static float ref_u1 = U1_MIN;
uint8_t qg_sp_takeoff;

void qg_setpoint_prepare(void)
{
    const float lim = 0.8f * qg_settings.tilt_limit_rad;
    setpoint_t n;
    uint8_t i;
    float p = qg_tlm.phi_d, t = qg_tlm.theta_d;
    if (p > lim) p = lim;
    if (p < -lim) p = -lim;
    if (t > lim) t = lim;
    if (t < -lim) t = -lim;
    n.f[0] = p;
    n.f[1] = t;
    n.f[2] = qg_tlm.psi_d;
    n.f[3] = qg_tlm.thrust * 4.0f * QG_PARAM_b * QG_PARAM_omega_max * QG_PARAM_omega_max;
    if (n.f[3] < U1_MIN)
        n.f[3] = U1_MIN;     /* the law's declared envelope (the fixed back end clamps below it) */
    n.takeoff = qg_tlm.thrust >= QG_TAKEOFF_THRUST;
    for (i = 0; i < 4; i++)
        qg_attitude_reference_elem_from_float(&n.a, i, n.f[i]);
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE) {
        sp_next = n;
        sp_ready = 1;
    }
}

void qg_setpoint_latch(void)
{
    if (!sp_ready)
        return;
    qg_ref_phi = sp_next.f[0];
    qg_ref_theta = sp_next.f[1];
    qg_ref_psi = sp_next.f[2];
    ref_u1 = sp_next.f[3];
    qg_aref = sp_next.a;
    qg_sp_takeoff = sp_next.takeoff;
    sp_ready = 0;
}

void qg_setpoint_on_arm(void)
{
    qg_ref_phi = qg_ref_theta = 0.0f;
    qg_ref_psi = qg_tlm.psi_d;
    qg_attitude_reference_elem_from_float(&qg_aref, 0, qg_ref_phi);
    qg_attitude_reference_elem_from_float(&qg_aref, 1, qg_ref_theta);
    qg_attitude_reference_elem_from_float(&qg_aref, 2, qg_ref_psi);
    sp_wanted = 1;                /* the host's setpoint again at the next latch */
}

uint8_t qg_setpoint_job(void)
{
    uint8_t m;
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE) {
        m = (uint8_t)(sp_wanted | qg_tlm.setpoint_new);
        sp_wanted = 0;
        qg_tlm.setpoint_new = 0;
    }
    if (!m)
        return 0;
    qg_part = 3;
    qg_setpoint_prepare();
    qg_part = 0;
    return 1;
}

#if !QG_BENCH_MODE
#define FIX_HOLD_TICKS ticks_for_ms(QG_POSITION_TIMEOUT_MS)   /* then fault 512 disarms */
#define REF_HOLD_TICKS ticks_for_ms(500)  /* no trajectory point for 0.5 s: hold the last point */

static fix_in_t fix_next;                 /* background-written, published with its flag */
fix_in_t qg_fix_cur;
static ref_in_t ref_next;
ref_in_t qg_ref_cur;
static volatile uint8_t fix_ready, ref_ready;
volatile uint32_t qg_fix_ms;
volatile uint8_t qg_have_fix;
uint8_t qg_have_target;
static uint32_t mocap_last_clock;         /* the last ATT_POS_MOCAP's stamp (its period: mocap_gain) */
static uint8_t mocap_seen;

/* the blend weight a motion-capture sample of `period` s asks for, min(1, period / tau_s), over the
   generated blend's own (the accelerometer's period over tau_s); periods outside (0, 0.25] s (a
   first sample, a gap) count as one accelerometer period */
static float mocap_gain(float period)
{
    float k = period * (float)(1.0 / QG_EST_TAU_S);   /* constants folded: no division at run time */
    if (!(period > 0.0f && period <= 0.25f))
        return 1.0f;
    return (k < 1.0f ? k : 1.0f) * (float)(1.0 / QG_EST_BLEND_K);
}

/* seconds from the clock stamp c to the compare match of tick tk (qg_cycles_since(0)'s clock) */
static float seconds_to_tick(uint32_t tk, uint32_t c)
{
    return (float)(int32_t)(tk * PERIOD_CYC - c) * (1.0f / (float)F_CPU);
}

void qg_hostin_take(void)
{
    uint32_t tk = qg_loop_next_tick();
    uint8_t i;
    if (qg_tlm.fix_new) {
        fix_in_t *n = &fix_next;
        const float *h = qg_tlm.fix;
        float dt = seconds_to_tick(tk, qg_tlm.fix_clock);
        qg_tlm.fix_new = 0;
        fix_ready = 0;                    /* (one not latched yet is replaced by this newer one) */
        for (i = 0; i < 3; i++) {
            n->f[i] = h[i] + h[3 + i] * dt;
            n->f[3 + i] = h[3 + i];
            qg_state_elem_from_float(&n->dx, i, h[3 + i] * TICK_S);
        }
        for (i = 0; i < 6; i++)
            qg_state_elem_from_float(&n->x, i, n->f[i]);
        n->at = tk;
        ATOMIC_BLOCK(ATOMIC_RESTORESTATE) {
            fix_ready = 1;
            qg_fix_ms = qg_now_ms;
            qg_have_fix = 1;
        }
    }
    if (qg_tlm.mocap_new) {
        /* armed, the host's attitude takes the accelerometer's place in the estimator's blend,
           carried from its sample time to the next tick. The blend's weight QG_EST_BLEND_K is
           the accelerometer's correction period over tau_s; a motion-capture sample stands for
           its own period (the time since the last one), so its innovation is scaled by that
           period over the accelerometer's: the same time constant tau_s at any host rate */
        qg_est_acc_t a;
        qg_estimator_t e;
        float att[6], m[2], dt = seconds_to_tick(tk, qg_tlm.mocap_clock);
        float period = (float)(int32_t)(qg_tlm.mocap_clock - mocap_last_clock) * (1.0f / (float)F_CPU);
        float gain = mocap_seen ? mocap_gain(period) : 1.0f;
        qg_tlm.mocap_new = 0;
        mocap_last_clock = qg_tlm.mocap_clock;
        mocap_seen = 1;
        ATOMIC_BLOCK(ATOMIC_RESTORESTATE) { e = qg_est; }
        qg_estimator_floats(&e, att);      /* carried to the tick by the estimate's own rates */
        for (i = 0; i < 2; i++) {
            float x = att[i] + att[3 + i] * TICK_S;   /* the estimate at that tick */
            m[i] = x + gain * (qg_tlm.mocap_att[i] + att[3 + i] * dt - x);
        }
        if (qg_armed && qg_estimator_angles_from_float(m[0], m[1], &a)) {
            ATOMIC_BLOCK(ATOMIC_RESTORESTATE) {
                if (qg_acc_state == 0) {
                    qg_acc_ang = a;
                    qg_acc_state = 2;
                }
            }
        }
    }
    if (qg_tlm.target_new) {
        ref_in_t *n = &ref_next;
        const float *h = qg_tlm.target;   /* x y z psi, dx dy dz dpsi, ddx ddy ddz ddpsi */
        float dt = seconds_to_tick(tk, qg_tlm.target_clock);
        qg_tlm.target_new = 0;
        ref_ready = 0;
        for (i = 0; i < 3; i++) {
            float v = h[4 + i] + h[8 + i] * dt, a = h[8 + i];
            n->rf[i] = h[i] + (h[4 + i] + 0.5f * a * dt) * dt;
            n->rf[4 + i] = v;
            n->rf[8 + i] = a;
            /* p(k+1) = p(k) + v(k) T + a T^2/2, v(k+1) = v(k) + a T: exact for a constant a */
            qg_reference_elem_from_float(&n->dr, i, (v + 0.5f * a * TICK_S) * TICK_S);
            qg_reference_elem_from_float(&n->ddr, i, a * TICK_S * TICK_S);
            qg_reference_elem_from_float(&n->dr, (uint8_t)(4 + i), a * TICK_S);
        }
        n->rf[3] = h[3] + h[7] * dt;
        n->rf[7] = h[7];
        n->rf[11] = h[11];
        qg_reference_elem_from_float(&n->dr, 3, h[7] * TICK_S);
        qg_reference_elem_from_float(&n->dr, 7, h[11] * TICK_S);
        for (i = 0; i < 12; i++)
            qg_reference_elem_from_float(&n->r, i, n->rf[i]);
        n->at = tk;
        qg_have_target = 1;
        ATOMIC_BLOCK(ATOMIC_RESTORESTATE) { ref_ready = 1; }
    }
}

/* one step normally, more after an overrun; the fix holds after FIX_HOLD_TICKS, the trajectory
   stops at its last point after REF_HOLD_TICKS */
void qg_hostin_advance(uint32_t tk)
{
    uint8_t i, n;
    if (fix_ready) {                      /* the background never preempts the tick: no tearing */
        qg_fix_cur = fix_next;
        fix_ready = 0;
    }
    if (ref_ready) {
        qg_ref_cur = ref_next;
        ref_ready = 0;
    }
    for (n = 0; (int32_t)(tk - qg_fix_cur.at) > 0 && n < 8; n++) {
        if (tk - qg_fix_cur.at > FIX_HOLD_TICKS)
            break;
        for (i = 0; i < 3; i++)
            qg_fix_cur.x.v[i] += qg_fix_cur.dx.v[i];
        qg_fix_cur.at++;
    }
    for (n = 0; (int32_t)(tk - qg_ref_cur.at) > 0 && n < 8; n++) {
        if (tk - qg_ref_cur.at > REF_HOLD_TICKS) {
            memset(&qg_ref_cur.r.v[4], 0, 8 * sizeof qg_ref_cur.r.v[0]);   /* hold: no velocity, no acceleration */
            memset(&qg_ref_cur.dr, 0, sizeof qg_ref_cur.dr);
            memset(&qg_ref_cur.ddr, 0, sizeof qg_ref_cur.ddr);
            break;
        }
        for (i = 0; i < 8; i++)
            qg_ref_cur.r.v[i] += qg_ref_cur.dr.v[i];
        for (i = 0; i < 3; i++)
            qg_ref_cur.dr.v[i] += qg_ref_cur.ddr.v[i];
        qg_ref_cur.at++;
    }
}
#endif
