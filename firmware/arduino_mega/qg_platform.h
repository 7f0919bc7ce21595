/* quadgen firmware platform for the Arduino MEGA 2560 (hand-written, copied into every sketch).
 *
 * Entry points (the generated .ino calls exactly these two from setup() and loop()):
 *     void qg_platform_setup(void);   ESCs to 1000 us, UART, TWI + MPU-6050, loop timer, watchdog
 *     void qg_platform_loop(void);    returns at once unless a loop tick is due; runs one tick
 *
 * What the platform owns on the chip (a sketch must not use them):
 *   USART0 (MAVLink v2 at 115200 baud, own ISRs: do not use Serial), TWI (own driver at
 *   400 kHz: do not use Wire), Timer1 (loop tick, TIMER1_COMPA_vect), Timer3 and Timer4
 *   (ESC PWM at 400 Hz: OC3A = D5 motor 1, OC3B = D2 motor 2, OC3C = D3 motor 3, OC4A = D6
 *   motor 4), the watchdog (60 ms). Timer0 stays with the Arduino core (millis/micros).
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
 * What one tick does (Timer1 at QG_INNER_RATE_HZ = the law's QG_CTRL_RATE_HZ): watchdog reset,
 * one 14-byte MPU-6050 burst, gyro propagation of the complementary filter, qg_attitude_step
 * (bench mode: the board has no position sensor, so qg_law_step's outer loops are not flown;
 * host setpoints are latched into the attitude reference at QG_OUTER_RATE_HZ), fault checks,
 * ESC update. Between ticks, background jobs run only if they fit before the next tick: MAVLink
 * RX parsing, the accelerometer angles (QG_EST_ACC_HZ), the WHO_AM_I re-check, telemetry frames.
 * Start-up: 1 s gyro calibration while still, during which the whole pipeline is timed; a rate
 * whose tick plus the background's need does not fit is refused (fault 128, never arms).
 */
#ifndef QG_PLATFORM_H
#define QG_PLATFORM_H

#ifdef __cplusplus
extern "C" {
#endif

void qg_platform_setup(void);
void qg_platform_loop(void);

#ifdef __cplusplus
}
#endif

#endif /* QG_PLATFORM_H */
