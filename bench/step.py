"""Cost of the ECU core step and of one full decode + step + encode cycle: ``python -m bench.step``.

    python -m bench.step [--json PATH] [--repeat N]

Inputs are realistic: one closed-loop stop (dry asphalt, 20 m/s, realistic sensing) is run through the
codec exactly like :mod:`sim.codec_loop`, and every period's received frames and the core's ``Inputs``
are recorded.  The benchmark then replays them (fresh state each repetition, so it retraces the stop):

* ``step``: the controller core for the 4 wheels alone on the default backend
  (:data:`controller.core.backend.BACKEND`: the board's C compiled for the host where it is built), each
  call timed with ``perf_counter_ns``, the Python -> C call included (the input copy is outside the timed
  region); ``python_step`` the same on the Python reference (:func:`controller.core.step.step`), in the
  same run;
* ``cycle``: our ECU cycle, :class:`controller.node.EcuNode` ``on_frame`` for each frame of the period
  (fast codec: DLC + E2E + decode into preallocated arrays) and ``cycle`` (validity, supervision, step,
  encode ``ABS_PiezoCmd`` and, at their rates, ``ABS_Status``/``ABS_StatusDtc``/``ABS_Diag``) on the default
  node backend (``ecu_backend``: the board's C node where built); ``python_cycle`` the same on the Python node
  (its core and safety on their default backends), in the same run;
* ``io_cycle``: decode + E2E + step + encode alone (:func:`unsupervised_period`: the same node without its
  supervisor, as the naive cycle has none) on the default node: on the C node the C shell and the C core;
  ``python_io_cycle`` the same on the Python node (Python shell, its default core), for information;
* ``naive_cycle``: the same work written the obvious way: cantools ``decode`` into dicts, the E2E check
  with :class:`dbc.e2e.P11Receiver`, dicts copied into ``Inputs``, the same core step, output dicts,
  cantools ``encode`` and :func:`dbc.e2e.p11_protect`.  It is the in-run baseline of the ratio.

Goals: core step on the default backend <= 1 us median (issue 11; the Python reference's goal was 5 us,
issue 7), decode + step + encode (``io_cycle``, default node) >= 10x faster than the naive one (issue 7),
and the full supervised cycle of the default node >= 10x faster than the naive one (issue 12).  Times in
us; ``gc`` disabled while timing, as in the real-time processes.
"""

from __future__ import annotations

import argparse
import gc
import sys
import time
from collections.abc import Callable
from typing import Any

import cantools
import numpy as np

from bench.common import format_goals, goal_row, machine, percentile, write_json
from common import cli
from common.outputs import output_file
from controller import ecu_backend
from controller.core import backend
from controller.core.backend import Core
from controller.core.params import ControllerParams
from controller.node import EcuConfig, EcuNode
from dbc import e2e, load_database
from dbc.codec import E2E_PROFILE_P11C, Codec, message_attribute
from dbc.codes import EcuMode, PedalSwitch, WarnLamp
from plant_sim.runtime import PlantRun, Scenario

STEP_GOAL_US = 1.0  # default backend (the compiled core)
CYCLE_RATIO_GOAL = 10.0
WHEELS = ("FL", "FR", "RL", "RR")
_ARRAYS = ("wheel_speed_radps", "wheel_speed_valid", "brake_pressure_pa", "pressure_valid", "stack_voltage_v",
           "true_slip_rate_per_s")
_SCALARS = ("accel_mps2", "accel_valid", "master_pressure_pa", "master_valid", "pedal_pressed",
            "true_speed_mps", "truth_valid")

Frames = list[tuple[int, bytes, int]]


