/* The telemetry schedule: see qg_schedule.h. Background context, except qg_say() (the tick's
 * and the set-up's), whose queue the background drains with interrupts off. */
#include "qg_schedule.h"

#include "qg_calib.h"
#include "qg_esc.h"
#include "qg_hostin.h"
#include "qg_imuseq.h"
#include "qg_loop.h"
#include "qg_mav_gen.h"
#include "qg_mixer.h"
#include "qg_platform.h"
#include "qg_supervisor.h"
#include "qg_telemetry.h"

#include <avr/interrupt.h>
#include <avr/pgmspace.h>
#include <string.h>
#include <util/atomic.h>

enum { M_HB, M_ATT, M_ATT_T, M_SERVO, M_U234, M_U1, M_LOOP, M_OVR, M_SYS, M_CYC, M_POS, M_TGT, M_SPOOL, M_N };
#if QG_BENCH_MODE
#define FLIGHT_MS 60000U                 /* M_POS, M_TGT: flight mode only (a no-op here) */
#define ATT_T_MS 40U
#else
#define FLIGHT_MS 100U
#define ATT_T_MS 100U                    /* a new attitude target every frame: its trig costs ~25k cycles */
#endif
static const uint16_t m_default_ms[M_N] = {1000, 20, ATT_T_MS, 40, 40, 40, 200, 200, 500, 1000, FLIGHT_MS, FLIGHT_MS, 100};
static uint16_t m_period_ms[M_N];        /* SET_MESSAGE_INTERVAL: 0 is off */
/* each stream's MAVLink message (the ids of common.xml) */
static const uint16_t m_msgid[M_N] = {0 /* HEARTBEAT */, 30 /* ATTITUDE */, 83 /* ATTITUDE_TARGET */,
                                      36 /* SERVO_OUTPUT_RAW */, 250 /* DEBUG_VECT */, 251, 251, 251 /* NAMED_VALUE_FLOAT */,
                                      1 /* SYS_STATUS */, 251, 32 /* LOCAL_POSITION_NED */, 85 /* POSITION_TARGET_LOCAL_NED */,
                                      251 /* NAMED_VALUE_FLOAT spool */};
/* each stream's MAV_DATA_STREAM group (REQUEST_DATA_STREAM; docs/telemetry.md): 0 none (the heartbeat) */
static const uint8_t m_group[M_N] = {0, 10 /* EXTRA1 */, 4 /* RAW_CONTROLLER */, 3 /* RC_CHANNELS */, 4, 4,
                                     12 /* EXTRA3 */, 12, 2 /* EXTENDED_STATUS */, 12, 6 /* POSITION */, 4, 12};
static uint32_t m_due[M_N];
volatile uint32_t qg_oldest_due;
uint32_t qg_tlm_cycles[M_N];             /* max cycles per message type (read by the PIL harness) */
static uint8_t cyc_index;
static uint8_t text_pending[8];
static volatile uint8_t text_head, text_len;

static const char t_imu_timeout[] PROGMEM = "FAULT imu timeout/bus stuck";
static const char t_imu_nack[] PROGMEM = "FAULT imu nack";
static const char t_whoami[] PROGMEM = "FAULT imu WHO_AM_I mismatch";
static const char t_frozen[] PROGMEM = "FAULT imu frozen data";
static const char t_tilt[] PROGMEM = "FAULT tilt limit";
static const char t_law[] PROGMEM = "FAULT law output invalid";
static const char t_hb[] PROGMEM = "FAULT host heartbeat lost";
static const char t_rate[] PROGMEM = "FAULT loop rate refused";
static const char t_wdt[] PROGMEM = "reset by watchdog";
static const char t_pos[] PROGMEM = "FAULT host position lost";
static const char t_armed[] PROGMEM = "armed";
static const char t_disarmed[] PROGMEM = "disarmed";
static const char t_deny[] PROGMEM = "arm denied: not level/throttle/faults";
static const char t_calib[] PROGMEM = "gyro calibrated";
static const char t_notstill[] PROGMEM = "calibration: not still, retrying";
static const char t_boot[] PROGMEM = "quadgen " QG_LAW_NAME " boot";
static const char t_level[] PROGMEM = "level calibrated: acc_offset sent";
static const char t_level_fail[] PROGMEM = "level calibration: not still or not level, not applied";
static const char t_ee_loaded[] PROGMEM = "level: acc_offset from EEPROM";
static const char t_ee_stored[] PROGMEM = "level: acc_offset stored in EEPROM";
static const char t_ee_erased[] PROGMEM = "level: EEPROM record erased, config acc_offset after reset";
static const char t_rate_busy[] PROGMEM = "rate check: background busy (link?), repeating";
static const char t_who_unknown[] PROGMEM = "imu WHO_AM_I 0x?? unknown: not MPU-6050/6500/92x0";   /* ?? = the byte */
static const char t_mount[] PROGMEM = "imu mount: gravity not down, check [imu] rotation";
static const char *const texts[] PROGMEM = {t_imu_timeout, t_imu_nack, t_whoami, t_frozen, t_tilt, t_law, t_hb,
                                            t_rate, t_wdt, t_pos, t_armed, t_disarmed, t_deny, t_calib, t_notstill, t_boot, t_level, t_level_fail,
                                            t_ee_loaded, t_ee_stored, t_ee_erased, t_rate_busy, t_mount, t_who_unknown};
