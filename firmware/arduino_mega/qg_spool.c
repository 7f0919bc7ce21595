/* Motor spool states. See qg_spool.h. */
#include "qg_spool.h"

static uint16_t up(uint16_t v, uint16_t step)
{
    return (uint16_t)(v >= QG_SPOOL_ONE - step ? QG_SPOOL_ONE : v + step);
}

static uint16_t down(uint16_t v, uint16_t step)
{
    return (uint16_t)(v <= step ? 0 : v - step);
}

uint8_t qg_spool_update(qg_spool_t *s, uint8_t armed, uint8_t takeoff, uint16_t step)
{
    if (!armed) {
        s->state = QG_SPOOL_SHUT_DOWN;
        s->spin = s->authority = 0;
        return s->state;
    }
    switch (s->state) {
    case QG_SPOOL_SHUT_DOWN:
        s->state = QG_SPOOL_GROUND_IDLE;
        break;
    case QG_SPOOL_GROUND_IDLE:
        s->authority = 0;
        if (s->spin < QG_SPOOL_ONE)
            s->spin = up(s->spin, step);   /* the motors reach idle before any take-off */
        else if (takeoff)
            s->state = QG_SPOOL_SPOOLING_UP;
        break;
    case QG_SPOOL_SPOOLING_UP:
        if (!takeoff) {
            s->state = QG_SPOOL_SPOOLING_DOWN;
            break;
        }
        s->authority = up(s->authority, step);
        if (s->authority == QG_SPOOL_ONE)
            s->state = QG_SPOOL_UNLIMITED;
        break;
    case QG_SPOOL_UNLIMITED:
        if (!takeoff)
            s->state = QG_SPOOL_SPOOLING_DOWN;
        break;
    default:   /* QG_SPOOL_SPOOLING_DOWN */
        if (takeoff) {
            s->state = QG_SPOOL_SPOOLING_UP;
            break;
        }
        s->authority = down(s->authority, step);
        if (s->authority == 0)
            s->state = QG_SPOOL_GROUND_IDLE;
        break;
    }
    return s->state;
}

uint8_t qg_spool_holds_law(const qg_spool_t *s)
{
    return s->state <= QG_SPOOL_SPOOLING_UP;
}

void qg_spool_pulses(const qg_spool_t *s, uint16_t us[4], uint16_t us_min, uint16_t idle_us)
{
    uint8_t i;
    if (s->state == QG_SPOOL_UNLIMITED)
        return;
    if (s->state == QG_SPOOL_SHUT_DOWN || s->state == QG_SPOOL_GROUND_IDLE) {
        /* min + (idle - min) x spin: the idle pulse itself once spun up */
        uint16_t p = (uint16_t)(us_min + (uint16_t)(((uint32_t)(idle_us - us_min) * s->spin) >> 15));
        if (s->state == QG_SPOOL_SHUT_DOWN)
            p = us_min;
        for (i = 0; i < 4; i++)
            us[i] = p;
        return;
    }
    /* spooling: idle + (law - idle) x authority, either side of idle (Q15: 16 x 16 products) */
    for (i = 0; i < 4; i++) {
        int16_t d = (int16_t)(us[i] - idle_us);
        us[i] = (uint16_t)(idle_us + (int16_t)(((int32_t)d * (int32_t)s->authority) >> 15));
    }
}