def record(road: str = "dry_asphalt", speed_mps: float = 20.0, max_periods: int | None = None
           ) -> tuple[list[Frames], list[tuple[Any, ...]], Any]:
    """Run one stop through the codec; returns per period the frames and the core's input snapshot."""
    scenario = Scenario(road=road, initial_speed_mps=speed_mps, sensing="realistic")
    plant_run = PlantRun(scenario, Codec.from_path())
    node = EcuNode(EcuConfig(period_s=scenario.period_s), Codec.from_path())
    period_ns = round(scenario.period_s * 1e9)
    io = plant_run.io
    frames: list[Frames] = []
    inputs: list[tuple[Any, ...]] = []
    while max_periods is None or len(frames) < max_periods:
        n = plant_run.begin_period()
        if n == 0 and plant_run.done:
            break
        now = node.k * period_ns
        period_frames: Frames = []
        for i in range(n):
            m = io.tx[i]
            data = bytes(m.buf)
            period_frames.append((m.frame_id, data, m.length))
            node.on_frame(m.frame_id, data, m.length, now)
        node.cycle(now)
        inp = node.shell.inputs
        snap = tuple(tuple(getattr(inp, a)) for a in _ARRAYS) + tuple(getattr(inp, a) for a in _SCALARS)
        inputs.append(snap)
        frames.append(period_frames)
        for j in range(node.n_tx):
            m = node.tx[j]
            io.on_frame(m.frame_id, bytes(m.buf), m.length)
        plant_run.end_period()
    return frames, inputs, node.params




def _load(inp: Any, snap: tuple[Any, ...]) -> None:
    for k, a in enumerate(_ARRAYS):
        arr = getattr(inp, a)
        vals = snap[k]
        for i in range(4):
            arr[i] = vals[i]
    for k, a in enumerate(_SCALARS):
        setattr(inp, a, snap[len(_ARRAYS) + k])


def time_step(core: Core, params: ControllerParams, snaps: list[tuple[Any, ...]], repeat: int) -> list[int]:
    """Per-call ns of ``core``'s step over ``repeat`` replays of the recorded stop (call included)."""
    clock = time.perf_counter_ns
    samples: list[int] = []
    step, cp = core.step, core.params(params)
    for _ in range(repeat):
        st, inp, out = core.State(), core.Inputs(), core.Outputs()
        for snap in snaps:
            _load(inp, snap)
            t0 = clock()
            step(cp, st, inp, out)
            samples.append(clock() - t0)
    return samples


def time_cycle(frames: list[Frames], repeat: int, ecu_backend: str | None = None) -> list[int]:
    """Per-period ns of our ECU cycle (all frames of the period decoded, then ``EcuNode.cycle``) on the node
    of ``ecu_backend`` (None: the default, the C node where built)."""
    clock = time.perf_counter_ns
    samples: list[int] = []
    for _ in range(repeat):
        node = EcuNode(EcuConfig(ecu_backend=ecu_backend), Codec.from_path())
        on_frame, cycle = node.on_frame, node.cycle
        for k, period in enumerate(frames):
            now = k * 1_000_000
            t0 = clock()
            for fid, data, dlc in period:
                on_frame(fid, data, dlc, now)
            cycle(now)
            samples.append(clock() - t0)
    return samples


Period = Callable[[int, int, Frames], None]


