"""Which controller core runs: the board's C (compiled for the host) or the Python reference.

Three cores run the same ``step(params, state, inputs, outputs)`` (docs/porting.md):

* ``"c"`` (default where it is built): :mod:`controller.core._ccore`, the board's C
  (controller/core/c/abs_core.c) with ``real_t`` = double, compiled by ``pip install`` where a C
  compiler exists. Bit-identical to the Python reference (tests/test_core_backends.py compares every
  output and state word, every period) and several times faster (``python -m bench.step``; bench/README.md).
* ``"python"``: :mod:`controller.core.step`, the readable reference; the fallback where nothing was
  compiled.
* ``"c_f32"`` (never a default): :mod:`controller.core._ccore_f32`, the same C with ``real_t`` = float
  and the project's own ``expf``, i.e. the board's arithmetic on the host (float32 tests, bench.c_core).

:func:`core` returns a :class:`Core` (the functions and classes of one backend); ``core()`` without an
argument uses the environment variable ``ABS_CORE_BACKEND`` (``auto`` | ``c`` | ``python``; ``auto`` = C
if built). :data:`BACKEND` is what ``core()`` gives in this process and :data:`BACKEND_REASON` says why,
as :data:`dbc.codec.BACKEND` does for the codec. A build compiled from other C sources than those in the
tree is refused (its ``SOURCE_HASH`` differs): it would test code that is not the code in the tree.

The calibration has one source of truth, :class:`~controller.core.params.ControllerParams`;
:func:`param_values` flattens it in the order of the C struct ``abs_core_params_t``
(:data:`PARAM_FIELDS`, checked against the extension's own table), ``Core.params`` turns it into what the
backend's ``step`` takes, and ``python -m controller.core.gen_params`` writes the same values into the
board's ``const`` header.

This module is host-side glue, not part of the port (tests/test_core_alloc.py keeps the step's modules
from importing it).
"""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType
from typing import Any, Final

from common.extensions import default_backend, import_checked, sources_hash
from controller.core import step as py_step
from controller.core import types as py_types
from controller.core.params import ControllerParams

__all__ = ["BACKEND", "BACKEND_ENV", "BACKEND_REASON", "C_SOURCES", "PARAM_FIELDS", "Core", "available",
           "c_sources_hash", "core", "param_values", "resolve_backend", "unavailable_reason"]

#: C sources both extensions are built from; setup.py compiles their SHA-256 into them (``SOURCE_HASH``).
C_SOURCES: Final = ("_ccore.c", "c/abs_core.c", "c/abs_core.h", "c/abs_expf.c", "c/abs_expf.h")

#: Fields of ``abs_core_params_t`` in struct order, as attribute paths of a ControllerParams.
PARAM_FIELDS: Final = (
    "period_s", "c_lambda_per_s", "k_lambda_per_s2", "boundary_layer_per_s", "boundary_layer_knee_mps",
    "boundary_layer_max_factor", "voltage_min_v", "voltage_max_v", "brake_on_pressure_pa", "abs_on_speed_mps",
    "abs_off_speed_mps", "underbrake_slip_ratio", "max_pressure_pa", "max_accel_mps2", "max_speed_mps",
    "min_model_speed_mps", "valve_error_max_pa", "search_initial_slip", "search_min_slip", "search_max_slip",
    "search_drop_ratio", "search_drop_min", "search_track_ratio", "search_mu_min", "search_min_speed_mps",
    "release_slip_margin", "search_jump_ratio", "search_jump_min", "adaptive_on_speed_mps",
    "lowspeed_max_speed_mps", "lowspeed_reapply_ratio", "lowspeed_floor_ratio", "lowspeed_pressure_gain",
    "lowspeed_entry_ratio",
    "ideal_sensing", "rear_select_low",
    "road.target_slip", "road.c1", "road.c2", "road.c3",
    "plant.wheel_radius_m", "plant.g_mps2", "plant.l_front_m", "plant.l_rear_m", "plant.h_cg_m",
    "plant.brake_gain_nm_per_pa", "plant.valve_gain_pa_per_v", "plant.valve_offset_pa", "plant.eta_b",
    "derived.load_k", "derived.gain_num", "derived.f_pressure", "derived.f_load", "derived.reach_scale",
    "derived.max_step_v", "derived.w_max_radps", "derived.decay", "derived.inv_one_minus_decay",
    "derived.valve_k", "derived.ref_k", "derived.obs_l1", "derived.obs_l2_i", "derived.inv_inertia",
    "derived.age_angle_rad", "derived.underbrake_timeout_ticks", "derived.adaptive", "derived.mu_k",
    "derived.search_k", "derived.search_hold_ticks", "derived.inv_road_mu_peak", "derived.lowspeed_ramp_k",
    "derived.pitch_rad", "derived.now_max_radps", "derived.now_max_ticks", "derived.now_bound_tol_s",
    "derived.now_res_radps", "derived.now_torque_k", "derived.now_on",
)
#: Fields that are integers in C (uint8_t / uint32_t); all others are real_t.
INT_FIELDS: Final = frozenset({"ideal_sensing", "rear_select_low", "derived.underbrake_timeout_ticks",
                               "derived.adaptive",
                               "derived.search_hold_ticks", "derived.now_max_ticks", "derived.now_on"})

