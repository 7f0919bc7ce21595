/* Arming and fault supervision: see qg_supervisor.h. */
#include "qg_supervisor.h"

#include "qg_calib.h"
#include "qg_esc.h"
#include "qg_hostin.h"
#include "qg_imuseq.h"
#include "qg_loop.h"
#include "qg_mavparam.h"
#include "qg_motortest.h"
#include "qg_esccal.h"
#include "qg_ratecheck.h"
#include "qg_schedule.h"
#include "qg_telemetry.h"

#include <avr/interrupt.h>
#include <util/atomic.h>

#define CMD_ARM_DISARM 400          /* MAV_CMD_COMPONENT_ARM_DISARM */
#define CMD_DO_MOTOR_TEST 209       /* one motor, disarmed, bounded (qg_motortest.c) */
#define CMD_PREFLIGHT_CALIBRATION 241   /* param7 = 1: ESC calibration (qg_esccal.c) */

uint8_t qg_armed;
uint32_t qg_faults_active, qg_faults_latched, qg_faults_boot;
static uint32_t faults_reported;
static volatile uint8_t ack_pending;      /* COMMAND_ACK result + 1, sent by the background */
static volatile uint16_t ack_command;     /* ... of this command */

void qg_disarm(void)
{
    if (qg_armed)
        qg_say(TX_DISARMED);
    qg_armed = 0;
    qg_esc_off();
}

void qg_supervisor_update(void)
{
    uint32_t a = qg_faults_boot | qg_imuseq_faults();
    uint8_t i;
    if (qg_running && qg_estimator_beyond_limit(&qg_est, &qg_settings.tilt))
        a |= QG_FAULT_TILT;
    if (!qg_law_valid) a |= QG_FAULT_LAW_INVALID;
    if (qg_settings.hb_timeout_ms && qg_tlm.hb_seen && (qg_now_ms - qg_tlm.hb_last_ms) > qg_settings.hb_timeout_ms)
        a |= QG_FAULT_HEARTBEAT;
#if !QG_BENCH_MODE
    if (!qg_have_fix || (qg_now_ms - qg_fix_ms) > QG_POSITION_TIMEOUT_MS)
        a |= QG_FAULT_POSITION_LOST;
#endif
    qg_faults_active = a;
    qg_faults_latched |= a;
    if (a & ~faults_reported) {               /* a new fault: name it once */
        for (i = 0; i < QG_N_FAULTS; i++) {
            uint32_t bit = 1UL << i;
            if ((a & bit) && !(faults_reported & bit))
                qg_say(i);
        }
    }
    faults_reported = a;
    if (qg_armed && (a & DISARM_MASK))
        qg_disarm();
}

void qg_queue_ack(uint16_t command, uint8_t result)
{
    ack_command = command;
    ack_pending = (uint8_t)(result + 1);
}

/* calibrated, the rate check passed, level, thrust 0, no level calibration under way, no fault
   that disarms, a ground station's heartbeat (unless its timeout is off), flight mode: a
   trajectory point */
uint8_t qg_armable(void)
{
    uint8_t ok = qg_running && qg_check_state == CK_DONE && qg_tlm_available && qg_tlm.thrust == 0.0f &&
                 !qg_estimator_beyond_limit(&qg_est, &qg_settings.arm_level) && qg_level_state != LV_MEASURING &&
                 !(qg_faults_active & DISARM_MASK) && qg_esccal_state(qg_now_ms) == QG_ESCCAL_OFF;
    if (qg_settings.hb_timeout_ms)
        ok = ok && qg_tlm.hb_seen;
#if !QG_BENCH_MODE
    ok = ok && qg_have_target;            /* a fix too: no fix is fault 512 */
#endif
    return ok;
}

static void handle_arm_request(void)
{
    uint8_t req = qg_tlm.arm_request;
    qg_tlm.arm_request = 0;
    if (req == 2) {
        qg_disarm();
        qg_queue_ack(CMD_ARM_DISARM, RESULT_ACCEPTED);
        return;
    }
    if (req != 1)
        return;
    if (qg_armed) {
        qg_queue_ack(CMD_ARM_DISARM, RESULT_ACCEPTED);
        return;
    }
    {
        if (qg_armable()) {
            qg_faults_latched = qg_faults_active;
            qg_law_init(&qg_platform_memory);
            qg_law_valid = 1;
            qg_setpoint_on_arm();
            qg_motortest_stop();          /* arming ends a motor test */
            qg_armed = 1;
            qg_say(TX_ARMED);
            qg_queue_ack(CMD_ARM_DISARM, RESULT_ACCEPTED);
        } else {
            qg_say(TX_DENY);
            qg_queue_ack(CMD_ARM_DISARM, RESULT_REJECTED);
        }
    }
}

void qg_supervisor_commands(void)
{
    if (qg_tlm.arm_request)
        handle_arm_request();
    if (qg_tlm.level_request)
        qg_calib_level_request();
    if (qg_tlm.storage_request)
        qg_calib_storage_request();
    if (qg_tlm.motor_test_request) {
        qg_tlm.motor_test_request = 0;
        qg_queue_ack(CMD_DO_MOTOR_TEST, qg_motortest_start(qg_tlm.motor_test[0], qg_tlm.motor_test[1],
                                                           qg_tlm.motor_test[2], qg_tlm.motor_test[3],
                                                           qg_armed || !qg_running ||
                                                           qg_esccal_state(qg_now_ms) != QG_ESCCAL_OFF, qg_now_ms));
    }
    if (qg_tlm.esc_cal_request) {
        uint8_t confirm = qg_tlm.esc_cal_request == 2;
        qg_tlm.esc_cal_request = 0;
        qg_queue_ack(CMD_PREFLIGHT_CALIBRATION, qg_esccal_request(confirm, qg_armed || !qg_running, qg_now_ms));
    }
}

uint8_t qg_supervisor_ack_job(void)
{
    uint8_t ack;
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE) {
        ack = ack_pending;
        ack_pending = 0;
    }
    if (!ack)
        return 0;
    qg_part = 5;
    qg_tlm_command_ack(ack_command, (uint8_t)(ack - 1));
    qg_part = 0;
    return 1;
}
