"""Real-time behaviour of the ECU runtime at 1 kHz against the plant: ``python -m bench.realtime``.

    python -m bench.realtime [--duration S] [--naive-duration S] [--json PATH]

Set-up as ``python -m sim.launch`` without kernel CAN: a python-can-remote hub on 127.0.0.1
(:class:`sim.hub.Hub`), the plant as its own process (``python -m plant_sim``, real time, wet Jennite
from 30 m/s: a ~9 s stop, ideal sensing) and the ECU runtime (:class:`controller.runtime.EcuRuntime`,
absolute schedule, hybrid sleep/spin, gc frozen) in this process for ``--duration`` seconds.  Reported
from the runtime's own statistics: deadline misses (work ended after the next release), overruns,
start lateness (start - release) p50/p99/max and cycle work time.

In the same run, the naive loop: the same ECU cycle followed by ``time.sleep(period)``, on a private
virtual bus, for ``--naive-duration`` seconds.  Its lateness is measured per period
(start_k - start_{k-1} - T, which flatters it: the absolute-schedule error grows without bound, reported
as the drift), and a period counts as late when it is more than 10 % long.

Goals (issue 7): misses <= 0.1 %, p99 lateness <= 100 us on this machine.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time
import uuid
from typing import Any

import can

from bench.common import format_goals, goal_row, machine, percentile, write_json
from common import cli
from common.outputs import output_file
from controller.runtime import EcuConfig, EcuNode, EcuRuntime, set_realtime_priority
from sim.hub import Hub

MISS_GOAL_PERCENT = 0.1
LATENESS_GOAL_US = 100.0
PERIOD_S = 1.0e-3


def runtime_run(duration_s: float, road: str = "wet_jennite", speed_mps: float = 30.0) -> dict[str, Any]:
    """ECU runtime here, plant in a subprocess, both on a local hub; returns the runtime's statistics."""
    with Hub() as hub:
        plant = subprocess.Popen(
            [sys.executable, "-m", "plant_sim", *hub.bus_args(), "--road", road, "--speed", str(speed_mps),
             "--sensing", "ideal", "--mode", "realtime", "--wait-ecu", "30"],
            stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
        )
        bus = can.Bus(interface="remote", channel=hub.channel)
        try:
            rt_error = set_realtime_priority(10)
            node = EcuNode(EcuConfig(period_s=PERIOD_S))
            rt = EcuRuntime(node, bus)
            stats = rt.run_realtime(duration_s=duration_s).as_dict()
        finally:
            bus.shutdown()
            if plant.poll() is None:
                plant.terminate()
            try:
                plant.wait(10.0)
            except subprocess.TimeoutExpired:
                plant.kill()
                plant.wait(5.0)
    stats["rt_priority"] = "SCHED_FIFO 10" if rt_error is None else f"normal ({rt_error})"
    stats["transport"] = "python-can-remote hub on 127.0.0.1"
    return stats


