"""The board's C core (controller/core/c/abs_core.c) against the Python reference (controller/core).

* double build (``controller.core._ccore``): bit for bit. Every output and every state word is compared as
  IEEE bits after every period (so NaN == NaN and -0.0 != 0.0), the C core fed exactly the inputs the
  Python core saw: the 18 paper runs (3 roads x 10/20/30 m/s, ideal and realistic sensing), the fault-table
  scenarios of ``bench.faults`` through the ECU node, and hypothesis-generated input sequences with NaN,
  +-inf and out-of-range values in every field, the state carried across steps.
* float32 build (``controller.core._ccore_f32``, the board's arithmetic): closed loop within 0.1 % of the
  stopping distance and 5e-4 of slip RMS on the 18 runs; for any input the command is finite, within
  +-350 V and within the slew step.
* the backend plumbing: built where a compiler is, the source-hash guard, ``ABS_CORE_BACKEND``, the
  parameter table shared with the extension.

The default run takes a few representative closed-loop runs; the full sets are marked ``slow`` (CI runs them).
"""

from __future__ import annotations

import ast
import math
import os
import shutil
import struct
import subprocess
import sys
import sysconfig
from array import array
from dataclasses import replace
from pathlib import Path
from typing import Any

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from bench.faults import CASES
from controller.core import backend
from controller.core.params import ROAD_CALIBRATIONS, ControllerParams, Road
from controller.core.types import Inputs, Outputs, State
from controller.runtime import EcuConfig, EcuNode
from plant_sim.plant import Plant, PlantCommand, PlantSample
from plant_sim.road import parse_road
from plant_sim.runtime import PlantRun, Scenario
from plant_sim.tyre import get_surface
from sim import codec_loop
from sim.offline import RunConfig, fill_inputs, run

HAVE_C = backend.available("c")
HAVE_F32 = backend.available("c_f32")
needs_c = pytest.mark.skipif(not HAVE_C, reason=backend.unavailable_reason("c"))
needs_f32 = pytest.mark.skipif(not HAVE_F32, reason=backend.unavailable_reason("c_f32"))
ROOT = Path(__file__).resolve().parents[1]
CORE_DIR = ROOT / "controller" / "core"

ROADS = ("dry_asphalt", "wet_asphalt", "wet_jennite")
SPEEDS = (10.0, 20.0, 30.0)
SENSINGS = ("ideal", "realistic")
PAPER_RUNS = [(r, v, s) for r in ROADS for v in SPEEDS for s in SENSINGS]
# One per road, both sensings, low and high speed: the default run; the other 15 are marked slow.
QUICK_RUNS = [("dry_asphalt", 20.0, "realistic"), ("wet_asphalt", 10.0, "ideal"),
              ("wet_jennite", 30.0, "realistic")]
QUICK_FAULTS = {"none (reference)", "WSS jump +40 rad/s FR", "pressure stuck FR", "amplifier short FR",
                "frame loss 30 % all frames"}


def _runs(runs: list[tuple[str, float, str]], quick: list[tuple[str, float, str]]) -> list[Any]:
    return [pytest.param(*r, id=f"{r[0]}-{r[1]:.0f}-{r[2]}", marks=() if r in quick else pytest.mark.slow)
            for r in runs]


# ------------------------------------------------------------------------------------------------ helpers

def _fields(cls: type) -> tuple[str, ...]:
    return tuple(cls.__slots__)  # type: ignore[attr-defined]


def bits(x: float) -> bytes:
    """IEEE bits of ``x`` (real_t widened to double exactly); every NaN maps to one pattern.

    IEEE 754 leaves the sign and payload of a NaN result unspecified, and a compiler may swap the operands
    of a commutative operation (x86 then propagates the other NaN): NaN equals NaN here, nothing else is
    relaxed (-0.0 != 0.0).
    """
    return b"NaN" if x != x else struct.pack("<d", x)


def snapshot(obj: Any, names: tuple[str, ...]) -> dict[str, Any]:
    """Every field as exact bits (floats, see :func:`bits`) or ints."""
    out: dict[str, Any] = {}
    for name in names:
        v = getattr(obj, name)
        if isinstance(v, float):
            out[name] = bits(v)
        elif isinstance(v, int):
            out[name] = v
        else:
            out[name] = tuple(bits(x) if isinstance(x, float) else x for x in v)
    return out


