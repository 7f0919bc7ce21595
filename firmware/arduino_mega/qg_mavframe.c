/* MAVLink inbound framing and the message table: see qg_mavframe.h. No AVR header: the framer
 * is host-compiled in the tests, fed pymavlink's frames. */
#include "qg_mavframe.h"

#ifdef QG_HAVE_MAVLINK
#include "qg_crc.h"
#include "qg_telemetry.h"

#include <string.h>

/* Only the messages this firmware sends or accepts (the full common.xml table would cost
 * about 2 kB of RAM on the AVR). A frame of another id cannot be checked (its CRC_EXTRA is not
 * here): it is counted apart (rx_frames_unknown), not as a corrupt frame, and ignored. */
#define QG_ENTRY(NAME, TS, TC) {MAVLINK_MSG_ID_##NAME, MAVLINK_MSG_ID_##NAME##_CRC, \
    MAVLINK_MSG_ID_##NAME##_MIN_LEN, MAVLINK_MSG_ID_##NAME##_LEN, 0, TS, TC}
static const mavlink_msg_entry_t entries[] = {
    QG_ENTRY(HEARTBEAT, 0, 0),
    QG_ENTRY(SYS_STATUS, 0, 0),
    QG_ENTRY(ATTITUDE, 0, 0),
    QG_ENTRY(SERVO_OUTPUT_RAW, 0, 0),
    QG_ENTRY(COMMAND_LONG, 0, 0),
    QG_ENTRY(COMMAND_ACK, 0, 0),
    QG_ENTRY(SET_ATTITUDE_TARGET, 0, 0),
    QG_ENTRY(ATTITUDE_TARGET, 0, 0),
    QG_ENTRY(DEBUG_VECT, 0, 0),
    QG_ENTRY(NAMED_VALUE_FLOAT, 0, 0),
    QG_ENTRY(STATUSTEXT, 0, 0),
    QG_ENTRY(LOCAL_POSITION_NED, 0, 0),
    QG_ENTRY(SET_POSITION_TARGET_LOCAL_NED, 0, 0),
    QG_ENTRY(POSITION_TARGET_LOCAL_NED, 0, 0),
    QG_ENTRY(ATT_POS_MOCAP, 0, 0),
    QG_ENTRY(NAMED_VALUE_INT, 0, 0),
    QG_ENTRY(PARAM_REQUEST_READ, 0, 0),
    QG_ENTRY(PARAM_REQUEST_LIST, 0, 0),
    QG_ENTRY(PARAM_VALUE, 0, 0),
    QG_ENTRY(PARAM_SET, 0, 0),
    QG_ENTRY(COMMAND_INT, 0, 0),
    QG_ENTRY(AUTOPILOT_VERSION, 0, 0),
    QG_ENTRY(MISSION_REQUEST_LIST, 0, 0),
    QG_ENTRY(MISSION_COUNT, 0, 0),
    QG_ENTRY(MISSION_ACK, 0, 0),
    QG_ENTRY(MESSAGE_INTERVAL, 0, 0),
    QG_ENTRY(REQUEST_DATA_STREAM, 0, 0),
};

const mavlink_msg_entry_t *mavlink_get_msg_entry(uint32_t msgid)
{
    uint8_t i;
    for (i = 0; i < sizeof entries / sizeof entries[0]; i++)
        if (entries[i].msgid == msgid)
            return &entries[i];
    return 0;
}

static mavlink_message_t rx_msg;       /* incoming, filled by frame_byte() */

/* Inbound framing (MAVLink v1 and v2), this firmware's own: pymavlink's mavlink_frame_char_buffer
 * costs ~450 cycles a byte on the AVR (a call per byte, its status bookkeeping), 13-21 % of the CPU
 * for a motion-capture feed in flight mode. Here a payload byte, nearly all of the traffic, is one
 * store and one CRC step (qg_crc.h: avr-libc's _crc_ccitt_update is MAVLink's X.25 CRC). A frame is good
 * with a message id of `entries`, a payload no longer than that message's, its CRC_EXTRA and a
 * good checksum (signatures are read, not checked). Unlike pymavlink's framer it resynchronises:
 * a frame that fails (bad checksum, unknown id, a length beyond the message's: a corrupted length
 * byte would otherwise swallow the frames after it) is rescanned from the byte after its start,
 * so one corrupted frame costs only itself. Unknown incompatibility flags drop a frame quietly. */
