/* Complementary filter: the platform's side of it. See qg_estimator.h. */
#include "qg_estimator.h"
#include "qg_platform_config.h"
#if QG_EST_FIXED
#include "qg_fixed.h"
#endif

#include <math.h>
#include <stdint.h>

#define QG_PI 3.14159265f
#define QG_HALF_PI 1.57079633f

#if QG_EST_GYRO_FS != QG_MPU_GYRO_FS || QG_EST_ACCEL_FS != QG_MPU_ACCEL_FS
#error "the estimator was generated for other MPU-6050 full scales than the driver configures"
#endif

static inline int16_t word(const qg_imu_sample_t *s, uint8_t k)   /* big-endian int16 k of the burst */
{
    return (int16_t)(((uint16_t)s->raw[2 * k] << 8) | s->raw[2 * k + 1]);
}

/* the board's accelerometer bias ([estimator] acc_offset) in counts; the level calibration replaces it */
static int16_t acc_offset[3] = {QG_EST_ACC_OFFSET_0, QG_EST_ACC_OFFSET_1, QG_EST_ACC_OFFSET_2};

void qg_estimator_set_acc_offset(const int16_t off[3])
{
    uint8_t i;
    for (i = 0; i < 3; i++)
        acc_offset[i] = off[i];
}

void qg_estimator_get_acc_offset(int16_t off[3])
{
    uint8_t i;
    for (i = 0; i < 3; i++)
        off[i] = acc_offset[i];
}

void qg_estimator_acc_counts(const qg_imu_sample_t *s, int16_t acc[3])
{
    uint8_t i;
    for (i = 0; i < 3; i++) {
        int32_t v = (int32_t)word(s, i) - acc_offset[i];
        acc[i] = (int16_t)(v > 32767 ? 32767 : (v < -32768 ? -32768 : v));
    }
}

static uint8_t in_gate(const int16_t a[3])
{
    uint32_t a2 = (uint32_t)((int32_t)a[0] * a[0]) + (uint32_t)((int32_t)a[1] * a[1]) +
                  (uint32_t)((int32_t)a[2] * a[2]);
    /* a_z >= QG_EST_AZ_MIN keeps the generated code inside its declared input range */
    return a2 >= QG_EST_GATE_LO2 && a2 <= QG_EST_GATE_HI2 && a[2] >= QG_EST_AZ_MIN;
}

#if QG_EST_FIXED
/* value <-> raw at f fraction bits (constant f: folded by the compiler) */
#define RAW(v, f) ((int32_t)((v) * (float)(1UL << (f))))
#define TO_FLOAT(x, f) ((float)(x) * (1.0f / (float)(1UL << (f))))
/* raw at f_from -> raw at f_to */
#define RESHIFT(x, f_from, f_to) ((f_to) >= (f_from) ? qg_shl((x), (uint8_t)((f_to) - (f_from))) \
                                                     : qg_asr((x), (uint8_t)((f_from) - (f_to))))
#define GYRO_F QG_EST_PROPAGATE_IN0_FRAC_0
#define ANG_F(i) QG_EST_PROPAGATE_IN1_FRAC_##i
#define RATE_F(i) QG_EST_PROPAGATE_OUT1_FRAC_##i
#if QG_EST_PROPAGATE_IN0_FRAC_1 != GYRO_F || QG_EST_PROPAGATE_IN0_FRAC_2 != GYRO_F || \
    QG_EST_BLEND_IN0_FRAC_0 != ANG_F(0) || QG_EST_BLEND_IN0_FRAC_1 != ANG_F(1)
#error "estimator formats do not chain (codegen/emit/estimator_c.py)"
#endif
#define GYRO_LIM (32767L << GYRO_F)
#define PSI_PI RAW(QG_PI, ANG_F(2))

/* x clamped to +-lim (raw at f_from), then at f_to; *clamped set if it was beyond */
static inline int32_t to_law(int32_t x, int32_t lim, uint8_t *clamped)
{
    if (x > lim || x < -lim) {
        *clamped = 1;
        x = x > 0 ? lim : -lim;
    }
    return x;
}

void qg_estimator_update(qg_estimator_t *e, const qg_imu_sample_t *s, uint8_t ticks)
{
    int32_t g[3], n[1];
    uint8_t i;
    for (i = 0; i < 3; i++) {
        int32_t v = qg_shl(word(s, (uint8_t)(4 + i)), GYRO_F) - e->bias[i];   /* byte moves, no loop */
        g[i] = v > GYRO_LIM ? GYRO_LIM : (v < -GYRO_LIM ? -GYRO_LIM : v);
    }
    n[0] = qg_shl(ticks < 1 ? 1 : (ticks > QG_EST_MAX_TICKS ? QG_EST_MAX_TICKS : ticks), QG_EST_PROPAGATE_IN2_FRAC_0);
    qg_est_propagate(g, e->att, n, e->att, e->rate);   /* the generated code stores after all reads */
    if (e->att[2] > PSI_PI) e->att[2] -= 2 * PSI_PI;
    if (e->att[2] < -PSI_PI) e->att[2] += 2 * PSI_PI;
}

