/* The board's parameters (MAVLink's parameter service): the generated table (qg_mav_gen.h, from
 * quadgen.codegen.build.services), the writable settings the platform reads at run time, their range
 * checks and their EEPROM record (qg_store.h). No MAVLink here: qg_telemetry.c speaks PARAM_*.
 * Background (and set-up) context; the tick only reads qg_settings. */
#ifndef QG_MAVPARAM_H
#define QG_MAVPARAM_H

#include <stdint.h>

#include "qg_estimator.h"
#include "qg_mav_gen.h"

typedef struct {
    uint16_t hb_timeout_ms;       /* host heartbeat loss -> disarm; 0: off */
    float arm_level_rad;          /* arming only while |roll|, |pitch| below this */
    float tilt_limit_rad;         /* the tilt failsafe (the setpoint clamp is 0.8 of it) */
    qg_est_limit_t tilt;          /* ... as the estimator's raw compare (the tick's) */
    qg_est_limit_t arm_level;     /* the arming check's, the same way */
} qg_settings_t;
extern qg_settings_t qg_settings;

/* the compiled values, then the parameter record's (each range-checked: a record out of range
   is ignored); the acc offsets are the estimator's (the level record, loaded by the platform) */
void qg_param_init(void);
/* the index of a param_id (16 characters, NUL-padded or not), or QG_PARAM_N */
uint8_t qg_param_index(const char *id);
/* entry i: its id (16 characters, NUL-padded), MAV_PARAM_TYPE and value */
void qg_param_get(uint8_t i, char id[16], uint8_t *type, float *value);

enum { QG_PARAM_OK, QG_PARAM_READ_ONLY, QG_PARAM_RANGE, QG_PARAM_ARMED, QG_PARAM_UNKNOWN };
/* set entry i (refused read-only, out of range or not a whole number for an integer type,
   armed: the old value kept); an accepted value is applied at once and its record written */
uint8_t qg_param_set(uint8_t i, float value, uint8_t armed);

#endif