#: Environment variable that selects the default backend: ``auto`` (C if built), ``c`` or ``python``.
BACKEND_ENV: Final = "ABS_CORE_BACKEND"
_CHOICES: Final = ("auto", "c", "python")
_MODULES: Final = {"c": "controller.core._ccore", "c_f32": "controller.core._ccore_f32"}


def param_values(p: ControllerParams) -> tuple[float | int, ...]:
    """The calibration flattened in :data:`PARAM_FIELDS` order (bools as 0/1), what ``Params()`` takes."""
    out: list[float | int] = []
    for name in PARAM_FIELDS:
        obj: Any = p
        for part in name.split("."):
            obj = getattr(obj, part)
        out.append(int(obj) if name in INT_FIELDS else float(obj))
    return tuple(out)


def c_sources_hash(root: Path | None = None) -> str:
    """SHA-256 over :data:`C_SOURCES` below ``root`` (default: this package's folder), as in setup.py."""
    return sources_hash(root if root is not None else Path(__file__).resolve().parent, C_SOURCES)


def _import(name: str) -> tuple[ModuleType | None, str]:
    """The extension, or ``None`` and why not: not built, stale, or with other parameter fields."""
    modname = _MODULES[name]
    mod, why = import_checked(modname, c_sources_hash, "the compiled core")
    if mod is not None and tuple(getattr(mod, "PARAM_FIELDS", ())) != PARAM_FIELDS:
        return None, f"{modname}: its abs_core_params_t fields differ from backend.PARAM_FIELDS"
    return mod, why


_EXT: Final = {name: _import(name) for name in _MODULES}


def available(name: str = "c") -> bool:
    """True if the compiled backend ``name`` (``"c"`` or ``"c_f32"``) was built from these sources."""
    return _EXT[name][0] is not None


def unavailable_reason(name: str = "c") -> str:
    """Why the compiled backend ``name`` is not available (empty if it is)."""
    return _EXT[name][1]


def resolve_backend(backend: str | None = None) -> str:
    """``"c"``, ``"c_f32"`` or ``"python"`` for a requested backend (``None``: ``ABS_CORE_BACKEND``).

    ``auto`` picks C where it is built. Asking for a compiled backend where it is not raises ``RuntimeError``
    with the reason, rather than silently running the slow path.
    """
    want = (backend if backend is not None else os.environ.get(BACKEND_ENV, "auto")).strip().lower() or "auto"
    if want not in (*_CHOICES, "c_f32"):
        raise ValueError(f"core backend must be one of {', '.join(_CHOICES)} (or c_f32), got {want!r}")
    if want == "python":
        return "python"
    if want == "auto":
        return "c" if available("c") else "python"
    if not available(want):
        raise RuntimeError(_EXT[want][1])
    return want


@dataclass(frozen=True, slots=True)
class Core:
    """One backend's core: ``step(params(p), State(), Inputs(), Outputs())``, plus its batch step if compiled.

    ``Inputs`` / ``State`` / ``Outputs`` have the attributes of :mod:`controller.core.types` (the compiled
    ones are views of the C structs: per-wheel fields are memoryviews, assign their items). ``params``
    turns a :class:`ControllerParams` into what ``step`` reads (the Python core reads it as it is).
    ``real`` is ``"float64"`` or ``"float32"``; ``module`` the extension (``None`` for Python).
    """

    name: str
    step: Callable[[Any, Any, Any, Any], None]
    Inputs: Callable[[], Any]
    State: Callable[[], Any]
    Outputs: Callable[[], Any]
    params: Callable[[ControllerParams], Any]
    real: str
    module: ModuleType | None

    @property
    def compiled(self) -> bool:
        return self.module is not None


def _python_params(p: ControllerParams) -> ControllerParams:
    return p


_PYTHON: Final = Core("python", py_step.step, py_types.Inputs, py_types.State, py_types.Outputs,
                      _python_params, "float64", None)


def core(backend: str | None = None) -> Core:
    """The :class:`Core` of ``backend`` (see :func:`resolve_backend`)."""
    name = resolve_backend(backend)
    if name == "python":
        return _PYTHON
    mod = _EXT[name][0]
    assert mod is not None  # resolve_backend checked it

    def params(p: ControllerParams, _mod: ModuleType = mod) -> Any:
        return _mod.Params(param_values(p))

    return Core(name, mod.step, mod.Inputs, mod.State, mod.Outputs, params, mod.REAL, mod)


def _default() -> tuple[str, str]:
    return default_backend(resolve_backend, "core()",
                           "controller.core._ccore (the board's C, real_t = double)",
                           missing=_EXT["c"][1], env=BACKEND_ENV)


#: What ``core()`` without an argument uses in this process (``"c"``, ``"python"``, or ``"unavailable"``
#: when ``ABS_CORE_BACKEND`` asks for something it cannot have) and why. ``python -m bench.step`` prints both.
BACKEND, BACKEND_REASON = _default()
