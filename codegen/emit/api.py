"""The vectors of the C interface (docs/c_api.md): struct, size macro and element names."""
from __future__ import annotations

from dataclasses import dataclass

from quadgen.codegen.laws import ATTITUDE_REFERENCE_NAMES, COMMAND_NAMES, MEMORY_NAMES, REFERENCE_NAMES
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
REFERENCE = Vector("reference", "QG_NR", REFERENCE_NAMES)
ATTITUDE_REFERENCE = Vector("attitude_reference", "QG_NA", ATTITUDE_REFERENCE_NAMES)
MEMORY = Vector("memory", "QG_NM", MEMORY_NAMES)
COMMAND = Vector("command", "QG_NU", COMMAND_NAMES)
VECTORS = (STATE, REFERENCE, ATTITUDE_REFERENCE, MEMORY, COMMAND)

# The two law functions: (C name, input vectors, output vectors); outputs are (command, memory_next).
STEP_SIGNATURE = ((STATE, REFERENCE, MEMORY), (COMMAND, MEMORY))
ATTITUDE_SIGNATURE = ((STATE, ATTITUDE_REFERENCE, MEMORY), (COMMAND, MEMORY))
