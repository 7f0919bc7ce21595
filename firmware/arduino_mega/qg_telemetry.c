/* MAVLink v2 telemetry. See qg_telemetry.h and docs/telemetry.md. */
#include "qg_telemetry.h"
#include "qg_platform_config.h"
#include "qg_estimator.h"
#include "qg_mav_gen.h"
#include "qg_mavframe.h"
#include "qg_mavparam.h"
#include "qg_platform.h"

#include <avr/interrupt.h>
#include <avr/io.h>
#include <avr/pgmspace.h>
#include <math.h>
#include <string.h>
#include <util/atomic.h>

qg_tlm_t qg_tlm;

static volatile uint8_t tx_buf[QG_TX_RING];
static volatile uint16_t tx_head, tx_tail;    /* head: next write (loop), tail: next send (ISR) */
volatile uint8_t qg_rx_buf[QG_RX_RING];   /* the RX ring (qg_mavframe.h) */
volatile uint8_t qg_rx_head, qg_rx_tail;
uint8_t qg_rx_scan;

ISR(USART0_UDRE_vect)
{
    if (tx_tail == tx_head) {
        UCSR0B &= (uint8_t)~(1 << UDRIE0);
        return;
    }
    UDR0 = tx_buf[tx_tail];
    tx_tail = (uint16_t)((tx_tail + 1) & (QG_TX_RING - 1));
}

/* Inter-frame gap: the bytes of a real frame arrive back to back; a silence of QG_RX_GAP_MS in
 * the middle of a "frame" means the parser locked onto garbage (say a bogus start byte with
 * length 255 that would swallow the next real frames): it is reset at that byte. */
unsigned long millis(void);               /* Arduino core (Timer0) */
volatile uint8_t qg_rx_gap_at;
volatile uint8_t qg_rx_gap;
static volatile uint32_t rx_last_ms;
#if !QG_BENCH_MODE
/* Flight mode: when each MAVLink v2 start byte (0xFD) arrived (the platform's clock), by its ring
 * index, so that a host sample is stamped with the moment its frame began however late the
 * background parses it (payload bytes equal to 0xFD take slots too: 8 are kept) */
#define STX_SLOTS 8
static volatile uint8_t stx_index[STX_SLOTS], stx_next;
static volatile uint32_t stx_clock[STX_SLOTS];
#endif

ISR(USART0_RX_vect)
{
    uint8_t b = UDR0;
    uint8_t next = (uint8_t)((qg_rx_head + 1) & (QG_RX_RING - 1));
    uint32_t now = millis();
    if (next == qg_rx_tail) {
        qg_tlm.rx_overflow++;
        return;
    }
    if (now - rx_last_ms >= QG_RX_GAP_MS) {
        qg_rx_gap_at = qg_rx_head;
        qg_rx_gap = 1;
    }
    rx_last_ms = now;
    qg_rx_buf[qg_rx_head] = b;
#if !QG_BENCH_MODE
    if (b == 0xFD) {                      /* MAVLink v2 start marker */
        uint8_t k = stx_next;
        stx_index[k] = qg_rx_head;
        stx_clock[k] = qg_tlm_clock();
        stx_next = (uint8_t)((k + 1) & (STX_SLOTS - 1));
    }
#endif
    qg_rx_head = next;
}

uint8_t qg_tlm_rx_pending(void)
{
    return qg_rx_head != qg_rx_scan;
}

uint8_t qg_tlm_rx_due(void)
{
    uint8_t n = (uint8_t)((qg_rx_head - qg_rx_scan) & (QG_RX_RING - 1));
    uint32_t last;
    if (n == 0)
        return 0;
    if (n >= QG_RX_RING / 4)
        return 1;
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE) { last = rx_last_ms; }
    return millis() - last >= 1;          /* the line went quiet: a frame has ended */
}

uint16_t qg_tlm_tx_free(void)
{
    uint16_t h, t;
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE) { h = tx_head; t = tx_tail; }
    return (uint16_t)((QG_TX_RING - 1) - ((h - t) & (QG_TX_RING - 1)));
}

/* queue a whole frame or nothing */
static uint8_t queue_frame(const uint8_t *p, uint16_t n)
{
    uint16_t i, h;
    if (qg_tlm_tx_free() < n) {
        qg_tlm.frames_dropped++;
        return 0;
    }
    h = tx_head;
    for (i = 0; i < n; i++) {
        tx_buf[h] = p[i];
        h = (uint16_t)((h + 1) & (QG_TX_RING - 1));
    }
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE) {
        tx_head = h;
        UCSR0B |= (1 << UDRIE0);
    }
    return 1;
}

static void uart_init(void)
{
    uint16_t ubrr = (uint16_t)((F_CPU / (8UL * QG_UART_BAUD)) - 1);   /* U2X: 16 -> 2.1 % error */
    UCSR0A = (1 << U2X0);
    UBRR0H = (uint8_t)(ubrr >> 8);
    UBRR0L = (uint8_t)ubrr;
    UCSR0C = (1 << UCSZ01) | (1 << UCSZ00);   /* 8N1 */
    UCSR0B = (1 << RXEN0) | (1 << TXEN0) | (1 << RXCIE0);
}

