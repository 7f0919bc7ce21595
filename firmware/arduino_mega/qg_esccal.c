/* ESC throttle-range calibration. See qg_esccal.h. */
#include "qg_esccal.h"
#include "qg_platform_config.h"

static uint8_t stage = QG_ESCCAL_OFF;
static uint32_t since_ms;

uint8_t qg_esccal_request(uint8_t confirm, uint8_t not_ready, uint32_t now_ms)
{
    uint8_t s;
    if (not_ready)
        return 1;                                  /* MAV_RESULT_TEMPORARILY_REJECTED */
    s = qg_esccal_state(now_ms);
    if (s == QG_ESCCAL_OFF && confirm)
        return 2;                                  /* MAV_RESULT_DENIED: nothing to confirm */
    if (s == QG_ESCCAL_OFF)
        stage = QG_ESCCAL_HIGH;
    else if (s == QG_ESCCAL_HIGH && confirm)
        stage = QG_ESCCAL_LOW;                     /* confirmed: the ESCs have the highest pulse */
    else
        return 0;                                  /* sent again: the stage goes on */
    since_ms = now_ms;
    return 0;
}

void qg_esccal_stop(void)
{
    stage = QG_ESCCAL_OFF;
}

/* the stage at now_ms: each ends on its own clock (no confirmation: back to the lowest pulse) */
uint8_t qg_esccal_state(uint32_t now_ms)
{
    if ((stage == QG_ESCCAL_HIGH && now_ms - since_ms >= QG_ESC_CAL_WAIT_MS) ||
        (stage == QG_ESCCAL_LOW && now_ms - since_ms >= QG_ESC_CAL_LOW_MS))
        stage = QG_ESCCAL_OFF;
    return stage;
}

uint8_t qg_esccal_outputs(uint16_t us[4], uint32_t now_ms)
{
    uint8_t i, s = qg_esccal_state(now_ms);
    if (s == QG_ESCCAL_OFF)
        return 0;
    for (i = 0; i < 4; i++)
        us[i] = s == QG_ESCCAL_HIGH ? QG_ESC_US_MAX : QG_ESC_US_MIN;
    return 1;
}