enum { RX_IDLE, RX_LEN, RX_INCOMPAT, RX_COMPAT, RX_SEQ, RX_SYSID, RX_COMPID, RX_MSGID0, RX_MSGID1,
       RX_MSGID2, RX_PAYLOAD, RX_CRC0, RX_CRC1, RX_SIGNATURE };
enum { FRAME_NONE, FRAME_OK, FRAME_BAD, FRAME_DROP, FRAME_UNKNOWN };
static struct {
    uint8_t state, v1, idx, good, signature_left;
    uint8_t start;                     /* ring index of the frame's start byte (its arrival stamp) */
    uint8_t shadow_start, shadow_len;  /* the span an unknown-id frame claims: a "frame" found
                                          failing inside it is that frame's payload, not corruption */
    uint8_t hdr[3];                    /* seq, sysid, compid */
    uint16_t crc;
    uint32_t msgid;
    const mavlink_msg_entry_t *entry;
} rx;

void qg_frame_reset(void) { rx.state = RX_IDLE; }
uint8_t qg_frame_start(void) { return rx.start; }

/* the header is complete: the payload follows (or the checksum of an empty one), or FRAME_BAD
   for an id we do not know or a payload longer than its message's */
static uint8_t header_done(void)
{
    rx.entry = mavlink_get_msg_entry(rx.msgid);
    if (!rx.entry)
        return FRAME_UNKNOWN;
    if (rx_msg.len > rx.entry->max_msg_len)
        return FRAME_BAD;
    rx_msg.msgid = rx.msgid;
    rx_msg.seq = rx.hdr[0];
    rx_msg.sysid = rx.hdr[1];
    rx_msg.compid = rx.hdr[2];
    rx.idx = 0;
    rx.state = rx_msg.len ? RX_PAYLOAD : RX_CRC0;
    return FRAME_NONE;
}

