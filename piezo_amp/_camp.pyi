"""Type stub of the amplifier node's C safety logic (piezo_amp/_camp.c over piezo_amp/c/amp_safety.c).

Build instances through :func:`piezo_amp.backend.amp_safety`.
"""

from collections.abc import Sequence

#: SHA-256 of the C sources this build was compiled from (piezo_amp.backend.c_sources_hash).
SOURCE_HASH: str
#: "float64": the C ``amp_real_t`` of this build.
REAL: str

class AmpSafety:
    """``amp_safety_params_t`` / ``_state_t`` / ``_inputs_t`` / ``_outputs_t`` of one amplifier node."""

    def __init__(self, command_timeout_us: int, status_timeout_cmds: int = 30) -> None: ...
    def init(self, now_us: int) -> None: ...
    def on_command(self, status: int, voltage_v: Sequence[float], modulate: Sequence[bool | int],
                   now_us: int) -> bool: ...
    def on_status(self, status: int, discharge_request: bool | int) -> bool: ...
    def step(self, now_us: int, stage_fault: Sequence[int], stage_limit_v: Sequence[float]) -> None: ...
    def snapshot(self) -> tuple[object, ...]: ...

def limit_command(cmd_v: float, held_v: float, voltage_min_v: float, voltage_max_v: float,
                  limit_v: float) -> float: ...
