/* Motor spool states, as ArduPilot's AP_Motors names and orders them (SpoolState): shut down
 * (disarmed, outputs at the ESC minimum), ground idle (armed, every motor at the idle pulse, the
 * law's integrators held at zero), spooling up (the law's authority ramped in from idle),
 * throttle unlimited (the law alone), spooling down (its authority ramped out, back to ground
 * idle). Arming spins the motors from the minimum up to idle over the spool time first.
 *
 * Pure C (no AVR headers): the tick calls it on the chip, the unit tests compile it for the host. */
#ifndef QG_SPOOL_H
#define QG_SPOOL_H

#include <stdint.h>

enum { QG_SPOOL_SHUT_DOWN, QG_SPOOL_GROUND_IDLE, QG_SPOOL_SPOOLING_UP, QG_SPOOL_UNLIMITED, QG_SPOOL_SPOOLING_DOWN };
#define QG_SPOOL_ONE 32768u   /* 1.0 of the two ramps (Q15) */

typedef struct {
    uint8_t state;
    uint16_t spin;            /* ground idle's spin-up, 0..QG_SPOOL_ONE: min pulse -> idle pulse */
    uint16_t authority;       /* the law's share of the outputs above idle, 0..QG_SPOOL_ONE */
} qg_spool_t;

/* One tick: `armed`, `takeoff` (the host's thrust setpoint at or above the take-off threshold),
 * `step` = QG_SPOOL_ONE / (spool time x loop rate), rounded up. Returns the new state. */
uint8_t qg_spool_update(qg_spool_t *s, uint8_t armed, uint8_t takeoff, uint16_t step);
/* the law's integrators are held at zero (its memory re-initialised every tick) in this state:
   on the ground, and while the authority ramps in (ArduPilot's take-off keeps them reset until
   the motors are unlimited) */
uint8_t qg_spool_holds_law(const qg_spool_t *s);
/* the law's pulses us[4] (from the ESC map) -> what goes to the ESCs in this state */
void qg_spool_pulses(const qg_spool_t *s, uint16_t us[4], uint16_t us_min, uint16_t idle_us);

#endif