def unsupervised_period(node: Any) -> Period:
    """``period(k, now_ns, frames)``: decode + E2E + step + encode of one period on ``node`` without the
    supervisor (monitors, DTC debounce, mode manager), the like-for-like figure for issue 7's ratio (the
    naive cycle has no supervision either).

    The node's own shell and core run, with the transmit schedule of :meth:`EcuNode.cycle` (ABS_PiezoCmd
    every period, the status pair every ``div_status``, ABS_Diag phased half a status cycle later):

    * the Python node (:class:`controller.node.EcuNode`): its shell's calls taken apart
      (``on_frame``, ``refresh``, the core step on its core backend, ``encode_*``);
    * the C node (:class:`controller.cnode.CEcuNode`): the C shell's entry points (``abs_shell_on_frame``,
      ``abs_shell_refresh``, ``abs_shell_encode_*`` through the node's methods) and the C core
      (``abs_core_step`` through ``_ccore.step_batch`` on the node's own state / inputs / outputs structs,
      so the shell encodes what the core wrote, in place, as ``abs_node_cycle`` does). The C node's
      ``cycle`` is one call with the supervisor inside; this is the same C without it.
    """
    on_frame = node.on_frame
    period_s = node.config.period_s  # the nodes' schedule: divisors of the DBC cycle times
    div_status = max(1, round(node.shell.status.cycle_time_s / period_s))
    div_diag = max(1, round(node.shell.diag.cycle_time_s / period_s))
    diag_phase = div_status // 2
    max_step, limit = node._max_step_v, node._limit_v  # the cycle's own slew and limit settings
    if node.backend == "python":
        sh, step, cp, st, out = node.shell, node.core.step, node.core_params, node.state, node.out
        refresh, inp, safety_out = sh.refresh, sh.inputs, node.safety_out
        encode_cmd, encode_status, encode_dtc, encode_diag = (sh.encode_cmd, sh.encode_status, sh.encode_dtc,
                                                              sh.encode_diag)

        def period(k: int, now: int, frames: Frames) -> None:
            for fid, data, dlc in frames:
                on_frame(fid, data, dlc, now)
            refresh(now)
            step(cp, st, inp, out)
            encode_cmd(out, False, max_step, limit)
            if k % div_status == 0:
                encode_status(1, out, False, 0, 0, 0)
                encode_dtc(safety_out)
            if k % div_diag == diag_phase:
                encode_diag(out, True)

        return period
    structs = node._EXT.layout()["structs"]
    core = node.core

    def one(kind: str, name: str) -> np.ndarray:  # the node's struct as a 1-element array of its size
        return np.frombuffer(node.storage, dtype=np.dtype((np.void, core.module.layout()[kind][0])), count=1,
                             offset=structs[name][0])

    c_state, c_inputs, c_out = one("state", "state"), one("inputs", "inputs"), one("outputs", "out")
    c_step, c_params = core.module.step_batch, core.params(node.params)
    c_refresh, c_cmd, c_status, c_dtc, c_diag = (node.refresh, node.encode_cmd, node.encode_status,
                                                 node.encode_dtc, node.encode_diag)

    def c_period(k: int, now: int, frames: Frames) -> None:
        for fid, data, dlc in frames:
            on_frame(fid, data, dlc, now)
        c_refresh(now)
        c_step(c_params, c_state, c_inputs, c_out)
        c_cmd(False, max_step, limit)
        if k % div_status == 0:
            c_status(1, False, 0, 0, 0)
            c_dtc()
        if k % div_diag == diag_phase:
            c_diag(True)

    return c_period


def time_cycle_unsupervised(frames: list[Frames], repeat: int, ecu_backend: str | None = None) -> list[int]:
    """Per-period ns of :func:`unsupervised_period` on the node of ``ecu_backend`` (None: the default, the C
    node where built); ``cycle - this`` is what the supervision costs on that node."""
    clock = time.perf_counter_ns
    samples: list[int] = []
    for _ in range(repeat):
        period = unsupervised_period(EcuNode(EcuConfig(ecu_backend=ecu_backend), Codec.from_path()))
        for k, period_frames in enumerate(frames):
            now = k * 1_000_000
            t0 = clock()
            period(k, now, period_frames)
            samples.append(clock() - t0)
    return samples