#ifndef QG_HAVE_MAVLINK
#warning "MAVLink headers not generated (run quadgen.codegen.build.platform.prepare_sketch): no telemetry, arming impossible"
const uint8_t qg_tlm_available = 0;
void qg_tlm_init(void) { memset(&qg_tlm, 0, sizeof qg_tlm); uart_init(); }
void qg_tlm_poll_rx(uint8_t max_bytes, uint32_t now_ms) { (void)max_bytes; (void)now_ms; qg_rx_tail = qg_rx_scan = qg_rx_head; }
uint8_t qg_tlm_heartbeat(uint8_t a, uint32_t m, uint32_t f, uint32_t ms) { (void)a; (void)m; (void)f; (void)ms; return 0; }
uint8_t qg_tlm_attitude(uint32_t ms, const float att[3], const float r[3]) { (void)ms; (void)att; (void)r; return 0; }
void qg_tlm_say_interval_refused(void) {}
uint8_t qg_tlm_attitude_target(uint32_t ms, float a, float b, float c, float d) { (void)ms; (void)a; (void)b; (void)c; (void)d; return 0; }
uint8_t qg_tlm_servo(uint32_t ms, const uint16_t us[4]) { (void)ms; (void)us; return 0; }
uint8_t qg_tlm_debug_vect(uint32_t ms, const char *n, float x, float y, float z) { (void)ms; (void)n; (void)x; (void)y; (void)z; return 0; }
uint8_t qg_tlm_named_float(uint32_t ms, const char *n, float v) { (void)ms; (void)n; (void)v; return 0; }
uint8_t qg_tlm_sys_status(uint16_t l, uint16_t s, uint32_t f, uint8_t a) { (void)l; (void)s; (void)f; (void)a; return 0; }
uint8_t qg_tlm_service(void) { return 0; }
uint8_t qg_tlm_statustext(uint8_t s, const char *t) { (void)s; (void)t; return 0; }
uint8_t qg_tlm_command_ack(uint16_t c, uint8_t r) { (void)c; (void)r; return 0; }
uint8_t qg_tlm_local_position(uint32_t ms, const float p[6]) { (void)ms; (void)p; return 0; }
uint8_t qg_tlm_position_target(uint32_t ms, const float r[12]) { (void)ms; (void)r; return 0; }
#else

const uint8_t qg_tlm_available = 1;

static mavlink_message_t msg;          /* outgoing, packed then serialised */
static uint8_t frame[MAVLINK_NUM_NON_PAYLOAD_BYTES + MAVLINK_MSG_ID_AUTOPILOT_VERSION_LEN];   /* the longest sent */

static uint8_t send_msg(void)
{
    uint16_t n = mavlink_msg_to_send_buffer(frame, &msg);
    return queue_frame(frame, n);
}

void qg_tlm_init(void)
{
    memset(&qg_tlm, 0, sizeof qg_tlm);
    qg_frame_reset();
    tx_head = tx_tail = 0;
    qg_rx_head = qg_rx_tail = qg_rx_scan = 0;
    uart_init();
}

static void euler_from_quat(const float q[4], float *phi, float *theta, float *psi)
{
    float s = 2.0f * (q[0] * q[2] - q[3] * q[1]);
    if (s > 1.0f) s = 1.0f;
    if (s < -1.0f) s = -1.0f;
    *phi = qg_fast_atan2(2.0f * (q[0] * q[1] + q[2] * q[3]), 1.0f - 2.0f * (q[1] * q[1] + q[2] * q[2]));
    *theta = asinf(s);
    *psi = qg_fast_atan2(2.0f * (q[0] * q[3] + q[1] * q[2]), 1.0f - 2.0f * (q[2] * q[2] + q[3] * q[3]));
}

#if !QG_BENCH_MODE
static uint8_t all_finite(const float *v, uint8_t n)
{
    while (n--)
        if (!isfinite(v[n]))
            return 0;
    return 1;
}

/* a host sample for the platform: all finite (else counted bad and dropped), with its clock */
static void take_sample(float *dst, const float *v, uint8_t n, uint32_t *dst_clock, uint32_t clock, uint8_t *flag)
{
    if (!all_finite(v, n)) {
        qg_tlm.rx_frames_bad++;
        return;
    }
    memcpy(dst, v, n * sizeof *v);
    *dst_clock = clock;
    *flag = 1;
}

#define BYTE_CYC (10UL * F_CPU / QG_UART_BAUD)   /* one byte on the wire, 8N1 */

/* the clock at which the frame just parsed held: when its start byte arrived (the interrupt comes
 * at the end of the byte: one byte time earlier) */
