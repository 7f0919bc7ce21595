"""The vectors of the C interface (docs/c_api.md): struct, size macro and element names."""
from __future__ import annotations

from dataclasses import dataclass

from quadgen.codegen.model import STATE_NAMES


@dataclass(frozen=True)
class Vector:
    key: str        # "state" -> qg_state_t, qg_state_from_float
    macro: str      # size macro, e.g. QG_NX
    names: tuple[str, ...]

    @property
    def struct(self) -> str:
        return f"qg_{self.key}_t"

    @property
    def size(self) -> int:
        return len(self.names)


STATE = Vector("state", "QG_NX", STATE_NAMES)
REFERENCE = Vector("reference", "QG_NR", ("x_d", "y_d", "z_d", "psi_d", "dx_d", "dy_d", "dz_d", "dpsi_d",
                                           "ddx_d", "ddy_d", "ddz_d", "ddpsi_d"))
ATTITUDE_REFERENCE = Vector("attitude_reference", "QG_NA", ("phi_d", "theta_d", "psi_d", "U1"))
MEMORY = Vector("memory", "QG_NM", ("int_ex", "int_ey", "int_ez", "int_ephi", "int_etheta", "int_epsi", "omega_r"))
COMMAND = Vector("command", "QG_NU", ("U1", "U2", "U3", "U4", "phi_d", "theta_d", "w2_1", "w2_2", "w2_3", "w2_4"))
VECTORS = (STATE, REFERENCE, ATTITUDE_REFERENCE, MEMORY, COMMAND)

# The two law functions: (C name, input vectors, output vectors); outputs are (command, memory_next).
STEP_SIGNATURE = ((STATE, REFERENCE, MEMORY), (COMMAND, MEMORY))
ATTITUDE_SIGNATURE = ((STATE, ATTITUDE_REFERENCE, MEMORY), (COMMAND, MEMORY))