class NaiveEcu:
    """The ECU cycle written the obvious way: cantools, dicts, and the same core step (default backend)."""

    def __init__(self, params: Any) -> None:
        self.db = load_database()
        self.core = backend.core()
        self.params = self.core.params(params)
        self.rx = {m.frame_id: m for m in self.db.messages}
        self.receivers: dict[int, e2e.P11Receiver] = {}
        self.senders: dict[str, int] = {}
        for m in self.db.messages:
            data_id = _data_id(m)
            if data_id is not None:
                self.receivers[m.frame_id] = e2e.P11Receiver(data_id, m.length)
                self.senders[m.name] = 0
        self.signals: dict[str, float] = {}
        self.state, self.inputs, self.out = self.core.State(), self.core.Inputs(), self.core.Outputs()
        self.k = 0
        self.alive = 0
        self.tx: list[bytes] = []

    def on_frame(self, frame_id: int, data: bytes) -> None:
        msg = self.rx.get(frame_id)
        if msg is None:
            return
        rx = self.receivers.get(frame_id)
        if rx is not None and not e2e.status_accepted(rx.check(data, len(data))):
            return
        self.signals.update(msg.decode(data, decode_choices=False))

    def cycle(self) -> None:
        sig, inp = self.signals, self.inputs
        for i, w in enumerate(WHEELS):
            if f"WhlSpd_{w}" in sig:
                inp.wheel_speed_radps[i] = sig[f"WhlSpd_{w}"]
                inp.wheel_speed_valid[i] = 1
            if f"BrkPrs_{w}" in sig:
                inp.brake_pressure_pa[i] = sig[f"BrkPrs_{w}"] * 1e5
                inp.pressure_valid[i] = 1
            if f"PzMeasVolt_{w}" in sig:
                inp.stack_voltage_v[i] = sig[f"PzMeasVolt_{w}"]
        if "VehAccLong" in sig:
            inp.accel_mps2 = sig["VehAccLong"]
            inp.accel_valid = 1
            inp.master_pressure_pa = sig["MstCylPrs"] * 1e5
            inp.master_valid = 1
            inp.pedal_pressed = 1 if sig["BrkPedalSw"] == PedalSwitch.PRESSED else 0
        self.core.step(self.params, self.state, inp, self.out)
        out = self.out
        cmd = {f"PzCmdVolt_{w}": out.voltage_v[i] for i, w in enumerate(WHEELS)}
        cmd.update({f"VlvMode_{w}": int(out.modulate[i]) for i, w in enumerate(WHEELS)})
        self.tx = [self._encode("ABS_PiezoCmd", cmd)]
        if self.k % 10 == 0:
            status = {"EcuMode": EcuMode.ACTIVE, "WarnLamp": WarnLamp.OFF, "PzDischReq": 0, "DlMissCnt": 0,
                      "OverrunCnt": 0, "EcuAliveCnt": self.alive}
            status.update({f"AbsActive_{w}": int(out.abs_active[i]) for i, w in enumerate(WHEELS)})
            self.alive = (self.alive + 1) & 0xFF
            self.tx.append(self._encode("ABS_Status", status))
            self.tx.append(self._encode("ABS_StatusDtc", {}))
        if self.k % 20 == 0:
            diag = {"VehSpdEst": out.speed_estimate_mps}
            diag.update({f"Slip_{w}": out.slip[i] for i, w in enumerate(WHEELS)})
            self.tx.append(self._encode("ABS_Diag", diag))
        self.k += 1

    def _encode(self, name: str, values: dict[str, float]) -> bytes:
        msg = self.db.get_message_by_name(name)
        full = {s.name: 0 for s in msg.signals}
        full.update(values)
        for s in msg.signals:  # clamp into the DBC range, as the fast codec does
            if s.minimum is not None and full[s.name] < s.minimum:
                full[s.name] = s.minimum
            if s.maximum is not None and full[s.name] > s.maximum:
                full[s.name] = s.maximum
        data = bytearray(msg.encode(full, strict=False))
        if name in self.senders:
            counter = self.senders[name]
            e2e.p11_protect(data, msg.length, _data_id(msg) or 0, counter)
            self.senders[name] = e2e.next_counter(counter)
        return bytes(data)


def _data_id(msg: Any) -> int | None:
    """E2E Data ID of a cantools message (None if unprotected), read from its DBC attributes."""
    if message_attribute(msg, "E2E_Profile", "NONE") != E2E_PROFILE_P11C:
        return None
    return int(message_attribute(msg, "E2E_DataID", -1))


