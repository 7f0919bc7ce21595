/* The start-up rate check (qg_ratecheck.c), stepped by the tick: two windows of full ticks, the
 * first from the first tick on, the second after the gyro calibration. Arming waits for both to
 * pass (CK_DONE). A refusal ends in CK_REFUSED, not CK_DONE: its fault bit reaches the active
 * faults only at the supervisor's next pass, and an arm request handled in between would
 * otherwise see a finished check and no fault (measured: armed for 3 ms on a refused 200 Hz). */
#ifndef QG_RATECHECK_H
#define QG_RATECHECK_H

#include <stdint.h>

enum { CK_WAIT1, CK_WINDOW1, CK_WAIT2, CK_WINDOW2, CK_DONE, CK_REFUSED };
extern uint8_t qg_check_state;            /* tick-written */
/* a window is open: the disarmed tick does an armed tick's work, so that the check times it */
#define CHECK_WINDOW() (qg_check_state == CK_WINDOW1 || qg_check_state == CK_WINDOW2)

enum { QG_RC_GOING, QG_RC_BUSY, QG_RC_REFUSED };
/* tick: one tick of loop_cycles (from its compare match) with or without a fresh IMU sample;
   QG_RC_BUSY when the second window repeats for a busy background the first time (say so),
   QG_RC_REFUSED when the rate is refused (fault 128); else QG_RC_GOING */
uint8_t qg_ratecheck_step(uint32_t loop_cycles, uint8_t fresh, uint8_t calibrated, uint32_t overruns);

/* the clocks it reads when a window opens and closes (qg_loop.c) */
uint32_t qg_cycles_since(uint32_t t0);
uint32_t qg_loop_idle_cycles(void);

#endif /* QG_RATECHECK_H */
