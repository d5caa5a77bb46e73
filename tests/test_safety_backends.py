"""The two forms of the ECU's safety logic give the same bits (docs/porting.md, "The safety port").

The Python package :mod:`controller.safety` is the reference, ``controller/safety/c`` its port for the board
(:mod:`controller.safety._csafety` on the host, ``real_t`` = double). Both are driven with the same inputs and
every output and state word is compared after every frame and every period:

* open loop, records in and out: generated frame streams (E2E statuses of every kind, SNA flags, signal
  values in and out of range, NaN and +-inf, jumps and gaps, deadline misses, stalls, internal errors) fed
  to the receive checker, the per-frame monitors and the supervisor of each backend;
* closed loop: the whole node (:class:`controller.node.EcuNode`) in the codec loop against the plant, once per
  safety backend, with faults injected; the node's frames and the safety state compared every period.

The behaviour tests (test_safety.py, test_supervision_spec.py, test_fault_kinds.py, test_watchdog.py) run on
both backends through the ``safety_backend`` fixture (tests/conftest.py).
"""

from __future__ import annotations

import math
import os
import random
import shutil
import struct
import subprocess
import sys
import sysconfig
from array import array
from pathlib import Path
from typing import Any, ClassVar

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from controller import ecu_backend
from controller.core import backend as core_backend
from controller.core.params import ControllerParams, Road
from controller.core.types import Inputs
from controller.node import EcuConfig, EcuNode
from controller.safety import backend
from controller.safety.rx import N_SLOTS, timeout_for_cycle_s
from dbc.codes import E2EStatus
from plant_sim.faults import FaultSpec
from plant_sim.runtime import Scenario
from sim import codec_loop

pytestmark = pytest.mark.skipif(not backend.available(), reason=backend.unavailable_reason())

ROOT = Path(__file__).resolve().parents[1]
MS = 1_000_000
STATUSES = [int(s) for s in E2EStatus]
#: DBC cycle times of the receive slots (shell order), for realistic timeouts
CYCLES_S = (0.001, 0.001, 0.001, 0.001, 0.010, 0.100, 0.100, 0.001, 0.001)


# ------------------------------------------------------------------------------------------ comparison
def _canon(v: Any) -> Any:
    """Bits of a value: floats by their IEEE bytes (NaN == NaN, -0.0 != 0.0), arrays and struct views by
    their bytes (same item format and values), other sequences item by item."""
    if isinstance(v, array | memoryview):
        return v.tobytes()
    if isinstance(v, bool):
        return int(v)
    if isinstance(v, float):
        return struct.pack("<d", v)
    if isinstance(v, int):
        return v
    return [_canon(x) for x in v]


#: C fields of the DTC memory that the reference keeps in its entry table instead of arrays
_FROM_ENTRIES = {
    "n_entries": lambda d: len(d.entries),
    "kind": lambda d: [int(e.kind) for e in d.entries],
    "index": lambda d: [e.index for e in d.entries],
    "number": lambda d: [e.number for e in d.entries],
}


def _py_attr(obj: Any, name: str) -> Any:
    if hasattr(obj, name):
        return getattr(obj, name)
    if hasattr(obj, "_" + name):
        return getattr(obj, "_" + name)
    return _FROM_ENTRIES[name](obj)


def _mro_fields(c_obj: Any) -> list[str]:
    """The struct fields of a C view (the getset descriptors of its extension type)."""
    for t in type(c_obj).__mro__:
        if t.__module__ == "controller.safety._csafety":
            return [n for n, d in vars(t).items() if type(d).__name__ == "getset_descriptor"
                    and n not in ("monitors", "dtcs", "modes")]
    raise AssertionError(f"{type(c_obj)} is not a view of the C safety structs")


def state_words(py: Any, c: Any) -> dict[str, tuple[Any, Any]]:
    """Every field of a C struct view paired with the reference's attribute of the same name."""
    out = {}
    for name in _mro_fields(c):
        ref, port = _py_attr(py, name), getattr(c, name)
        if isinstance(port, memoryview) and isinstance(ref, list):  # an entry-table column of the reference
            ref = array(port.format, ref)
        out[name] = (_canon(ref), _canon(port))
    return out


