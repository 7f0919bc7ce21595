/* quadgen firmware platform: the set-up's order and the background's dispatch. Entry points in
 * qg_platform.h; configuration in qg_platform_config.h; telemetry contract in docs/telemetry.md.
 *
 * The jobs live in their own files: the fixed-rate tick and its time base (qg_loop.c), the
 * start-up rate check (qg_ratecheck.c), the IMU's sequencing (qg_imuseq.c), the calibrations and
 * their EEPROM record (qg_calib.c, qg_store.c), arming and fault supervision (qg_supervisor.c),
 * the host's setpoint and flight-mode samples (qg_hostin.c), the mixer (qg_mixer.c, qg_esc_map.c,
 * qg_spool.c) and the telemetry schedule (qg_schedule.c). The tick preempts the background,
 * never the reverse (qg_loop.h). */
#include "qg_platform.h"
#include "qg_platform_config.h"
#include "qg_law.h"

#include "qg_calib.h"
#include "qg_esc.h"
#include "qg_hostin.h"
#include "qg_imuseq.h"
#include "qg_loop.h"
#include "qg_mavparam.h"
#include "qg_mixer.h"
#include "qg_resetcause.h"
#include "qg_schedule.h"
#include "qg_supervisor.h"
#include "qg_telemetry.h"
#include "qg_twi.h"

#include <avr/interrupt.h>

extern uint8_t qg_mcusr;                  /* MCUSR as the reset left it (qg_loop.c) */

/* ---- background (qg_platform_loop): preempted by the tick, so no job has to fit between
 * two ticks; a pass runs one job and returns ---- */
static uint8_t background(void)
{
    uint32_t now = qg_rd32(&qg_now_ms), c0 = qg_cycles_since(0), b0 = qg_loop_busy();
    if (qg_imuseq_job())
        return 1;
#if QG_BENCH_MODE
    if (qg_tlm_rx_pending()) {
        qg_part = 5;
        qg_tlm_poll_rx(16, now);
#else
    if (qg_tlm_rx_due()) {                /* in batches (samples carry their own arrival stamps) */
        qg_part = 6;
        qg_tlm_poll_rx(32, now);
        qg_hostin_take();
#endif
        qg_part = 0;
        return 1;
    }
    if (qg_supervisor_ack_job())
        return 1;
    if (qg_calib_job())
        return 1;
    if (qg_tlm_service()) {
        qg_loop_note_tlm(qg_own_cycles(c0, b0));
        return 1;
    }
    if (qg_setpoint_job())
        return 1;
    if (qg_acc_job())
        return 1;
    return qg_schedule_job(now, c0, b0);
}

void qg_platform_setup(void)
{
    cli();
    qg_esc_init();                     /* motors safe first */
    qg_tlm_init();
    qg_twi_init();
    sei();
    if (qg_resetcause_watchdog(qg_mcusr)) {
        qg_faults_boot |= QG_FAULT_WATCHDOG_RESET;
    }
    qg_say(TX_BOOT);
    qg_imuseq_init();
    qg_calib_init();                   /* a stored level calibration beats the config's acc_offset */
    qg_param_init();                   /* the settings: compiled, or the stored parameters */
    qg_law_init(&qg_platform_memory);
    qg_mixer_init();
    qg_setpoint_prepare();             /* the first reference: level, U1 at the envelope's floor */
    qg_setpoint_latch();
    qg_schedule_init();
    qg_loop_start();
}

/* background: one job per pass */
void qg_platform_loop(void)
{
    uint32_t c0 = qg_cycles_since(0), b0 = qg_loop_busy();
    qg_loop_bg_pass(background(), c0, b0);
}

/* ---- for the MAVLink services (qg_platform.h): background context ---- */
uint8_t qg_platform_armed(void) { return qg_armed; }
