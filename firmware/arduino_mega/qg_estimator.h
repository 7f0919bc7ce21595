/* Complementary attitude filter: roll/pitch from gyro integration corrected by the
 * accelerometer's gravity direction ([estimator] tau_s), yaw from integrated rate. Outputs Euler
 * angles and Euler angle rates (the law's state order).
 *
 * The arithmetic is generated (qg_est_gen.c, from codegen/model/estimator.py) in the law's numeric back
 * end: for a fixed-point law it runs in integers from the MPU-6050's raw counts and hands the law
 * its state elements in the law's raw formats (no float conversion in the tick); for a float law
 * it is float. This file: gyro bias, accelerometer gate, yaw wrap, the hand-over to the law.
 *
 * Split for the loop budget: qg_estimator_update() (gyro propagation, in the fixed-rate tick)
 * and qg_estimator_accel_angles() (two square roots and two asin: run in the background by the
 * platform), whose result is blended in by qg_estimator_correct() at the next tick. */
#ifndef QG_ESTIMATOR_H
#define QG_ESTIMATOR_H

#include <stdint.h>

#include "qg_est_gen.h"
#include "qg_imu.h"
#include "qg_law.h"

typedef struct {
    qg_est_real_t att[3];         /* phi, theta, psi (fixed: at QG_EST_PROPAGATE_IN1_FRAC_i) */
    qg_est_real_t rate[3];        /* dphi, dtheta, dpsi (fixed: at QG_EST_PROPAGATE_OUT1_FRAC_i) */
    qg_est_real_t bias[3];        /* gyro bias in counts (fixed: at QG_EST_PROPAGATE_IN0_FRAC_i) */
    float gyro_bias[3];           /* rad/s: set by the calibration before qg_estimator_reset() */
} qg_estimator_t;

typedef struct { qg_est_real_t v[2]; } qg_est_acc_t;   /* roll, pitch of the gravity vector */

/* level from gravity (0 if the accelerometer is outside the gate); takes gyro_bias */
void qg_estimator_reset(qg_estimator_t *e, const qg_imu_sample_t *s);
/* propagate `ticks` periods (1 normally, more after an overrun; at most QG_EST_MAX_TICKS) */
void qg_estimator_update(qg_estimator_t *e, const qg_imu_sample_t *s, uint8_t ticks);
/* the board's accelerometer bias in counts (from [estimator] acc_offset; the level calibration sets it) */
void qg_estimator_set_acc_offset(const int16_t off[3]);
void qg_estimator_get_acc_offset(int16_t off[3]);
/* accelerometer counts of a sample, less the board's bias ([estimator] acc_offset) */
void qg_estimator_acc_counts(const qg_imu_sample_t *s, int16_t acc[3]);
/* roll/pitch of the gravity vector; returns 0 (no correction) outside [estimator] acc_gate */
uint8_t qg_estimator_accel_angles(const int16_t acc[3], qg_est_acc_t *out);
/* an external roll/pitch (rad, e.g. motion capture) as such a result; 0 if beyond +-pi/2 */
uint8_t qg_estimator_angles_from_float(float roll, float pitch, qg_est_acc_t *out);
/* blend one accelerometer result in (weight: the correction period over tau) */
void qg_estimator_correct(qg_estimator_t *e, const qg_est_acc_t *a);
/* the law's phi, theta, psi, dphi, dtheta, dpsi (state 6..11) in its own format; returns 1 if an
   element was beyond the law's declared range (clamped; the law's own converters flag that too) */
uint8_t qg_estimator_to_state(const qg_estimator_t *e, qg_state_t *x);
void qg_estimator_floats(const qg_estimator_t *e, float att[6]);   /* the six in rad, rad/s */

/* |roll| or |pitch| beyond lim (rad, a constant: folded into a raw compare for a fixed law; a
   float NaN counts as beyond) - the tilt and arming checks, every tick, without a conversion */
static inline uint8_t qg_estimator_beyond(const qg_estimator_t *e, float lim)
{
#if QG_EST_FIXED
    const int32_t l0 = (int32_t)(lim * (float)(1UL << QG_EST_PROPAGATE_IN1_FRAC_0));
    const int32_t l1 = (int32_t)(lim * (float)(1UL << QG_EST_PROPAGATE_IN1_FRAC_1));
    return e->att[0] > l0 || e->att[0] < -l0 || e->att[1] > l1 || e->att[1] < -l1;
#else
    return !(e->att[0] <= lim && e->att[0] >= -lim && e->att[1] <= lim && e->att[1] >= -lim);
#endif
}

/* the same test against a limit set at run time (a parameter): converted once by
   qg_estimator_limit, so the tick's compare stays raw */
typedef struct { qg_est_real_t l0, l1; } qg_est_limit_t;
static inline void qg_estimator_limit(float lim, qg_est_limit_t *out)
{
#if QG_EST_FIXED
    out->l0 = (int32_t)(lim * (float)(1UL << QG_EST_PROPAGATE_IN1_FRAC_0));
    out->l1 = (int32_t)(lim * (float)(1UL << QG_EST_PROPAGATE_IN1_FRAC_1));
#else
    out->l0 = out->l1 = lim;
#endif
}
static inline uint8_t qg_estimator_beyond_limit(const qg_estimator_t *e, const qg_est_limit_t *l)
{
#if QG_EST_FIXED
    return e->att[0] > l->l0 || e->att[0] < -l->l0 || e->att[1] > l->l1 || e->att[1] < -l->l1;
#else
    return !(e->att[0] <= l->l0 && e->att[0] >= -l->l0 && e->att[1] <= l->l1 && e->att[1] >= -l->l1);
#endif
}

float qg_fast_sin(float x);
float qg_fast_cos(float x);
float qg_fast_atan2(float y, float x);

#endif
