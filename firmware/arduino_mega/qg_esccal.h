/* ESC throttle-range calibration (MAV_CMD_PREFLIGHT_CALIBRATION, param7 = 1, as ArduPilot's
 * ESC_CALIBRATION and MultiWii's ESC_CALIB): every output at the highest pulse until the user
 * confirms (the same command with COMMAND_LONG's confirmation field above 0) or
 * QG_ESC_CAL_WAIT_MS passes, then every output at the
 * lowest pulse (QG_ESC_CAL_LOW_MS, while the ESCs store it), then done: disarmed, at the lowest
 * pulse. Only disarmed; arming and motor tests are refused while it runs; a fault ends it.
 * No registers here (the platform writes the pulses): the host tests compile it too. */
#ifndef QG_ESCCAL_H
#define QG_ESCCAL_H

#include <stdint.h>

/* its times, QG_ESC_CAL_WAIT_MS and QG_ESC_CAL_LOW_MS: qg_platform_config.h */

enum { QG_ESCCAL_OFF, QG_ESCCAL_HIGH, QG_ESCCAL_LOW };

/* MAV_RESULT of a request (confirm: its confirmation field was above 0): 1 temporarily
 * rejected (armed or not ready); 2 denied, a confirmation with nothing running (one arriving
 * after the wait never starts the highest pulse again); else 0 accepted: a start from off
 * starts the highest pulse, a confirmation of it starts the lowest, anything else (a start
 * sent again) changes nothing. */
uint8_t qg_esccal_request(uint8_t confirm, uint8_t not_ready, uint32_t now_ms);
void qg_esccal_stop(void);
uint8_t qg_esccal_state(uint32_t now_ms);
/* while it runs: us[] = the stage's pulse on all four; returns 1 (0: not running) */
uint8_t qg_esccal_outputs(uint16_t us[4], uint32_t now_ms);

#endif
