/* Complementary filter. See qg_estimator.h. */
#include "qg_estimator.h"
#include "qg_platform_config.h"

#include <math.h>

#define QG_PI 3.14159265f
#define QG_HALF_PI 1.57079633f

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

void qg_fast_sincos(float x, float *s, float *c)
{
    float x2;
    if (x > QG_HALF_PI || x < -QG_HALF_PI) {
        *s = qg_fast_sin(x);
        *c = qg_fast_cos(x);
        return;
    }
    x2 = x * x;   /* Taylor to x^9 / x^8 on [-pi/2, pi/2]: error < 4e-6 / 2.5e-5 */
    *s = x * (1.0f + x2 * (-1.0f / 6.0f + x2 * (1.0f / 120.0f + x2 * (-1.0f / 5040.0f + x2 * (1.0f / 362880.0f)))));
    *c = 1.0f + x2 * (-0.5f + x2 * (1.0f / 24.0f + x2 * (-1.0f / 720.0f + x2 * (1.0f / 40320.0f - x2 * (1.0f / 3628800.0f)))));
}

unsigned char qg_estimator_accel_angles(const float acc[3], float *phi, float *theta)
{
    float a2 = acc[0] * acc[0] + acc[1] * acc[1] + acc[2] * acc[2];
    if (!(a2 > 0.5625f * 96.17f && a2 < 1.5625f * 96.17f))
        return 0;
    *phi = qg_fast_atan2(acc[1], acc[2]);
    *theta = qg_fast_atan2(-acc[0], sqrtf(acc[1] * acc[1] + acc[2] * acc[2]));
    return 1;
}

void qg_estimator_reset(qg_estimator_t *e, const float acc[3])
{
    if (!qg_estimator_accel_angles(acc, &e->phi, &e->theta))
        e->phi = e->theta = 0.0f;
    e->psi = 0.0f;
    e->dphi = e->dtheta = e->dpsi = 0.0f;
}

void qg_estimator_update(qg_estimator_t *e, const float gyro[3], float dt)
{
    float p = gyro[0] - e->gyro_bias[0], q = gyro[1] - e->gyro_bias[1], r = gyro[2] - e->gyro_bias[2];
    float sf, cf, st, ct, inv_ct, qr;
    qg_fast_sincos(e->phi, &sf, &cf);
    qg_fast_sincos(e->theta, &st, &ct);
    if (ct < 0.05f) ct = 0.05f;   /* never at +-90 deg on a bench; keeps 1/cos finite */
    inv_ct = 1.0f / ct;
    qr = sf * q + cf * r;
    /* body rates -> Euler rates (Z-Y-X) */
    e->dphi = p + qr * st * inv_ct;
    e->dtheta = cf * q - sf * r;
    e->dpsi = qr * inv_ct;
    e->phi += e->dphi * dt;
    e->theta += e->dtheta * dt;
    e->psi += e->dpsi * dt;
    if (e->psi > QG_PI) e->psi -= 2.0f * QG_PI;
    if (e->psi < -QG_PI) e->psi += 2.0f * QG_PI;
}

void qg_estimator_correct(qg_estimator_t *e, float phi_acc, float theta_acc, float age_s)
{
    float k = age_s * (1.0f / QG_EST_TAU_S);   /* first order: dt / tau for dt << tau */
    if (k > 0.2f) k = 0.2f;
    e->phi += k * (phi_acc - e->phi);
    e->theta += k * (theta_acc - e->theta);
}