static uint8_t who_unknown;               /* the WHO_AM_I byte that was not one of the family */

void qg_say(uint8_t id)
{
    if (text_len < sizeof text_pending) {
        text_pending[(text_head + text_len) % sizeof text_pending] = id;
        text_len++;
    }
}

void qg_say_who_unknown(uint8_t who)
{
    who_unknown = who;
    qg_say(TX_WHO_UNKNOWN);
}

void qg_say_now(uint8_t id) { ATOMIC_BLOCK(ATOMIC_RESTORESTATE) { qg_say(id); } }

/* what a frame reads of the tick's state, copied with interrupts off: a frame never mixes two
   ticks and never sees a half-written word */
static struct {
    qg_estimator_t est;
    qg_command_t cmd;
    float ref[3];
    uint16_t esc[4];
#if !QG_BENCH_MODE
    float f[6], rf[12];
#endif
    uint32_t faults, loop_cyc, ovr, part[P_N], now, mode;
    int16_t gyro[3];
    uint16_t starved;
    uint8_t armed, armable, spool;
} snap;

/* only what message m reads: the interrupts-off time delays the next tick (and counts in it) */
static void snapshot(uint8_t m)
{
    uint8_t i;
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE) {
        snap.now = qg_now_ms;
        snap.faults = qg_faults_latched | qg_faults_active;
        snap.armed = qg_armed;
        if (m == M_HB)
            snap.mode = (qg_faults_active & DISARM_MASK) ? QG_MODE_FAILSAFE :
                        (!qg_running || qg_level_state == LV_MEASURING) ? QG_MODE_CALIBRATING :
                        QG_BENCH_MODE ? QG_MODE_BENCH : QG_MODE_FLIGHT;
        if (m == M_SYS)
            snap.armable = qg_armable();
        switch (m) {
        case M_ATT:
            snap.est = qg_est;
            for (i = 0; i < 3; i++)       /* the gyro's counts: their rates outside (interrupts on) */
                snap.gyro[i] = qg_imu_raw(&qg_imu_sample, (uint8_t)(4 + i));
            break;
#if QG_BENCH_MODE
        case M_ATT_T: snap.ref[0] = qg_ref_phi; snap.ref[1] = qg_ref_theta; snap.ref[2] = qg_ref_psi; break;
#else
        case M_ATT_T: snap.cmd = qg_cmd; snap.ref[2] = qg_ref_cur.rf[3]; break;   /* phi_d, theta_d of the position loop */
        case M_POS: memcpy(snap.f, qg_fix_cur.f, sizeof snap.f); break;         /* the fix as latched */
        case M_TGT: memcpy(snap.rf, qg_ref_cur.rf, sizeof snap.rf); break;
#endif
        case M_SERVO: memcpy(snap.esc, qg_esc_us, sizeof snap.esc); break;
        case M_U234: case M_U1: snap.cmd = qg_cmd; break;
        case M_LOOP: snap.loop_cyc = qg_loop_report_200ms; break;
        case M_OVR: snap.ovr = qg_overruns; break;
        case M_SYS: snap.part[P_LOOP] = qg_part_report[P_LOOP]; snap.starved = qg_bg_starved_ticks; break;
        case M_CYC: memcpy(snap.part, qg_part_report, sizeof snap.part); break;
        case M_SPOOL: snap.spool = qg_spool.state; break;
        }
    }
}

