/* The telemetry schedule (qg_schedule.c, background): which MAVLink message is due when (each
 * stream's period, SET_MESSAGE_INTERVAL), the copy of the tick's state a frame reads, and the
 * queue of status texts the tick and the set-up leave to the background. */
#ifndef QG_SCHEDULE_H
#define QG_SCHEDULE_H

#include "qg_platform_config.h"

#include <stdint.h>

/* the texts: a fault's is its bit number (0 .. QG_N_FAULTS - 1), then these */
enum { TX_ARMED = QG_N_FAULTS, TX_DISARMED, TX_DENY, TX_CALIB, TX_NOTSTILL, TX_BOOT, TX_LEVEL, TX_LEVEL_FAIL,
       TX_EE_LOADED, TX_EE_STORED, TX_EE_ERASED, TX_RATE_BUSY, TX_MOUNT, TX_WHO_UNKNOWN };

void qg_say(uint8_t id);                  /* tick (or set-up) context: the background sends it */
void qg_say_now(uint8_t id);              /* background: qg_say() with the tick kept out */
void qg_say_who_unknown(uint8_t who);     /* TX_WHO_UNKNOWN with the WHO_AM_I byte read */

extern volatile uint32_t qg_oldest_due;   /* earliest due frame, for the tick's starvation count */

void qg_schedule_init(void);              /* set-up: the default periods, staggered */
/* background: a text, or the most overdue frame; 0 when nothing was due this millisecond */
uint8_t qg_schedule_job(uint32_t now, uint32_t c0, uint32_t b0);

#endif /* QG_SCHEDULE_H */
