/* MAVLink v2 telemetry on USART0: interrupt-driven non-blocking TX ring that drops whole
 * frames when full (counted), RX ring + parser for the host's commands. Contract:
 * docs/telemetry.md. */
#ifndef QG_TELEMETRY_H
#define QG_TELEMETRY_H

#include <stdint.h>

typedef struct {
    /* set by the parser, consumed by the platform */
    uint8_t arm_request;          /* 1 arm, 2 disarm, 0 none */
    uint8_t level_request;        /* MAV_CMD_PREFLIGHT_CALIBRATION, param5 = 2: measure acc_offset */
    uint8_t storage_request;      /* MAV_CMD_PREFLIGHT_STORAGE, param1 = 2: erase the EEPROM record */
    uint8_t motor_test_request;   /* MAV_CMD_DO_MOTOR_TEST: its params 1..4 in motor_test[] */
    float motor_test[4];          /* motor (1..4), throttle type, throttle, seconds */
    uint8_t esc_cal_request;      /* MAV_CMD_PREFLIGHT_CALIBRATION, param7 = 1: 1 start, 2 confirm (qg_esccal.c) */
    uint8_t setpoint_new;
    float phi_d, theta_d, psi_d;  /* rad, from SET_ATTITUDE_TARGET */
    float thrust;                 /* 0..1 */
    uint8_t hb_seen;              /* a ground station's HEARTBEAT (MAV_TYPE_GCS, any system id) */
    uint32_t hb_last_ms;
    uint8_t cmd_sysid, cmd_compid;   /* the last command's sender: its COMMAND_ACK goes there */
    /* flight mode (QG_BENCH_MODE 0): the host's position fix (LOCAL_POSITION_NED) and trajectory
       point (SET_POSITION_TARGET_LOCAL_NED), in the model's frame (x north, y west, z up: NED with
       y, z and yaw negated), each with the clock (qg_tlm_clock) at which its value held: the
       frame's arrival less its time on the wire. Background only (parsed and read there). */
    uint8_t fix_new, target_new, mocap_new;
    float mocap_att[2];           /* roll, pitch (model frame) from ATT_POS_MOCAP's quaternion */
    uint32_t mocap_clock;
    float fix[6];                 /* x, y, z, dx, dy, dz */
    float target[12];             /* the law's reference order: x y z psi, dx dy dz dpsi, ddx ddy ddz ddpsi */
    uint32_t fix_clock, target_clock;
    /* counters (last: the PIL tests read them by their place at the end) */
    uint16_t rx_frames_unknown;   /* RX frames of ids this firmware does not take (not checkable) */
    uint16_t frames_dropped;      /* TX frames not queued: ring full */
    uint16_t rx_overflow;         /* RX bytes lost: ring full */
    uint16_t rx_frames_ok, rx_frames_bad, rx_frames_foreign;
} qg_tlm_t;

extern qg_tlm_t qg_tlm;
extern const uint8_t qg_tlm_available;   /* 0 when built without MAVLink headers */

/* cycles since boot (wraps): provided by the platform, stamps the host's position samples */
uint32_t qg_tlm_clock(void);

void qg_tlm_init(void);
/* parse at most max_bytes received bytes; now_ms stamps heartbeats */
void qg_tlm_poll_rx(uint8_t max_bytes, uint32_t now_ms);
uint16_t qg_tlm_tx_free(void);
uint8_t qg_tlm_rx_pending(void);          /* received bytes not parsed yet */
uint8_t qg_tlm_rx_due(void);              /* worth a parse: a quarter ring waiting, or the line quiet 1 ms */

/* a background job of the MAVLink services (the parameter list, paced by the TX ring): 1 if it sent */
uint8_t qg_tlm_service(void);
void qg_tlm_say_interval_refused(void);  /* STATUSTEXT: SET_MESSAGE_INTERVAL faster than allowed */

/* each returns 1 if the frame was queued, 0 if dropped */
/* HEARTBEAT (custom_mode: a QG_MODE_* of qg_mav_gen.h) and NAMED_VALUE_INT "faults" (the bitmask) */
uint8_t qg_tlm_heartbeat(uint8_t armed, uint32_t mode, uint32_t faults, uint32_t ms);
/* the model's phi, theta, psi and body rates p, q, r, sent in MAVLink's frame */
uint8_t qg_tlm_attitude(uint32_t ms, const float att[3], const float body_rates[3]);
uint8_t qg_tlm_attitude_target(uint32_t ms, float phi_d, float theta_d, float psi_d, float thrust);
uint8_t qg_tlm_servo(uint32_t ms, const uint16_t us[4]);
uint8_t qg_tlm_debug_vect(uint32_t ms, const char *name, float x, float y, float z);
uint8_t qg_tlm_named_float(uint32_t ms, const char *name, float value);
#define QG_SYS_ARMED 1
#define QG_SYS_ARMABLE 2                  /* arming would be accepted now (the pre-arm check's health) */
uint8_t qg_tlm_sys_status(uint16_t load_permille, uint16_t starved, uint32_t faults, uint8_t flags);
uint8_t qg_tlm_statustext(uint8_t severity, const char *text);
uint8_t qg_tlm_command_ack(uint16_t command, uint8_t result);
/* flight mode: the position the law flies and its reference (model frame, sent as NED) */
uint8_t qg_tlm_local_position(uint32_t ms, const float p[6]);
uint8_t qg_tlm_position_target(uint32_t ms, const float r[12]);

#endif
