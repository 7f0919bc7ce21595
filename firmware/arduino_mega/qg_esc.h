/* Four ESC outputs at QG_ESC_HZ (400 Hz) on Timer3 OC3A/OC3B/OC3C (D5, D2, D3) and Timer4
 * OC4A (D6), fast PWM with ICR as TOP, 0.5 us resolution. */
#ifndef QG_ESC_H
#define QG_ESC_H

#include <stdint.h>

void qg_esc_init(void);                          /* all outputs QG_ESC_US_MIN */
void qg_esc_write_us(const uint16_t us[4]);      /* clamped to [QG_ESC_US_MIN, QG_ESC_US_MAX] */
void qg_esc_off(void);                           /* all outputs QG_ESC_US_MIN */
uint16_t qg_esc_us_from_w2(float w2);
extern uint16_t qg_esc_us[4];                    /* what is on the pins now */

#endif
