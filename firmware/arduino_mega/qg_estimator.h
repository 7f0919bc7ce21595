/* Complementary attitude filter: roll/pitch from gyro integration corrected by the
 * accelerometer's gravity direction (time constant QG_EST_TAU_S), yaw from integrated rate.
 * Outputs Euler angles and Euler angle rates (the law's state order). Float arithmetic;
 * trigonometry by polynomial approximations (|error| < 2e-5 rad) to fit the 1 kHz budget. */
#ifndef QG_ESTIMATOR_H
#define QG_ESTIMATOR_H

typedef struct {
    float phi, theta, psi;        /* rad */
    float dphi, dtheta, dpsi;     /* rad/s (Euler rates) */
    float gyro_bias[3];           /* rad/s, from calibration */
} qg_estimator_t;

void qg_estimator_reset(qg_estimator_t *e, const float acc[3]);   /* level from gravity */
void qg_estimator_update(qg_estimator_t *e, const float acc[3], const float gyro[3], float dt);
float qg_fast_sin(float x);
float qg_fast_cos(float x);
float qg_fast_atan2(float y, float x);

#endif
