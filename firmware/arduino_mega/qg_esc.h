/* Four ESC outputs at QG_ESC_HZ (400 Hz) on Timer3 OC3A/OC3B/OC3C (D5, D2, D3) and Timer4
 * OC4A (D6), fast PWM with ICR as TOP, 0.5 us resolution. The us[4] arrays are in motor order;
 * motor i's pin is QG_MOTOR_PIN_i (qg_params.h, from the frame's table). */
#ifndef QG_ESC_H
#define QG_ESC_H

#include <stdint.h>

void qg_esc_init(void);                          /* all outputs QG_ESC_US_MIN */
void qg_esc_write_us(const uint16_t us[4]);      /* clamped to [QG_ESC_US_MIN, QG_ESC_US_MAX] */
void qg_esc_off(void);                           /* all outputs QG_ESC_US_MIN */
/* The map (qg_esc_map.c, no registers): w2 <= 0 -> QG_ESC_US_MIN; linear up to QG_ESC_US_MAX at
 * QG_ESC_W2_FULL, or with QG_ESC_CURVE ([firmware] thrust_expo, spin_min_us) ArduPilot's thrust
 * linearisation from the spin minimum up (a table, quadgen.codegen.model.esc). */
uint16_t qg_esc_us_from_w2(float w2);
/* The same map on a fixed-point w2 with `frac` fractional bits, in integers: a shift and a
 * 16 x 16 multiply (error < 0.2 us before rounding). qg_esc_q_init() once per format. */
typedef struct {
    uint16_t full;   /* QG_ESC_W2_FULL >> shift, in 8192..16383 */
    uint16_t mul;    /* (QG_ESC_US_MAX - QG_ESC_US_MIN) / full in Q18 */
    uint16_t tmul;   /* 2^28 / full: the thrust fraction in Q28 (the curved map, QG_ESC_CURVE) */
    uint8_t shift;
} qg_esc_q_t;
void qg_esc_q_init(qg_esc_q_t *q, uint8_t frac);
uint16_t qg_esc_us_from_w2_q(const qg_esc_q_t *q, int32_t w2);
extern uint16_t qg_esc_us[4];                    /* what is on the pins now */

#endif
