"""A law of my own: pole placement per channel (docs/extending.md walks through it).

Each channel of the cascade is a double integrator once the model is inverted; this law places
its poles: nu = ddref + wn^2 e + 2 zeta wn de + ki chi (chi: the integral of e).
Fly it with `quadgen sim --law docs/examples/my_law.py`; tune it in a config's [gains.my_law].
"""
from quadgen.codegen.laws.channels import ChannelDesign
from quadgen.codegen.model.params import CHANNELS, ConfigError, non_negative, positive


def pole(where, value):
    """[wn (rad/s), zeta, ki]: natural frequency > 0, damping > 0, integral gain >= 0."""
    if not isinstance(value, list) or len(value) != 3:
        raise ConfigError(f"{where}: expected [wn, zeta, ki], got {value!r}")
    return (positive(f"{where}[0]", value[0]), positive(f"{where}[1]", value[1]), non_negative(f"{where}[2]", value[2]))


def design(gains, dt):
    def nu(channel, e, de, ddref, chi):
        wn, zeta, ki = gains[channel]
        return ddref + wn * wn * e + 2.0 * zeta * wn * de + ki * chi

    return ChannelDesign("my-law", nu, uses_integrator=True)


# imported here so the file stays a plain module to quadgen's loader
from quadgen.codegen.laws.registry import LawRecord  # noqa: E402

LAW = LawRecord(
    name="my-law",
    schema={ch: pole for ch in CHANNELS},
    defaults={"z": [3.0, 1.0, 2.0], "xy": [3.0, 1.0, 1.0], "phi": [15.0, 1.0, 5.0], "theta": [15.0, 1.0, 5.0],
              "psi": [4.0, 1.0, 1.0]},
    channels=design,
    summary="pole placement per channel",
)