def assert_same(py: Any, c: Any, names: tuple[str, ...], where: str) -> None:
    a, b = snapshot(py, names), snapshot(c, names)
    if a != b:
        bad = [n for n in names if a[n] != b[n]]
        n = bad[0]
        raise AssertionError(f"{where}: {bad} differ, first {n}: python {a[n]!r} != c {b[n]!r}")


def copy_inputs(src: Any, dst: Any, conv: Any = float) -> None:
    for name in _fields(Inputs):
        v = getattr(src, name)
        if isinstance(v, float):
            setattr(dst, name, conv(v))
        elif isinstance(v, int):
            setattr(dst, name, v)
        else:
            view = getattr(dst, name)
            for i in range(4):
                view[i] = conv(v[i]) if isinstance(v[i], float) else v[i]


def to_f32(x: float) -> float:
    """IEEE conversion to float (finite values beyond FLT_MAX become +-inf, as a C cast does)."""
    try:
        return struct.unpack("<f", struct.pack("<f", x))[0]
    except OverflowError:
        return math.copysign(math.inf, x)


def f32_ulp(x: float) -> float:
    """Unit in the last place of ``x`` as a normal float32."""
    return math.ldexp(1.0, math.frexp(x)[1] - 24)


class Shadow:
    """A compiled core stepped on the inputs the Python core saw, compared word for word after each step."""

    def __init__(self, params: ControllerParams, name: str = "c") -> None:
        self.core = backend.core(name)
        self.params = self.core.params(params)
        self.state, self.inputs, self.out = self.core.State(), self.core.Inputs(), self.core.Outputs()
        self.steps = 0

    def step_and_compare(self, inp: Inputs, st_py: State, out_py: Outputs, where: str) -> None:
        copy_inputs(inp, self.inputs)
        self.core.step(self.params, self.state, self.inputs, self.out)
        self.steps += 1
        assert_same(out_py, self.out, _fields(Outputs), f"{where}, step {self.steps}: outputs")
        assert_same(st_py, self.state, _fields(State), f"{where}, step {self.steps}: state")


def lockstep_run(road: str, v0: float, sensing: str, target_mode: str = "paper",
                 select_low: bool = False) -> int:
    """The sim.offline closed loop driven by the Python core, the C core shadowing it; returns periods.

    ``road`` in the text form of plant_sim.road (segments, split-mu); paper mode is told its first surface.
    """
    cfg = RunConfig(parse_road(road), v0, sensing=sensing, record=False)
    p = replace(cfg.controller_params(), target_mode=target_mode, rear_select_low=select_low)
    plant = Plant(cfg.plant, cfg.surface, v0, cfg.maneuver, period_s=p.period_s, seed=cfg.seed,
                  ideal_sensors=sensing == "ideal")
    py = backend.core("python")
    inp, out, st_ = Inputs(), Outputs(), State()
    shadow = Shadow(p)
    sample, cmd = PlantSample(), PlantCommand()
    k = 0
    while not plant.stopped and k < 60_000:
        plant.sample(sample)
        fill_inputs(sample, inp, sensing == "ideal")
        py.step(p, st_, inp, out)
        shadow.step_and_compare(inp, st_, out, f"{road} {v0} m/s {sensing}")
        for i in range(4):
            cmd.voltage_v[i] = out.voltage_v[i]
            cmd.modulate[i] = out.modulate[i] != 0
        plant.step(cmd)
        k += 1
    assert plant.stopped
    return k


# ------------------------------------------------------------------------------------------------ plumbing

def test_extension_is_built_where_a_compiler_and_headers_exist() -> None:
    """``pip install -e .`` builds both core extensions on a machine with gcc and Python.h (as CI has), from
    the sources in this tree (a quietly failed rebuild would leave an old one: it must not count as built)."""
    headers = Path(sysconfig.get_paths()["include"], "Python.h")
    if shutil.which("gcc") is None or not headers.exists():
        pytest.skip("no gcc or no Python headers: the Python core is expected here")
    assert HAVE_C, backend.unavailable_reason("c")
    assert HAVE_F32, backend.unavailable_reason("c_f32")
    from controller.core import _ccore, _ccore_f32

    assert _ccore.SOURCE_HASH == _ccore_f32.SOURCE_HASH == backend.c_sources_hash()
    assert (_ccore.REAL, _ccore_f32.REAL) == ("float64", "float32")


