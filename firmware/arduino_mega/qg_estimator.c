/* Complementary filter. See qg_estimator.h. */
#include "qg_estimator.h"
#include "qg_platform_config.h"

#include <avr/pgmspace.h>
#include <math.h>
#include <stdint.h>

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

/* sin on [0, pi/2] sampled at 128 + 1 points (+1 guard), linear interpolation: |error| < 2e-5 */
#define SIN_LUT_N 128
static const float sin_lut[130] PROGMEM = {
    0.000000000e+00f, 1.227153829e-02f, 2.454122852e-02f, 3.680722294e-02f, 4.906767433e-02f, 6.132073630e-02f,
    7.356456360e-02f, 8.579731234e-02f, 9.801714033e-02f, 1.102222073e-01f, 1.224106752e-01f, 1.345807085e-01f,
    1.467304745e-01f, 1.588581433e-01f, 1.709618888e-01f, 1.830398880e-01f, 1.950903220e-01f, 2.071113762e-01f,
    2.191012402e-01f, 2.310581083e-01f, 2.429801799e-01f, 2.548656596e-01f, 2.667127575e-01f, 2.785196894e-01f,
    2.902846773e-01f, 3.020059493e-01f, 3.136817404e-01f, 3.253102922e-01f, 3.368898534e-01f, 3.484186802e-01f,
    3.598950365e-01f, 3.713171940e-01f, 3.826834324e-01f, 3.939920401e-01f, 4.052413140e-01f, 4.164295601e-01f,
    4.275550934e-01f, 4.386162385e-01f, 4.496113297e-01f, 4.605387110e-01f, 4.713967368e-01f, 4.821837721e-01f,
    4.928981922e-01f, 5.035383837e-01f, 5.141027442e-01f, 5.245896827e-01f, 5.349976199e-01f, 5.453249884e-01f,
    5.555702330e-01f, 5.657318108e-01f, 5.758081914e-01f, 5.857978575e-01f, 5.956993045e-01f, 6.055110414e-01f,
    6.152315906e-01f, 6.248594881e-01f, 6.343932842e-01f, 6.438315429e-01f, 6.531728430e-01f, 6.624157776e-01f,
    6.715589548e-01f, 6.806009978e-01f, 6.895405447e-01f, 6.983762494e-01f, 7.071067812e-01f, 7.157308253e-01f,
    7.242470830e-01f, 7.326542717e-01f, 7.409511254e-01f, 7.491363945e-01f, 7.572088465e-01f, 7.651672656e-01f,
    7.730104534e-01f, 7.807372286e-01f, 7.883464276e-01f, 7.958369046e-01f, 8.032075315e-01f, 8.104571983e-01f,
    8.175848132e-01f, 8.245893028e-01f, 8.314696123e-01f, 8.382247056e-01f, 8.448535652e-01f, 8.513551931e-01f,
    8.577286100e-01f, 8.639728561e-01f, 8.700869911e-01f, 8.760700942e-01f, 8.819212643e-01f, 8.876396204e-01f,
    8.932243012e-01f, 8.986744657e-01f, 9.039892931e-01f, 9.091679831e-01f, 9.142097557e-01f, 9.191138517e-01f,
    9.238795325e-01f, 9.285060805e-01f, 9.329927988e-01f, 9.373390119e-01f, 9.415440652e-01f, 9.456073254e-01f,
    9.495281806e-01f, 9.533060404e-01f, 9.569403357e-01f, 9.604305194e-01f, 9.637760658e-01f, 9.669764710e-01f,
    9.700312532e-01f, 9.729399522e-01f, 9.757021300e-01f, 9.783173707e-01f, 9.807852804e-01f, 9.831054874e-01f,
    9.852776424e-01f, 9.873014182e-01f, 9.891765100e-01f, 9.909026354e-01f, 9.924795346e-01f, 9.939069700e-01f,
    9.951847267e-01f, 9.963126122e-01f, 9.972904567e-01f, 9.981181129e-01f, 9.987954562e-01f, 9.993223846e-01f,
    9.996988187e-01f, 9.999247018e-01f, 1.000000000e+00f, 9.999247018e-01f, 
};

static float lut_sin(float a)   /* 0 <= a <= pi/2 */
{
    float pos = a * ((float)SIN_LUT_N / QG_HALF_PI), f, y0, y1;
    uint8_t i = (uint8_t)pos;           /* truncation = floor for pos >= 0 */
    if (i >= SIN_LUT_N) i = SIN_LUT_N - 1;
    f = pos - (float)i;
    y0 = pgm_read_float(&sin_lut[i]);
    y1 = pgm_read_float(&sin_lut[i + 1]);
    return y0 + f * (y1 - y0);
}

void qg_fast_sincos(float x, float *s, float *c)
{
    float ax;
    if (x > QG_HALF_PI || x < -QG_HALF_PI) {
        *s = qg_fast_sin(x);
        *c = qg_fast_cos(x);
        return;
    }
    ax = x < 0.0f ? -x : x;
    *s = x < 0.0f ? -lut_sin(ax) : lut_sin(ax);
    *c = lut_sin(QG_HALF_PI - ax);       /* cos is even and positive on [-pi/2, pi/2] */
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
