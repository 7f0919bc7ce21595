/* The gyro and level calibrations and the EEPROM record's jobs: see qg_calib.h.
 *
 * Level calibration: disarmed and still, the mean accelerometer over QG_CALIB_MS less 1 g on z
 * is the board's offset; applied at once, sent to the host (NAMED_VALUE_FLOAT acc_off_x/y/z,
 * m/s^2) and stored in EEPROM (qg_store.h), which the next boots apply over the config's
 * [estimator] acc_offset. */
#include "qg_calib.h"

#include "qg_estimator.h"
#include "qg_imuseq.h"
#include "qg_loop.h"
#include "qg_schedule.h"
#include "qg_store.h"
#include "qg_supervisor.h"
#include "qg_telemetry.h"

#include <avr/interrupt.h>
#include <util/atomic.h>

#define CALIB_TICKS ((uint16_t)((uint32_t)(QG_CALIB_MS) * (QG_INNER_RATE_HZ) / 1000UL))
#define CMD_PREFLIGHT_CALIBRATION 241   /* param5 = 2: board level (the accelerometer's offset) */
#define CMD_PREFLIGHT_STORAGE 245       /* param1 = 2: erase the stored level calibration */

uint8_t qg_running;
volatile uint8_t qg_level_state;
static uint16_t calib_n, calib_attempts;
static int32_t gsum[3];                 /* gyro counts: integer sums, no float in the tick */
static int16_t gmin[3], gmax[3];
static uint16_t level_n;
static int32_t level_sum[3];
static int16_t level_off[3];
static volatile uint8_t ee_erase_wanted;  /* tick -> background: MAV_CMD_PREFLIGHT_STORAGE accepted */
static uint8_t ee_done_text;              /* what to say when the write under way ends */
static uint8_t ee_loaded;                 /* the offset came from EEPROM: say so once the host is there */

void qg_calib_init(void)
{
    int16_t off[3];
    ee_loaded = qg_store_load(off);
    if (ee_loaded)
        qg_estimator_set_acc_offset(off);
}

/* One still window of CALIB_TICKS fresh samples, shared by the gyro calibration (sums the gyro,
 * first word 4) and the level calibration (sums the accelerometer, word 0): sum[] of the three
 * words from word k0 on, and the gyro's spread. *n counts the samples (0 starts a window). */
enum { WIN_OPEN, WIN_STILL, WIN_MOVED };
static uint8_t still_window_add(uint16_t *n, int32_t sum[3], uint8_t k0)
{
    uint8_t i;
    for (i = 0; i < 3; i++) {
        int16_t g = qg_imu_raw(&qg_imu_sample, (uint8_t)(4 + i));
        if (*n == 0) {
            sum[i] = 0;
            gmin[i] = gmax[i] = g;
        }
        sum[i] += qg_imu_raw(&qg_imu_sample, (uint8_t)(k0 + i));
        if (g < gmin[i]) gmin[i] = g;
        if (g > gmax[i]) gmax[i] = g;
    }
    if (++*n < CALIB_TICKS)
        return WIN_OPEN;
    for (i = 0; i < 3; i++)
        if ((float)(gmax[i] - gmin[i]) * qg_imu_gyro_scale() > QG_CALIB_MAX_GYRO_SPREAD)
            return WIN_MOVED;
    return WIN_STILL;
}

/* a level calibration may start when calibrated, disarmed and not already measuring */
void qg_calib_level_request(void)
{
    qg_tlm.level_request = 0;
    if (!qg_running || qg_armed || qg_level_state == LV_MEASURING) {
        qg_queue_ack(CMD_PREFLIGHT_CALIBRATION, RESULT_REJECTED);
        return;
    }
    level_n = 0;
    qg_level_state = LV_MEASURING;
    qg_queue_ack(CMD_PREFLIGHT_CALIBRATION, RESULT_ACCEPTED);
}

/* sum the raw accelerometer, watch the gyro for stillness */
void qg_calib_level_step(void)
{
    uint8_t i, w = still_window_add(&level_n, level_sum, 0);
    if (w == WIN_OPEN)
        return;
    if (w == WIN_MOVED) {
        qg_level_state = LV_FAILED;
        return;
    }
    for (i = 0; i < 3; i++) {   /* rounded mean; 1 g on z: 16384 counts at 2 g full scale */
        int32_t s = level_sum[i] - (i == 2 ? (int32_t)(16384L >> QG_MPU_ACCEL_FS) * (int32_t)CALIB_TICKS : 0);
        s = (s + (s >= 0 ? (int32_t)CALIB_TICKS / 2 : -(int32_t)CALIB_TICKS / 2)) / (int32_t)CALIB_TICKS;
        if (s > QG_LEVEL_MAX_COUNTS || s < -QG_LEVEL_MAX_COUNTS) {   /* beyond 1/8 g: not level */
            qg_level_state = LV_FAILED;
            return;
        }
        level_off[i] = (int16_t)s;
    }
    qg_level_state = LV_DONE;
}