def test_setup_hashes_the_same_sources_as_the_backend() -> None:
    tree = ast.parse((ROOT / "setup.py").read_text())
    consts = {t.id: ast.literal_eval(node.value) for node in tree.body if isinstance(node, ast.Assign)
              for t in node.targets if isinstance(t, ast.Name) and t.id == "CORE_C_SOURCES"}
    assert consts["CORE_C_SOURCES"] == backend.C_SOURCES


@needs_c
def test_a_stale_build_is_refused_with_the_reason(tmp_path: Path) -> None:
    """The built extension next to C sources it was not built from: the Python core runs and says why."""
    from controller.core import _ccore

    shutil.copytree(ROOT / "controller", tmp_path / "controller",
                    ignore=shutil.ignore_patterns("__pycache__"))
    pkg = tmp_path / "controller" / "core"
    assert Path(_ccore.__file__).name in {p.name for p in pkg.iterdir()}
    with (pkg / "c" / "abs_core.c").open("a") as fh:
        fh.write("/* an edit that was never compiled */\n")
    probe = (f"import controller.core.backend as b; assert b.__file__.startswith({str(pkg)!r}); "
             "print(b.BACKEND); print(b.BACKEND_REASON)")
    env = {**os.environ, "PYTHONPATH": str(tmp_path), "ABS_CORE_BACKEND": "auto"}
    res = subprocess.run([sys.executable, "-c", probe], cwd=tmp_path, env=env, capture_output=True, text=True,
                         timeout=120)
    assert res.returncode == 0, res.stderr
    name, reason = res.stdout.strip().splitlines()
    assert name == "python" and "stale" in reason and "pip install -e ." in reason
    env["ABS_CORE_BACKEND"] = "c"
    forced = subprocess.run([sys.executable, "-c", "import controller.core.backend as b; b.core()"],
                            cwd=tmp_path, env=env, capture_output=True, text=True, timeout=120)
    assert forced.returncode != 0 and "RuntimeError" in forced.stderr and "stale" in forced.stderr


@pytest.mark.parametrize(("env", "want"), [("python", "python"), ("auto", "c" if HAVE_C else "python"),
                                           ("", "c" if HAVE_C else "python"), ("fortran", "unavailable")])