static uint8_t send_one(uint8_t m)
{
    static const char *const cyc_names[P_N] = {"c_imu", "c_est", "c_law", "c_mix", "c_tlm", "c_loop"};
    float att[6];
    const uint32_t ms = snap.now;
    switch (m) {
    case M_HB: return qg_tlm_heartbeat(snap.armed, snap.mode, snap.faults, ms);
    case M_ATT: {
        float rates[3];                   /* the gyro's body rates, bias taken out */
        uint8_t i;
        for (i = 0; i < 3; i++)
            rates[i] = (float)snap.gyro[i] * qg_imu_gyro_scale() - snap.est.gyro_bias[i];
        qg_estimator_floats(&snap.est, att);
        return qg_tlm_attitude(ms, att, rates);
    }
#if QG_BENCH_MODE
    case M_ATT_T: return qg_tlm_attitude_target(ms, snap.ref[0], snap.ref[1], snap.ref[2], qg_tlm.thrust);
    case M_POS: case M_TGT: return 0;
#else
    case M_ATT_T:
        return qg_tlm_attitude_target(ms, qg_command_elem_to_float(&snap.cmd, 4), qg_command_elem_to_float(&snap.cmd, 5),
                                      snap.ref[2], qg_command_elem_to_float(&snap.cmd, 0) *
                                      (1.0f / (4.0f * QG_PARAM_b * QG_PARAM_omega_max * QG_PARAM_omega_max)));
    case M_POS: return qg_tlm_local_position(ms, snap.f);
    case M_TGT: return qg_tlm_position_target(ms, snap.rf);
#endif
    case M_SERVO: return qg_tlm_servo(ms, snap.esc);
    case M_U234:
        return qg_tlm_debug_vect(ms, "U234", qg_command_elem_to_float(&snap.cmd, 1),
                                 qg_command_elem_to_float(&snap.cmd, 2), qg_command_elem_to_float(&snap.cmd, 3));
    case M_U1: return qg_tlm_named_float(ms, "U1", qg_command_elem_to_float(&snap.cmd, 0));
    case M_LOOP: return qg_tlm_named_float(ms, "loop_us", (float)snap.loop_cyc * (1e6f / (float)F_CPU));
    case M_OVR: return qg_tlm_named_float(ms, "ovr", (float)snap.ovr);
    case M_SPOOL: return qg_tlm_named_float(ms, "spool", (float)snap.spool);
    case M_SYS: {
        uint32_t load = snap.part[P_LOOP] * 1000UL / PERIOD_CYC;
        return qg_tlm_sys_status((uint16_t)(load > 1000 ? 1000 : load), snap.starved, snap.faults,
                                 (uint8_t)((snap.armed ? QG_SYS_ARMED : 0) | (snap.armable ? QG_SYS_ARMABLE : 0)));
    }
    case M_CYC: {
        uint8_t i = cyc_index;
        cyc_index = (uint8_t)((cyc_index + 1) % P_N);
        if (cyc_index != 0)
            m_due[M_CYC] -= m_period_ms[M_CYC] - 10;   /* the six values 10 ms apart, once a second */
        return qg_tlm_named_float(ms, cyc_names[i], (float)snap.part[i]);
    }
    }
    return 0;
}

static uint8_t frame_due(uint32_t now)   /* 1 + the most overdue message, or 0 */
{
    uint8_t m, best = 0;
    int32_t late = -1;
    for (m = 0; m < M_N; m++) {
        int32_t d = (int32_t)(now - m_due[m]);
        if (!m_period_ms[m])
            continue;                     /* off */
        if (d >= 0 && d > late) {
            late = d;
            best = (uint8_t)(m + 1);
        }
    }
    return best;
}

static void publish_oldest_due(void)
{
    uint32_t o = m_due[0];                /* the heartbeat, never off */
    uint8_t m;
    for (m = 1; m < M_N; m++)
        if (m_period_ms[m] && (int32_t)(m_due[m] - o) < 0)
            o = m_due[m];
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE) { qg_oldest_due = o; }
}

static void send_text(void)
{
    char buf[50];
    uint8_t id;
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE) {
        id = text_pending[text_head];
        text_head = (uint8_t)((text_head + 1) % sizeof text_pending);
        text_len--;
    }
    strncpy_P(buf, (const char *)pgm_read_word(&texts[id]), sizeof buf - 1);
    buf[sizeof buf - 1] = 0;
    if (id == TX_WHO_UNKNOWN) {           /* the byte read, in hex, at the "??" */
        static const char hex[] = "0123456789ABCDEF";
        char *at = strchr(buf, '?');
        if (at) {
            at[0] = hex[who_unknown >> 4];
            at[1] = hex[who_unknown & 15];
        }
    }
    qg_tlm_statustext(id < QG_N_FAULTS || id == TX_MOUNT || id == TX_WHO_UNKNOWN ? 2 : 6,
                      buf);                            /* MAV_SEVERITY_CRITICAL / INFO */
}

static void send_frame(uint8_t m, uint32_t now)
{
    m_due[m] += m_period_ms[m];
    if ((int32_t)(now - m_due[m]) > 0)
        m_due[m] = now + m_period_ms[m];    /* fell behind: no burst catch-up */
    snapshot(m);
    send_one(m);
    publish_oldest_due();
}

void qg_schedule_init(void)
{
    uint8_t i;
    for (i = 0; i < M_N; i++) {
        m_period_ms[i] = m_default_ms[i];
        m_due[i] = 5UL * i;            /* staggered */
    }
    publish_oldest_due();
}

