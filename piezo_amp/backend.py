"""Which amplifier-node safety logic runs: the board's C (compiled for the host) or the Python reference.

* ``"c"`` (default where built): :mod:`piezo_amp._camp`, ``piezo_amp/c/amp_safety.c`` with ``amp_real_t`` =
  double, bit-identical to the reference (tests/test_amp_safety.py compares every state and output field,
  every tick);
* ``"python"``: :mod:`piezo_amp.safety`, the readable reference.

:func:`amp_safety` returns an :class:`AmpSafety` of either backend (``ABS_AMP_BACKEND`` = ``auto`` | ``c`` |
``python`` when no argument is given); both have the same methods and the same :meth:`AmpSafety.snapshot`.
:data:`BACKEND` / :data:`BACKEND_REASON` say which one ``amp_safety()`` gives in this process and why, as
:data:`dbc.codec.BACKEND` does for the codec.  A build from other C sources than the tree's is refused
(:func:`common.extensions.import_checked`).  The plant's emulation always runs the reference
(:mod:`plant_sim.amplifier` imports :mod:`piezo_amp.safety`): the C is what a board runs, and is held to it.
"""

from __future__ import annotations

import hashlib
import os
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Final, Protocol

from common.extensions import import_checked
from piezo_amp import safety

__all__ = ["BACKEND", "BACKEND_ENV", "BACKEND_REASON", "C_SOURCES", "SNAPSHOT_FIELDS", "AmpSafety",
           "PyAmpSafety", "amp_safety", "available", "c_sources_hash", "limit_command", "resolve_backend",
           "unavailable_reason"]

BACKEND_ENV: Final = "ABS_AMP_BACKEND"
#: Every C file the extension is compiled from, relative to the repository (setup.py hashes the same list).
C_SOURCES: Final = ("piezo_amp/_camp.c", "piezo_amp/c/amp_safety.c", "piezo_amp/c/amp_safety.h",
                    "dbc/c/abs_e2e.c", "dbc/c/abs_e2e.h", "common/c/abs_time.h")
#: What :meth:`AmpSafety.snapshot` returns, in order (state fields, then outputs).
SNAPSHOT_FIELDS: Final = ("last_command_us", "timed_out", "voltage_v", "modulate", "accepted", "rejected",
                          "discharge_requested", "cmds_since_status", "status_lost", "discharge",
                          "out.enable", "out.discharge", "out.voltage_v", "out.modulate", "out.amp_state",
                          "out.fault", "out.timed_out")
_ROOT: Final = Path(__file__).resolve().parents[1]


class AmpSafety(Protocol):
    """One amplifier node's safety logic (either backend)."""

    def init(self, now_us: int) -> None: ...
    def on_command(self, status: int, voltage_v: Sequence[float], modulate: Sequence[bool | int],
                   now_us: int) -> bool: ...
    def on_status(self, status: int, discharge_request: bool | int) -> bool: ...
    def step(self, now_us: int, stage_fault: Sequence[int], stage_limit_v: Sequence[float]) -> None: ...
    def snapshot(self) -> tuple[object, ...]: ...


