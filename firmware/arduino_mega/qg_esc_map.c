/* The ESC map: squared rotor speed -> pulse (us), a pure function of the config (no registers:
 * the host tests compile it). See qg_esc.h and quadgen.codegen.model.esc for the curve. */
#include "qg_esc.h"
#include "qg_platform_config.h"

#ifdef QG_ESC_CURVE
/* [firmware] thrust_expo / spin_min_us: a table of pulses in 1/QG_ESC_CURVE_UNIT us at the
 * thrust fractions T = 0, then octaves 2^-OCTAVES .. 1 of 2^STEPS_LOG2 steps each (the
 * breakpoints of quadgen.codegen.model.esc), interpolated linearly */
#define OCT QG_ESC_CURVE_OCTAVES
#define STEPS_LOG2 QG_ESC_CURVE_STEPS_LOG2
#define T_BITS 28                               /* the thrust fraction T as t / 2^28 */
#define LOW_BITS (T_BITS - OCT)                 /* t < 2^LOW_BITS: below the lowest octave */
#ifdef __AVR__
#include <avr/pgmspace.h>
static const uint16_t curve[] PROGMEM = QG_ESC_CURVE;
#define CURVE(i) pgm_read_word(&curve[i])
#else
static const uint16_t curve[] = QG_ESC_CURVE;
#define CURVE(i) (curve[i])
#endif

/* the pulse at thrust fraction t / 2^T_BITS (t < 2^T_BITS); the octave found on t's high word
   (16-bit compares), the multiplies 16 x 16 */
static uint16_t curve_us(uint32_t t)
{
    uint8_t j = 0, e;
    uint16_t frac, a, b, hi = (uint16_t)(t >> 16);
    if (hi < (1U << (LOW_BITS - 16))) {
        e = 0;
        frac = (uint16_t)(t >> (LOW_BITS - 16));
    } else {
        /* constant shifts only, doubled as j climbs: a variable shift is a bit loop on the AVR */
        uint16_t next = 1U << (LOW_BITS - 15);  /* high word of the next octave's start */
        uint32_t base = 1UL << LOW_BITS, x;
        while (j < OCT - 1 && hi >= next) {
            j++;
            next <<= 1;
            base <<= 1;
        }
        x = t - base;
        for (e = 0; e < LOW_BITS - 16 - STEPS_LOG2 + j; e++)   /* to Q16 steps: 1 + j bits */
            x >>= 1;
        e = (uint8_t)(1 + (j << STEPS_LOG2) + (uint8_t)(x >> 16));
        frac = (uint16_t)x;
    }
    a = CURVE(e);
    b = CURVE(e + 1);
    return (uint16_t)((a + (uint16_t)(((uint32_t)(uint16_t)(b - a) * frac + 32768UL) >> 16) +
                       QG_ESC_CURVE_UNIT / 2) / QG_ESC_CURVE_UNIT);
}
#endif

uint16_t qg_esc_us_from_w2(float w2)
{
    float us;
    if (!(w2 > 0.0f))                 /* also catches NaN */
        return QG_ESC_US_MIN;
#ifdef QG_ESC_CURVE
    us = w2 * (1.0f / (float)(QG_ESC_W2_FULL));      /* the thrust fraction T */
    if (us >= 1.0f)
        return QG_ESC_US_MAX;
    return curve_us((uint32_t)(us * (float)(1UL << T_BITS)));
#endif
    us = (float)QG_ESC_US_MIN + w2 * ((float)(QG_ESC_US_MAX - QG_ESC_US_MIN) / (float)(QG_ESC_W2_FULL));
    if (us >= (float)QG_ESC_US_MAX)
        return QG_ESC_US_MAX;
    return (uint16_t)(us + 0.5f);
}

void qg_esc_q_init(qg_esc_q_t *q, uint8_t frac)
{
    float full = (float)(QG_ESC_W2_FULL) * (float)(1UL << frac);   /* raw w2 at full output */
    uint8_t shift = 0;
    while (full >= 16384.0f) {
        full *= 0.5f;
        shift++;
    }
    q->shift = shift;
    q->full = (uint16_t)full;
    q->mul = (uint16_t)((float)(QG_ESC_US_MAX - QG_ESC_US_MIN) * 262144.0f / full + 0.5f);
    q->tmul = (uint16_t)(268435456.0f / full + 0.5f);   /* 2^28 / full: 16385..32768 */
}

uint16_t qg_esc_us_from_w2_q(const qg_esc_q_t *q, int32_t w2)
{
    uint32_t v = (uint32_t)w2;
    uint8_t s = q->shift;
    if (w2 <= 0)
        return QG_ESC_US_MIN;
    if (s >= 16) { v >>= 16; s -= 16; }   /* whole bytes first: a variable shift is a bit loop */
    if (s >= 8) { v >>= 8; s -= 8; }
    v >>= s;
    if (v >= q->full)
        return QG_ESC_US_MAX;
#ifdef QG_ESC_CURVE
    return curve_us((uint32_t)(uint16_t)v * q->tmul);   /* 16 x 16 */
#endif
    v = (uint32_t)(uint16_t)v * q->mul + (1UL << 17);
    return (uint16_t)(QG_ESC_US_MIN + ((uint16_t)(v >> 16) >> 2));   /* >> 18 as a word move + 2 */
}
