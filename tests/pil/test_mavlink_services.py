"""MAVLink as ground stations speak it, against the real firmware in simavr: the spec's frames
(ATTITUDE, ATTITUDE_TARGET, SET_ATTITUDE_TARGET in NED/FRD), HEARTBEAT and SYS_STATUS per
common.xml, the parameter service (list, read, set, refusals, EEPROM), commands from any system
id with a COMMAND_ACK each, AUTOPILOT_VERSION, the mission count and the message intervals.

The expected signs come from MAVLink's definitions (common.xml: ATTITUDE in a NED world with an
FRD body, so a nose-up pose has a positive pitch, right side down a positive roll, a clockwise
turn seen from above a positive yaw rate), applied to a physical pose of the simulated board."""
from __future__ import annotations

import math
import os

import numpy as np
import pytest

from pil_support import build

pytestmark = pytest.mark.slow

OTHER_GCS = 245          # a second ground station (MAVSDK's default system id)


@pytest.fixture(scope="module")
def fw(tmp_path_factory):
    return build(tmp_path_factory)


def _since(board, n, kind):
    return [m for _, m in board.link.messages[n:] if m.get_type() == kind]


def _wait(board, n, kind, seconds=1.0, pred=lambda m: True):
    """The first `kind` message after index n that satisfies pred, stepping the board up to `seconds`."""
    board.run_for(seconds, until=lambda b: any(pred(m) for m in _since(b, n, kind)))
    got = [m for m in _since(board, n, kind) if pred(m)]
    assert got, f"no {kind} within {seconds} s"
    return got[0]


class Gcs:
    """Another ground station on the board's pty: its own system id and sequence."""

    def __init__(self, board, sysid=OTHER_GCS, compid=190):
        from pymavlink.dialects.v20 import common as mavlink
        self.m, self.board = mavlink, board
        self.mav = mavlink.MAVLink(None, srcSystem=sysid, srcComponent=compid)

    def send(self, msg) -> bytes:
        data = msg.pack(self.mav)
        self.mav.seq = (self.mav.seq + 1) % 256
        os.write(self.board.link.fd, data)
        return data

    def command(self, cmd, *params, use_int=False) -> int:
        """Send a command (COMMAND_LONG, or COMMAND_INT) and return its COMMAND_ACK's result."""
        p = list(params) + [0.0] * (7 - len(params))
        n = len(self.board.link.messages)
        if use_int:
            self.send(self.m.MAVLink_command_int_message(1, 1, 0, cmd, 0, 0, p[0], p[1], p[2], p[3],
                                                         int(p[4]), int(p[5]), p[6]))
        else:
            self.send(self.m.MAVLink_command_long_message(1, 1, cmd, 0, *p))
        ack = _wait(self.board, n, "COMMAND_ACK", 1.0, lambda a: a.command == cmd)
        assert (ack.target_system, ack.target_component) == (self.mav.srcSystem, self.mav.srcComponent)
        return ack.result

    def param_set(self, name, value):
        n = len(self.board.link.messages)
        self.send(self.m.MAVLink_param_set_message(1, 1, name.encode(), value, self.m.MAV_PARAM_TYPE_REAL32))
        return _wait(self.board, n, "PARAM_VALUE", 1.0, lambda p: p.param_id == name)

    def param_read(self, name=None, index=-1):
        n = len(self.board.link.messages)
        self.send(self.m.MAVLink_param_request_read_message(1, 1, (name or "").encode(), index))
        return _wait(self.board, n, "PARAM_VALUE", 1.0)



def _heartbeats_from(station, period: float = 0.25):
    """A board step hook: `station` (anything with send()) sends a GCS HEARTBEAT every `period`
    board seconds, as a ground station does while the board's own test link stays quiet."""
    from pymavlink.dialects.v20 import common as mavlink
    last = [-period]

    def beat(b):
        if b.t - last[0] >= period:
            station.send(mavlink.MAVLink_heartbeat_message(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID,
                                                           0, 0, 0, 3))
            last[0] = b.t
    return beat

