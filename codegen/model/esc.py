"""The map from a squared rotor speed to an ESC pulse, with ArduPilot's thrust linearisation.

An ESC and its motor make thrust from a pulse in two ways the linear map ignores: nothing turns
below a start pulse (the dead band: MOT_SPIN_MIN in ArduPilot, `[firmware] spin_min_us` here),
and above it the thrust grows closer to throttle squared than to throttle. ArduPilot models the
thrust fraction as T = (1 - e) u + e u^2 of the throttle u in [0, 1] above the start pulse (e =
MOT_THST_EXPO, `[firmware] thrust_expo`), and inverts it (AP_MotorsMulticopter::
apply_thrust_curve_and_volt_scaling, without the battery scaling):

    u = ((e - 1) + sqrt((1 - e)^2 + 4 e T)) / (2 e),   pulse = spin_min + (max - spin_min) u,

with T = w^2 / omega_max^2. w^2 <= 0 is no thrust: the lowest pulse (disarmed, motors stopped).
e = 0 and spin_min = esc_us min is the linear map the firmware had before.

The firmware flies it as a table of pulses (in 1/16 us) interpolated linearly (qg_esc_map.c),
the table from here: u(T) is steep near T = 0 (for e = 1 it is sqrt T), so the breakpoints are
octaves of T, each cut in OCTAVE_STEPS: T = 0, then 2^-OCTAVES (1 + i / OCTAVE_STEPS) 2^j for
octave j = 0..OCTAVES-1 and step i, up to T = 1 (the linear interpolation's error shrinks with
the octave where the curve bends most).
"""
from __future__ import annotations

import math

OCTAVES = 8                # the lowest octave starts at T = 2^-8 (omega_min = 30 of 350 rad/s: T = 0.0073)
OCTAVE_STEPS = 8
CURVE_UNIT = 16            # table entries per microsecond


def breakpoints() -> list[float]:
    """The thrust fractions T of the table's entries, ascending (0, 2^-8, ..., 1)."""
    points = [0.0]
    for j in range(OCTAVES):
        base = 2.0 ** (j - OCTAVES)
        points += [base * (1 + i / OCTAVE_STEPS) for i in range(OCTAVE_STEPS)]
    return points + [1.0]


def throttle_from_thrust(thrust: float, expo: float) -> float:
    """ArduPilot's linearisation: the throttle u in [0, 1] that makes the thrust fraction T."""
    thrust = min(max(thrust, 0.0), 1.0)
    if expo == 0.0:
        return thrust
    return ((expo - 1.0) + math.sqrt((1.0 - expo) ** 2 + 4.0 * expo * thrust)) / (2.0 * expo)


def thrust_from_throttle(throttle: float, expo: float) -> float:
    """The motor model the linearisation inverts: T = (1 - e) u + e u^2."""
    u = min(max(throttle, 0.0), 1.0)
    return (1.0 - expo) * u + expo * u * u


def pulse_from_w2(w2: float, omega_max: float, esc_us: tuple[int, int], spin_min_us: float, expo: float) -> float:
    """The pulse (us, not rounded) for a squared rotor speed."""
    if not w2 > 0.0:
        return float(esc_us[0])
    u = throttle_from_thrust(w2 / omega_max ** 2, expo)
    return spin_min_us + (esc_us[1] - spin_min_us) * u


def is_linear(firmware: dict) -> bool:
    return firmware["thrust_expo"] == 0.0 and firmware["spin_min_us"] == firmware["esc_us"][0]


def curve_table(firmware: dict) -> list[int]:
    """The firmware's table: the pulse at each of breakpoints(), in 1/16 us (entry 0 is the spin
    minimum: the pulse just above zero thrust)."""
    lo, hi = firmware["spin_min_us"], firmware["esc_us"][1]
    e = firmware["thrust_expo"]
    return [round((lo + (hi - lo) * throttle_from_thrust(t, e)) * CURVE_UNIT) for t in breakpoints()]


def c_macros(firmware: dict) -> list[tuple[str, str]]:
    """qg_params.h's ESC curve: nothing for the linear map (qg_esc_map.c keeps its linear code)."""
    if is_linear(firmware):
        return []
    table = curve_table(firmware)
    return [("QG_ESC_CURVE_OCTAVES", str(OCTAVES)), ("QG_ESC_CURVE_STEPS_LOG2", str(OCTAVE_STEPS.bit_length() - 1)),
            ("QG_ESC_CURVE_UNIT", str(CURVE_UNIT)),
            ("QG_ESC_CURVE", "{" + ", ".join(f"{v}u" for v in table) + "}")]


class EscModel:
    """A simulated ESC and motor: the thrust fraction T = (1 - e) u + e u^2 of the throttle u
    above its start pulse (nothing below it), full thrust at the top pulse. PIL's board has one of
    its own, so a firmware map that does not match the ESC shows in the flight."""

    def __init__(self, esc_us: tuple[int, int], start_us: float | None = None, expo: float = 0.0):
        self.lo, self.hi = float(esc_us[0]), float(esc_us[1])
        self.start = self.lo if start_us is None else float(start_us)
        self.expo = float(expo)

    def thrust(self, us: float) -> float:
        """The thrust fraction of full (omega_max^2 b) for a pulse; 0 at or below the start."""
        if us <= self.start:
            return 0.0
        return thrust_from_throttle((us - self.start) / (self.hi - self.start), self.expo)