static uint32_t sample_clock(void)
{
    uint8_t n = (uint8_t)((qg_rx_scan - qg_frame_start()) & (QG_RX_RING - 1)), k;   /* bytes since the start byte */
    uint32_t c = 0;
    uint8_t found = 0;
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE) {
        for (k = 0; k < STX_SLOTS; k++)
            if (stx_index[k] == qg_frame_start()) {
                c = stx_clock[k];
                found = 1;
            }
    }
    if (found)
        return c - BYTE_CYC;
    return qg_tlm_clock() - (uint32_t)n * BYTE_CYC;   /* not seen (slots overwritten): parsed now */
}
#endif

/* ---- commands: COMMAND_LONG and COMMAND_INT alike, one case per command ---- */
typedef struct {
    uint16_t command;
    float p[7];                        /* param1..7 (COMMAND_INT's x, y as their integers) */
    uint8_t confirmation;              /* COMMAND_LONG's: 0 a first transmission, else a confirmation */
} cmd_t;

/* after the COMMAND_ACK, a reply a command asked for (REQUEST_MESSAGE of a telemetry-answered message) */
static uint32_t reply_msgid = 0xFFFFFFFFUL;

static uint8_t request_message(uint32_t id)
{
    if (id == MAVLINK_MSG_ID_AUTOPILOT_VERSION || id == MAVLINK_MSG_ID_PARAM_VALUE) {
        reply_msgid = id;              /* PARAM_VALUE: param2 is the index (see command()) */
        return MAV_RESULT_ACCEPTED;
    }
    return qg_platform_request_message(id);   /* a stream: its next frame now */
}

static uint8_t param2_index;
static uint32_t interval_of;          /* GET_MESSAGE_INTERVAL's message id */

/* a command's float parameter as a message id or an index: out of range (negative, NaN, huge)
   is no id (a float-to-unsigned conversion out of range is undefined in C) */
static uint32_t as_id(float v)
{
    return (v >= 0.0f && v < 16777216.0f) ? (uint32_t)v : 0xFFFFFFFFUL;
}

/* MAV_RESULT, or QG_ACK_LATER: the platform decides in its tick and acknowledges then */
#define QG_ACK_LATER 0xFF
static uint8_t command(const cmd_t *c)
{
    const float *p = c->p;
    switch (c->command) {
    case MAV_CMD_COMPONENT_ARM_DISARM:
        if (p[0] == 1.0f) qg_tlm.arm_request = 1;
        else if (p[0] == 0.0f) qg_tlm.arm_request = 2;
        else return MAV_RESULT_DENIED;
        return QG_ACK_LATER;
    case MAV_CMD_PREFLIGHT_CALIBRATION:    /* one sensor at a time: param5 = 2 board level, param7 = 1 ESCs */
        if (p[0] != 0.0f || p[1] != 0.0f || p[2] != 0.0f || p[3] != 0.0f || p[5] != 0.0f)
            return MAV_RESULT_UNSUPPORTED;
        if (p[4] == 2.0f && p[6] == 0.0f) {
            qg_tlm.level_request = 1;
            return QG_ACK_LATER;
        }
        if (p[4] == 0.0f && p[6] == 1.0f) {
            qg_tlm.esc_cal_request = c->confirmation ? 2 : 1;
            return QG_ACK_LATER;
        }
        return MAV_RESULT_UNSUPPORTED;
    case MAV_CMD_PREFLIGHT_STORAGE:        /* param1 = 2: reset to defaults (the EEPROM records go) */
        if (p[0] == 2.0f) {
            qg_tlm.storage_request = 1;
            return QG_ACK_LATER;
        }
        return MAV_RESULT_UNSUPPORTED;
    case MAV_CMD_DO_MOTOR_TEST:            /* checked, run and answered by the platform (qg_motortest.c) */
        qg_tlm.motor_test[0] = p[0];
        qg_tlm.motor_test[1] = p[1];
        qg_tlm.motor_test[2] = p[2];
        qg_tlm.motor_test[3] = p[3];
        qg_tlm.motor_test_request = 1;
        return QG_ACK_LATER;
    case MAV_CMD_REQUEST_MESSAGE:
        param2_index = p[1] >= 0.0f && p[1] < (float)QG_PARAM_N ? (uint8_t)p[1] : QG_PARAM_N;
        return request_message(as_id(p[0]));
    case MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES:
        if (p[0] != 1.0f)
            return MAV_RESULT_DENIED;
        reply_msgid = MAVLINK_MSG_ID_AUTOPILOT_VERSION;
        return MAV_RESULT_ACCEPTED;
    case MAV_CMD_SET_MESSAGE_INTERVAL:
        return qg_platform_set_interval(as_id(p[0]), p[1]);
    case MAV_CMD_GET_MESSAGE_INTERVAL:
        reply_msgid = MAVLINK_MSG_ID_MESSAGE_INTERVAL;
        param2_index = 0;
        interval_of = as_id(p[0]);
        return MAV_RESULT_ACCEPTED;
    default:
        return MAV_RESULT_UNSUPPORTED;
    }
}

static void send_reply(void);