/* one byte of the inbound stream, at ring index `at`: FRAME_OK when rx_msg holds a good frame */
static uint8_t frame_byte(uint8_t b, uint8_t at)
{
    if (rx.state == RX_PAYLOAD) {      /* the common case first */
        _MAV_PAYLOAD_NON_CONST(&rx_msg)[rx.idx++] = (char)b;
        rx.crc = qg_crc_x25_update(rx.crc, b);
        if (rx.idx == rx_msg.len)
            rx.state = RX_CRC0;
        return FRAME_NONE;
    }
    if (rx.state == RX_IDLE) {
        if (b == MAVLINK_STX || b == MAVLINK_STX_MAVLINK1) {
            rx.v1 = b == MAVLINK_STX_MAVLINK1;
            rx.start = at;
            rx.crc = 0xFFFF;           /* the start byte is not in the checksum */
            rx.state = RX_LEN;
        }
        return FRAME_NONE;
    }
    if (rx.state < RX_CRC0)            /* a header byte */
        rx.crc = qg_crc_x25_update(rx.crc, b);
    switch (rx.state) {
    case RX_LEN:
        rx_msg.len = b;
        rx_msg.incompat_flags = 0;
        rx.state = rx.v1 ? RX_SEQ : RX_INCOMPAT;
        break;
    case RX_INCOMPAT:
        rx_msg.incompat_flags = b;
        if (b & ~MAVLINK_IFLAG_MASK)   /* a feature we do not know */
            return FRAME_DROP;
        rx.state = RX_COMPAT;
        break;
    case RX_COMPAT:
        rx.state = RX_SEQ;
        break;
    case RX_SEQ:
    case RX_SYSID:
    case RX_COMPID:                    /* in this order, as the header's bytes */
        rx.hdr[rx.state - RX_SEQ] = b;
        rx.state++;
        break;
    case RX_MSGID0:
        rx.msgid = b;
        if (rx.v1)                     /* a one-byte id */
            return header_done();
        rx.state = RX_MSGID1;
        break;
    case RX_MSGID1:
        rx.msgid |= (uint32_t)b << 8;
        rx.state = RX_MSGID2;
        break;
    case RX_MSGID2:
        rx.msgid |= (uint32_t)b << 16;
        return header_done();
    case RX_CRC0:
        rx.crc = qg_crc_x25_update(rx.crc, rx.entry->crc_extra);
        rx.good = b == (uint8_t)rx.crc;
        if (rx.idx < rx.entry->max_msg_len)   /* a v2 payload's trailing zeros are not sent */
            memset(&_MAV_PAYLOAD_NON_CONST(&rx_msg)[rx.idx], 0, rx.entry->max_msg_len - rx.idx);
        rx.state = RX_CRC1;
        break;
    case RX_CRC1:
        rx.good = rx.good && b == (uint8_t)(rx.crc >> 8);
        if (!rx.good)
            return FRAME_BAD;          /* (a signed one too: its signature is rescanned) */
        if (rx_msg.incompat_flags & MAVLINK_IFLAG_SIGNED) {
            rx.signature_left = MAVLINK_SIGNATURE_BLOCK_LEN;   /* read, not checked */
            rx.state = RX_SIGNATURE;
            break;
        }
        return FRAME_OK;
    case RX_SIGNATURE:
        if (--rx.signature_left)
            break;
        return FRAME_OK;
    default:
        break;
    }
    return FRAME_NONE;
}

/* a frame ended (good or not) or was given up: the framer starts over at ring index `from`,
   and the bytes before it are the ISR's again */
static void restart_at(uint8_t from)
{
    rx.state = RX_IDLE;
    qg_rx_scan = from;
    qg_rx_tail = from;
}

void qg_tlm_poll_rx(uint8_t max_bytes, uint32_t now_ms)
{
    while (max_bytes-- && qg_rx_scan != qg_rx_head) {
        uint8_t at = qg_rx_scan, b = qg_rx_buf[at], r;
        if (qg_rx_gap && at == qg_rx_gap_at) {
            qg_rx_gap = 0;
            if (rx.state != RX_IDLE) {     /* mid-frame after a silence: that frame was cut */
                restart_at(at);
                qg_tlm.rx_frames_bad++;
            }
        }
        qg_rx_scan = (uint8_t)((at + 1) & (QG_RX_RING - 1));
        r = frame_byte(b, at);
        if (r == FRAME_NONE) {
            if (rx.state == RX_IDLE)
                qg_rx_tail = qg_rx_scan;         /* not in a frame: nothing to keep */
            continue;
        }
        if (r == FRAME_OK) {
            rx.state = RX_IDLE;
            qg_rx_tail = qg_rx_scan;
            rx.shadow_len = 0;
            qg_tlm.rx_frames_ok++;
            qg_tlm_handle(&rx_msg, now_ms);
            continue;
        }
        if (r == FRAME_UNKNOWN) {
            uint16_t n = (uint16_t)(rx.v1 ? 8 : 12) + rx_msg.len;   /* header, payload, checksum */
            qg_tlm.rx_frames_unknown++;
            rx.shadow_start = rx.start;
            rx.shadow_len = (uint8_t)(n < QG_RX_RING - 1 ? n : QG_RX_RING - 1);
        } else if (r == FRAME_BAD) {
            if ((uint8_t)((rx.start - rx.shadow_start) & (QG_RX_RING - 1)) < rx.shadow_len)
                qg_tlm.rx_frames_unknown++;
            else
                qg_tlm.rx_frames_bad++;
        }
        restart_at((uint8_t)((rx.start + 1) & (QG_RX_RING - 1)));   /* resynchronise */
    }
}
#endif