def _boot(fw, **kw):
    from quadgen.pil.driver import Board
    board = Board(fw, bench=True, **kw)
    board.send_setpoint(0.0, 0.0, 0.0, 0.0)
    assert board.run_for(4.0, until=lambda b: any("calibrated" in s for _, s in b.texts()))
    return board


def test_attitude_of_a_physical_pose_in_mavlink_frames(fw, tmp_path):
    """The board pitched nose up by 10 deg and rolled right side down by 8 deg, then turned
    clockwise (seen from above) at 0.5 rad/s: ATTITUDE pitch +10, roll +8, yawspeed positive."""
    from quadgen.codegen.model import rotation_body_to_inertial
    from quadgen.host.mavframe import attitude_model
    from quadgen.pil.driver import Board
    nose_up, right_down, turn = math.radians(10.0), math.radians(8.0), 0.5
    board = Board(fw, bench=True, out=tmp_path)
    try:
        # the plant's pose in the model's angles (body x toward motor 1, y left, z up)
        board.xp[6], board.xp[7] = right_down, -nose_up
        R = np.array(rotation_body_to_inertial(board.xp[6], board.xp[7], 0.0), dtype=float)
        assert R[2, 0] == pytest.approx(math.sin(nose_up))    # the nose (body x) points up
        assert R[2, 1] > 0.0                                   # the left side (body y) is up: right down
        board.send_setpoint(0.0, 0.0, 0.0, 0.0)
        assert board.run_for(4.0, until=lambda b: any("calibrated" in s for _, s in b.texts()))
        board.run_for(0.6)
        a = board.last("ATTITUDE")
        assert math.degrees(a.pitch) == pytest.approx(10.0, abs=1.0)
        assert math.degrees(a.roll) == pytest.approx(8.0, abs=1.0)
        assert abs(a.yawspeed) < 0.02
        # a clockwise turn about the vertical: the model's yaw rate (about z up) is negative
        board.xp[11] = -turn
        board.run_for(0.3)
        a = board.last("ATTITUDE")
        # FRD r of a pure turn at this tilt: cos(roll) cos(pitch) times the turn rate (MAVLink's
        # yawspeed is the body rate, not the Euler rate)
        assert a.yawspeed == pytest.approx(math.cos(right_down) * math.cos(nose_up) * turn, rel=0.05)
        # the host's CSV columns are the model's: dpsi is the (negative) Euler yaw rate again
        phi, theta, psi, dphi, dtheta, dpsi = attitude_model(a)
        assert dpsi == pytest.approx(-turn, rel=0.05) and theta == pytest.approx(-nose_up, abs=math.radians(1))
        n_att = sum(1 for _, m in board.link.messages if m.get_type() == "ATTITUDE")
    finally:
        board.close()
    # the .tlog the PIL board wrote reads in pymavlink's log tool, every frame with a real date
    import shutil
    import subprocess
    import sys
    import time
    (tlog,) = tmp_path.glob("*.tlog")
    dump = shutil.which("mavlogdump.py") or os.path.join(os.path.dirname(sys.executable), "mavlogdump.py")
    p = subprocess.run([sys.executable, dump, "--types", "ATTITUDE", str(tlog)], capture_output=True, text=True,
                       timeout=120)
    lines = [ln for ln in p.stdout.splitlines() if "ATTITUDE {" in ln]
    assert p.returncode == 0 and len(lines) == n_att
    assert all(ln.startswith(time.strftime("%Y-")) for ln in lines)


