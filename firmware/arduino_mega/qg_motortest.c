/* Bring-up motor test. See qg_motortest.h. */
#include "qg_motortest.h"
#include "qg_platform_config.h"

static uint8_t motor;            /* 1..4 while a test runs, 0 none */
static uint16_t pulse;
static uint32_t start_ms, length_ms;

uint8_t qg_motortest_start(float m, float throttle_type, float percent, float seconds, uint8_t armed,
                           uint32_t now_ms)
{
    if (armed)
        return 1;                                  /* MAV_RESULT_TEMPORARILY_REJECTED */
    /* the bounds written so that NaN fails every one of them */
    if (!(m == 1.0f || m == 2.0f || m == 3.0f || m == 4.0f) || throttle_type != 0.0f ||
        !(percent >= 0.0f && percent <= QG_MOTOR_TEST_MAX_PCT) ||
        !(seconds > 0.0f && seconds * 1000.0f <= (float)QG_MOTOR_TEST_MAX_MS))
        return 2;                                  /* MAV_RESULT_DENIED */
    motor = (uint8_t)m;
    pulse = (uint16_t)((float)QG_ESC_US_MIN + percent * 0.01f * (float)(QG_ESC_US_MAX - QG_ESC_US_MIN) + 0.5f);
    start_ms = now_ms;
    length_ms = (uint32_t)(seconds * 1000.0f + 0.5f);
    return 0;
}

void qg_motortest_stop(void)
{
    motor = 0;
}

uint8_t qg_motortest_outputs(uint16_t us[4], uint32_t now_ms)
{
    uint8_t i;
    if (!motor)
        return 0;
    if (now_ms - start_ms >= length_ms) {
        motor = 0;
        return 0;
    }
    for (i = 0; i < 4; i++)
        us[i] = i + 1 == motor ? pulse : QG_ESC_US_MIN;
    return 1;
}