/* [firmware] gcs_sysids (qg_platform_config.h): a sender the board takes commands and the like from */
static uint8_t from_gcs(uint8_t sysid)
{
#if QG_GCS_SYSIDS_N
    static const uint8_t ids[QG_GCS_SYSIDS_N] = QG_GCS_SYSIDS;
    uint8_t i;
    for (i = 0; i < QG_GCS_SYSIDS_N; i++)
        if (ids[i] == sysid)
            return 1;
    return 0;
#else
    (void)sysid;
    return 1;
#endif
}

static void run_command(const mavlink_message_t *m, const cmd_t *c, uint8_t target_system, uint8_t target_component)
{
    uint8_t r;
    if (target_system != QG_MAV_SYSID || (target_component != QG_MAV_COMPID && target_component != 0)) {
        qg_tlm.rx_frames_foreign++;
        return;
    }
    qg_tlm.cmd_sysid = m->sysid;       /* the COMMAND_ACK goes back to the sender */
    qg_tlm.cmd_compid = m->compid;
    /* another ground station's: answered (the command protocol acknowledges every command
       addressed to the board) with DENIED, which asks for no retry: the same sender's would fail */
    r = from_gcs(m->sysid) ? command(c) : MAV_RESULT_DENIED;
    if (r != QG_ACK_LATER)
        qg_tlm_command_ack(c->command, r);
    if (reply_msgid != 0xFFFFFFFFUL)
        send_reply();
}

/* ---- parameters (qg_mavparam.h): PARAM_VALUE one at a time, the list paced by the TX ring ---- */
static uint8_t param_next = QG_PARAM_N;   /* the list's next index (QG_PARAM_N: no list under way) */

static uint8_t send_param(uint8_t i)
{
    char id[16];
    uint8_t type;
    float v;
    qg_param_get(i, id, &type, &v);
    mavlink_msg_param_value_pack(QG_MAV_SYSID, QG_MAV_COMPID, &msg, id, v, type, QG_PARAM_N, i);
    return send_msg();
}

static const char t_p_ro[] PROGMEM = "param: read-only (compiled in; rebuild to change)";
static const char t_p_range[] PROGMEM = "param: out of range, not set";
static const char t_p_armed[] PROGMEM = "param: disarm first, not set";
static const char t_i_fast[] PROGMEM = "interval: faster than the default rate (link/loop budget), refused";

static void say_P(uint8_t severity, const char *t)
{
    char buf[51];
    strncpy_P(buf, t, sizeof buf - 1);
    buf[sizeof buf - 1] = 0;
    qg_tlm_statustext(severity, buf);
}

void qg_tlm_say_interval_refused(void) { say_P(MAV_SEVERITY_WARNING, t_i_fast); }

static void param_set(const mavlink_param_set_t *ps)
{
    uint8_t i = qg_param_index(ps->param_id), r;
    if (i >= QG_PARAM_N)
        return;                        /* unknown: no PARAM_VALUE (the spec's silence) */
    r = qg_param_set(i, ps->param_value, qg_platform_armed());
    if (r == QG_PARAM_READ_ONLY) say_P(MAV_SEVERITY_WARNING, t_p_ro);
    else if (r == QG_PARAM_RANGE) say_P(MAV_SEVERITY_WARNING, t_p_range);
    else if (r == QG_PARAM_ARMED) say_P(MAV_SEVERITY_WARNING, t_p_armed);
    send_param(i);                     /* the value now in use: the new one, or the old one kept */
}

static void send_autopilot_version(void)
{
    static const uint8_t none[18] = {0};
    mavlink_msg_autopilot_version_pack(QG_MAV_SYSID, QG_MAV_COMPID, &msg, QG_MAV_CAPABILITIES, 0, 0, 0, 0,
                                       none, none, none, 0, 0, 0, none);
    send_msg();
}

static void send_reply(void)
{
    uint32_t id = reply_msgid;
    reply_msgid = 0xFFFFFFFFUL;
    if (id == MAVLINK_MSG_ID_AUTOPILOT_VERSION)
        send_autopilot_version();
    else if (id == MAVLINK_MSG_ID_PARAM_VALUE && param2_index < QG_PARAM_N)
        send_param(param2_index);
    else if (id == MAVLINK_MSG_ID_MESSAGE_INTERVAL) {
        mavlink_msg_message_interval_pack(QG_MAV_SYSID, QG_MAV_COMPID, &msg, (uint16_t)interval_of,
                                          qg_platform_get_interval(interval_of));
        send_msg();
    }
}

uint8_t qg_tlm_service(void)
{
    /* half the ring kept for the telemetry streams: a parameter download never starves them */
    if (param_next < QG_PARAM_N && qg_tlm_tx_free() >= QG_TX_RING / 2) {
        send_param(param_next++);
        return 1;
    }
    return 0;
}

static uint8_t for_us(uint8_t target_system, uint8_t target_component)
{
    if (target_system == QG_MAV_SYSID && (target_component == QG_MAV_COMPID || target_component == 0))
        return 1;
    qg_tlm.rx_frames_foreign++;
    return 0;
}