def test_abs_core_backend_selects_the_default(env: str, want: str) -> None:
    probe = "import controller.core.backend as b; print(b.BACKEND); print(b.BACKEND_REASON)"
    res = subprocess.run([sys.executable, "-c", probe], env={**os.environ, "ABS_CORE_BACKEND": env},
                         capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr
    name, reason = res.stdout.strip().splitlines()
    assert name == want and reason
    if env == "python":
        assert "ABS_CORE_BACKEND=python" in reason


def test_resolve_backend_refuses_what_it_cannot_give(monkeypatch: pytest.MonkeyPatch) -> None:
    with pytest.raises(ValueError, match="one of"):
        backend.resolve_backend("fortran")
    monkeypatch.setitem(backend._EXT, "c", (None, "controller.core._ccore is not built (test)"))
    assert backend.resolve_backend("auto") == "python"
    with pytest.raises(RuntimeError, match="not built"):
        backend.core("c")


@needs_c
@pytest.mark.parametrize("name", ["c", pytest.param("c_f32", marks=needs_f32)])
def test_parameter_table_is_the_extension_s(name: str) -> None:
    """The Python order of abs_core_params_t is the C one; Params stores what it is given (float rounded)."""
    mod = backend.core(name).module
    assert mod is not None
    assert mod.PARAM_FIELDS == backend.PARAM_FIELDS
    size, rows = mod.layout()["params"]
    assert tuple(r[0] for r in rows) == backend.PARAM_FIELDS
    assert [r[1] for r in rows] == sorted(r[1] for r in rows) and size >= rows[-1][1]
    for road in Road:
        if road not in ROAD_CALIBRATIONS:
            continue
        p = replace(ControllerParams().for_road(road), ideal_sensing=road == Road.WET_ASPHALT)
        values = backend.param_values(p)
        stored = mod.Params(values).values()
        conv = to_f32 if name == "c_f32" else float
        want = tuple(v if isinstance(v, int) else conv(v) for v in values)
        assert snapshot_tuple(stored) == snapshot_tuple(want)
    with pytest.raises(ValueError, match="values"):
        mod.Params(values[:-1])


def snapshot_tuple(values: tuple[float | int, ...]) -> tuple[Any, ...]:
    return tuple(bits(v) if isinstance(v, float) else v for v in values)


@needs_c
def test_c_structs_have_the_reference_s_fields_and_refuse_rebinding_arrays() -> None:
    c = backend.core("c")
    for py_cls, c_cls in ((Inputs, c.Inputs), (State, c.State), (Outputs, c.Outputs)):
        obj, ref = c_cls(), py_cls()
        assert snapshot(obj, _fields(py_cls)) == snapshot(ref, _fields(py_cls))  # both start at zero
        assert {n for n in dir(obj) if not n.startswith("_")} == set(_fields(py_cls))
    inp = c.Inputs()
    inp.wheel_speed_radps[2] = 12.5
    inp.pressure_valid[1] = 1
    assert list(inp.wheel_speed_radps) == [0.0, 0.0, 12.5, 0.0] and list(inp.pressure_valid) == [0, 1, 0, 0]
    with pytest.raises(AttributeError, match="assign its items"):
        inp.wheel_speed_radps = array("d", [1.0] * 4)
    with pytest.raises(OverflowError):
        inp.accel_valid = 256
    with pytest.raises(TypeError):
        c.step(ControllerParams(), c.State(), inp, c.Outputs())  # the C step takes its own Params
    with pytest.raises(TypeError):
        c.step(c.params(ControllerParams()), State(), inp, c.Outputs())
    assert c.module is not None
    with pytest.raises(ValueError, match="never filled"):
        c.step(c.module.Params.__new__(c.module.Params), c.State(), inp, c.Outputs())


# ---------------------------------------------------------------------------------------------- double parity

@needs_c
@pytest.mark.parametrize(("road", "v0", "sensing"), _runs(PAPER_RUNS, QUICK_RUNS))
def test_double_build_is_bit_identical_over_the_paper_runs(road: str, v0: float, sensing: str) -> None:
    assert lockstep_run(road, v0, sensing) > 500


@needs_c
@pytest.mark.parametrize(("road", "v0", "sensing"), [
    ("wet_jennite,dry_asphalt@12", 20.0, "realistic"),  # the peak search follows a surface change
    ("dry_asphalt|wet_jennite", 12.0, "ideal"),  # split-mu
    ("snow", 8.0, "realistic"),
    # lock releases held from the first tone-ring edge, then the low-speed re-apply (step.lock_release)
    ("dry_asphalt", 4.5, "realistic"),
    ("wet_jennite", 3.0, "realistic"),  # armed below abs_on_speed_mps (adaptive_on_speed_mps)
])
def test_double_build_is_bit_identical_in_adaptive_mode(road: str, v0: float, sensing: str) -> None:
    """The friction estimate, the peak search and the nominal curve that follows it, and the lock release, in
    C and Python alike."""
    assert lockstep_run(road, v0, sensing, "adaptive") > 500


@needs_c
@pytest.mark.parametrize("mode", ["paper", "adaptive"])
def test_double_build_is_bit_identical_with_rear_select_low(mode: str) -> None:
    """The rear axle's lower command on both rear wheels (split-mu: the high-mu rear follows the low-mu)."""
    assert lockstep_run("dry_asphalt|wet_jennite", 12.0, "realistic", mode, select_low=True) > 500


@needs_c
@pytest.mark.parametrize(("name", "faults"),
                         [pytest.param(n, f, id=n, marks=() if n in QUICK_FAULTS else pytest.mark.slow)
                          for n, f in CASES])
def test_double_build_is_bit_identical_through_the_node_under_faults(name: str, faults: tuple) -> None:
    """bench.faults' cases through EcuNode (shell, supervisor, validity flags) on the Python core, the C core
    shadowing every step the node's core made, on exactly the inputs the node gave it."""
    shadow: list[Shadow] = []
    stepped = 0

    def obs(k: int, node: EcuNode, pr: PlantRun) -> None:
        nonlocal stepped
        if not node.started:
            return
        if not shadow:
            shadow.append(Shadow(node.params))
        shadow[0].step_and_compare(node.shell.inputs, node.state, node.out, f"{name} period {k}")
        stepped += 1

    scenario = Scenario(road="dry_asphalt", sensing="realistic", initial_speed_mps=25.0, seed=1,
                        faults=faults)
    codec_loop.run(scenario, EcuConfig(period_s=scenario.period_s, core_backend="python"), observer=obs)
    assert stepped > 500


# Inputs: in range, out of range, non-finite and extremes, in every field.
_ANY = st.one_of(st.floats(allow_nan=True, allow_infinity=True),
                 st.sampled_from([0.0, -0.0, math.nan, -math.nan, math.inf, -math.inf, 1e308, -1e308,
                                  5e-324]))
_SPEED = st.one_of(st.floats(-5.0, 320.0), _ANY)  # rad/s; the plausible maximum is 300
_PRESSURE = st.one_of(st.floats(-1e5, 5e7), _ANY)  # Pa; full scale 4e7
_ACCEL = st.one_of(st.floats(-40.0, 40.0), _ANY)
_RATE = st.one_of(st.floats(-100.0, 100.0), _ANY)
_TRUE_SPEED = st.one_of(st.floats(-5.0, 100.0), _ANY)
_FLAG = st.sampled_from([0, 1, 1, 1, 2])
_PERIOD = st.fixed_dictionaries({
    "wheel_speed_radps": st.lists(_SPEED, min_size=4, max_size=4),
    "brake_pressure_pa": st.lists(_PRESSURE, min_size=4, max_size=4),
    "stack_voltage_v": st.lists(_ANY, min_size=4, max_size=4),
    "true_slip_rate_per_s": st.lists(_RATE, min_size=4, max_size=4),
    "wheel_speed_valid": st.lists(_FLAG, min_size=4, max_size=4),
    "pressure_valid": st.lists(_FLAG, min_size=4, max_size=4),
    "accel_mps2": _ACCEL, "master_pressure_pa": _PRESSURE, "true_speed_mps": _TRUE_SPEED,
    "accel_valid": _FLAG, "master_valid": _FLAG, "pedal_pressed": _FLAG, "truth_valid": _FLAG,
})
_PARAMS = st.builds(
    lambda road, ideal, valve, timeout, select_low, mode: replace(
        ControllerParams().for_road(road), ideal_sensing=ideal, valve_error_filter_s=valve,
        underbrake_timeout_s=timeout, rear_select_low=select_low, target_mode=mode),
    st.sampled_from([Road.DRY_ASPHALT, Road.WET_ASPHALT, Road.WET_JENNITE]), st.booleans(),
    st.sampled_from([0.0, 0.03]), st.sampled_from([0.0, 0.003, 0.25]), st.booleans(),
    st.sampled_from(["paper", "adaptive"]))  # adaptive: the peak search, lock release, tone_ring_now
SETTINGS = settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def _load(inp: Any, values: dict[str, Any], conv: Any = float) -> None:
    for name, v in values.items():
        if isinstance(v, list):
            view = getattr(inp, name)
            for i in range(4):
                view[i] = conv(v[i]) if isinstance(v[i], float) else v[i]
        else:
            setattr(inp, name, conv(v) if isinstance(v, float) else v)


@needs_c
@SETTINGS
@given(_PARAMS, st.lists(_PERIOD, min_size=1, max_size=40))
def test_double_build_is_bit_identical_on_any_input_sequence(p: ControllerParams,
                                                             periods: list[dict]) -> None:
    """Generated sequences (state carried across steps; the first periods often brake with ABS armed)."""
    py = backend.core("python")
    st_, inp, out = State(), Inputs(), Outputs()
    shadow = Shadow(p)
    for k, values in enumerate(periods):
        _load(inp, values)
        py.step(p, st_, inp, out)
        shadow.step_and_compare(inp, st_, out, f"period {k}")


@needs_c
def test_double_build_is_bit_identical_through_hand_back_and_resume() -> None:
    """A wheel under-braked long enough to be handed back, then locked again (resumes): the tick counter."""
    p = ControllerParams().for_road(Road.DRY_ASPHALT)
    py = backend.core("python")
    st_, inp, out = State(), Inputs(), Outputs()
    shadow = Shadow(p)
    seen = set()
    for k in range(900):
        for i in range(4):
            inp.wheel_speed_valid[i] = inp.pressure_valid[i] = 1
            # wheel 0 free rolling at a low pressure (under-braked), the others at target slip
            slip = 0.0 if (i == 0 and k < 500) else (0.6 if i == 0 else 0.2)
            inp.wheel_speed_radps[i] = 20.0 * (1.0 - slip) / 0.3
            inp.brake_pressure_pa[i] = 5e5 if i == 0 else 60e5
        inp.accel_mps2, inp.accel_valid = -1.0, 1
        inp.master_pressure_pa, inp.master_valid, inp.pedal_pressed = 100e5, 1, 1
        py.step(p, st_, inp, out)
        shadow.step_and_compare(inp, st_, out, f"period {k}")
        seen.add((st_.handed_back[0], out.abs_active[0]))
    assert (1, 0) in seen and (0, 1) in seen  # handed back, and active again after the lock


# ------------------------------------------------------------------------------------------------ float32

@needs_f32
@pytest.mark.parametrize(("road", "v0", "sensing"), _runs(PAPER_RUNS, QUICK_RUNS))
def test_float32_build_stays_within_tolerance_over_the_paper_runs(road: str, v0: float, sensing: str) -> None:
    """Closed loop on the board's arithmetic: distance within 0.1 %, slip RMS within 5e-4 of the reference."""
    ref = run(RunConfig(get_surface(road), v0, sensing=sensing, core_backend="python"))
    f32 = run(RunConfig(get_surface(road), v0, sensing=sensing, core_backend="c_f32"))
    assert ref.stopped and f32.stopped
    assert abs(f32.stop_distance_m - ref.stop_distance_m) <= 1e-3 * ref.stop_distance_m
    for a, b in zip(f32.slip_rms, ref.slip_rms, strict=True):
        assert abs(a - b) <= 5e-4


@needs_f32
@SETTINGS
@given(_PARAMS, st.lists(_PERIOD, min_size=1, max_size=40))
def test_float32_command_is_finite_limited_and_slew_limited_for_any_input(p: ControllerParams,
                                                                           periods: list[dict]) -> None:
    c = backend.core("c_f32")
    cp = c.params(p)
    max_step = to_f32(p.derived.max_step_v)
    tol = f32_ulp(p.voltage_max_v)  # one float rounding of prev + max_step
    st_, inp, out = c.State(), c.Inputs(), c.Outputs()
    prev = [0.0] * 4
    for values in periods:
        _load(inp, values, to_f32)
        c.step(cp, st_, inp, out)
        for i in range(4):
            v = out.voltage_v[i]
            assert math.isfinite(v) and p.voltage_min_v <= v <= p.voltage_max_v
            assert abs(v - prev[i]) <= max_step + tol
            prev[i] = v


@needs_f32
def test_own_expf_is_accurate_and_handles_special_values() -> None:
    from controller.core import _ccore_f32

    expf = _ccore_f32.expf
    worst = 0.0
    x = -87.0
    while x < 88.0:
        xf = to_f32(x)
        want = math.exp(xf)
        got = expf(xf)
        worst = max(worst, abs(got - want) / f32_ulp(want))
        x += 0.0173
    assert worst <= 2.0
    assert expf(0.0) == 1.0 and expf(-math.inf) == 0.0 and expf(math.inf) == math.inf
    assert math.isnan(expf(math.nan)) and expf(100.0) == math.inf and expf(-120.0) == 0.0
    assert 0.0 < expf(-100.0) < 1.2e-38  # subnormal range


# ------------------------------------------------------------------------------------------------ node

def test_ecu_node_runs_the_selected_backend(core: backend.Core) -> None:
    node = EcuNode(EcuConfig(core_backend=core.name, ecu_backend="python"))  # the C node runs its own core
    assert node.core is core or node.core.name == core.name
    assert type(node.state) is core.State and type(node.out) is core.Outputs
    assert type(node.shell.inputs) is core.Inputs


# ------------------------------------------------------------------------------------------------ sanitizers

def _sanitizer_runtime(name: str) -> str | None:
    out = subprocess.run(["gcc", f"-print-file-name={name}"], capture_output=True, text=True).stdout.strip()
    return out if out and Path(out).is_absolute() and Path(out).exists() else None


# The generated-input, struct-view and batch-buffer tests (the closed-loop runs add time, not coverage of the
# extension's memory handling; subprocess and stale-build tests do not run the sanitized build).
ASAN_SELECTION = "not stale and not selects_the_default and not paper_runs and not under_faults"


@needs_c
@pytest.mark.slow
def test_c_core_is_clean_under_asan_and_ubsan(tmp_path: Path) -> None:
    """Rebuild both core extensions with AddressSanitizer + UndefinedBehaviorSanitizer and rerun the parity,
    batch and backend tests on them: any out-of-bounds access (struct views, batch buffers) or undefined
    conversion the generated inputs provoke aborts the run (``-fno-sanitize-recover``)."""
    asan, ubsan = _sanitizer_runtime("libasan.so"), _sanitizer_runtime("libubsan.so")
    if shutil.which("gcc") is None or asan is None or ubsan is None:
        pytest.skip("gcc with libasan and libubsan is needed")
    shutil.copytree(ROOT / "controller", tmp_path / "controller",
                    ignore=shutil.ignore_patterns("*.so", "__pycache__"))
    pkg = tmp_path / "controller" / "core"
    suffix = sysconfig.get_config_var("EXT_SUFFIX")
    digest = backend.c_sources_hash(pkg)
    f32 = ["-DABS_CORE_REAL_FLOAT", str(pkg / "c" / "abs_expf.c")]
    for name, extra in (("_ccore", []), ("_ccore_f32", f32)):
        cmd = ["gcc", "-shared", "-fPIC", "-O1", "-g", "-fno-omit-frame-pointer",
               "-fsanitize=address,undefined", "-fno-sanitize-recover=undefined", "-ffp-contract=off",
               "-I", str(pkg), f'-DABS_CCORE_SOURCE_HASH="{digest}"', "-I", sysconfig.get_paths()["include"],
               str(pkg / "_ccore.c"), str(pkg / "c" / "abs_core.c"), *extra,
               "-o", str(pkg / f"{name}{suffix}"), "-lm"]
        subprocess.run(cmd, check=True, capture_output=True, timeout=300)
    env = {**os.environ, "LD_PRELOAD": f"{asan}:{ubsan}", "ASAN_OPTIONS": "detect_leaks=0:abort_on_error=1",
           "PYTHONPATH": str(tmp_path), "ABS_CORE_BACKEND": "c"}
    where = subprocess.run([sys.executable, "-c", "import controller.core.backend as b; print(b.__file__); "
                            "print(b.available('c') and b.available('c_f32'))"], cwd=tmp_path, env=env,
                           capture_output=True, text=True, timeout=120)
    assert where.returncode == 0, where.stderr[-2000:]
    path, ok = where.stdout.split()
    assert path.startswith(str(pkg)) and ok == "True"
    tests = [str(ROOT / "tests" / "test_core_backends.py"), str(ROOT / "tests" / "test_batch.py")]
    res = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "-x", *tests, "-m",
                          "not slow", "-k", ASAN_SELECTION], cwd=tmp_path, env=env,
                         capture_output=True, text=True, timeout=900)
    assert res.returncode == 0, (res.stdout[-3000:], res.stderr[-3000:])  # a sanitizer report aborts
    summary = res.stdout.strip().splitlines()[-1]
    assert " failed" not in summary and int(summary.split(" passed")[0].split()[-1]) >= 12, summary