def time_naive(frames: list[Frames], params: Any, repeat: int) -> list[int]:
    """Per-period ns of the naive cycle."""
    clock = time.perf_counter_ns
    samples: list[int] = []
    for _ in range(repeat):
        ecu = NaiveEcu(params)
        for period in frames:
            t0 = clock()
            for fid, data, _dlc in period:
                ecu.on_frame(fid, data)
            ecu.cycle()
            samples.append(clock() - t0)
    return samples


def run(repeat: int = 10, naive_repeat: int = 2, max_periods: int | None = None) -> dict[str, Any]:
    """Record the stop, time the three variants; returns the JSON result."""
    frames, snaps, params = record(max_periods=max_periods)
    gc.collect()
    gc.disable()
    default = backend.core()
    try:
        step_ns = time_step(default, params, snaps, repeat)
        py_step_ns = time_step(backend.core("python"), params, snaps, repeat)
        cycle_ns = time_cycle(frames, repeat)
        py_cycle_ns = time_cycle(frames, repeat, "python")
        io_ns = time_cycle_unsupervised(frames, repeat)
        py_io_ns = time_cycle_unsupervised(frames, repeat, "python")
        naive_ns = time_naive(frames, params, naive_repeat)
    finally:
        gc.enable()
    us = 1e-3
    res: dict[str, Any] = {
        "backend": default.name,
        "backend_reason": backend.BACKEND_REASON,
        "periods": len(frames),
        "frames_per_period": sum(len(f) for f in frames) / max(1, len(frames)),
        "step_median_us": percentile(step_ns, 50) * us,
        "step_p99_us": percentile(step_ns, 99) * us,
        "step_max_us": max(step_ns) * us,
        "python_step_median_us": percentile(py_step_ns, 50) * us,
        "python_step_p99_us": percentile(py_step_ns, 99) * us,
        "ecu_backend": ecu_backend.BACKEND,
        "ecu_backend_reason": ecu_backend.BACKEND_REASON,
        "cycle_median_us": percentile(cycle_ns, 50) * us,
        "cycle_p99_us": percentile(cycle_ns, 99) * us,
        "python_cycle_median_us": percentile(py_cycle_ns, 50) * us,
        "python_cycle_p99_us": percentile(py_cycle_ns, 99) * us,
        "io_cycle_median_us": percentile(io_ns, 50) * us,
        "io_cycle_p99_us": percentile(io_ns, 99) * us,
        "python_io_cycle_median_us": percentile(py_io_ns, 50) * us,
        "python_io_cycle_p99_us": percentile(py_io_ns, 99) * us,
        "naive_cycle_median_us": percentile(naive_ns, 50) * us,
        "naive_cycle_p99_us": percentile(naive_ns, 99) * us,
        "steps_timed": len(step_ns),
        "cycles_timed": len(cycle_ns),
        "naive_cycles_timed": len(naive_ns),
        "cantools": cantools.__version__,
        "machine": machine(),
    }
    res["step_speedup"] = res["python_step_median_us"] / res["step_median_us"]
    res["cycle_ratio"] = res["naive_cycle_median_us"] / res["cycle_median_us"]
    # like for like: the naive cycle has no supervision either (the default node's shell and core; the
    # Python node's in the same run, for information)
    res["io_cycle_ratio"] = res["naive_cycle_median_us"] / res["io_cycle_median_us"]
    res["python_io_cycle_ratio"] = res["naive_cycle_median_us"] / res["python_io_cycle_median_us"]
    res["supervision_median_us"] = res["cycle_median_us"] - res["io_cycle_median_us"]
    res["python_supervision_median_us"] = res["python_cycle_median_us"] - res["python_io_cycle_median_us"]
    # Both cycles run the same core step, so the ratio is bounded by naive/step (Amdahl); the I/O-only
    # ratio shows what the codec itself buys.
    step_med = res["step_median_us"]
    io_only = max(1e-9, res["io_cycle_median_us"] - step_med)
    res["io_ratio"] = (res["naive_cycle_median_us"] - step_med) / io_only
    res["ratio_bound"] = res["naive_cycle_median_us"] / step_med
    res["goals"] = [
        goal_row(f"core step median ({default.name} backend)", res["step_median_us"], STEP_GOAL_US, "us",
                 False),
        goal_row(f"naive / fast decode+E2E+step+encode ({res['ecu_backend']} node, no supervision)",
                 res["io_cycle_ratio"], CYCLE_RATIO_GOAL, "x", True),
        goal_row(f"naive / full supervised cycle ({res['ecu_backend']} node)", res["cycle_ratio"],
                 CYCLE_RATIO_GOAL, "x", True),
    ]
    return res