def assert_same(where: str, py: Any, c: Any) -> None:
    diff = {k: v for k, v in state_words(py, c).items() if v[0] != v[1]}
    assert not diff, f"{where}: {type(c).__name__} differs in {sorted(diff)}: {diff}"


def assert_same_supervisor(where: str, py: Any, c: Any) -> None:
    assert_same(where, py.dtcs, c.dtcs)
    assert_same(where, py.monitors, c.monitors)
    assert_same(where, py.modes, c.modes)
    assert_same(where, py, c)  # internal_error, stall_armed


def test_the_extension_is_built_from_the_tree() -> None:
    mod = backend.safety("c").module
    assert backend.c_sources_hash() == mod.SOURCE_HASH
    assert tuple(mod.PARAM_FIELDS) == backend.PARAM_FIELDS
    assert mod.REAL == "float64"


def test_backend_is_reported_and_explicit_c_is_honoured(monkeypatch: pytest.MonkeyPatch) -> None:
    assert backend.BACKEND in ("c", "python") and backend.BACKEND_REASON
    monkeypatch.setenv(backend.BACKEND_ENV, "python")
    assert EcuNode(EcuConfig()).safety_impl.name == "python"
    assert EcuNode(EcuConfig(safety_backend="c", ecu_backend="python")).safety_impl.name == "c"
    with pytest.raises(ValueError, match="safety backend"):
        backend.resolve_backend("fortran")


def test_the_c_fault_table_is_the_reference_table() -> None:
    py = backend.safety("python").Supervisor(ControllerParams())
    c = backend.safety("c").Supervisor(ControllerParams())
    assert_same_supervisor("start-up", py, c)
    assert [e.number for e in py.entries] == list(c.dtcs.number)
    assert [int(e.kind) for e in py.entries] == list(c.dtcs.kind)
    assert [e.index for e in py.entries] == list(c.dtcs.index)


# ------------------------------------------------------------------------------------------ open loop
def _valid_flags(sig: Any) -> tuple[Any, ...]:
    """The core's validity flags (int8 in the Python Inputs, uint8 in the compiled core's: compare values)."""
    return list(sig.wheel_speed_valid), list(sig.pressure_valid), sig.accel_valid, sig.master_valid


class Pair:
    """The same records on both backends: receive checker, signal status, supervisor, inputs, outputs."""

    def __init__(self, params: ControllerParams, c_inputs: str) -> None:
        timeouts = [timeout_for_cycle_s(c) for c in CYCLES_S]
        self.sides = []
        for name in ("python", "c"):
            s = backend.safety(name)
            compiled = name == "c" and c_inputs == "compiled_core"
            sig = core_backend.core("c").Inputs() if compiled else Inputs()
            self.sides.append((s, s.RxChecker(timeouts), s.RxStatus(), s.Supervisor(params, N_SLOTS),
                               s.SafetyInputs(), s.SafetyOutputs(), sig))

    def each(self) -> list[tuple[Any, ...]]:
        return self.sides

    def compare_frame(self, where: str) -> None:
        """What a frame changes: the receive records and the per-frame monitors' state."""
        (_, pck, prx, psup, *_), (_, cck, crx, csup, *_) = self.sides
        assert_same(where, pck, cck)
        assert_same(where, prx, crx)
        assert_same(where, psup.monitors, csup.monitors)

    def compare(self, where: str) -> None:
        (_, pck, prx, psup, _, pout, psig), (_, cck, crx, csup, _, cout, csig) = self.sides
        assert_same(where, pck, cck)
        assert_same(where, prx, crx)
        assert_same(where, pout, cout)
        assert_same_supervisor(where, psup, csup)
        assert _valid_flags(psig) == _valid_flags(csig), where


def _value(rng: random.Random, nominal: float, spread: float, wild: float) -> float:
    u = rng.random()
    if u < wild:
        return rng.choice([math.nan, math.inf, -math.inf, -nominal, 10.0 * nominal + 1e6, 0.0, -0.0])
    if u < 2.0 * wild:
        return nominal + rng.uniform(-20.0, 20.0) * spread  # a jump
    return nominal + rng.uniform(-1.0, 1.0) * spread