def test_heartbeat_status_params_and_commands(fw, tmp_path):
    from pymavlink.dialects.v20 import common as mavlink
    from quadgen.codegen.build.services import CAPABILITIES, CUSTOM_MODES, TYPES, param_table
    eeprom = tmp_path / "eeprom.bin"
    board = _boot(fw, eeprom=eeprom)
    gcs = Gcs(board)
    try:
        hbs = [m for _, m in board.link.messages if m.get_type() == "HEARTBEAT"]
        assert hbs[0].custom_mode == CUSTOM_MODES["calibrating"] and hbs[0].system_status == mavlink.MAV_STATE_CALIBRATING
        assert all(h.base_mode & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED for h in hbs)
        n = len(board.link.messages)
        hb = _wait(board, n, "HEARTBEAT", 1.5)
        assert hb.custom_mode == CUSTOM_MODES["bench"] and hb.system_status == mavlink.MAV_STATE_STANDBY
        assert hb.type == mavlink.MAV_TYPE_QUADROTOR and not hb.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED
        prearm, imu = mavlink.MAV_SYS_STATUS_PREARM_CHECK, mavlink.MAV_SYS_STATUS_SENSOR_3D_GYRO
        sts = [m for _, m in board.link.messages if m.get_type() == "SYS_STATUS"]
        assert sts and all(st.onboard_control_sensors_present & prearm for st in sts)
        assert not sts[0].onboard_control_sensors_health & prearm          # calibrating: arming refused
        # the rate check's second window ends ~0.15 s after the calibration: then armable
        st = _wait(board, len(board.link.messages), "SYS_STATUS", 1.5,
                   lambda m: m.onboard_control_sensors_health & prearm)
        assert (st.voltage_battery, st.current_battery, st.battery_remaining) == (65535, -1, -1)   # unknown
        assert st.onboard_control_sensors_health & imu
        assert not st.onboard_control_sensors_enabled & mavlink.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
        # a thrust other than 0 refuses arming: the pre-arm check's health bit goes
        board.send_setpoint(0.0, 0.0, 0.0, 0.2)
        st = _wait(board, len(board.link.messages), "SYS_STATUS", 1.0)
        assert not st.onboard_control_sensors_health & prearm
        board.send_setpoint(0.0, 0.0, 0.0, 0.0)

        # ---- every parameter, as the table the firmware was generated from says
        table = param_table(fw.law)
        n = len(board.link.messages)
        gcs.send(mavlink.MAVLink_param_request_list_message(1, 1))
        board.run_for(1.5, until=lambda b: len(_since(b, n, "PARAM_VALUE")) >= len(table))
        got = _since(board, n, "PARAM_VALUE")
        assert [p.param_index for p in got] == list(range(len(table)))
        assert all(p.param_count == len(table) for p in got)
        assert [p.param_id for p in got] == [p.name for p in table]
        assert [p.param_type for p in got] == [TYPES[p.ptype] for p in table]
        assert [p.param_value for p in got] == pytest.approx([p.value for p in table], rel=1e-6)
        assert got[[p.name for p in table].index("FW_LOOP_HZ")].param_value == fw.law.ctrl_rate

        # ---- set, read back, refusals (the old value kept, a STATUSTEXT says why)
        assert gcs.param_set("FW_ARM_LEVEL", 7.5).param_value == 7.5
        assert gcs.param_read("FW_ARM_LEVEL").param_value == 7.5
        assert gcs.param_read(index=1).param_id == "FW_ARM_LEVEL"
        for name, bad in (("FW_ARM_LEVEL", 31.0), ("FW_TILT_LIMIT", 20.0), ("FW_HB_TIMEOUT", 50.0),
                          ("FW_HB_TIMEOUT", 1500.5), ("FW_ARM_LEVEL", float("nan"))):
            t0 = len(board.texts())
            old = gcs.param_read(name).param_value
            assert gcs.param_set(name, bad).param_value == old, name
            assert board.texts()[t0:][-1][1] == "param: out of range, not set"
        for name in ("GAIN_PHI_0", "FW_LOOP_HZ", "FW_MODE"):
            old = gcs.param_read(name).param_value
            assert gcs.param_set(name, old + 1.0).param_value == old
            assert board.texts()[-1][1].startswith("param: read-only")

        # ---- commands from another system id: each answered to it
        assert gcs.command(mavlink.MAV_CMD_NAV_TAKEOFF) == mavlink.MAV_RESULT_UNSUPPORTED
        assert gcs.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1.0) == mavlink.MAV_RESULT_ACCEPTED
        board.run_for(0.05)
        assert board.armed()
        assert gcs.param_set("FW_ARM_LEVEL", 6.0).param_value == 7.5        # armed: not applied
        assert board.texts()[-1][1] == "param: disarm first, not set"
        st = _wait(board, len(board.link.messages), "SYS_STATUS", 1.0)
        assert st.onboard_control_sensors_health & prearm                   # "always healthy when armed"
        assert st.onboard_control_sensors_enabled & mavlink.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
        # SET_ATTITUDE_TARGET decoded in its frame: the spec's quaternion of a 10 deg nose-up pitch
        # (a rotation about FRD y, right) makes the rig's nose go up
        half = math.radians(10.0) / 2
        gcs.send(mavlink.MAVLink_set_attitude_target_message(0, 1, 1, 0b00000111,
                                                             [math.cos(half), 0.0, math.sin(half), 0.0],
                                                             0, 0, 0, board.hover_thrust()))
        board.run_for(1.5)
        from quadgen.codegen.model import rotation_body_to_inertial
        R = np.array(rotation_body_to_inertial(board.xp[6], board.xp[7], board.xp[8]), dtype=float)
        assert math.degrees(math.asin(R[2, 0])) == pytest.approx(10.0, abs=1.0)   # the nose, physically up
        assert math.degrees(board.last("ATTITUDE").pitch) == pytest.approx(10.0, abs=1.0)
        q = board.last("ATTITUDE_TARGET").q
        assert q == pytest.approx([math.cos(half), 0.0, math.sin(half), 0.0], abs=1e-3)
        gcs.send(mavlink.MAVLink_set_attitude_target_message(0, 1, 1, 0b00000111, [1, 0, 0, 0], 0, 0, 0, 0.0))
        assert gcs.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0.0, use_int=True) == mavlink.MAV_RESULT_ACCEPTED
        board.run_for(0.05)
        assert not board.armed()

        # ---- AUTOPILOT_VERSION, the mission count, message intervals
        n = len(board.link.messages)
        assert gcs.command(mavlink.MAV_CMD_REQUEST_MESSAGE, mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION) == 0
        av = _wait(board, n, "AUTOPILOT_VERSION", 0.5)
        for cap in ("MAVLINK2", "PARAM_FLOAT", "COMMAND_INT", "SET_ATTITUDE_TARGET"):
            assert av.capabilities & getattr(mavlink, f"MAV_PROTOCOL_CAPABILITY_{cap}"), cap
        assert av.capabilities == CAPABILITIES
        n = len(board.link.messages)
        gcs.send(mavlink.MAVLink_mission_request_list_message(1, 1, 0))
        mc = _wait(board, n, "MISSION_COUNT", 0.5)
        assert (mc.count, mc.target_system) == (0, OTHER_GCS)
        assert gcs.command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 30, 100000) == mavlink.MAV_RESULT_ACCEPTED
        t0, n = board.t, len(board.link.messages)
        board.run_for(1.0)
        assert len(_since(board, n, "ATTITUDE")) == pytest.approx(10, abs=1)
        assert gcs.command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 30, 5000) == mavlink.MAV_RESULT_DENIED
        assert board.texts()[-1][1].startswith("interval: faster than the default")
        assert gcs.command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 30, 0) == mavlink.MAV_RESULT_ACCEPTED
        # the heartbeat is never off; an id that is no stream is unsupported; NAMED_VALUE_FLOAT is all
        # of its names, and 100 ms is faster than "loop_us"'s 5 Hz: refused, and none of them changed
        assert gcs.command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 0, -1) == mavlink.MAV_RESULT_DENIED
        assert gcs.command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, mavlink.MAVLINK_MSG_ID_VFR_HUD,
                           100000) == mavlink.MAV_RESULT_UNSUPPORTED
        assert gcs.command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, mavlink.MAVLINK_MSG_ID_NAMED_VALUE_FLOAT,
                           100000) == mavlink.MAV_RESULT_DENIED
        n = len(board.link.messages)
        board.run_for(1.0)
        assert len([m for m in _since(board, n, "NAMED_VALUE_FLOAT") if m.name == "U1"]) == pytest.approx(25, abs=1)
        assert len(_since(board, n, "HEARTBEAT")) >= 1
        n = len(board.link.messages)
        assert gcs.command(mavlink.MAV_CMD_GET_MESSAGE_INTERVAL, 30) == mavlink.MAV_RESULT_ACCEPTED
        assert _wait(board, n, "MESSAGE_INTERVAL", 0.5).interval_us == 20000

        # ---- errors_comm counts corrupt frames only: not a good frame of an id the board does not take
        st0 = board.last("SYS_STATUS")
        gcs.send(mavlink.MAVLink_system_time_message(1_700_000_000_000_000, 0))     # unknown here, intact
        bad = bytearray(gcs.mav.param_request_read_encode(1, 1, b"FW_MODE", -1).pack(gcs.mav))
        bad[-1] ^= 0xFF                                                              # a corrupt checksum
        os.write(board.link.fd, bytes(bad))
        board.run_for(1.2)
        st = board.last("SYS_STATUS")
        assert st.errors_comm == st0.errors_comm + 1
        assert 0 < st.drop_rate_comm <= 10000
        board.run_for(0.1)                                   # the parameter record's write has ended
    finally:
        board.close()

    # ---- the set value survived the reset (EEPROM); any ground station's heartbeat keeps the link
    board = _boot(fw, eeprom=eeprom)
    gcs = Gcs(board)
    try:
        assert gcs.param_read("FW_ARM_LEVEL").param_value == 7.5
        board.send_heartbeats = False

        board.on_step = _heartbeats_from(gcs)
        board.run_for(2.0)
        assert not board.faults() & 64
        assert board.last("SYS_STATUS").onboard_control_sensors_health & mavlink.MAV_SYS_STATUS_SENSOR_RC_RECEIVER
    finally:
        board.close()


