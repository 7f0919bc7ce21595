/* Complementary attitude filter: roll/pitch from gyro integration corrected by the
 * accelerometer's gravity direction (time constant QG_EST_TAU_S), yaw from integrated rate.
 * Outputs Euler angles and Euler angle rates (the law's state order). Float arithmetic;
 * trigonometry by a flash lookup table (sin/cos) and polynomials (atan2), |error| < 2e-5, to fit
 * the loop budget.
 *
 * Split for the loop budget: qg_estimator_update() (gyro propagation, in the fixed-rate tick)
 * and qg_estimator_accel_angles() (two atan2 + sqrt: run in the background by the platform),
 * whose result is blended in by qg_estimator_correct() at the next tick. */
#ifndef QG_ESTIMATOR_H
#define QG_ESTIMATOR_H

typedef struct {
    float phi, theta, psi;        /* rad */
    float dphi, dtheta, dpsi;     /* rad/s (Euler rates) */
    float gyro_bias[3];           /* rad/s, from calibration */
} qg_estimator_t;

void qg_estimator_reset(qg_estimator_t *e, const float acc[3]);   /* level from gravity */
void qg_estimator_update(qg_estimator_t *e, const float gyro[3], float dt);
/* roll/pitch of the gravity vector; returns 0 (no correction) if |a| is not within 0.75..1.25 g */
unsigned char qg_estimator_accel_angles(const float acc[3], float *phi, float *theta);
/* blend accelerometer angles taken `age_s` of filter time after the last correction */
void qg_estimator_correct(qg_estimator_t *e, float phi_acc, float theta_acc, float age_s);
float qg_fast_sin(float x);
float qg_fast_cos(float x);
void qg_fast_sincos(float x, float *s, float *c);
float qg_fast_atan2(float y, float x);

#endif