def drive(pair: Pair, seed: int, periods: int, bad: float) -> None:
    """``periods`` of generated traffic; ``bad``: share of non-OK statuses / SNA / wild values."""
    rng = random.Random(seed)
    ws = [60.0, 60.0, 60.0, 60.0]
    misses = stalls = 0
    for k in range(periods):
        now = k * MS + rng.choice((0, 0, 0, 1, 250_000, -1))
        if rng.random() < 0.002:
            now += rng.randint(1, 60) * MS  # a gap: timeouts, stale jump references
        for slot in range(N_SLOTS):
            if rng.random() > (0.8 if CYCLES_S[slot] <= 0.001 else 0.1):
                continue
            status = int(E2EStatus.OK) if rng.random() > bad else rng.choice(STATUSES)
            for i in range(4):
                if rng.random() < 0.01:
                    ws[i] = rng.choice((0.0, 30.0, 60.0, 90.0, 140.0))  # a wheel stuck, dropped, fast
            sna = [1 if rng.random() < bad * 0.3 else 0 for _ in range(4)]
            vals = [_value(rng, ws[i], 0.5, bad * 0.1) for i in range(4)]
            prs = [_value(rng, 60.0e5, 3.0e5, bad * 0.1) for _ in range(4)]
            volts = [_value(rng, 100.0, 30.0, bad * 0.2) for _ in range(4)]
            codes = [rng.choice((0, 0, 0, 0, 1, 2, 3, 4, 5, 6, 15)) if rng.random() < bad else 0
                     for _ in range(4)]
            veh = (_value(rng, -6.0, 2.0, bad * 0.1), _value(rng, 80.0e5, 5.0e5, bad * 0.1))
            veh_sna = (1 if rng.random() < bad * 0.2 else 0, 1 if rng.random() < bad * 0.2 else 0)
            results = []
            for _s, ck, rx, sup, _si, _so, sig in pair.each():
                ok = ck.on_status(slot, status, now)
                results.append(ok)
                if not ok:
                    continue
                mon = sup.monitors
                if slot == 0:
                    for i in range(4):
                        rx.prs_sna[i] = sna[i]
                        if not sna[i]:
                            sig.brake_pressure_pa[i] = prs[i]
                elif slot in (1, 2):
                    for j in range(2):
                        i = j + (0 if slot == 1 else 2)
                        rx.wss_sna[i] = sna[i]
                        if not sna[i]:
                            sig.wheel_speed_radps[i] = vals[i]
                            mon.wheel_sample(i, vals[i], now)
                elif slot == 3:
                    rx.acc_sna, rx.mc_sna = veh_sna
                    if not veh_sna[0]:
                        sig.accel_mps2 = veh[0]
                    if not veh_sna[1]:
                        sig.master_pressure_pa = veh[1]
                elif slot == 4:
                    for i in range(4):
                        if volts[i] == volts[i]:
                            sig.stack_voltage_v[i] = volts[i]
                        mon.amp_sample(i, volts[i])
                elif slot == 5:
                    for i in range(4):
                        rx.amp_fault_code[i] = codes[i]
            assert results[0] == results[1]
            pair.compare_frame(f"seed {seed} period {k} after slot {slot} status {status:#x}")
        if rng.random() < bad * 0.2:
            misses += 1 if rng.random() < 0.9 else 0
        if rng.random() < bad * 0.01:
            stalls += 1
        ready = rng.random() < 0.9
        cmd_v = [rng.uniform(-350.0, 350.0) for _ in range(4)]
        cmd_m = [rng.randint(0, 1) for _ in range(4)]
        internal = 1 if rng.random() < bad * 0.001 else 0
        modes = []
        for s, ck, rx, sup, si, so, sig in pair.each():
            for i in range(4):
                sig.wheel_speed_valid[i] = 1
                sig.pressure_valid[i] = 1
            sig.accel_valid = sig.master_valid = 1
            si.now_ns = now
            si.ready = ready
            si.deadline_misses = misses
            si.stalls = stalls
            if internal:
                sup.internal_error = 1
            modes.append(sup.step(si, ck, rx, sig, so))
            s.apply_decision(so, sig)
            sup.monitors.command_sent(cmd_v, cmd_m)
        assert modes[0] == modes[1], f"seed {seed} period {k}"
        pair.compare(f"seed {seed} period {k} (step)")