class PyAmpSafety:
    """:mod:`piezo_amp.safety` behind the :class:`AmpSafety` methods (the reference's own structs inside)."""

    __slots__ = ("inputs", "outputs", "params", "state")

    def __init__(self, command_timeout_us: int, status_timeout_cmds: int = 30) -> None:
        self.params = safety.Params(command_timeout_us, status_timeout_cmds)
        self.state = safety.State()
        self.inputs = safety.Inputs()
        self.outputs = safety.Outputs()
        safety.init(self.state, 0)

    def init(self, now_us: int) -> None:
        safety.init(self.state, _u32(now_us))

    def on_command(self, status: int, voltage_v: Sequence[float], modulate: Sequence[bool | int],
                   now_us: int) -> bool:
        if len(voltage_v) != safety.N_CHANNELS or len(modulate) != safety.N_CHANNELS:
            raise ValueError("voltage_v and modulate must have 4 items (FL, FR, RL, RR)")
        if any(m not in (0, 1) for m in modulate):
            raise ValueError("modulate items must be in 0..1")
        if not 0 <= status <= 0xFF:
            raise ValueError("an E2E status is one byte (dbc.e2e.E2EStatus)")
        return safety.on_command(self.params, self.state, status, [float(v) for v in voltage_v],
                                 [bool(m) for m in modulate], _u32(now_us))

    def on_status(self, status: int, discharge_request: bool | int) -> bool:
        if not 0 <= status <= 0xFF:
            raise ValueError("an E2E status is one byte (dbc.e2e.E2EStatus)")
        if discharge_request not in (0, 1):
            raise ValueError("discharge_request must be 0 or 1")
        return safety.on_status(self.state, status, bool(discharge_request))

    def step(self, now_us: int, stage_fault: Sequence[int], stage_limit_v: Sequence[float]) -> None:
        if len(stage_fault) != safety.N_CHANNELS or len(stage_limit_v) != safety.N_CHANNELS:
            raise ValueError("stage_fault and stage_limit_v must have 4 items (FL, FR, RL, RR)")
        if any(not 0 <= f <= 15 for f in stage_fault):
            raise ValueError("stage_fault items must be in 0..15")
        i = self.inputs
        i.now_us = _u32(now_us)
        i.stage_fault[:] = stage_fault
        i.stage_limit_v[:] = [float(x) for x in stage_limit_v]
        safety.step(self.params, self.state, i, self.outputs)

    def snapshot(self) -> tuple[object, ...]:
        s, o = self.state, self.outputs
        return (s.last_command_us, s.timed_out, tuple(s.voltage_v), tuple(s.modulate), s.accepted, s.rejected,
                s.discharge_requested, s.cmds_since_status, s.status_lost, s.discharge,
                o.enable, o.discharge, tuple(o.voltage_v), tuple(o.modulate), o.amp_state, tuple(o.fault),
                o.timed_out)


def _u32(x: int) -> int:
    if not isinstance(x, int) or not 0 <= x <= safety.U32:
        raise ValueError(f"now_us must be an integer in 0..2**32-1, got {x!r}")
    return x


def c_sources_hash(root: Path = _ROOT) -> str:
    """SHA-256 over :data:`C_SOURCES` (names and bytes), as setup.py compiles it into the extension."""
    h = hashlib.sha256()
    for name in C_SOURCES:
        h.update(name.encode())
        h.update((root / name).read_bytes())
    return h.hexdigest()


_CMOD, _C_REASON = import_checked("piezo_amp._camp", c_sources_hash, "the amplifier node's C safety logic")


def available(name: str = "c") -> bool:
    return name == "python" or (name == "c" and _CMOD is not None)


def unavailable_reason() -> str:
    """Why the C backend is not available (not built, or stale); empty when it is."""
    return _C_REASON


def resolve_backend(backend: str | None = None) -> str:
    """``"c"`` or ``"python"`` for ``backend`` (default: ``$ABS_AMP_BACKEND``, else ``auto``)."""
    want = backend or os.environ.get(BACKEND_ENV, "auto") or "auto"
    if want not in ("auto", "c", "python"):
        raise ValueError(f"{BACKEND_ENV}={want!r}: expected auto, c or python")
    if want == "c" and _CMOD is None:
        raise RuntimeError(f"the C amplifier safety is not available: {_C_REASON}")
    if want == "auto":
        return "c" if _CMOD is not None else "python"
    return want


def amp_safety(command_timeout_us: int = safety.Params().command_timeout_us,
               backend: str | None = None,
               status_timeout_cmds: int = safety.Params().status_timeout_cmds) -> AmpSafety:
    """A fresh amplifier node's safety logic (clock 0 at power-up) on ``backend``."""
    if resolve_backend(backend) == "c":
        return _CMOD.AmpSafety(command_timeout_us, status_timeout_cmds)  # type: ignore[union-attr]
    return PyAmpSafety(command_timeout_us, status_timeout_cmds)


def limit_command(backend: str | None = None) -> Callable[[float, float, float, float, float], float]:
    """:func:`piezo_amp.safety.limit_command` or its C port ``amp_safety_limit_command``."""
    if resolve_backend(backend) == "c":
        return _CMOD.limit_command  # type: ignore[union-attr]
    return safety.limit_command


def _default() -> tuple[str, str]:
    try:
        b = resolve_backend()
    except (ValueError, RuntimeError) as exc:
        return "python", str(exc)
    return b, ("C, piezo_amp/c/amp_safety.c (double)" if b == "c" else
               f"Python reference{'' if _CMOD is not None else ' (' + _C_REASON + ')'}")


BACKEND, BACKEND_REASON = _default()
