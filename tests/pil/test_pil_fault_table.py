"""The fault table of `quadgen bench --robust`, on three representative faults: one
that must disarm within 20 ms, one the firmware must ride through, one from the law's side."""
import pytest

from pil_support import require_toolchain

pytestmark = pytest.mark.slow


def test_fault_table_measures_detection_and_safe_times(tmp_path):
    require_toolchain()
    from quadgen.pil import faults
    names = ["IMU stops answering (NACK)", "single I2C NACK (glitch)", "law output non-finite"]
    rows = {r.fault: r for r in faults.run_fault_table(tmp_path, faults=names)}
    nack = rows["IMU stops answering (NACK)"]
    assert nack.survived and nack.rate_held and not nack.armed_after
    assert 0 < nack.safe_ms <= 20.0 and nack.detected_ms is not None and nack.detected_ms < 50.0
    glitch = rows["single I2C NACK (glitch)"]
    assert glitch.survived and glitch.armed_after and glitch.safe_ms is None
    law = rows["law output non-finite"]
    assert law.survived and law.safe_ms <= 20.0
    table = faults.format_table(list(rows.values()))
    assert table.count("ok") == 3 and "FAIL" not in table


def test_a_late_reaction_is_reported_as_a_failure():
    from quadgen.pil.faults import FaultRow
    late = FaultRow("x", expect_disarm=True, detected_ms=30.0, safe_ms=25.0, rate_held=True,
                    armed_after=False, deadline_ms=20.0)
    stuck = FaultRow("y", expect_disarm=False, detected_ms=None, safe_ms=None, rate_held=False,
                     armed_after=True, deadline_ms=None)
    assert not late.survived and late.verdict == "outputs not safe in time"
    assert not stuck.survived


def test_a_link_too_slow_for_the_telemetry_drops_frames_and_keeps_the_loop(tmp_path):
    """Telemetry buffer full: for 1 s the UART drains at 9600 baud (~960 B/s) against the ~6.5 kB/s
    the firmware produces. It must drop whole frames (its counter moves), keep its loop (no
    overrun), stay armed, and talk again at 1 Hz once the link is back."""
    require_toolchain()
    from quadgen.pil import faults
    (row,) = faults.run_fault_table(tmp_path, faults=["telemetry buffer full"])
    assert row.frames_dropped is not None and row.frames_dropped > 50   # ~5 kB of frames cannot pass in 1 s
    assert row.rate_held and row.armed_after and row.safe_ms is None and row.detected_ms is None
    assert row.survived


def test_a_watchdog_reset_goes_through_the_stock_bootloader(tmp_path):
    """The watchdog row on the stock board: the pins stop pulsing at the reset (safe at once), the
    bootloader's ~0.8 s wait passes, then the firmware boots, says so (its first text) and names the
    watchdog from its .noinit marker (the bootloader cleared MCUSR)."""
    require_toolchain()
    from quadgen.pil import faults
    (row,) = faults.run_fault_table(tmp_path, faults=["watchdog reset mid-flight"])
    assert row.survived and row.rate_held and not row.armed_after
    assert row.safe_ms is not None and row.safe_ms <= 2.0
    assert row.detected_ms is not None and 800.0 < row.detected_ms < 1500.0
    assert row.watchdog_named