@pytest.mark.parametrize("c_inputs", ["compiled_core", "python_inputs"])
@pytest.mark.parametrize(("seed", "bad"), [(1, 0.0), (2, 0.02), (3, 0.1), (4, 0.3)])
def test_generated_traffic_same_bits_every_frame_and_period(seed: int, bad: float, c_inputs: str) -> None:
    pair = Pair(ControllerParams(), c_inputs)
    drive(pair, seed, 1000, bad)
    sup = pair.sides[1][3]
    if bad == 0.0:
        assert sup.mode != 0  # the clean stream leaves INIT: the monitors ran, not only the self-check
    else:
        assert sup.dtcs.active_dtcs > 0 or any(x >= 0 for x in sup.first_failed_ns)


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**32 - 1), bad=st.sampled_from([0.0, 0.01, 0.05, 0.2, 0.5]),
       road=st.sampled_from(list(Road)[:3]), period_ms=st.sampled_from([1.0, 2.0]))
def test_hypothesis_traffic_same_bits(seed: int, bad: float, road: Road, period_ms: float) -> None:
    p = ControllerParams(period_s=period_ms * 1e-3).for_road(road)
    drive(Pair(p, "compiled_core"), seed, 300, bad)


def test_calibration_switch_same_bits() -> None:
    pair = Pair(ControllerParams(), "compiled_core")
    drive(pair, 7, 100, 0.05)
    p = ControllerParams().for_road(Road.WET_JENNITE)
    for _s, _ck, _rx, sup, *_ in pair.each():
        sup.set_params(p)
    pair.compare("after set_params")
    drive(pair, 8, 100, 0.05)


def test_bad_arguments_raise_instead_of_writing_out_of_bounds() -> None:
    s = backend.safety("c")
    ck = s.RxChecker([0.01] * 3)
    with pytest.raises(IndexError):
        ck.on_status(3, 0, 0)
    with pytest.raises(ValueError):
        s.RxChecker([0.01] * 10)
    sup = s.Supervisor(ControllerParams())
    with pytest.raises(IndexError):
        sup.monitors.wheel_sample(4, 1.0, 0)
    with pytest.raises(TypeError):
        sup.step(s.SafetyInputs(), ck, s.RxStatus(), Inputs(), object())
    with pytest.raises(OverflowError):
        s.RxStatus().acc_sna = 300


# ------------------------------------------------------------------------------------------ closed loop
class _RecordingNode(EcuNode):
    """The codec loop's node, recording what it was given: frames with their times, and each cycle."""

    made: ClassVar[list[_RecordingNode]] = []

    def __init__(self, config: EcuConfig, codec: Any = None) -> None:
        super().__init__(config, codec)
        self.log: list[tuple[Any, ...]] = []
        _RecordingNode.made.append(self)

    def on_frame(self, frame_id: int, data: bytes | bytearray, dlc: int, now_ns: int) -> int:
        self.log.append((frame_id, bytes(data), dlc, now_ns))
        return super().on_frame(frame_id, data, dlc, now_ns)

    def cycle(self, now_ns: int, stopping: bool = False) -> int:
        self.log.append((now_ns, stopping))
        return super().cycle(now_ns, stopping)


def _compare_frame(where: str, py: EcuNode, c: EcuNode) -> None:
    """What a frame changes: the receive records, the per-frame monitors' state, the decoded inputs."""
    assert_same(where, py.shell.rx_check, c.shell.rx_check)
    assert_same(where, py.shell.rx, c.shell.rx)
    assert_same(where, py.safety.monitors, c.safety.monitors)