uint8_t qg_schedule_job(uint32_t now, uint32_t c0, uint32_t b0)
{
    static uint32_t scanned_ms = 0xFFFFFFFFUL;
    uint8_t m;
    uint32_t c;
    if (text_len) {
        qg_part = 5;
        send_text();
        qg_part = 0;
    } else if (now != scanned_ms && (m = frame_due(now)) != 0) {
        qg_part = 5;
        send_frame((uint8_t)(m - 1), now);
        qg_part = 0;
        c = qg_own_cycles(c0, b0);
        if (c > qg_tlm_cycles[m - 1]) qg_tlm_cycles[m - 1] = c;
    } else {
        scanned_ms = now;                     /* nothing more due this millisecond */
        return 0;
    }
    qg_loop_note_tlm(qg_own_cycles(c0, b0));
    return 1;
}

/* stream m at period ms (0: off), its next frame at the scheduler's next pass */
static void set_period(uint8_t m, uint16_t ms)
{
    m_period_ms[m] = ms;
    m_due[m] = qg_rd32(&qg_now_ms) + 1;
}

/* the period SET_MESSAGE_INTERVAL's interval_us (checked: -1, 0 or 1 ms..60 s) asks of stream m:
   0 its default, -1 off, else the interval rounded to ms */
static uint16_t interval_ms(uint8_t m, float interval_us)
{
    return interval_us == 0.0f ? m_default_ms[m] : interval_us < 0.0f ? 0 : (uint16_t)(interval_us / 1000.0f + 0.5f);
}

/* the streams' periods: the defaults are what the loop's budget is measured with (the start-up
   rate check, `quadgen bench --loop`) and fit the 115200-baud link, so a stream may go slower
   (up to 60 s) or off, not faster; the heartbeat is never off (ground stations time the link by it).
   A message may be several streams (NAMED_VALUE_FLOAT): each is checked, then all are set. */
uint8_t qg_platform_set_interval(uint32_t msgid, float interval_us)
{
    uint8_t m, found = 0;
    if (!(interval_us == -1.0f || interval_us == 0.0f || (interval_us >= 1000.0f && interval_us <= 60e6f)))
        return 2;                         /* MAV_RESULT_DENIED: not an interval */
    for (m = 0; m < M_N; m++) {
        uint16_t ms;
        if (m_msgid[m] != msgid)
            continue;
        found = 1;
        if (interval_us == -1.0f && m == M_HB)
            return 2;
        ms = interval_ms(m, interval_us);
        if (ms && ms < m_default_ms[m]) {
            qg_tlm_say_interval_refused();
            return 2;
        }
    }
    if (!found)
        return 3;                         /* MAV_RESULT_UNSUPPORTED: not a stream of this board */
    for (m = 0; m < M_N; m++)
        if (m_msgid[m] == msgid)
            set_period(m, interval_ms(m, interval_us));
    publish_oldest_due();
    return 0;                             /* MAV_RESULT_ACCEPTED */
}

int32_t qg_platform_get_interval(uint32_t msgid)
{
    uint8_t m;
    for (m = 0; m < M_N; m++)
        if (m_msgid[m] == msgid)
            return m_period_ms[m] ? (int32_t)m_period_ms[m] * 1000L : -1;
    return 0;
}

/* stream m is in a REQUEST_DATA_STREAM group (0: in any) */
static uint8_t in_group(uint8_t m, uint8_t group)
{
    return m_group[m] && (group == 0 || m_group[m] == group);
}

/* a group's streams (0: every stream in one) at period_ms, each at most as fast as its default;
   refused below the group's fastest default */
uint8_t qg_platform_set_stream(uint8_t group, uint16_t period_ms)
{
    uint8_t m;
    uint16_t fastest = 0;                 /* the group's shortest default period; 0: no stream in it */
    for (m = 0; m < M_N; m++)
        if (in_group(m, group) && (!fastest || m_default_ms[m] < fastest))
            fastest = m_default_ms[m];
    if (!fastest)
        return 3;
    if (period_ms && period_ms < fastest) {
        qg_tlm_say_interval_refused();
        return 2;
    }
    for (m = 0; m < M_N; m++)
        if (in_group(m, group))
            set_period(m, period_ms && period_ms < m_default_ms[m] ? m_default_ms[m] : period_ms);
    publish_oldest_due();
    return 0;
}

uint8_t qg_platform_request_message(uint32_t msgid)
{
    uint8_t m, found = 0;
    uint32_t now = qg_rd32(&qg_now_ms);
    for (m = 0; m < M_N; m++)
        if (m_msgid[m] == msgid) {
            m_due[m] = now;               /* the scheduler sends it next */
            found = 1;
        }
    publish_oldest_due();
    return found ? 0 : 3;
}
