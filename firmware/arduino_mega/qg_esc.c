/* ESC PWM. See qg_esc.h. */
#include "qg_esc.h"
#include "qg_platform_config.h"

#include <avr/io.h>
#include <util/atomic.h>

#define ESC_TOP ((uint16_t)(F_CPU / 8UL / QG_ESC_HZ - 1))   /* prescaler 8: 0.5 us ticks */

/* The four outputs, by Arduino pin: D5 OC3A, D2 OC3B, D3 OC3C, D6 OC4A. Motor i goes to
 * QG_MOTOR_PIN_i (the frame's table in quadgen.codegen.model, through qg_params.h); a pin that
 * is not one of the four does not compile. */
#define ESC_OCR_PIN5 OCR3A
#define ESC_OCR_PIN2 OCR3B
#define ESC_OCR_PIN3 OCR3C
#define ESC_OCR_PIN6 OCR4A
#define ESC_CAT(a, b) a##b
#define ESC_OCR(pin) ESC_CAT(ESC_OCR_PIN, pin)
#ifndef QG_MOTOR_PIN_1   /* the chapter's plus frame: 1 front D5, 2 right D2, 3 back D3, 4 left D6 */
#define QG_MOTOR_PIN_1 5
#define QG_MOTOR_PIN_2 2
#define QG_MOTOR_PIN_3 3
#define QG_MOTOR_PIN_4 6
#endif
#if QG_MOTOR_PIN_1 + QG_MOTOR_PIN_2 + QG_MOTOR_PIN_3 + QG_MOTOR_PIN_4 != 16 || \
    QG_MOTOR_PIN_1 * QG_MOTOR_PIN_2 * QG_MOTOR_PIN_3 * QG_MOTOR_PIN_4 != 180
#error "QG_MOTOR_PIN_1..4 must be the ESC outputs 5, 2, 3 and 6, each once"
#endif

uint16_t qg_esc_us[4];

static uint16_t clamp_us(uint16_t us)
{
    if (us < QG_ESC_US_MIN) return QG_ESC_US_MIN;
    if (us > QG_ESC_US_MAX) return QG_ESC_US_MAX;
    return us;
}

void qg_esc_write_us(const uint16_t us[4])
{
    uint8_t i;
    uint16_t t[4];
    for (i = 0; i < 4; i++) {
        qg_esc_us[i] = clamp_us(us[i]);
        t[i] = (uint16_t)(qg_esc_us[i] * 2U - 1U);   /* high for OCR+1 ticks */
    }
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE) {
        ESC_OCR(QG_MOTOR_PIN_1) = t[0];
        ESC_OCR(QG_MOTOR_PIN_2) = t[1];
        ESC_OCR(QG_MOTOR_PIN_3) = t[2];
        ESC_OCR(QG_MOTOR_PIN_4) = t[3];
    }
}

void qg_esc_off(void)
{
    static const uint16_t off[4] = {QG_ESC_US_MIN, QG_ESC_US_MIN, QG_ESC_US_MIN, QG_ESC_US_MIN};
    qg_esc_write_us(off);
}

void qg_esc_init(void)
{
    /* mode 14: fast PWM, TOP = ICRn; non-inverting on the used channels; clk/8 */
    TCCR3B = 0;
    TCCR4B = 0;
    ICR3 = ESC_TOP;
    ICR4 = ESC_TOP;
    qg_esc_off();
    TCNT3 = 0;
    TCNT4 = 0;
    TCCR3A = (1 << COM3A1) | (1 << COM3B1) | (1 << COM3C1) | (1 << WGM31);
    TCCR4A = (1 << COM4A1) | (1 << WGM41);
    TCCR3B = (1 << WGM33) | (1 << WGM32) | (1 << CS31);
    TCCR4B = (1 << WGM43) | (1 << WGM42) | (1 << CS41);
    DDRE |= (1 << PE3) | (1 << PE4) | (1 << PE5);   /* D5, D2, D3 */
    DDRH |= (1 << PH3);                             /* D6 */
}
