/* Start-up rate check, in two windows of CHECK_TICKS full ticks (QG_RATE_CHECK_MS): the first
 * from the first full tick (IMU sample, estimator, law, ESC map) on, so an impossible rate is
 * refused long before the 1 s calibration ends; the second right after the calibration, with
 * the estimator's flight path (corrections, the real state) that the calibration ticks do not
 * run. In each: the longest tick plus 10 % (flight moves the float arithmetic's operands, the
 * rig sits still here) within QG_LOOP_BUDGET_PCT of the period and no tick missed (the first
 * overrun refuses at once); in the second also at least QG_IDLE_MIN_PCT of the CPU left idle by
 * the background (telemetry, RX: its average load, measured in the steady state, not in the
 * boot's backlog of texts and frames). Else the rate is refused (fault 128, never arms). Arming
 * waits for both. The idle share alone falling short repeats the second window, up to
 * QG_IDLE_RETRIES times: the background's load includes the link's, which the host sets (a wire
 * full of bytes takes ~15 % of the CPU at 115200 baud), and a burst of it at boot is no reason
 * to refuse the loop's rate for the whole power cycle; a load that lasts still refuses. In a
 * window the disarmed tick does an armed tick's work (setpoint latch, the law with its
 * integrators running, the ESC values); only the pins stay off.
 *
 * No AVR header: the clocks come from qg_cycles_since() and qg_loop_idle_cycles(), so the
 * arithmetic compiles on the host too. */
#include "qg_ratecheck.h"
#include "qg_timebase.h"

#define CHECK_TICKS (ticks_for_ms(QG_RATE_CHECK_MS) > 10 ? ticks_for_ms(QG_RATE_CHECK_MS) : 10)

uint8_t qg_check_state;
static uint16_t check_n;
static uint32_t check_max, check_ovr, check_c0, check_idle0;
static uint8_t check_retries;           /* second windows repeated for a busy background */

uint8_t qg_ratecheck_step(uint32_t loop_cycles, uint8_t fresh, uint8_t calibrated, uint32_t overruns)
{
    if (qg_check_state >= CK_DONE || !fresh)
        return QG_RC_GOING;
    /* the second window opens two ticks after the calibration's last one, which may overrun
       once (its estimator reset) while disarmed: that is not the loop's steady state */
    if (qg_check_state == CK_WAIT1 || (qg_check_state == CK_WAIT2 && calibrated && ++check_n > 2)) {
        qg_check_state++;
        check_n = 0;
        check_max = 0;
        check_ovr = overruns;
        check_c0 = qg_cycles_since(0);
        check_idle0 = qg_loop_idle_cycles();
        return QG_RC_GOING;
    }
    if (qg_check_state == CK_WAIT2)
        return QG_RC_GOING;
    if (loop_cycles > check_max)
        check_max = loop_cycles;
    if (++check_n < CHECK_TICKS && overruns == check_ovr)
        return QG_RC_GOING;
    {
        uint32_t window = qg_cycles_since(0) - check_c0, idle = qg_loop_idle_cycles() - check_idle0;
        uint8_t slow = overruns != check_ovr || check_max + check_max / 10UL > PERIOD_CYC / 100UL * QG_LOOP_BUDGET_PCT;
        uint8_t busy = qg_check_state == CK_WINDOW2 && idle < window / 100UL * QG_IDLE_MIN_PCT;
        if (busy && !slow && check_retries < QG_IDLE_RETRIES) {
            qg_check_state = CK_WAIT2;    /* the next tick opens the window again (++check_n > 2) */
            check_n = 2;
            return check_retries++ == 0 ? QG_RC_BUSY : QG_RC_GOING;
        }
        if (slow || busy) {
            qg_check_state = CK_REFUSED;
            return QG_RC_REFUSED;
        }
    }
    qg_check_state++;
    check_n = 0;
    return QG_RC_GOING;
}
