/* The IMU's fault logic: see qg_imuhealth.h. */
#include "qg_imuhealth.h"

#include <string.h>

uint8_t qg_imuhealth_setup_failed(qg_imuhealth_t *h, qg_twi_status_t st, uint8_t unknown)
{
    if (st == QG_TWI_ERROR && unknown) {
        h->whoami_bad_n = QG_WHOAMI_MISSES;
        return 1;
    }
    h->fail_n = QG_IMU_FAIL_N;
    h->last_err = (uint8_t)st;
    return 0;
}

uint8_t qg_imuhealth_period(qg_imuhealth_t *h, qg_twi_status_t st, const qg_imu_sample_t *s, int16_t who,
                            uint8_t who_ok)
{
    if (st != QG_TWI_OK) {
        /* the other counts wait: a failed read says nothing of the data or the chip */
        h->last_err = (uint8_t)st;
        if (h->fail_n < 0xFFFF) h->fail_n++;
        return 0;
    }
    h->fail_n = 0;
    if (memcmp(s->raw, h->last_raw, sizeof h->last_raw) == 0) {
        if (h->frozen_n < 0xFFFF) h->frozen_n++;
    } else {
        h->frozen_n = 0;
        memcpy(h->last_raw, s->raw, sizeof h->last_raw);
    }
    if (who >= 0)
        h->whoami_bad_n = who == who_ok ? 0 : (uint16_t)(h->whoami_bad_n + 1);
    return h->frozen_n < QG_IMU_FROZEN_N;
}

uint32_t qg_imuhealth_faults(const qg_imuhealth_t *h)
{
    uint32_t a = 0;
    if (h->fail_n >= QG_IMU_FAIL_N)
        a |= h->last_err == QG_TWI_NACK ? QG_FAULT_IMU_NACK : QG_FAULT_IMU_TIMEOUT;
    if (h->frozen_n >= QG_IMU_FROZEN_N) a |= QG_FAULT_IMU_FROZEN;
    if (h->whoami_bad_n >= QG_WHOAMI_MISSES) a |= QG_FAULT_WHOAMI;
    return a;
}
