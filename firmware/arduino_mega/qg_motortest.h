/* Bring-up motor test (MAV_CMD_DO_MOTOR_TEST): one motor at a bounded throttle for a bounded
 * time, only while disarmed; arming, a fault or the time running out ends it. No registers
 * here (the platform writes the pulses): the host tests compile it too. */
#ifndef QG_MOTORTEST_H
#define QG_MOTORTEST_H

#include <stdint.h>

/* its bounds, QG_MOTOR_TEST_MAX_PCT and QG_MOTOR_TEST_MAX_MS: qg_platform_config.h */

/* MAV_RESULT of a request: 0 accepted (a test running is replaced), 1 temporarily rejected
 * (armed), 2 denied (motor not 1..4, throttle type not percent, throttle or time outside its
 * bounds). */
uint8_t qg_motortest_start(float motor, float throttle_type, float percent, float seconds, uint8_t armed,
                           uint32_t now_ms);
void qg_motortest_stop(void);
/* while a test runs: us[] = the lowest pulse but the tested motor's; returns 1 (0: none runs) */
uint8_t qg_motortest_outputs(uint16_t us[4], uint32_t now_ms);

#endif