void qg_tlm_handle(const mavlink_message_t *m, uint32_t now_ms)
{
    if (m->sysid == QG_MAV_SYSID) {    /* our own id: another vehicle, or an echo */
        qg_tlm.rx_frames_foreign++;
        return;
    }
    switch (m->msgid) {                /* what anyone may do: read, or command (answered DENIED) */
    case MAVLINK_MSG_ID_COMMAND_LONG: case MAVLINK_MSG_ID_COMMAND_INT: case MAVLINK_MSG_ID_PARAM_REQUEST_LIST:
    case MAVLINK_MSG_ID_PARAM_REQUEST_READ: case MAVLINK_MSG_ID_MISSION_REQUEST_LIST:
        break;
    default:                           /* the rest moves or configures the board: its ground stations' only */
        if (!from_gcs(m->sysid)) {
            qg_tlm.rx_frames_foreign++;
            return;
        }
    }
    switch (m->msgid) {
    case MAVLINK_MSG_ID_HEARTBEAT:
        /* any ground station's (a GCS's heartbeat, from any system id) keeps the link alive */
        if (mavlink_msg_heartbeat_get_type(m) != MAV_TYPE_GCS) {
            qg_tlm.rx_frames_foreign++;
            return;
        }
        ATOMIC_BLOCK(ATOMIC_RESTORESTATE) {   /* the loop tick reads it between any two instructions */
            qg_tlm.hb_last_ms = now_ms;
            qg_tlm.hb_seen = 1;
        }
        break;
    case MAVLINK_MSG_ID_COMMAND_LONG: {
        mavlink_command_long_t c;
        cmd_t k;
        mavlink_msg_command_long_decode(m, &c);
        k.command = c.command;
        k.p[0] = c.param1; k.p[1] = c.param2; k.p[2] = c.param3; k.p[3] = c.param4;
        k.p[4] = c.param5; k.p[5] = c.param6; k.p[6] = c.param7;
        k.confirmation = c.confirmation;
        run_command(m, &k, c.target_system, c.target_component);
        break;
    }
    case MAVLINK_MSG_ID_COMMAND_INT: {
        mavlink_command_int_t c;
        cmd_t k;
        mavlink_msg_command_int_decode(m, &c);
        k.command = c.command;
        k.p[0] = c.param1; k.p[1] = c.param2; k.p[2] = c.param3; k.p[3] = c.param4;
        k.p[4] = (float)c.x; k.p[5] = (float)c.y; k.p[6] = c.z;
        k.confirmation = 0;
        run_command(m, &k, c.target_system, c.target_component);
        break;
    }
    case MAVLINK_MSG_ID_PARAM_REQUEST_LIST:
        if (for_us(mavlink_msg_param_request_list_get_target_system(m), mavlink_msg_param_request_list_get_target_component(m)))
            param_next = 0;
        break;
    case MAVLINK_MSG_ID_PARAM_REQUEST_READ: {
        mavlink_param_request_read_t r;
        uint8_t i;
        mavlink_msg_param_request_read_decode(m, &r);
        if (!for_us(r.target_system, r.target_component))
            return;
        i = r.param_index >= 0 ? (uint8_t)(r.param_index < QG_PARAM_N ? r.param_index : QG_PARAM_N)
                               : qg_param_index(r.param_id);
        if (i < QG_PARAM_N)
            send_param(i);
        break;
    }
    case MAVLINK_MSG_ID_PARAM_SET: {
        mavlink_param_set_t ps;
        mavlink_msg_param_set_decode(m, &ps);
        if (for_us(ps.target_system, ps.target_component))
            param_set(&ps);
        break;
    }
    case MAVLINK_MSG_ID_REQUEST_DATA_STREAM: {
        /* deprecated (SET_MESSAGE_INTERVAL's predecessor), still what MAVProxy and older ground
           stations send: a group of streams at a rate in Hz, started (1) or stopped (0); no reply */
        mavlink_request_data_stream_t r;
        uint16_t hz;
        mavlink_msg_request_data_stream_decode(m, &r);
        if (!for_us(r.target_system, r.target_component) || r.start_stop > 1)
            return;
        hz = r.start_stop ? r.req_message_rate : 0;
        qg_platform_set_stream(r.req_stream_id, hz == 0 ? 0 : hz >= 1000 ? 1 : (uint16_t)((1000U + hz / 2) / hz));
        break;
    }
    case MAVLINK_MSG_ID_MISSION_REQUEST_LIST: {
        /* no mission storage: a count of 0 ends the download at once */
        mavlink_mission_request_list_t r;
        mavlink_msg_mission_request_list_decode(m, &r);
        if (!for_us(r.target_system, r.target_component))
            return;
        mavlink_msg_mission_count_pack(QG_MAV_SYSID, QG_MAV_COMPID, &msg, m->sysid, m->compid, 0, r.mission_type);
        send_msg();
        break;
    }
    case MAVLINK_MSG_ID_SET_ATTITUDE_TARGET: {
        mavlink_set_attitude_target_t s;
        mavlink_msg_set_attitude_target_decode(m, &s);
        if (s.target_system != QG_MAV_SYSID) {
            qg_tlm.rx_frames_foreign++;
            return;
        }
        {
            /* decoded into locals, then published with interrupts off: the loop tick never
               latches half of a new setpoint */
            float phi = qg_tlm.phi_d, theta = qg_tlm.theta_d, psi = qg_tlm.psi_d, thrust = qg_tlm.thrust;
            if (!(s.type_mask & ATTITUDE_TARGET_TYPEMASK_ATTITUDE_IGNORE)) {
                float n2 = s.q[0] * s.q[0] + s.q[1] * s.q[1] + s.q[2] * s.q[2] + s.q[3] * s.q[3];
                if (!(n2 > 0.9f && n2 < 1.1f))
                    return;                       /* not a unit quaternion (or NaN): ignore */
                euler_from_quat(s.q, &phi, &theta, &psi);   /* MAVLink's roll, pitch, yaw -> the model's */
                phi *= QG_MAV_SX;
                theta *= QG_MAV_SY;
                psi *= QG_MAV_SZ;
            }
            if (!(s.type_mask & ATTITUDE_TARGET_TYPEMASK_THROTTLE_IGNORE)) {
                if (!(s.thrust >= 0.0f && s.thrust <= 1.0f))
                    return;
                thrust = s.thrust;
            }
            ATOMIC_BLOCK(ATOMIC_RESTORESTATE) {
                qg_tlm.phi_d = phi;
                qg_tlm.theta_d = theta;
                qg_tlm.psi_d = psi;
                qg_tlm.thrust = thrust;
                qg_tlm.setpoint_new = 1;
            }
        }
        break;
    }
#if !QG_BENCH_MODE
    case MAVLINK_MSG_ID_LOCAL_POSITION_NED: {
        mavlink_local_position_ned_t p;
        float v[6];
        uint32_t clock = sample_clock();
        mavlink_msg_local_position_ned_decode(m, &p);
        v[0] = QG_MAV_SX * p.x; v[1] = QG_MAV_SY * p.y; v[2] = QG_MAV_SZ * p.z;
        v[3] = QG_MAV_SX * p.vx; v[4] = QG_MAV_SY * p.vy; v[5] = QG_MAV_SZ * p.vz;
        take_sample(qg_tlm.fix, v, 6, &qg_tlm.fix_clock, clock, &qg_tlm.fix_new);
        break;
    }
    case MAVLINK_MSG_ID_ATT_POS_MOCAP: {
        /* the attitude only (the position comes with its velocity in LOCAL_POSITION_NED): NED/FRD
           Euler angles (roll, pitch, yaw) take the frame signs (qg_mav_gen.h) */
        mavlink_att_pos_mocap_t a;
        float phi, theta, psi, n2;
        uint32_t clock = sample_clock();
        mavlink_msg_att_pos_mocap_decode(m, &a);
        n2 = a.q[0] * a.q[0] + a.q[1] * a.q[1] + a.q[2] * a.q[2] + a.q[3] * a.q[3];
        if (!(n2 > 0.9f && n2 < 1.1f)) {
            qg_tlm.rx_frames_bad++;
            return;
        }
        euler_from_quat(a.q, &phi, &theta, &psi);
        qg_tlm.mocap_att[0] = QG_MAV_SX * phi;
        qg_tlm.mocap_att[1] = QG_MAV_SY * theta;
        qg_tlm.mocap_clock = clock;
        qg_tlm.mocap_new = 1;
        break;
    }
    case MAVLINK_MSG_ID_SET_POSITION_TARGET_LOCAL_NED: {
        /* position required; velocity, acceleration, yaw rate ignored by type_mask read as 0,
           an ignored yaw keeps the last */
        mavlink_set_position_target_local_ned_t s;
        float r[12];
        uint32_t clock = sample_clock();
        uint16_t k;
        mavlink_msg_set_position_target_local_ned_decode(m, &s);
        k = s.type_mask;
        if (s.target_system != QG_MAV_SYSID || s.coordinate_frame != MAV_FRAME_LOCAL_NED) {
            qg_tlm.rx_frames_foreign++;
            return;
        }
        if (k & (POSITION_TARGET_TYPEMASK_X_IGNORE | POSITION_TARGET_TYPEMASK_Y_IGNORE | POSITION_TARGET_TYPEMASK_Z_IGNORE))
            return;
        r[0] = QG_MAV_SX * s.x; r[1] = QG_MAV_SY * s.y; r[2] = QG_MAV_SZ * s.z;
        r[3] = (k & POSITION_TARGET_TYPEMASK_YAW_IGNORE) ? qg_tlm.target[3] : QG_MAV_SZ * s.yaw;
        r[4] = (k & POSITION_TARGET_TYPEMASK_VX_IGNORE) ? 0.0f : QG_MAV_SX * s.vx;
        r[5] = (k & POSITION_TARGET_TYPEMASK_VY_IGNORE) ? 0.0f : QG_MAV_SY * s.vy;
        r[6] = (k & POSITION_TARGET_TYPEMASK_VZ_IGNORE) ? 0.0f : QG_MAV_SZ * s.vz;
        r[7] = (k & POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE) ? 0.0f : QG_MAV_SZ * s.yaw_rate;
        r[8] = (k & POSITION_TARGET_TYPEMASK_AX_IGNORE) ? 0.0f : QG_MAV_SX * s.afx;
        r[9] = (k & POSITION_TARGET_TYPEMASK_AY_IGNORE) ? 0.0f : QG_MAV_SY * s.afy;
        r[10] = (k & POSITION_TARGET_TYPEMASK_AZ_IGNORE) ? 0.0f : QG_MAV_SZ * s.afz;
        r[11] = 0.0f;
        take_sample(qg_tlm.target, r, 12, &qg_tlm.target_clock, clock, &qg_tlm.target_new);
        break;
    }
#endif
    default:
        break;
    }
}

