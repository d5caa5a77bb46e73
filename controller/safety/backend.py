"""Which safety logic runs: the board's C (compiled for the host) or the Python reference.

Two forms of the same supervision (the panda pattern, docs/porting.md):

* ``"c"``: :mod:`controller.safety._csafety`, the board's C (controller/safety/c/abs_*.c) with ``real_t`` =
  double, compiled by ``pip install`` where a C compiler exists. Bit-identical to the Python reference:
  tests/test_safety_backends.py drives both with the same frames and periods and compares every output and
  state word, every period; the behaviour tests (test_safety.py, test_supervision_spec.py,
  test_fault_kinds.py, test_watchdog.py) run on both.
* ``"python"``: the modules of this package, the readable reference; the fallback where nothing was built.

:func:`safety` returns a :class:`Safety` (the classes of one backend, with the reference's names and
attributes: ``RxChecker``, ``RxStatus``, ``Supervisor``, ``SafetyInputs``, ``SafetyOutputs``,
``apply_decision``). ``safety()`` without an argument uses the environment variable ``ABS_SAFETY_BACKEND``
(``auto`` | ``c`` | ``python``; ``auto`` = C where built). :data:`BACKEND` is what ``safety()`` gives in
this process and :data:`BACKEND_REASON` says why, as :data:`controller.core.backend.BACKEND` does for the
core. A build compiled from other C sources than those in the tree is refused (its ``SOURCE_HASH``).

Host-side glue, not part of the port: the supervision modules never import it.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType
from typing import Any, Final

from common.extensions import default_backend, import_checked, sources_hash
from controller.core.params import ControllerParams
from controller.safety import modes as py_modes
from controller.safety import rx as py_rx
from controller.safety import supervisor as py_supervisor
from controller.safety.dtc import DtcLookups, DtcMemory, FaultKind

__all__ = ["BACKEND", "BACKEND_ENV", "BACKEND_REASON", "C_SOURCES", "PARAM_FIELDS", "DtcDiagnostics",
           "Safety", "available", "bind_diagnostics",
           "c_sources_hash", "param_values", "resolve_backend", "safety", "unavailable_reason"]

#: C sources of the extension, as setup.py hashes them (paths below controller/safety).
C_SOURCES: Final = ("_csafety.c", "c/abs_rx.c", "c/abs_rx.h", "c/abs_dtc.c", "c/abs_dtc.h",
                    "c/abs_monitors.c", "c/abs_monitors.h", "c/abs_modes.c", "c/abs_modes.h",
                    "c/abs_supervisor.c", "c/abs_supervisor.h", "../core/c/abs_core.h",
                    "../c/_pyarg.h")

#: The calibration the monitors read, in the order of the C struct ``abs_safety_params_t`` (attribute paths
#: of a ControllerParams; checked against the extension's own table).
PARAM_FIELDS: Final = (
    "period_s", "max_pressure_pa", "max_speed_mps", "max_accel_mps2", "plant.mass_kg", "plant.l_front_m",
    "plant.l_rear_m", "plant.h_cg_m", "plant.g_mps2", "plant.wheel_radius_m", "plant.wheel_inertia_kgm2",
    "plant.brake_gain_nm_per_pa", "plant.valve_gain_pa_per_v", "plant.valve_offset_pa", "plant.eta_b",
    "plant.valve_tau_s", "wss_teeth",
)

#: Environment variable that selects the default backend: ``auto`` (C if built), ``c`` or ``python``.
BACKEND_ENV: Final = "ABS_SAFETY_BACKEND"
_CHOICES: Final = ("auto", "c", "python")
_MODULE: Final = "controller.safety._csafety"


def param_values(p: ControllerParams) -> tuple[float, ...]:
    """The calibration flattened in :data:`PARAM_FIELDS` order, what the C ``Supervisor`` takes."""
    out: list[float] = []
    for name in PARAM_FIELDS:
        obj: Any = p
        for part in name.split("."):
            obj = getattr(obj, part)
        out.append(float(obj))
    return tuple(out)


def c_sources_hash(root: Path | None = None) -> str:
    """SHA-256 over :data:`C_SOURCES` below ``root`` (default: this package's folder), as in setup.py."""
    base = root if root is not None else Path(__file__).resolve().parent
    return sources_hash(base, C_SOURCES)


def _import() -> tuple[ModuleType | None, str]:
    mod, why = import_checked(_MODULE, c_sources_hash, "the compiled safety logic")
    if mod is not None and tuple(getattr(mod, "PARAM_FIELDS", ())) != PARAM_FIELDS:
        return None, f"{_MODULE}: its abs_safety_params_t fields differ from backend.PARAM_FIELDS"
    return mod, why


_EXT: Final = _import()


def available() -> bool:
    """True if the compiled safety logic was built from these sources."""
    return _EXT[0] is not None


def unavailable_reason() -> str:
    """Why the compiled safety logic is not available (empty if it is)."""
    return _EXT[1]


def resolve_backend(backend: str | None = None) -> str:
    """``"c"`` or ``"python"`` for a requested backend (``None``: ``ABS_SAFETY_BACKEND``).

    ``auto`` picks C where it is built. Asking for ``c`` where it is not raises ``RuntimeError`` with the
    reason, rather than silently running the reference.
    """
    want = (backend if backend is not None else os.environ.get(BACKEND_ENV, "auto")).strip().lower() or "auto"
    if want not in _CHOICES:
        raise ValueError(f"safety backend must be one of {', '.join(_CHOICES)}, got {want!r}")
    if want == "auto":
        return "c" if available() else "python"
    if want == "c" and not available():
        raise RuntimeError(_EXT[1])
    return want


@dataclass(frozen=True, slots=True)
class Safety:
    """One backend's safety classes, with the names and attributes of the Python reference.

    ``Supervisor(params, n_slots)`` takes the :class:`ControllerParams`; ``RxChecker(timeouts_s)``,
    ``RxStatus()``, ``SafetyInputs()``, ``SafetyOutputs()``; ``apply_decision(out, inputs)``. On the C
    backend the per-slot / per-wheel / per-entry fields are memoryviews of the C structs (assign items).
    """

    name: str
    RxChecker: Callable[[list[float]], Any]
    RxStatus: Callable[[], Any]
    Supervisor: Callable[..., Any]
    SafetyInputs: Callable[[], Any]
    SafetyOutputs: Callable[[], Any]
    apply_decision: Callable[[Any, Any], None]
    module: ModuleType | None

    @property
    def compiled(self) -> bool:
        return self.module is not None


_PYTHON: Final = Safety("python", py_rx.RxChecker, py_rx.RxStatus, py_supervisor.Supervisor,
                        py_supervisor.SafetyInputs, py_modes.SafetyOutputs, py_modes.apply_decision, None)


class DtcDiagnostics(DtcLookups):
    """The reference's diagnostics lookups (:class:`controller.safety.dtc.DtcMemory`'s) over a C
    ``abs_dtc_memory_t`` view: ``entries``, ``status``, ``latched``, ``fdc``, ``first_failed_ns`` and the
    entry bases, set by :func:`bind_diagnostics`; ``modes``: the ``abs_mode_manager_t`` view."""

    modes: Any

    @property
    def mode(self) -> int:
        """The current :class:`controller.core.types.Mode` value."""
        return int(self.modes.mode)

    @property
    def failsafe_latched(self) -> int:
        return int(self.modes.failsafe_latched)


def bind_diagnostics(obj: Any, dtcs: Any, params: ControllerParams, n_slots: int, source: str) -> None:
    """Give a :class:`DtcDiagnostics` its entry table and the arrays of the C DTC memory ``dtcs`` (a
    ``DtcMemory`` view), after checking that the C table is the reference's."""
    ref = DtcMemory(n_slots, params.period_s)  # the entry table (built once; its state is unused)
    obj.entries = ref.entries
    obj._base = [ref.base(k) for k in range(max(FaultKind) + 1)]
    if list(dtcs.number) != [e.number for e in ref.entries]:
        raise RuntimeError(f"{source}: the C DTC table differs from controller.safety.dtc")
    obj.fdc = dtcs.fdc
    obj.status = dtcs.status
    obj.latched = dtcs.latched
    obj.first_failed_ns = dtcs.first_failed_ns


def _c_safety(mod: ModuleType) -> Safety:
    class Supervisor(DtcDiagnostics, mod.Supervisor):  # type: ignore[misc, name-defined]
        """The board's ``abs_supervisor_t`` with the reference's diagnostics
        (:class:`controller.safety.supervisor.Supervisor`): the same lookups over the same entry table."""

        def __init__(self, params: ControllerParams, n_slots: int = py_rx.N_SLOTS) -> None:
            super().__init__(param_values(params), n_slots)
            self._bind(params, n_slots)

        @classmethod
        def view(cls, storage: bytearray, offset: int, params: ControllerParams,
                 n_slots: int = py_rx.N_SLOTS) -> Supervisor:
            """The ``abs_supervisor_t`` another extension owns at ``storage[offset:]`` (the C node's), with
            these diagnostics; nothing is initialised or copied."""
            self: Supervisor = mod._view(cls, storage, offset)
            self._bind(params, n_slots)
            return self

        def _bind(self, params: ControllerParams, n_slots: int) -> None:
            bind_diagnostics(self, self.dtcs, params, n_slots, mod.__name__)

        def set_params(self, params: ControllerParams) -> None:
            """The node switched its calibration (before the start): monitors use the new one."""
            super().set_params(param_values(params))

    Supervisor.__module__ = __name__
    Supervisor.__qualname__ = "CSupervisor"
    return Safety("c", mod.RxChecker, mod.RxStatus, Supervisor, mod.SafetyInputs, mod.SafetyOutputs,
                  mod.apply_decision, mod)


_C: Final = _c_safety(_EXT[0]) if _EXT[0] is not None else None


def safety(backend: str | None = None) -> Safety:
    """The :class:`Safety` of ``backend`` (see :func:`resolve_backend`)."""
    name = resolve_backend(backend)
    if name == "python":
        return _PYTHON
    assert _C is not None  # resolve_backend checked it
    return _C


def _default() -> tuple[str, str]:
    return default_backend(resolve_backend, "safety()",
                           f"{_MODULE} (the board's C, real_t = double, bit-identical)", _EXT[1], BACKEND_ENV)


#: What ``safety()`` without an argument uses in this process (``"c"``, ``"python"``, or ``"unavailable"``
#: when ``ABS_SAFETY_BACKEND`` asks for something it cannot have) and why.
BACKEND, BACKEND_REASON = _default()
