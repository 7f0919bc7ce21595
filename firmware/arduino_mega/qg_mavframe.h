/* MAVLink inbound framing (qg_mavframe.c): the bytes of the RX ring (filled by qg_telemetry.c's
 * USART interrupt) to checked frames for qg_tlm_handle(), and the message table both directions
 * use. Also the MAVLink headers' configuration, the same for every file that includes them. */
#ifndef QG_MAVFRAME_H
#define QG_MAVFRAME_H

#include "qg_platform_config.h"

#include <stdint.h>

#if defined(__has_include)
#if __has_include("mavlink/common/mavlink.h")
#define QG_HAVE_MAVLINK 1
#endif
#endif

/* The RX ring: the interrupt writes at head; the background frames from scan on and frees up to
   tail (tail..scan is the frame in progress, kept to rescan if it fails); gap_at is the index of
   the first byte after a silence of QG_RX_GAP_MS, not reached by the framer yet while gap is set */
extern volatile uint8_t qg_rx_buf[QG_RX_RING];
extern volatile uint8_t qg_rx_head, qg_rx_tail;
extern uint8_t qg_rx_scan;
extern volatile uint8_t qg_rx_gap_at, qg_rx_gap;

#ifdef QG_HAVE_MAVLINK
#define MAVLINK_COMM_NUM_BUFFERS 1
#define MAVLINK_GET_MSG_ENTRY 1
#define MAVLINK_NO_SIGNATURE_CHECK 1
#define MAVLINK_NO_SIGN_PACKET 1
#include "mavlink/mavlink_types.h"
const mavlink_msg_entry_t *mavlink_get_msg_entry(uint32_t msgid);   /* of the messages this firmware takes */
#include "mavlink/common/mavlink.h"

void qg_frame_reset(void);                /* the framer idle (set-up) */
uint8_t qg_frame_start(void);             /* ring index of the start byte of the frame just handed over */
/* background: frame up to max_bytes of the ring; each good frame goes to qg_tlm_handle(), the
   others are counted in qg_tlm (rx_frames_bad, rx_frames_unknown) */
void qg_tlm_poll_rx(uint8_t max_bytes, uint32_t now_ms);
void qg_tlm_handle(const mavlink_message_t *m, uint32_t now_ms);   /* qg_telemetry.c */
#endif

#endif /* QG_MAVFRAME_H */