/* erasing the stored calibration is refused armed (the same rule as measuring it) */
void qg_calib_storage_request(void)
{
    qg_tlm.storage_request = 0;
    if (qg_armed) {
        qg_queue_ack(CMD_PREFLIGHT_STORAGE, RESULT_REJECTED);
        return;
    }
    ee_erase_wanted = 1;
    qg_queue_ack(CMD_PREFLIGHT_STORAGE, RESULT_ACCEPTED);
}

void qg_calib_gyro(void)
{
    uint8_t i, w;
    if (!qg_imu_fresh) {
        calib_n = 0;               /* needs an unbroken still window */
        return;
    }
    if (!qg_imu_gravity_down(&qg_imu_sample)) {   /* chip mounted otherwise than [imu] rotation: never arms */
        static uint8_t mount_said;
        calib_n = 0;
        if (!mount_said) {
            mount_said = 1;
            qg_say(TX_MOUNT);
        }
        return;
    }
    w = still_window_add(&calib_n, gsum, 4);
    if (w == WIN_OPEN)
        return;
    if (w == WIN_MOVED) {
        calib_n = 0;
        calib_attempts++;
        qg_say(TX_NOTSTILL);
        return;
    }
    for (i = 0; i < 3; i++)
        qg_est.gyro_bias[i] = (float)gsum[i] * (qg_imu_gyro_scale() / (float)CALIB_TICKS);
    qg_estimator_reset(&qg_est, &qg_imu_sample);
    qg_running = 1;
    qg_say(TX_CALIB);
}

/* background: the offset in use as NAMED_VALUE_FLOAT acc_off_x/y/z, m/s^2 */
static void send_acc_offset(const int16_t off[3])
{
    static const char *const names[3] = {"acc_off_x", "acc_off_y", "acc_off_z"};
    const float ms2_per_count = 9.80665f / (float)(16384L >> QG_MPU_ACCEL_FS);
    uint8_t i;
    for (i = 0; i < 3; i++)
        qg_tlm_named_float(qg_rd32(&qg_now_ms), names[i], (float)off[i] * ms2_per_count);
}

/* background: apply the level calibration's offset, send it and start storing it (or say it failed) */
static void report_level(void)
{
    qg_part = 5;
    if (qg_level_state == LV_DONE) {
        ATOMIC_BLOCK(ATOMIC_RESTORESTATE) { qg_estimator_set_acc_offset(level_off); }
        send_acc_offset(level_off);
        qg_store_save(level_off);
        ee_done_text = TX_EE_STORED;
    }
    qg_say_now(qg_level_state == LV_DONE ? TX_LEVEL : TX_LEVEL_FAIL);
    qg_level_state = LV_IDLE;
    qg_part = 0;
}

/* background: the EEPROM record's work, one step a pass: the boot's report (once the host's
   heartbeat says the link is up, so a host that opens the port late still hears it), an erase
   to start, or one byte to write when the EEPROM is ready (~3.4 ms a byte on the chip: the
   passes between find it busy and go on). 0 when there was nothing to do. */
static uint8_t store_job(void)
{
    uint8_t r;
    if (ee_loaded && qg_tlm.hb_seen) {
        int16_t off[3];
        ee_loaded = 0;
        qg_part = 5;
        qg_estimator_get_acc_offset(off);
        send_acc_offset(off);
        qg_say_now(TX_EE_LOADED);
        qg_part = 0;
        return 1;
    }
    if (ee_erase_wanted) {
        ee_erase_wanted = 0;
        qg_store_erase();
        ee_done_text = TX_EE_ERASED;
        return 1;
    }
    r = qg_store_step();
    if (r == QG_STORE_DONE)
        qg_say_now(ee_done_text);
    return r != QG_STORE_IDLE;
}

uint8_t qg_calib_job(void)
{
    if (qg_level_state >= LV_DONE) {
        report_level();
        return 1;
    }
    return store_job();
}