def _rates(board, seconds=2.0):
    """Messages a second on the wire over the next `seconds` of board time, by type (NAMED_VALUE_FLOAT
    by its name)."""
    from collections import Counter
    n = len(board.link.messages)
    board.run_for(seconds)
    kinds = Counter(m.name if m.get_type() == "NAMED_VALUE_FLOAT" else m.get_type()
                    for _, m in board.link.messages[n:])
    return {k: v / seconds for k, v in kinds.items()}


def test_request_data_stream_sets_a_group_in_hz_starts_and_stops_within_the_budget(fw):
    """common.xml's REQUEST_DATA_STREAM: req_message_rate in Hz, start_stop 1 starts and 0 stops a
    MAV_DATA_STREAM (the board's groups: docs/telemetry.md); measured as messages a second on the
    wire. A group faster than any of its streams may go is refused; ALL leaves the heartbeat."""
    from pymavlink.dialects.v20 import common as mavlink
    board = _boot(fw)
    gcs = Gcs(board)

    def request(stream, hz, start=1):
        gcs.send(mavlink.MAVLink_request_data_stream_message(1, 1, stream, hz, start))
        board.run_for(0.1)
    try:
        before = _rates(board)
        request(mavlink.MAV_DATA_STREAM_EXTRA1, 10)                  # ATTITUDE
        r = _rates(board)
        assert r["ATTITUDE"] == pytest.approx(10, abs=0.5)
        assert r["SERVO_OUTPUT_RAW"] == pytest.approx(before["SERVO_OUTPUT_RAW"], abs=0.5)
        request(mavlink.MAV_DATA_STREAM_RC_CHANNELS, 5, start=0)      # SERVO_OUTPUT_RAW stopped
        r = _rates(board)
        assert "SERVO_OUTPUT_RAW" not in r and r["ATTITUDE"] == pytest.approx(10, abs=0.5)
        request(mavlink.MAV_DATA_STREAM_ALL, 2)
        r = _rates(board, 3.0)
        for kind in ("ATTITUDE", "SERVO_OUTPUT_RAW", "ATTITUDE_TARGET", "SYS_STATUS", "U1", "loop_us", "ovr"):
            assert r[kind] == pytest.approx(2, abs=0.4), kind
        # 1 Hz streams (one message more or less in the window): c_loop held at its budget, the
        # heartbeat in no group
        assert r["c_loop"] == pytest.approx(1, abs=0.34) and r["HEARTBEAT"] == pytest.approx(1, abs=0.34)
        n = len(board.texts())
        request(mavlink.MAV_DATA_STREAM_EXTRA1, 100)                 # beyond ATTITUDE's 50 Hz: refused
        assert board.texts()[n:] and board.texts()[-1][1].startswith("interval: faster than the default")
        assert _rates(board)["ATTITUDE"] == pytest.approx(2, abs=0.4)
        request(mavlink.MAV_DATA_STREAM_ALL, 4, start=0)
        assert set(_rates(board)) <= {"HEARTBEAT", "NAMED_VALUE_INT", "STATUSTEXT"}
    finally:
        board.close()


