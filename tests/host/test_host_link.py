"""The host's Link on a real pty: messages() hands frames out one at a time, so a reader that
stops after the frame it waited for (an ACK) leaves the frames after it for the next reader."""
from __future__ import annotations

import time

from pymavlink.dialects.v20 import common as mavlink

from host_peer import PtyPeer
from quadgen.host.runlog import Link
from quadgen.host.streamgen import pack


def test_a_reader_that_stops_inside_a_batch_leaves_the_rest_to_the_next():
    peer = PtyPeer()
    link = Link(peer.port, reset=False, log=lambda text: None)
    try:
        batch = pack(peer.mav, mavlink.MAVLink_command_ack_message(241, 0))
        for text in (b"level calibrated", b"acc_offset stored in EEPROM"):
            batch += pack(peer.mav, mavlink.MAVLink_statustext_message(6, text))
        peer.write(batch)                         # one write: the host reads all three at once
        time.sleep(0.2)
        first = next(m for m in link.messages(2.0) if m.get_type() == "COMMAND_ACK")
        assert (first.command, first.result) == (241, 0)
        rest = [m.text for m in link.messages(0.5) if m.get_type() == "STATUSTEXT"]
        assert rest == ["level calibrated", "acc_offset stored in EEPROM"]
        assert [m.get_type() for m in link.messages(0.2) if m.get_type() != "HEARTBEAT"] == []   # each once
    finally:
        link.close()
        peer.close()
