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
    qg_fault_inputs_t in;
    uint32_t a, fresh;
    uint8_t i;
    in.boot = qg_faults_boot;
    in.imu = qg_imuseq_faults();
    in.now_ms = qg_now_ms;
    in.hb_last_ms = qg_tlm.hb_last_ms;
    in.hb_timeout_ms = qg_settings.hb_timeout_ms;
    in.running = qg_running;
    /* compared only while running: float in a float build, and the first rate check times these ticks */
    in.tilted = qg_running && qg_estimator_beyond_limit(&qg_est, &qg_settings.tilt);
    in.law_valid = qg_law_valid;
    in.hb_seen = qg_tlm.hb_seen;
#if !QG_BENCH_MODE
    in.fix_ms = qg_fix_ms;
    in.have_fix = qg_have_fix;
#else
    in.fix_ms = 0;                            /* no host position in bench mode */
    in.have_fix = 0;
#endif
    a = qg_faults_now(&in);
    qg_faults_active = a;
    fresh = qg_faults_pass(a, &qg_faults_latched, &faults_reported);
    if (fresh) {                              /* a new fault: name it once */
        for (i = 0; i < QG_N_FAULTS; i++)
            if (fresh & (1UL << i))
                qg_say(i);
    }
    if (qg_faults_disarm(qg_armed, a))
        qg_disarm();
}

void qg_queue_ack(uint16_t command, uint8_t result)
{
    ack_command = command;
    ack_pending = (uint8_t)(result + 1);
}

/* the arming predicate's inputs. It is an AND: the cheap ones first, the costly ones (the level
   and thrust compares, float in a float build; the ESC calibration's clock) taken as met and read
   only when the rest holds, so that the snapshot's interrupts-off read (qg_schedule.c) stays
   short while arming cannot be accepted: the start-up rate check times the ticks it delays.
   Returns the cheap ones' verdict. */
static uint8_t arm_inputs(qg_arm_inputs_t *in)
{
    in->active = qg_faults_active;
    in->hb_timeout_ms = qg_settings.hb_timeout_ms;
    in->running = qg_running;
    in->rate_checked = qg_check_state == CK_DONE;
    in->tlm_available = qg_tlm_available;
    in->level_measuring = qg_level_state == LV_MEASURING;
    in->hb_seen = qg_tlm.hb_seen;
#if !QG_BENCH_MODE
    in->have_target = qg_have_target;
#else
    in->have_target = 0;                      /* bench mode needs none */
#endif
    in->thrust_zero = in->level = in->esccal_off = 1;
    if (!qg_faults_armable(in))
        return 0;
    in->thrust_zero = qg_tlm.thrust == 0.0f;
    in->level = !qg_estimator_beyond_limit(&qg_est, &qg_settings.arm_level);
    in->esccal_off = qg_esccal_state(qg_now_ms) == QG_ESCCAL_OFF;
    return 1;
}

uint8_t qg_armable(void)
{
    qg_arm_inputs_t in;
    return arm_inputs(&in) && qg_faults_armable(&in);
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
        qg_arm_inputs_t in;
        if (arm_inputs(&in) && qg_faults_arm(&in, &qg_faults_latched)) {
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