def format_table(r: dict[str, Any]) -> str:
    """Readable table of one result."""
    lines = [
        f"ECU core step and cycle, replay of a recorded stop ({r['periods']} periods, "
        f"{r['frames_per_period']:.1f} frames/period)",
        f"{'':38s} {'median':>9s} {'p99':>9s}  [us]",
        f"{'core step (4 wheels), ' + r['backend']:38s} {r['step_median_us']:9.2f} {r['step_p99_us']:9.2f}",
        f"{'core step (4 wheels), python':38s} {r['python_step_median_us']:9.2f} "
        f"{r['python_step_p99_us']:9.2f}",
        f"{'cycle: full ECU, ' + r['ecu_backend'] + ' node':38s} {r['cycle_median_us']:9.2f} "
        f"{r['cycle_p99_us']:9.2f}",
        f"{'cycle: full ECU, python node':38s} {r['python_cycle_median_us']:9.2f} "
        f"{r['python_cycle_p99_us']:9.2f}",
        f"{'cycle: decode+E2E+step+encode, ' + r['ecu_backend']:38s} {r['io_cycle_median_us']:9.2f} "
        f"{r['io_cycle_p99_us']:9.2f}",
        f"{'cycle: decode+E2E+step+encode, python':38s} {r['python_io_cycle_median_us']:9.2f} "
        f"{r['python_io_cycle_p99_us']:9.2f}",
        f"{'cycle: cantools + dicts (naive)':38s} {r['naive_cycle_median_us']:9.2f} "
        f"{r['naive_cycle_p99_us']:9.2f}",
        f"naive / decode+step+encode: {r['io_cycle_ratio']:.1f}x on the {r['ecu_backend']} node, "
        f"{r['python_io_cycle_ratio']:.1f}x on the python node "
        f"(naive / full ECU cycle {r['cycle_ratio']:.1f}x; supervision {r['supervision_median_us']:.1f} us "
        f"on the {r['ecu_backend']} node, {r['python_supervision_median_us']:.1f} us on the python node); "
        f"without the shared core step (I/O part only): "
        f"{r['io_ratio']:.1f}x; upper bound with free I/O (naive / step): {r['ratio_bound']:.1f}x",
        format_goals(r["goals"]),
    ]
    return "\n".join(lines)


def build_parser() -> argparse.ArgumentParser:
    ap = cli.ArgumentParser(prog="python -m bench.step", description=__doc__.splitlines()[0])
    ap.add_argument("--json", type=output_file((".json",)), help="write the result as JSON")
    ap.add_argument("--repeat", type=cli.number(1, 1000, integer=True), default=10,
                    help="replays of the stop (core and fast cycle)")
    ap.add_argument("--naive-repeat", type=cli.number(1, 1000, integer=True), default=2,
                    help="replays for the naive cycle")
    ap.add_argument("--max-periods", type=cli.number(1, 10**7, integer=True), default=None,
                    help="record at most this many periods")
    return ap


def _main(argv: list[str] | None) -> int:
    args = build_parser().parse_args(argv)
    res = run(args.repeat, args.naive_repeat, args.max_periods)
    print(format_table(res))
    write_json(args.json, res)
    return 0


def main(argv: list[str] | None = None) -> int:
    """CLI entry point (exit 2 on bad input)."""
    return cli.run(lambda: _main(argv), "python -m bench.step")


if __name__ == "__main__":
    sys.exit(main())