uint8_t qg_estimator_accel_angles(const int16_t acc[3], qg_est_acc_t *out)
{
    int32_t a[3];
    if (!in_gate(acc))
        return 0;
    a[0] = qg_shl(acc[0], QG_EST_ACCEL_ANGLES_IN0_FRAC_0);
    a[1] = qg_shl(acc[1], QG_EST_ACCEL_ANGLES_IN0_FRAC_1);
    a[2] = qg_shl(acc[2], QG_EST_ACCEL_ANGLES_IN0_FRAC_2);
    qg_est_accel_angles(a, out->v);
    return 1;
}

/* gyro bias in counts, an accelerometer angle as the estimator's angle i (0, 1) */
#define BIAS_COUNTS(rad) ((int32_t)lroundf((rad) * (1.0f / QG_EST_GYRO_RAD_PER_COUNT) * (float)(1UL << GYRO_F)))
#define ACC_ANGLE(a, i) RESHIFT((a).v[i], QG_EST_BLEND_IN1_FRAC_##i, ANG_F(i))

uint8_t qg_estimator_to_state(const qg_estimator_t *e, qg_state_t *x)
{
    uint8_t clamped = 0, ignored = 0;
    /* roll and pitch beyond the law's declared tilt (the commanded clamp, which the flown tilt may
       overshoot) saturate there, as SIL's converters saturate them; the tilt failsafe
       ([firmware] tilt_limit_deg, above it) disarms beyond that: not a law fault */
    x->v[6] = RESHIFT(to_law(e->att[0], RAW(QG_EST_LAW_TILT, ANG_F(0)), &ignored), ANG_F(0), QG_STATE_FRAC_BITS_6);
    x->v[7] = RESHIFT(to_law(e->att[1], RAW(QG_EST_LAW_TILT, ANG_F(1)), &ignored), ANG_F(1), QG_STATE_FRAC_BITS_7);
    /* yaw wraps at +-pi, which [envelope] max_yaw may round just below: clamped, not a fault */
    x->v[8] = RESHIFT(to_law(e->att[2], RAW(QG_EST_LAW_YAW, ANG_F(2)), &ignored), ANG_F(2), QG_STATE_FRAC_BITS_8);
    x->v[9] = RESHIFT(to_law(e->rate[0], RAW(QG_EST_LAW_RATE, RATE_F(0)), &clamped), RATE_F(0), QG_STATE_FRAC_BITS_9);
    x->v[10] = RESHIFT(to_law(e->rate[1], RAW(QG_EST_LAW_RATE, RATE_F(1)), &clamped), RATE_F(1), QG_STATE_FRAC_BITS_10);
    x->v[11] = RESHIFT(to_law(e->rate[2], RAW(QG_EST_LAW_RATE, RATE_F(2)), &clamped), RATE_F(2), QG_STATE_FRAC_BITS_11);
    return clamped;
}

void qg_estimator_floats(const qg_estimator_t *e, float att[6])
{
    att[0] = TO_FLOAT(e->att[0], ANG_F(0));
    att[1] = TO_FLOAT(e->att[1], ANG_F(1));
    att[2] = TO_FLOAT(e->att[2], ANG_F(2));
    att[3] = TO_FLOAT(e->rate[0], RATE_F(0));
    att[4] = TO_FLOAT(e->rate[1], RATE_F(1));
    att[5] = TO_FLOAT(e->rate[2], RATE_F(2));
}

#else /* float law: the same generated equations in float */


void qg_estimator_update(qg_estimator_t *e, const qg_imu_sample_t *s, uint8_t ticks)
{
    float g[3], n[1], att[3];
    uint8_t i;
    for (i = 0; i < 3; i++) {
        g[i] = (float)word(s, (uint8_t)(4 + i)) - e->bias[i];
        att[i] = e->att[i];   /* the float code may store an output before its last read */
    }
    n[0] = (float)(ticks < 1 ? 1 : (ticks > QG_EST_MAX_TICKS ? QG_EST_MAX_TICKS : ticks));
    qg_est_propagate(g, att, n, e->att, e->rate);
    if (e->att[2] > QG_PI) e->att[2] -= 2.0f * QG_PI;
    if (e->att[2] < -QG_PI) e->att[2] += 2.0f * QG_PI;
}