def naive_run(duration_s: float) -> dict[str, Any]:
    """The same ECU cycle with ``time.sleep(period)`` in between, on a private virtual bus."""
    channel = f"naive-{uuid.uuid4().hex[:12]}"
    bus = can.Bus(interface="virtual", channel=channel)
    peer = can.Bus(interface="virtual", channel=channel)
    node = EcuNode(EcuConfig(period_s=PERIOD_S))
    rt = EcuRuntime(node, bus, spin_s=0.0)
    period_ns = round(PERIOD_S * 1e9)
    late: list[int] = []
    clock = time.monotonic_ns
    try:
        t0 = prev = clock()
        end = t0 + int(duration_s * 1e9)
        n = 0
        while True:
            start = clock()
            if n:
                late.append(start - prev - period_ns)
            prev = start
            rt._drain(start)  # the runtime's own per-cycle steps (no public single-cycle call)
            node.cycle(start)
            rt._send_tx()
            while peer.recv(0.0) is not None:
                pass
            n += 1
            if start >= end:
                break
            time.sleep(PERIOD_S)
        drift_ns = (prev - t0) - (n - 1) * period_ns
    finally:
        bus.shutdown()
        peer.shutdown()
    return {
        "cycles": n,
        "lateness_p50_us": percentile(late, 50) / 1e3,
        "lateness_p99_us": percentile(late, 99) / 1e3,
        "lateness_max_us": max(late) / 1e3 if late else 0.0,
        "late_percent": 100.0 * sum(1 for x in late if x > period_ns // 10) / max(1, len(late)),
        "drift_ms_per_s": drift_ns / 1e6 / max(1e-9, (prev - t0) / 1e9),
    }


def run(duration_s: float = 10.0, naive_duration_s: float = 3.0) -> dict[str, Any]:
    """Both loops in one run; returns the JSON result."""
    ecu = runtime_run(duration_s)
    naive = naive_run(naive_duration_s)
    cycles = max(1, int(ecu["cycles"]))
    res: dict[str, Any] = {
        "duration_s": duration_s,
        "period_s": PERIOD_S,
        "cycles": ecu["cycles"],
        "deadline_misses": ecu["deadline_misses"],
        "overruns": ecu["overruns"],
        "miss_percent": 100.0 * ecu["deadline_misses"] / cycles,
        "lateness_p50_us": ecu["lateness_p50_us"],
        "lateness_p99_us": ecu["lateness_p99_us"],
        "lateness_max_us": ecu["lateness_max_us"],
        "work_p50_us": ecu["work_p50_us"],
        "work_p99_us": ecu["work_p99_us"],
        "frames_rx": ecu["frames_rx"],
        "frames_tx": ecu["frames_tx"],
        "ecu": ecu,
        "naive_duration_s": naive_duration_s,
        "naive_lateness_p50_us": naive["lateness_p50_us"],
        "naive_lateness_p99_us": naive["lateness_p99_us"],
        "naive": naive,
        "machine": machine(),
    }
    res["goals"] = [
        goal_row("deadline misses", res["miss_percent"], MISS_GOAL_PERCENT, "%", False),
        goal_row("start lateness p99", res["lateness_p99_us"], LATENESS_GOAL_US, "us", False),
    ]
    return res


def format_table(r: dict[str, Any]) -> str:
    """Readable comparison of both loops."""
    n = r["naive"]
    return "\n".join([
        f"ECU runtime at 1 kHz for {r['duration_s']:.1f} s against the plant process "
        f"({r['ecu']['transport']}, priority {r['ecu']['rt_priority']})",
        f"{'loop':28s} {'cycles':>7s} {'misses':>8s} {'late p50':>9s} {'p99':>8s} {'max':>8s}  [us]",
        f"{'runtime (absolute, spin)':28s} {r['cycles']:7d} {r['miss_percent']:7.2f}% "
        f"{r['lateness_p50_us']:9.1f} {r['lateness_p99_us']:8.1f} {r['lateness_max_us']:8.0f}",
        f"{'naive time.sleep(period)':28s} {n['cycles']:7d} {n['late_percent']:7.2f}% "
        f"{n['lateness_p50_us']:9.1f} {n['lateness_p99_us']:8.1f} {n['lateness_max_us']:8.0f}",
        f"runtime work p50/p99 {r['work_p50_us']:.1f}/{r['work_p99_us']:.1f} us, frames rx/tx "
        f"{r['frames_rx']}/{r['frames_tx']}; naive loop drifts {n['drift_ms_per_s']:.0f} ms per second "
        f"(its 'misses' = periods > 1.1 T)",
        format_goals(r["goals"]),
    ])


def build_parser() -> argparse.ArgumentParser:
    ap = cli.ArgumentParser(prog="python -m bench.realtime", description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=cli.number(0.0, 3600.0, lo_open=True, unit="s"), default=10.0,
                    help="runtime loop duration in s")
    ap.add_argument("--naive-duration", type=cli.number(0.0, 3600.0, lo_open=True, unit="s"), default=3.0,
                    help="naive loop duration in s")
    ap.add_argument("--json", type=output_file((".json",)), help="write the result as JSON")
    return ap


def _main(argv: list[str] | None) -> int:
    args = build_parser().parse_args(argv)
    res = run(args.duration, args.naive_duration)
    print(format_table(res))
    write_json(args.json, res)
    return 0


def main(argv: list[str] | None = None) -> int:
    """CLI entry point (exit 2 on bad input)."""
    return cli.run(lambda: _main(argv), "python -m bench.realtime")


if __name__ == "__main__":
    sys.exit(main())