# ------------------------------------------------------------------------------------------------ behaviour

@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf, 1e9], ids=["nan", "inf", "-inf", "huge"])
@pytest.mark.parametrize("field", ["wheel_speed_radps", "brake_pressure_pa"])
def test_a_bad_reading_does_not_stay_in_the_observer(core: backend.Core, field: str, bad: float) -> None:
    """One implausible reading of wheel 1 (valid flag still set): the observer holds through it, so once
    the readings are good again the wheel's slip rate and the state are finite and ABS controls it."""
    p = ControllerParams().for_road(Road.DRY_ASPHALT)
    cp, st_, inp, out = core.params(p), core.State(), core.Inputs(), core.Outputs()
    for k in range(400):
        for i in range(4):
            inp.wheel_speed_valid[i] = inp.pressure_valid[i] = 1
            inp.wheel_speed_radps[i] = 20.0 * 0.8 / 0.3
            inp.brake_pressure_pa[i] = 60e5
        if k == 100:
            getattr(inp, field)[1] = bad
        inp.accel_mps2, inp.accel_valid = -8.0, 1
        inp.master_pressure_pa, inp.master_valid, inp.pedal_pressed = 100e5, 1, 1
        core.step(cp, st_, inp, out)
        if k == 100:
            assert out.abs_active[1] == 0 and out.voltage_v[1] == st_.voltage_v[1]  # the bad wheel passes
    assert all(math.isfinite(x) for x in (*st_.omega_hat_radps, *st_.torque_hat_nm, *out.slip_rate_per_s))
    assert list(out.abs_active) == [1, 1, 1, 1]
