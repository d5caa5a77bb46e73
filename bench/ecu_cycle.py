"""Cost of one full ECU cycle over python-can's virtual bus: ``python -m bench.ecu_cycle``.

    python -m bench.ecu_cycle [--json PATH] [--repeat N]

The cycle is exactly what :meth:`controller.runtime.EcuRuntime.run_realtime` does once per period:
drain the received frames (python-can ``recv``), decode + E2E-check them (fast codec, via the shell),
refresh validity, core step, encode ``ABS_PiezoCmd`` (+ status/DTC/diag at their rates) and send them
(python-can ``Message`` + ``send``).  A "plant" bus on the same private virtual channel puts the frames
of one recorded closed-loop stop (dry asphalt, 20 m/s, realistic sensing; :func:`bench.step.record`)
on the bus before each cycle (not timed) and drains the ECU's frames after it (not timed).

Both node backends (:mod:`controller.ecu_backend`) in one run, replays interleaved: ``cycle_median_us`` is the
default one's (``backend``: the C node where built), ``python_cycle_median_us`` the Python node's (the
reference; its core and safety on their own default backends, C where built).  Goal (issue 12): <= 25 us
median for the default node (issue 7's was 60 us).  Times in us, ``gc`` disabled as in the real-time loop.
"""

from __future__ import annotations

import argparse
import gc
import sys
import time
import uuid
from typing import Any

import can

from bench.common import format_goals, goal_row, machine, percentile, write_json
from bench.step import record
from common import cli
from common.outputs import output_file
from controller import ecu_backend
from controller.runtime import EcuConfig, EcuNode, EcuRuntime
from dbc.codec import Codec

CYCLE_GOAL_US = 25.0  # issue 12: the default (C) node, supervision included


def _time_stop(backend: str, msgs: list[list[can.Message]], bus_ecu: can.BusABC, bus_plant: can.BusABC,
               out: dict[str, list[int]]) -> int:
    """One replay of the recorded stop through the runtime's cycle on a node of ``backend``; appends the
    cycle times (ns) to ``out["cycle"]`` and the drain + decode times to ``out["drain"]``; returns the frames
    the node sent."""
    clock = time.perf_counter_ns
    node = EcuNode(EcuConfig(ecu_backend=backend), Codec.from_path())
    rt = EcuRuntime(node, bus_ecu, spin_s=0.0)
    cycle, drain = out["cycle"], out["drain"]
    tx_frames = 0
    for k, period in enumerate(msgs):
        for m in period:
            bus_plant.send(m)
        now = k * 1_000_000
        # One cycle of EcuRuntime.run_realtime (its per-period body: drain, cycle, send).  The
        # runtime has no public single-cycle call; _drain/_send_tx are that loop's own steps.
        t0 = clock()
        rt._drain(now)
        t1 = clock()
        node.cycle(now)
        rt._send_tx()
        t2 = clock()
        cycle.append(t2 - t0)
        drain.append(t1 - t0)
        while bus_plant.recv(0.0) is not None:
            tx_frames += 1
    return tx_frames


def run(repeat: int = 3, max_periods: int | None = None) -> dict[str, Any]:
    """Record the stop, replay it ``repeat`` times through the runtime's cycle on the default node backend
    (the C node where built) and on the Python node, interleaved in one run; returns the JSON result."""
    frames, _, _ = record(max_periods=max_periods)
    channel = f"bench-{uuid.uuid4().hex[:12]}"
    bus_ecu = can.Bus(interface="virtual", channel=channel)
    bus_plant = can.Bus(interface="virtual", channel=channel)
    default = ecu_backend.resolve_backend()
    backends = [default] if default == "python" else [default, "python"]
    times: dict[str, dict[str, list[int]]] = {b: {"cycle": [], "drain": []} for b in backends}
    tx_frames = 0
    try:
        msgs = [[can.Message(arbitration_id=fid, data=data, is_extended_id=False, dlc=dlc)
                 for fid, data, dlc in period] for period in frames]
        gc.collect()
        gc.disable()
        for _ in range(repeat):
            for b in backends:
                sent = _time_stop(b, msgs, bus_ecu, bus_plant, times[b])
                if b == default:
                    tx_frames += sent
    finally:
        gc.enable()
        bus_ecu.shutdown()
        bus_plant.shutdown()
    us = 1e-3
    samples, drain_only = times[default]["cycle"], times[default]["drain"]
    py = times["python"]
    res: dict[str, Any] = {
        "backend": default,
        "backend_reason": ecu_backend.BACKEND_REASON,
        "periods": len(frames),
        "cycles_timed": len(samples),
        "rx_frames_per_cycle": sum(len(p) for p in frames) / max(1, len(frames)),
        "tx_frames_per_cycle": tx_frames / max(1, len(samples)),
        "cycle_median_us": percentile(samples, 50) * us,
        "cycle_p99_us": percentile(samples, 99) * us,
        "cycle_max_us": max(samples) * us,
        "drain_decode_median_us": percentile(drain_only, 50) * us,
        "python_cycle_median_us": percentile(py["cycle"], 50) * us,
        "python_cycle_p99_us": percentile(py["cycle"], 99) * us,
        "python_drain_decode_median_us": percentile(py["drain"], 50) * us,
        "interface": "virtual",
        "python_can": can.__version__,
        "machine": machine(),
    }
    res["python_ratio"] = res["python_cycle_median_us"] / res["cycle_median_us"]
    res["goals"] = [goal_row(f"ECU cycle median (virtual bus, {default} node)", res["cycle_median_us"],
                             CYCLE_GOAL_US, "us", False)]
    return res


def format_table(r: dict[str, Any]) -> str:
    """Readable summary."""
    return "\n".join([
        f"ECU cycle over python-can virtual bus: {r['cycles_timed']} cycles, "
        f"{r['rx_frames_per_cycle']:.1f} frames in, {r['tx_frames_per_cycle']:.1f} out per cycle",
        f"  {r['backend']} node: median {r['cycle_median_us']:.1f} us, p99 {r['cycle_p99_us']:.1f} us, "
        f"max {r['cycle_max_us']:.0f} us (drain + decode + E2E alone: median "
        f"{r['drain_decode_median_us']:.1f} us)",
        f"  python node: median {r['python_cycle_median_us']:.1f} us ({r['python_ratio']:.1f}x)",
        format_goals(r["goals"]),
    ])


def build_parser() -> argparse.ArgumentParser:
    ap = cli.ArgumentParser(prog="python -m bench.ecu_cycle", description=__doc__.splitlines()[0])
    ap.add_argument("--json", type=output_file((".json",)), help="write the result as JSON")
    ap.add_argument("--repeat", type=cli.number(1, 1000, integer=True), default=3,
                    help="replays of the recorded stop")
    ap.add_argument("--max-periods", type=cli.number(1, 10**7, integer=True), default=None,
                    help="record at most this many periods")
    return ap


def _main(argv: list[str] | None) -> int:
    args = build_parser().parse_args(argv)
    res = run(args.repeat, args.max_periods)
    print(format_table(res))
    write_json(args.json, res)
    return 0


def main(argv: list[str] | None = None) -> int:
    """CLI entry point (exit 2 on bad input)."""
    return cli.run(lambda: _main(argv), "python -m bench.ecu_cycle")


if __name__ == "__main__":
    sys.exit(main())