uint8_t qg_tlm_heartbeat(uint8_t armed, uint32_t mode, uint32_t faults, uint32_t ms)
{
    uint8_t state = armed ? MAV_STATE_ACTIVE : mode == QG_MODE_FAILSAFE ? MAV_STATE_CRITICAL :
                    mode == QG_MODE_CALIBRATING ? MAV_STATE_CALIBRATING : MAV_STATE_STANDBY;
    uint8_t ok;
    mavlink_msg_heartbeat_pack(QG_MAV_SYSID, QG_MAV_COMPID, &msg, MAV_TYPE_QUADROTOR, MAV_AUTOPILOT_GENERIC,
                               (uint8_t)(MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (armed ? MAV_MODE_FLAG_SAFETY_ARMED : 0)),
                               mode, state);
    ok = send_msg();
    /* the whole fault bitmask (qg_platform_config.h), right after: host tools read each fault */
    mavlink_msg_named_value_int_pack(QG_MAV_SYSID, QG_MAV_COMPID, &msg, ms, "faults", (int32_t)faults);
    send_msg();
    return ok;
}

/* att: the estimator's phi, theta, psi (model frame); rates: the gyro's body rates p, q, r (model
   frame): sent in MAVLink's (NED/FRD) */
uint8_t qg_tlm_attitude(uint32_t ms, const float a[3], const float rates[3])
{
    mavlink_msg_attitude_pack(QG_MAV_SYSID, QG_MAV_COMPID, &msg, ms, QG_MAV_SX * a[0], QG_MAV_SY * a[1],
                              QG_MAV_SZ * a[2], QG_MAV_SX * rates[0], QG_MAV_SY * rates[1], QG_MAV_SZ * rates[2]);
    return send_msg();
}

