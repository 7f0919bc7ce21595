/* The mixer: see qg_mixer.h. */
#include "qg_mixer.h"

#include "qg_esc.h"
#include "qg_loop.h"
#include "qg_motortest.h"
#include "qg_esccal.h"
#include "qg_supervisor.h"

qg_spool_t qg_spool;

#if QG_NUMERIC_FIXED
static qg_esc_q_t esc_q[4];                  /* the ESC map on the law's raw w2 (no float) */
void qg_mixer_init(void)
{
    qg_esc_q_init(&esc_q[0], QG_COMMAND_FRAC_BITS_6);
    qg_esc_q_init(&esc_q[1], QG_COMMAND_FRAC_BITS_7);
    qg_esc_q_init(&esc_q[2], QG_COMMAND_FRAC_BITS_8);
    qg_esc_q_init(&esc_q[3], QG_COMMAND_FRAC_BITS_9);
}
#define ESC_US(i) qg_esc_us_from_w2_q(&esc_q[i], qg_cmd.v[6 + (i)])
#else
void qg_mixer_init(void) {}
#define ESC_US(i) qg_esc_us_from_w2(qg_cmd.v[6 + (i)])
#endif

void qg_mix(void)
{
    uint16_t us[4];
    uint8_t i;
    for (i = 0; i < 4; i++)             /* also disarmed: the rate check times an armed tick */
        us[i] = ESC_US(i);
    if (!qg_armed || !qg_law_valid) {
        if (qg_armed)
            qg_disarm();
        if (!qg_armed && !(qg_faults_active & DISARM_MASK) &&
            (qg_esccal_outputs(us, qg_now_ms) || qg_motortest_outputs(us, qg_now_ms))) {
            qg_esc_write_us(us);          /* an ESC calibration, or a motor test: bounded */
            return;
        }
        qg_esccal_stop();                 /* a fault ends them */
        qg_motortest_stop();
        qg_esc_off();
        return;
    }
    qg_spool_pulses(&qg_spool, us, QG_ESC_US_MIN, QG_IDLE_US);   /* ground idle, or the ramp */
    qg_esc_write_us(us);
}
