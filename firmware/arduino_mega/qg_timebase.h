/* The loop's period in CPU cycles and Timer1 counts, and milliseconds in ticks: compile-time
 * arithmetic of F_CPU and QG_INNER_RATE_HZ (qg_platform_config.h), shared by the loop, the
 * modules that count ticks and the host-compiled tests (no AVR header here). */
#ifndef QG_TIMEBASE_H
#define QG_TIMEBASE_H

#include "qg_platform_config.h"

#include <stdint.h>

#define PERIOD_CYC (F_CPU / (QG_INNER_RATE_HZ))
#if PERIOD_CYC <= 65536UL
#define T1_PRESCALE 1UL
#elif PERIOD_CYC <= 8UL * 65536UL
#define T1_PRESCALE 8UL
#else
#define T1_PRESCALE 64UL
#endif
#define T1_TOP ((uint16_t)(PERIOD_CYC / T1_PRESCALE - 1))
#define ticks_for_ms(ms) ((uint16_t)(((uint32_t)(ms) * (QG_INNER_RATE_HZ) + 999UL) / 1000UL))
#define TICK_S (1.0f / (float)(QG_INNER_RATE_HZ))

#endif /* QG_TIMEBASE_H */