uint8_t qg_tlm_attitude_target(uint32_t ms, float phi, float theta, float psi, float thrust)
{
    static float q[4] = {1.0f, 0.0f, 0.0f, 0.0f}, last[3];
    if (phi != last[0] || theta != last[1] || psi != last[2]) {   /* trig only on a new setpoint */
        float cr = qg_fast_cos(0.5f * phi), sr = qg_fast_sin(0.5f * phi);
        float cp = qg_fast_cos(0.5f * theta), sp = qg_fast_sin(0.5f * theta);
        float cy = qg_fast_cos(0.5f * psi), sy = qg_fast_sin(0.5f * psi);
        q[0] = cr * cp * cy + sr * sp * sy;                 /* the model's quaternion, */
        q[1] = QG_MAV_SX * (sr * cp * cy - cr * sp * sy);   /* in MAVLink's frame */
        q[2] = QG_MAV_SY * (cr * sp * cy + sr * cp * sy);
        q[3] = QG_MAV_SZ * (cr * cp * sy - sr * sp * cy);
        last[0] = phi; last[1] = theta; last[2] = psi;
    }
    mavlink_msg_attitude_target_pack(QG_MAV_SYSID, QG_MAV_COMPID, &msg, ms,
                                     ATTITUDE_TARGET_TYPEMASK_BODY_ROLL_RATE_IGNORE |
                                     ATTITUDE_TARGET_TYPEMASK_BODY_PITCH_RATE_IGNORE |
                                     ATTITUDE_TARGET_TYPEMASK_BODY_YAW_RATE_IGNORE,
                                     q, 0.0f, 0.0f, 0.0f, thrust);
    return send_msg();
}

uint8_t qg_tlm_servo(uint32_t ms, const uint16_t us[4])
{
    mavlink_msg_servo_output_raw_pack(QG_MAV_SYSID, QG_MAV_COMPID, &msg, ms * 1000UL, 0, us[0], us[1], us[2], us[3],
                                      0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0);
    return send_msg();
}

uint8_t qg_tlm_debug_vect(uint32_t ms, const char *name, float x, float y, float z)
{
    mavlink_msg_debug_vect_pack(QG_MAV_SYSID, QG_MAV_COMPID, &msg, name, (uint64_t)ms * 1000ULL, x, y, z);
    return send_msg();
}