@pytest.fixture(scope="module")
def fw_one_gcs(tmp_path_factory):
    import re
    from quadgen.codegen.model.params import default_config_path
    from quadgen.pil.driver import build_firmware
    from pil_support import RATE_HZ, require_toolchain
    require_toolchain()
    out = tmp_path_factory.mktemp("fw_one_gcs")
    quad = re.search(r"^\[quad\].*?(?=\n\[)", default_config_path().read_text(), re.S | re.M).group(0)
    params = out / "one_gcs.toml"
    params.write_text(f"{quad}\n[firmware]\ngcs_sysids = [{OTHER_GCS}]\n")
    return build_firmware("smc", "float", str(params), RATE_HZ, out, gate=False)


def test_configured_gcs_sysids_deny_another_stations_commands_and_ignore_its_heartbeat(fw_one_gcs):
    """[firmware] gcs_sysids = [245]: system 255 (the driver's own link and a second Gcs) may read
    parameters, its commands are answered MAV_RESULT_DENIED, its setpoints and heartbeats change
    nothing; system 245 commands the board and keeps its link."""
    from pymavlink.dialects.v20 import common as mavlink
    board = _boot(fw_one_gcs)
    ours, other = Gcs(board, sysid=OTHER_GCS), Gcs(board, sysid=255)
    try:
        assert other.param_read("FW_ARM_LEVEL").param_value == pytest.approx(5.0)
        for gcs, result in ((other, mavlink.MAV_RESULT_DENIED), (ours, mavlink.MAV_RESULT_ACCEPTED)):
            assert gcs.command(mavlink.MAV_CMD_REQUEST_MESSAGE, mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION) == result
        assert other.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1.0) == mavlink.MAV_RESULT_DENIED
        other.send(mavlink.MAVLink_request_data_stream_message(1, 1, mavlink.MAV_DATA_STREAM_ALL, 1, 0))
        rc = mavlink.MAV_SYS_STATUS_SENSOR_RC_RECEIVER
        board.run_for(1.2)
        assert not board.armed() and board.last("ATTITUDE") is not None
        assert not board.last("SYS_STATUS").onboard_control_sensors_health & rc    # 255's beats: not its link
        n = len(board.link.messages)

        board.on_step = _heartbeats_from(ours)
        board.run_for(1.2)
        assert len(_since(board, n, "ATTITUDE")) > 50                 # 255's stop request was ignored
        assert board.last("SYS_STATUS").onboard_control_sensors_health & rc
    finally:
        board.close()