def _compare_nodes(where: str, py: EcuNode, c: EcuNode) -> None:
    assert py.mode == c.mode, where
    _compare_frame(where, py, c)
    assert_same(where, py.safety_out, c.safety_out)
    assert_same_supervisor(where, py.safety, c.safety)
    assert _valid_flags(py.shell.inputs) == _valid_flags(c.shell.inputs), where


def _compare_core(where: str, py: EcuNode, c: EcuNode) -> None:
    """The core's state and outputs, the shell's decoded inputs as IEEE bits; the sent command, counters."""
    for name, a, b in (("state", py.state, c.state), ("out", py.out, c.out), ("inputs", py.shell.inputs,
                                                                                c.shell.inputs)):
        for field, _off, _kind, count in core_backend.core("c").module.layout()[
                {"state": "state", "out": "outputs", "inputs": "inputs"}[name]][1]:
            x, y = getattr(a, field), getattr(b, field)
            xs = list(x) if count > 1 else [x]
            ys = list(y) if count > 1 else [y]
            assert [_bits(v) for v in xs] == [_bits(v) for v in ys], f"{where}: {name}.{field} {xs} != {ys}"
    assert list(py.shell.sent_v) == list(c.shell.sent_v) and list(py.shell.sent_mod) == list(c.shell.sent_mod)
    for counter in ("frames_rejected", "frames_unknown", "error_frames", "alive_counter", "sim_road"):
        assert getattr(py.shell, counter) == getattr(c.shell, counter), f"{where}: {counter}"
    assert (py.k, py.started, py.params) == (c.k, c.started, c.params), where


def _bits(v: float | int) -> object:
    return struct.pack("<d", v) if isinstance(v, float) else int(v)


@pytest.mark.parametrize(("faults", "road", "expect"), [
    ((), "dry_asphalt", {1}),
    ((FaultSpec("sensor_dropout", 0.4, wheel=0),), "dry_asphalt", {2}),
    ((FaultSpec("amp_short", 0.4, wheel=1),), "dry_asphalt", {4}),
    ((FaultSpec("corrupt_crc", 0.4, message="PIEZO_BrakePressure", rate=0.7),), "dry_asphalt", {3}),
    ((FaultSpec("frame_loss", 0.4, message="VEH_Sensors"),), "wet_asphalt", {3}),
    # PRS_STUCK: the command-driven pressure model and its band, through to the wheel's DEGRADED reaction
    ((FaultSpec("sensor_stuck", 0.4, wheel=1, signal="pressure"),), "dry_asphalt", {2}),
], ids=["clean", "dropout", "amp_short", "corrupt_crc", "frame_loss", "pressure_stuck"])
@pytest.mark.parametrize("other", [
    pytest.param("python", id="safety_c"),
    pytest.param("c", id="ecu_c", marks=pytest.mark.skipif(not ecu_backend.available(),
                                                           reason=ecu_backend.unavailable_reason())),
])
def test_recorded_stops_same_frames_and_state_every_period(monkeypatch: pytest.MonkeyPatch,
                                                           faults: tuple[FaultSpec, ...], road: str,
                                                           expect: set[int], other: str) -> None:
    """A stop in the codec loop against the plant (reference safety), recorded; its frames replayed into a
    reference node and a C-safety node side by side -- the Python node on the C safety (``safety_c``) or the
    whole C node (``ecu_c``): the same frames out and safety state every period (and for the C node the
    core's state and outputs, bit for bit)."""
    _RecordingNode.made.clear()
    monkeypatch.setattr(codec_loop, "EcuNode", _RecordingNode)
    scenario = Scenario(road=road, sensing="realistic", initial_speed_mps=20.0, seed=3, faults=faults)
    result = codec_loop.run(scenario, EcuConfig(safety_backend="python"))
    assert result.stopped
    (recorded,) = _RecordingNode.made
    pynode = EcuNode(EcuConfig(safety_backend="python"))
    cnode = EcuNode(EcuConfig(safety_backend="c", ecu_backend=other))
    assert (pynode.safety_impl.name, cnode.safety_impl.name, cnode.backend) == ("python", "c", other)
    modes: set[int] = set()
    k = 0
    for event in recorded.log:
        if len(event) == 4:
            assert pynode.on_frame(*event) == cnode.on_frame(*event)
            _compare_frame(f"frame before period {k}", pynode, cnode)
            continue
        n = pynode.cycle(*event)
        assert cnode.cycle(*event) == n
        assert [bytes(pynode.tx[j].buf) for j in range(n)] == [bytes(cnode.tx[j].buf) for j in range(n)], k
        _compare_nodes(f"period {k}", pynode, cnode)
        if other == "c":
            _compare_core(f"period {k}", pynode, cnode)
        modes.add(pynode.mode)
        k += 1
    assert k > 500 and pynode.mode == recorded.mode
    assert expect <= modes, modes


