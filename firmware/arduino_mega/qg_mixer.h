/* The mixer (qg_mixer.c): the law's four squared speeds through the ESC map (qg_esc_map.c) and
 * the spool (qg_spool.h) to the ESC pulses; disarmed or with an invalid output the motors are
 * off (or one bounded bring-up motor test runs). */
#ifndef QG_MIXER_H
#define QG_MIXER_H

#include "qg_spool.h"

extern qg_spool_t qg_spool;               /* the motors' spool state (named: PIL reads it) */

void qg_mixer_init(void);                 /* set-up */
void qg_mix(void);                        /* tick: the pulses of the law's last output */

#endif /* QG_MIXER_H */
