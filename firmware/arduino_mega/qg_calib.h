/* The calibrations (qg_calib.c): the gyro's bias at start-up (the board still, gravity down) and
 * the board's level on MAV_CMD_PREFLIGHT_CALIBRATION (param5 = 2), with the EEPROM record's jobs
 * (qg_store.h): the stored level applied at boot and reported once the host is there, stored
 * after a level calibration, erased on MAV_CMD_PREFLIGHT_STORAGE (param1 = 2). */
#ifndef QG_CALIB_H
#define QG_CALIB_H

#include <stdint.h>

enum { LV_IDLE, LV_MEASURING, LV_DONE, LV_FAILED };
extern uint8_t qg_running;                /* the gyro calibration is done: the estimator runs */
extern volatile uint8_t qg_level_state;   /* LV_* */

void qg_calib_init(void);                 /* set-up: a stored level calibration beats the config's */
void qg_calib_gyro(void);                 /* tick, calibrating: one sample of the still window */
void qg_calib_level_step(void);           /* tick, LV_MEASURING with a fresh sample */
void qg_calib_level_request(void);        /* tick: the parser's level request (ACKed) */
void qg_calib_storage_request(void);      /* tick: the parser's erase request (ACKed) */
uint8_t qg_calib_job(void);               /* background: report a level result, the EEPROM's step */

#endif /* QG_CALIB_H */
