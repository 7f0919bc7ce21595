/* The fixed-rate loop (qg_loop.c): Timer1's tick and its pipeline (IMU sample, estimator, law,
 * supervisor, mixer), the chip's time base, the cycle budgets, the watchdog's feed.
 *
 * Two contexts: the tick (run from the Timer1 compare interrupt with interrupts enabled again)
 * and the background (qg_platform_loop()). The tick preempts the background, never the reverse,
 * so: what the background reads of the tick's state it copies with interrupts off; what it hands
 * to the tick it publishes with interrupts off; the tick never calls qg_tlm_* (the TX ring is not
 * re-entrant): it leaves texts and the ACKs to the background. */
#ifndef QG_LOOP_H
#define QG_LOOP_H

#include "qg_platform_config.h"
#include "qg_timebase.h"
#include "qg_law.h"
#include "qg_estimator.h"

#include <stdint.h>

/* cycle budget per part (the PIL profiler's qg_part numbers are these + 1; 6 is the RX batch) */
enum { P_IMU, P_EST, P_LAW, P_MIX, P_TLM, P_LOOP, P_N };

extern volatile uint8_t qg_part;          /* part now running: 0 idle, 1 imu, 2 est, 3 law, 4 mix, 5 tlm */
extern uint32_t qg_now_ms;                /* chip time base of all telemetry (tick-written: rd32) */
extern uint32_t qg_overruns;              /* ticks missed since boot */
extern uint32_t qg_part_report[P_N];      /* the last 1 s window's longest part, cycles */
extern uint32_t qg_loop_report_200ms;     /* the last 200 ms window's longest loop, cycles */
extern uint16_t qg_bg_starved_ticks;      /* ticks with a telemetry frame 200 ms overdue */
extern qg_estimator_t qg_est;             /* the attitude estimate (tick) */
extern qg_command_t qg_cmd;               /* the law's last output (tick) */
extern uint8_t qg_law_valid;              /* the last output was finite and not clamped */
extern qg_memory_t qg_platform_memory;    /* the law's memory (named for fault injection) */
/* accelerometer angles: the tick hands a sample to the background, which hands back angles */
extern qg_est_acc_t qg_acc_ang;
extern volatile uint8_t qg_acc_state;     /* 0 idle, 1 sample waiting, 2 angles ready */

void qg_loop_start(void);                 /* set-up: Timer1 (compare A the tick, B the IMU burst) */
uint32_t qg_rd32(const volatile uint32_t *p);   /* a tick-written word, read whole */
uint32_t qg_cycles_since(uint32_t t0);    /* cycles since the start of tick t0 (0: since boot) */
uint32_t qg_loop_since_tick(void);        /* cycles since the last tick's compare match */
uint32_t qg_loop_next_tick(void);         /* the number of the next tick */
/* background: cycles of its own work since (c0, b0 = qg_loop_busy()), the ticks taken out */
uint32_t qg_own_cycles(uint32_t c0, uint32_t b0);
uint32_t qg_loop_busy(void);              /* cycles spent in ticks since boot */
void qg_loop_note_tlm(uint32_t c);        /* background: a telemetry job's cycles (c_tlm) */
void qg_loop_bg_pass(uint8_t worked, uint32_t c0, uint32_t b0);   /* background: one pass done */
uint32_t qg_loop_idle_cycles(void);       /* cycles the background found nothing to do */
uint8_t qg_acc_job(void);                 /* background: the accelerometer angles, if asked */

#endif /* QG_LOOP_H */
