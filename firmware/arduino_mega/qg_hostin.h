/* The host's inputs as the law's (qg_hostin.c): the attitude setpoint (bench mode's reference),
 * and in flight mode the position fix, the motion-capture attitude and the trajectory point,
 * each carried to the tick's own time. The background prepares them (float, conversions); the
 * tick latches the newest with raw copies and adds. */
#ifndef QG_HOSTIN_H
#define QG_HOSTIN_H

#include "qg_platform_config.h"
#include "qg_law.h"

#include <stdint.h>

extern qg_attitude_reference_t qg_aref;   /* what the law flies (tick) */
extern float qg_ref_phi, qg_ref_theta, qg_ref_psi;   /* its floats (telemetry) */
extern uint8_t qg_sp_takeoff;             /* the latched setpoint asks for take-off (tick) */

void qg_setpoint_prepare(void);           /* background (and set-up): the host's setpoint as the reference */
void qg_setpoint_latch(void);             /* tick: take the prepared reference, if there is a new one */
void qg_setpoint_on_arm(void);            /* tick, arming: level at the host's heading; the setpoint again */
uint8_t qg_setpoint_job(void);            /* background: a new setpoint (or one asked for) prepared */

#if !QG_BENCH_MODE
/* Flight mode: the law's position/velocity state and its reference at each tick's own time,
   without float in the tick. For each new host fix (100 Hz) or trajectory point (10 Hz) the
   background carries it to the next tick's compare match by its derivatives and converts the
   values and their per-tick increments to the law's format once; the tick latches the newest and
   then steps it by the increments (raw adds: the increments share their element's format). */
typedef struct {
    qg_state_t x, dx;                     /* x 0..5 at tick `at`; dx 0..2: per tick (velocity x period) */
    float f[6];                           /* the floats at `at` (telemetry) */
    uint32_t at;
} fix_in_t;
typedef struct {
    qg_reference_t r, dr, ddr;            /* r at tick `at`; dr 0..7 per tick; ddr 0..2: dr's per tick */
    float rf[12];
    uint32_t at;
} ref_in_t;
extern fix_in_t qg_fix_cur;               /* what the law flies (tick only) */
extern ref_in_t qg_ref_cur;
extern volatile uint32_t qg_fix_ms;       /* now_ms of the last fix (the tick's freshness check) */
extern volatile uint8_t qg_have_fix;
extern uint8_t qg_have_target;

void qg_hostin_take(void);                /* background, after the parser: new samples for the next tick */
void qg_hostin_advance(uint32_t tk);      /* tick: the newest fix and trajectory point at tick tk */
#endif

#endif /* QG_HOSTIN_H */