uint8_t qg_estimator_accel_angles(const int16_t acc[3], qg_est_acc_t *out)
{
    float a[3];
    if (!in_gate(acc))
        return 0;
    a[0] = (float)acc[0]; a[1] = (float)acc[1]; a[2] = (float)acc[2];
    qg_est_accel_angles(a, out->v);
    return 1;
}

#define BIAS_COUNTS(rad) ((rad) * (1.0f / QG_EST_GYRO_RAD_PER_COUNT))
#define ACC_ANGLE(a, i) ((a).v[i])

uint8_t qg_estimator_to_state(const qg_estimator_t *e, qg_state_t *x)
{
    uint8_t i;
    for (i = 0; i < 3; i++) {
        x->v[6 + i] = e->att[i];
        x->v[9 + i] = e->rate[i];
    }
    return 0;
}

void qg_estimator_floats(const qg_estimator_t *e, float att[6])
{
    uint8_t i;
    for (i = 0; i < 3; i++) {
        att[i] = e->att[i];
        att[3 + i] = e->rate[i];
    }
}
#endif

/* both back ends */
void qg_estimator_reset(qg_estimator_t *e, const qg_imu_sample_t *s)
{
    int16_t acc[3];
    qg_est_acc_t a;
    uint8_t i;
    for (i = 0; i < 3; i++) {   /* once, at the end of the calibration: float is fine here */
        e->bias[i] = BIAS_COUNTS(e->gyro_bias[i]);
        e->rate[i] = 0;
    }
    qg_estimator_acc_counts(s, acc);
    if (qg_estimator_accel_angles(acc, &a)) {
        e->att[0] = ACC_ANGLE(a, 0);
        e->att[1] = ACC_ANGLE(a, 1);
    } else {
        e->att[0] = e->att[1] = 0;
    }
    e->att[2] = 0;
}

/* an external roll/pitch (a motion-capture attitude) in the accelerometer angles' format, for the
   same blend; 0 beyond +-pi/2 (or NaN): no correction */
uint8_t qg_estimator_angles_from_float(float roll, float pitch, qg_est_acc_t *out)
{
    if (!(roll > -QG_HALF_PI && roll < QG_HALF_PI && pitch > -QG_HALF_PI && pitch < QG_HALF_PI))
        return 0;
#if QG_EST_FIXED
    out->v[0] = (int32_t)lroundf(roll * (float)(1UL << QG_EST_BLEND_IN1_FRAC_0));
    out->v[1] = (int32_t)lroundf(pitch * (float)(1UL << QG_EST_BLEND_IN1_FRAC_1));
#else
    out->v[0] = roll;
    out->v[1] = pitch;
#endif
    return 1;
}

void qg_estimator_correct(qg_estimator_t *e, const qg_est_acc_t *a)
{
    qg_est_real_t att[2];   /* the float code may store an output before its last read */
    att[0] = e->att[0];
    att[1] = e->att[1];
    qg_est_blend(att, a->v, e->att);
}

/* Fast float trigonometry for the telemetry's quaternion <-> Euler conversions. */
float qg_fast_sin(float x)
{
    float x2;
    if (!(x > -16.0f && x < 16.0f))            /* non-finite or absurd: keeps the loops bounded */
        x = 0.0f;
    while (x > QG_PI) x -= 2.0f * QG_PI;       /* at most 3 iterations */
    while (x < -QG_PI) x += 2.0f * QG_PI;
    if (x > QG_HALF_PI) x = QG_PI - x;
    else if (x < -QG_HALF_PI) x = -QG_PI - x;
    x2 = x * x;  /* Taylor to x^9 on [-pi/2, pi/2]: error < 4e-6 */
    return x * (1.0f + x2 * (-1.0f / 6.0f + x2 * (1.0f / 120.0f + x2 * (-1.0f / 5040.0f + x2 * (1.0f / 362880.0f)))));
}

float qg_fast_cos(float x)
{
    return qg_fast_sin(x + QG_HALF_PI);
}

static float atan_unit(float z)   /* |z| <= 1, error < 1e-5 rad */
{
    float z2 = z * z;
    return z * (0.99997726f + z2 * (-0.33262347f + z2 * (0.19354346f + z2 * (-0.11643287f +
               z2 * (0.05265332f + z2 * (-0.01172120f))))));
}

float qg_fast_atan2(float y, float x)
{
    float ax = fabsf(x), ay = fabsf(y), a;
    if (ax < 1e-20f && ay < 1e-20f)
        return 0.0f;
    if (ay <= ax)
        a = atan_unit(ay / ax);
    else
        a = QG_HALF_PI - atan_unit(ax / ay);
    if (x < 0.0f) a = QG_PI - a;
    return y < 0.0f ? -a : a;
}


