/* quadgen firmware platform for the Arduino MEGA 2560 (hand-written, copied into every sketch).
 *
 * Entry points (the generated .ino calls exactly these two from setup() and loop()):
 *     void qg_platform_setup(void);   ESCs to 1000 us, UART, TWI + MPU-6050, loop timer, watchdog
 *     void qg_platform_loop(void);    returns at once unless a loop tick is due; runs one tick
 *
 * What the platform owns on the chip (a sketch must not use them):
 *   USART0 (MAVLink v2 at 115200 baud, own ISRs: do not use Serial), TWI (own driver at
 *   400 kHz, TWI_vect: do not use Wire), Timer1 (loop tick TIMER1_COMPA_vect, IMU burst start
 *   TIMER1_COMPB_vect), Timer3 and Timer4 (ESC PWM at 400 Hz: OC3A = D5 motor 1, OC3B = D2
 *   motor 2, OC3C = D3 motor 3, OC4A = D6 motor 4), the watchdog (64 ms, qg_resetcause.h; the tick feeds it only
 *   while the background runs too). Timer0 stays with the Arduino core (millis/micros).
 *
 * Build requirements:
 *   - the law's qg_law.h / qg_law.c / qg_params.h (docs/c_api.md) in the sketch folder;
 *   - the MAVLink C headers generated into <sketch>/mavlink/ by pymavlink's mavgen:
 *         from quadgen.firmware import prepare_sketch; prepare_sketch(sketch_folder)
 *     (never committed). Without them the platform still compiles (with a #warning) but has
 *     no telemetry and can never be armed.
 *   - the Arduino core linked as an archive (core.a), so HardwareSerial0's ISRs are not pulled in.
 *
 * Configuration: every QG_* macro of qg_platform_config.h can be overridden with -D or by a
 * definition in qg_params.h. Telemetry contract: docs/telemetry.md. PIL: docs/pil.md.
 *
 * What one tick does (Timer1 compare A at QG_INNER_RATE_HZ = the law's QG_CTRL_RATE_HZ, run inside
 * the interrupt with interrupts enabled again): watchdog reset, take the MPU-6050 sample (the
 * 14-byte burst was started by compare B ahead of the tick and ran on TWI interrupts: the CPU
 * never waits on the bus; the background adds a WHO_AM_I read every 2 ms), gyro propagation of
 * the estimator, qg_attitude_step (bench mode: no position sensor, so qg_law_step's outer loops
 * are not flown; host setpoints are latched into the attitude reference at QG_OUTER_RATE_HZ),
 * fault checks, ESC update. The background (loop()) is preempted by the tick: MAVLink RX
 * parsing, the attitude reference from the host's setpoint, the accelerometer angles, texts,
 * telemetry frames (which read the tick's state through a copy taken with interrupts off).
 * Start-up: the rate check times 150 ms of full ticks from the first tick on (an impossible rate
 * is refused long before the 1 s gyro calibration ends) and 150 ms after the calibration (the
 * estimator's flight path): longest tick + 10 % within QG_LOOP_BUDGET_PCT of the period, no
 * overrun, and (second window) >= QG_IDLE_MIN_PCT of the CPU idle with the background running.
 * A rate that fails is refused (fault 128, never arms); arming waits for both windows.
 */
#ifndef QG_PLATFORM_H
#define QG_PLATFORM_H

#ifdef __cplusplus
extern "C" {
#endif

void qg_platform_setup(void);
void qg_platform_loop(void);

/* for the MAVLink services (qg_telemetry.c, background context) */
#include <stdint.h>
uint8_t qg_platform_armed(void);
/* MAV_CMD_SET_MESSAGE_INTERVAL: a stream's period (interval_us: 0 the default, -1 off); MAV_RESULT */
uint8_t qg_platform_set_interval(uint32_t msgid, float interval_us);
int32_t qg_platform_get_interval(uint32_t msgid);   /* us; -1 off; 0 not a stream of this board */
uint8_t qg_platform_request_message(uint32_t msgid); /* MAV_CMD_REQUEST_MESSAGE of a stream; MAV_RESULT */
/* REQUEST_DATA_STREAM: every stream of MAV_DATA_STREAM `group` (0: all but the heartbeat) every
   period_ms (0: off), each held at its default where that is slower (the budget); refused (2, a
   STATUSTEXT) when faster than every stream of the group may go, 3 for a group without streams */
uint8_t qg_platform_set_stream(uint8_t group, uint16_t period_ms);

#ifdef __cplusplus
}
#endif

#endif /* QG_PLATFORM_H */