uint8_t qg_tlm_named_float(uint32_t ms, const char *name, float value)
{
    mavlink_msg_named_value_float_pack(QG_MAV_SYSID, QG_MAV_COMPID, &msg, ms, name, value);
    return send_msg();
}

uint8_t qg_tlm_sys_status(uint16_t load_permille, uint16_t starved, uint32_t faults, uint8_t flags)
{
    /* present and enabled: the IMU, the host link (a ground station's HEARTBEAT: RC_RECEIVER, the
       control link's bit), the law (attitude stabilisation), the motors (enabled while armed),
       flight mode's position from the host (VISION_POSITION), the pre-arm check (healthy when
       arming would be accepted, or armed) */
    uint32_t imu = MAV_SYS_STATUS_SENSOR_3D_GYRO | MAV_SYS_STATUS_SENSOR_3D_ACCEL;
    uint32_t present = imu | MAV_SYS_STATUS_SENSOR_RC_RECEIVER | MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION |
                       MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS | MAV_SYS_STATUS_PREARM_CHECK;
    uint32_t enabled, healthy;
    uint16_t ok = qg_tlm.rx_frames_ok, bad = qg_tlm.rx_frames_bad, drop = 0;
#if !QG_BENCH_MODE
    present |= MAV_SYS_STATUS_SENSOR_VISION_POSITION;
#endif
    enabled = healthy = present;
#if !QG_BENCH_MODE
    if (faults & QG_FAULT_POSITION_LOST) healthy &= ~(uint32_t)MAV_SYS_STATUS_SENSOR_VISION_POSITION;
#endif
    if (!(flags & QG_SYS_ARMED)) enabled &= ~(uint32_t)MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS;
    if (faults & (QG_FAULT_IMU_TIMEOUT | QG_FAULT_IMU_NACK | QG_FAULT_WHOAMI | QG_FAULT_IMU_FROZEN)) healthy &= ~imu;
    if ((faults & QG_FAULT_HEARTBEAT) || !qg_tlm.hb_seen) healthy &= ~(uint32_t)MAV_SYS_STATUS_SENSOR_RC_RECEIVER;
    if (faults & (QG_FAULT_LAW_INVALID | QG_FAULT_TILT | QG_FAULT_RATE_REFUSED))
        healthy &= ~(uint32_t)MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION;
    if (!(flags & (QG_SYS_ARMABLE | QG_SYS_ARMED))) healthy &= ~(uint32_t)MAV_SYS_STATUS_PREARM_CHECK;
    if (ok + bad)                      /* corrupted frames received, c% of all (spec: drop_rate_comm) */
        drop = (uint16_t)((uint32_t)bad * 10000UL / ((uint32_t)ok + bad));
    /* battery not measured: UINT16_MAX mV, -1 cA, -1 % (the spec's "unknown"); errors_count1..3:
       TX frames dropped (ring full), ticks with a frame 200 ms overdue, RX bytes lost (ring full) */
    mavlink_msg_sys_status_pack(QG_MAV_SYSID, QG_MAV_COMPID, &msg, present, enabled, healthy, load_permille,
                                UINT16_MAX, -1, -1, drop, bad, qg_tlm.frames_dropped, starved, qg_tlm.rx_overflow,
                                0, 0, 0, 0);
    return send_msg();
}

uint8_t qg_tlm_statustext(uint8_t severity, const char *text)
{
    mavlink_msg_statustext_pack(QG_MAV_SYSID, QG_MAV_COMPID, &msg, severity, text, 0, 0);
    return send_msg();
}

uint8_t qg_tlm_command_ack(uint16_t command, uint8_t result)
{
    mavlink_msg_command_ack_pack(QG_MAV_SYSID, QG_MAV_COMPID, &msg, command, result, 0, 0, qg_tlm.cmd_sysid,
                                 qg_tlm.cmd_compid);
    return send_msg();
}

uint8_t qg_tlm_local_position(uint32_t ms, const float p[6])
{
    mavlink_msg_local_position_ned_pack(QG_MAV_SYSID, QG_MAV_COMPID, &msg, ms, QG_MAV_SX * p[0], QG_MAV_SY * p[1],
                                        QG_MAV_SZ * p[2], QG_MAV_SX * p[3], QG_MAV_SY * p[4], QG_MAV_SZ * p[5]);
    return send_msg();
}

uint8_t qg_tlm_position_target(uint32_t ms, const float r[12])
{
    mavlink_msg_position_target_local_ned_pack(QG_MAV_SYSID, QG_MAV_COMPID, &msg, ms, MAV_FRAME_LOCAL_NED,
                                               POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE, QG_MAV_SX * r[0],
                                               QG_MAV_SY * r[1], QG_MAV_SZ * r[2], QG_MAV_SX * r[4], QG_MAV_SY * r[5],
                                               QG_MAV_SZ * r[6], QG_MAV_SX * r[8], QG_MAV_SY * r[9], QG_MAV_SZ * r[10],
                                               QG_MAV_SZ * r[3], 0.0f);
    return send_msg();
}
#endif
