/* The parameter service's table and settings. See qg_mavparam.h and docs/telemetry.md. */
#include "qg_mavparam.h"
#include "qg_platform_config.h"
#include "qg_store.h"

#include <avr/pgmspace.h>
#include <string.h>
#include <util/atomic.h>

#define DEG2RAD 0.0174532925f
#define F_WRITABLE 1
#define F_ZERO_OFF 2

typedef struct {
    char id[16];
    uint8_t type, flags;
    /* read through def_float's field index (pgm_read of value, lo or hi) */
    // cppcheck-suppress unusedStructMember
    float value, lo, hi;
} param_def_t;

#define QG_PARAM_DEF(ID, TYPE, FLAGS, VALUE, LO, HI) {ID, TYPE, FLAGS, VALUE, LO, HI},
static const param_def_t defs[QG_PARAM_N] PROGMEM = { QG_PARAM_DEFS };
#undef QG_PARAM_DEF

qg_settings_t qg_settings;
static float stored[QG_PW_STORED];        /* the parameter record's values, as set */
#define ACC_MS2_PER_COUNT (9.80665f / (float)(16384L >> QG_MPU_ACCEL_FS))

static float def_float(uint8_t i, uint8_t field)   /* 0 value, 1 lo, 2 hi */
{
    const float *f = &defs[i].value;
    return pgm_read_float(f + field);
}

static void apply(void)
{
    qg_settings_t s;
    s.hb_timeout_ms = (uint16_t)stored[QG_PW_FW_HB_TIMEOUT];
    s.arm_level_rad = stored[QG_PW_FW_ARM_LEVEL] * DEG2RAD;
    s.tilt_limit_rad = stored[QG_PW_FW_TILT_LIMIT] * DEG2RAD;
    qg_estimator_limit(s.tilt_limit_rad, &s.tilt);
    qg_estimator_limit(s.arm_level_rad, &s.arm_level);
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE) { qg_settings = s; }   /* the tick reads it whole */
}

static uint8_t in_range(uint8_t i, float v)
{
    uint8_t type = pgm_read_byte(&defs[i].type), flags = pgm_read_byte(&defs[i].flags);
    if (!((flags & F_ZERO_OFF) && v == 0.0f) && !(v >= def_float(i, 1) && v <= def_float(i, 2)))
        return 0;                          /* (NaN fails both compares) */
    /* an integer type takes whole numbers only (within its range: the conversion is defined) */
    return type == 9 /* MAV_PARAM_TYPE_REAL32 */ || (float)(int32_t)v == v;
}

void qg_param_init(void)
{
    float v[QG_PW_STORED];
    uint8_t i;
    for (i = 0; i < QG_PW_STORED; i++)
        stored[i] = def_float(i, 0);
    if (qg_store_load_params(v)) {
        uint8_t ok;
        for (ok = 1, i = 0; i < QG_PW_STORED; i++)
            ok = ok && in_range(i, v[i]);
        if (ok)
            memcpy(stored, v, sizeof stored);
    }
    apply();
}

uint8_t qg_param_index(const char *id)
{
    uint8_t i;
    for (i = 0; i < QG_PARAM_N; i++)
        if (strncmp_P(id, defs[i].id, 16) == 0)
            return i;
    return QG_PARAM_N;
}

static float value_of(uint8_t i)
{
    if (i < QG_PW_STORED)
        return stored[i];
    if (i >= QG_PW_EST_ACC_OFF_X && i <= QG_PW_EST_ACC_OFF_Z) {
        int16_t off[3];
        qg_estimator_get_acc_offset(off);
        return (float)off[i - QG_PW_EST_ACC_OFF_X] * ACC_MS2_PER_COUNT;
    }
    return def_float(i, 0);
}

void qg_param_get(uint8_t i, char id[16], uint8_t *type, float *value)
{
    memcpy_P(id, defs[i].id, 16);
    *type = pgm_read_byte(&defs[i].type);
    *value = value_of(i);
}

uint8_t qg_param_set(uint8_t i, float v, uint8_t armed)
{
    if (i >= QG_PARAM_N)
        return QG_PARAM_UNKNOWN;
    if (!(pgm_read_byte(&defs[i].flags) & F_WRITABLE))
        return QG_PARAM_READ_ONLY;
    if (!in_range(i, v))
        return QG_PARAM_RANGE;
    if (armed)
        return QG_PARAM_ARMED;
    if (i < QG_PW_STORED) {
        stored[i] = v;
        apply();
        qg_store_save_params(stored);
    } else {                               /* an acc offset: the level record, in counts */
        int16_t off[3];
        float c = v / ACC_MS2_PER_COUNT;
        ATOMIC_BLOCK(ATOMIC_RESTORESTATE) {
            qg_estimator_get_acc_offset(off);
            off[i - QG_PW_EST_ACC_OFF_X] = (int16_t)(c >= 0.0f ? c + 0.5f : c - 0.5f);
            qg_estimator_set_acc_offset(off);
        }
        qg_store_save(off);
    }
    return QG_PARAM_OK;
}