# ------------------------------------------------------------------------------------------ sanitizers
@pytest.mark.slow
def test_c_safety_is_clean_under_asan_and_ubsan(tmp_path: Path) -> None:
    """Rebuild the safety extension (and the core's, whose Inputs it reads in place) with AddressSanitizer +
    UndefinedBehaviorSanitizer and rerun generated-traffic parity and the argument checks on it: an
    out-of-bounds access of a struct view or an undefined conversion aborts the run."""
    from test_core_backends import _sanitizer_runtime

    asan, ubsan = _sanitizer_runtime("libasan.so"), _sanitizer_runtime("libubsan.so")
    if shutil.which("gcc") is None or asan is None or ubsan is None:
        pytest.skip("gcc with libasan and libubsan is needed")
    shutil.copytree(ROOT / "controller", tmp_path / "controller",
                    ignore=shutil.ignore_patterns("*.so", "__pycache__"))
    suffix = sysconfig.get_config_var("EXT_SUFFIX")
    core, safety = tmp_path / "controller" / "core", tmp_path / "controller" / "safety"
    flags = ["gcc", "-shared", "-fPIC", "-O1", "-g", "-fno-omit-frame-pointer",
             "-fsanitize=address,undefined", "-fno-sanitize-recover=undefined", "-ffp-contract=off",
             "-I", sysconfig.get_paths()["include"]]
    builds = [
        [*flags, "-I", str(core), f'-DABS_CCORE_SOURCE_HASH="{core_backend.c_sources_hash(core)}"',
         str(core / "_ccore.c"), str(core / "c" / "abs_core.c"), "-o", str(core / f"_ccore{suffix}"), "-lm"],
        [*flags, "-std=c11", "-I", str(safety), "-I", str(safety / "c"), "-I", str(core / "c"),
         f'-DABS_CSAFETY_SOURCE_HASH="{backend.c_sources_hash(safety)}"', str(safety / "_csafety.c"),
         *(str(p) for p in sorted((safety / "c").glob("abs_*.c"))), "-o", str(safety / f"_csafety{suffix}"),
         "-lm"],
    ]
    for cmd in builds:
        subprocess.run(cmd, check=True, capture_output=True, timeout=300)
    env = {**os.environ, "LD_PRELOAD": f"{asan}:{ubsan}", "ASAN_OPTIONS": "detect_leaks=0:abort_on_error=1",
           "PYTHONPATH": f"{tmp_path}{os.pathsep}{ROOT / 'tests'}"}
    where = subprocess.run([sys.executable, "-c", "import controller.safety.backend as b; print(b.__file__); "
                            "print(b.available())"], cwd=tmp_path, env=env, capture_output=True, text=True,
                           timeout=120)
    assert where.returncode == 0, where.stderr[-2000:]
    path, ok = where.stdout.split()
    assert path.startswith(str(safety)) and ok == "True"
    res = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "-x",
                          str(ROOT / "tests" / "test_safety_backends.py"), "-m", "not slow", "-k",
                          "(generated_traffic and 4-0.3) or bad_arguments or calibration_switch"
                          " or fault_table"],
                         cwd=tmp_path, env=env, capture_output=True, text=True, timeout=900)
    assert res.returncode == 0, (res.stdout[-3000:], res.stderr[-3000:])  # a sanitizer report aborts
    summary = res.stdout.strip().splitlines()[-1]
    assert " failed" not in summary and int(summary.split(" passed")[0].split()[-1]) >= 5, summary
