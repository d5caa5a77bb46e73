"""Fault benchmark: injected fault -> detection time -> mode -> stopping distance vs the fault-free run.

``python -m bench.faults --json out/faults.json [--no-doc]`` runs each case of :data:`CASES` through the
in-process codec loop (:mod:`sim.codec_loop`; dry asphalt, 25 m/s, realistic sensing, seed 1, fault from
``FAULT_AT_S``) and regenerates the table between the ``bench.faults`` markers of docs/reliability.md.

Columns: detection = first DTC testFailed after the fault start (ECU time); safe = first period after the
detection in which every affected output is in its defined state (faulty wheel / all wheels
PASS_THROUGH at 0 V, or for a DEGRADED wheel that wheel); ``max |V|`` over the whole run; distance and
its change against the fault-free run.  Goals (issue 6): detection within 3 cycles of the message
timeout for communication faults, fail-safe within 10 ms of detection, no crash, no command beyond
+-350 V.
"""

from __future__ import annotations

import argparse
import math
import re
import sys
import time
from pathlib import Path
from typing import Any

from bench.common import write_json
from common import cli
from common.outputs import check_output_file, output_file
from controller.core.types import Mode
from controller.node import EcuConfig, EcuNode
from plant_sim.faults import FaultSpec
from plant_sim.runtime import PlantRun, Scenario
from sim import codec_loop

FAULT_AT_S = 0.5
DOC = Path(__file__).resolve().parents[1] / "docs" / "reliability.md"
CASES: list[tuple[str, tuple[FaultSpec, ...]]] = [
    ("none (reference)", ()),
    ("frame loss 100 % WSS_WhlSpdFront", (FaultSpec("frame_loss", FAULT_AT_S, message="WSS_WhlSpdFront"),)),
    ("frame loss 30 % all frames", (FaultSpec("frame_loss", FAULT_AT_S, rate=0.3),)),
    ("delay 3 ms + jitter 2 ms", (FaultSpec("delay", FAULT_AT_S, value=0.003, jitter_s=0.002),)),
    ("corrupt CRC 70 % PIEZO_BrakePressure",
     (FaultSpec("corrupt_crc", FAULT_AT_S, message="PIEZO_BrakePressure", rate=0.7),)),
    ("frozen counter VEH_Sensors", (FaultSpec("frozen_counter", FAULT_AT_S, message="VEH_Sensors"),)),
    ("WSS dropout FL", (FaultSpec("sensor_dropout", FAULT_AT_S, wheel=0),)),
    ("WSS stuck RL", (FaultSpec("sensor_stuck", FAULT_AT_S, wheel=2),)),
    ("WSS jump +40 rad/s FR", (FaultSpec("sensor_jump", FAULT_AT_S, wheel=1, value=40.0),)),
    ("WSS noise burst 15 rad/s RR 0.2 s",
     (FaultSpec("sensor_noise", FAULT_AT_S, FAULT_AT_S + 0.2, wheel=3, value=15.0),)),
    ("pressure dropout FL", (FaultSpec("sensor_dropout", FAULT_AT_S, wheel=0, signal="pressure"),)),
    ("pressure stuck FR", (FaultSpec("sensor_stuck", FAULT_AT_S, wheel=1, signal="pressure"),)),
    ("amplifier open FL", (FaultSpec("amp_open", FAULT_AT_S, wheel=0),)),
    ("amplifier short FR", (FaultSpec("amp_short", FAULT_AT_S, wheel=1),)),
    ("amplifier saturation 50 V RL", (FaultSpec("amp_saturation", FAULT_AT_S, wheel=2, value=50.0),)),
    # 1 Mbit/s (DBC): 3 x 135 bits/ms of flood leave the plant's frames room (delayed, never lost); 5 leave
    # 1000 - 5 x 135 - 135 (ABS_PiezoCmd) = 190 bits/ms, below the plant's 299 bits/ms: its higher IDs starve.
    ("bus flood ID 0x001, 3 frames/ms (bus not saturated)", (FaultSpec("bus_flood", FAULT_AT_S, value=3),)),
    ("bus flood ID 0x001, 5 frames/ms (bus saturated)", (FaultSpec("bus_flood", FAULT_AT_S, value=5),)),
    ("replay of frames 0.2 s old", (FaultSpec("replay", FAULT_AT_S, value=0.2),)),
    ("ECU silent (plant side)", (FaultSpec("ecu_silent", FAULT_AT_S),)),
]


class _Track:
    """Detection, modes and safe state of one node over a run (times in ns on the node's clock)."""

    def __init__(self) -> None:
        self.detect_ns: int | None = None
        self.safe_ns: int | None = None
        self.max_v = 0.0
        self.modes: list[int] = []
        self.dtcs: list[str] = []
        self.backend = ""
        self.node: EcuNode | None = None

    def observe(self, node: EcuNode, t0_ns: int) -> None:
        sh = node.shell
        mon = node.safety
        self.backend = node.backend
        self.node = node
        self.max_v = max(self.max_v, *(abs(x) for x in sh.sent_v))
        if not self.modes or self.modes[-1] != node.mode:
            self.modes.append(node.mode)
        now = (node.k - 1) * round(node.config.period_s * 1e9)
        if self.detect_ns is None and now >= t0_ns:
            firsts = [t for t in mon.first_failed_ns if t >= t0_ns]
            if firsts:
                self.detect_ns = min(firsts)
                self.dtcs = [e.text for e in mon.active()][:3]
        if self.detect_ns is not None and self.safe_ns is None:
            safe = True
            for i in range(4):
                affected = node.mode in (Mode.PASSIVE, Mode.FAILSAFE) or node.safety_out.wheel_failed[i]
                if affected and (sh.sent_v[i] != 0.0 or sh.sent_mod[i] != 0):
                    safe = False
            if safe:
                self.safe_ns = now

    def row(self, t0_ns: int) -> dict[str, Any]:
        """The node's columns of a table row (ms relative to the fault start)."""
        det = None if self.detect_ns is None else (self.detect_ns - t0_ns) / 1e6
        safe = None
        if self.safe_ns is not None and self.detect_ns is not None:
            safe = (self.safe_ns - self.detect_ns) / 1e6
        return {
            "backend": self.backend,
            "detection_ms": det,
            "safe_after_detection_ms": safe,
            "dtcs": self.dtcs,
            "dtcs_all": [] if self.node is None else [e.text for e in self.node.safety.ever_failed()],
            "modes": [Mode(m).name for m in self.modes],
            "mode_reached": (Mode(max(self.modes, key=lambda m: (m != Mode.INIT, m))).name if self.modes
                             else ""),
            "max_abs_voltage_v": self.max_v,
        }


def run_case(name: str, faults: tuple[FaultSpec, ...], v0: float = 25.0, seed: int = 1,
             ecu_backend: str | None = None, shadow_backend: str | None = None) -> dict[str, Any]:
    """One case; returns the row of the table (times in ms relative to the fault start).

    ``ecu_backend``: the ECU node's backend (controller.ecu_backend; None = ``ABS_ECU_BACKEND``), in the row's
    ``backend``; the table is the same on every backend (tests/test_fault_table.py).
    ``shadow_backend``: also run a node of that backend open loop on exactly this run's frames
    (:func:`sim.codec_loop.run`'s ``shadow``); its columns are the row's ``shadow`` (no distance: it brakes
    nothing)."""
    track = _Track()
    shadow_track = _Track()
    t0_ns = round(FAULT_AT_S * 1e9)

    def obs(k: int, node: EcuNode, pr: PlantRun) -> None:
        track.observe(node, t0_ns)
        if shadow is not None:
            shadow_track.observe(shadow, t0_ns)

    t = time.perf_counter()
    crashed = ""
    scenario = Scenario(road="dry_asphalt", sensing="realistic", initial_speed_mps=v0, seed=seed,
                        faults=faults)
    shadow = None
    if shadow_backend is not None:
        shadow = EcuNode(EcuConfig(period_s=scenario.period_s, ecu_backend=shadow_backend))
    try:
        r = codec_loop.run(scenario, EcuConfig(period_s=scenario.period_s, ecu_backend=ecu_backend),
                           observer=obs, shadow=shadow)
    except Exception as exc:  # a crash is a result, not the end of the benchmark
        crashed = f"{type(exc).__name__}: {exc}"
        r = None
    cols = track.row(t0_ns)
    row = {
        "fault": name,
        "backend": cols["backend"],
        "detection_ms": cols["detection_ms"],
        "safe_after_detection_ms": cols["safe_after_detection_ms"],
        "dtcs": cols["dtcs"],
        "dtcs_all": cols["dtcs_all"],
        "modes": cols["modes"],
        "mode_reached": cols["mode_reached"],
        "stop_distance_m": None if r is None else r.stop_distance_m,
        "stopped": None if r is None else r.stopped,
        "plant_ecu_timeout": None if r is None else r.ecu_timeout,
        "max_abs_voltage_v": cols["max_abs_voltage_v"],
        "crash": crashed,
        "wall_s": round(time.perf_counter() - t, 2),
    }
    if shadow is not None:
        row["shadow"] = shadow_track.row(t0_ns)
    return row


def _fmt(x: float | None, spec: str = ".1f") -> str:
    return "-" if x is None or (isinstance(x, float) and math.isnan(x)) else format(x, spec)


def table(rows: list[dict[str, Any]]) -> str:
    ref = rows[0]["stop_distance_m"]
    out = ["| fault | detection (ms) | safe after detection (ms) | first DTCs | mode reached | distance (m) "
           "| vs fault-free | max abs V |", "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        d = r["stop_distance_m"]
        rel = "-" if d is None or ref is None else f"{100.0 * (d - ref) / ref:+.1f} %"
        extra = " (plant: ECU timeout)" if r["plant_ecu_timeout"] else ""
        out.append(f"| {r['fault']} | {_fmt(r['detection_ms'])} | {_fmt(r['safe_after_detection_ms'])} | "
                   f"{' '.join(r['dtcs']) or '-'} | {r['mode_reached']}{extra} | {_fmt(d, '.2f')} | {rel} | "
                   f"{r['max_abs_voltage_v']:.0f} |" + (f" crash: {r['crash']}" if r["crash"] else ""))
    return "\n".join(out)


def render(rows: list[dict[str, Any]]) -> str:
    """The markdown between the ``bench.faults`` markers of docs/reliability.md for rows of :data:`CASES`."""
    return ("Dry asphalt, 25 m/s, realistic sensing, seed 1, fault from 0.5 s; in-process codec loop "
            "(`python -m bench.faults`).\n\n" + table(rows))


def doc_block(path: Path = DOC) -> str:
    """The markdown currently between the ``bench.faults`` markers of ``path``."""
    pattern = r"<!-- BEGIN bench.faults -->\n(.*?)\n<!-- END bench.faults -->"
    m = re.search(pattern, path.read_text(), flags=re.S)
    if m is None:
        raise ValueError(f"{path} has no bench.faults markers")
    return m.group(1)


def write_doc(md: str, path: Path = DOC) -> None:
    text = path.read_text()
    new = re.sub(r"(<!-- BEGIN bench.faults -->\n).*?(\n<!-- END bench.faults -->)",
                 lambda m: m.group(1) + md + m.group(2), text, flags=re.S)
    path.write_text(new)


def build_parser() -> argparse.ArgumentParser:
    ap = cli.ArgumentParser(prog="python -m bench.faults", description=__doc__.split("\n")[0])
    ap.add_argument("--json", type=output_file((".json",)), default=None, help="write the rows as JSON")
    ap.add_argument("--no-doc", action="store_true", help="do not rewrite docs/reliability.md")
    ap.add_argument("--backend", choices=("auto", "c", "python"), default=None,
                    help="the ECU node's backend (default: ABS_ECU_BACKEND, the C node where built)")
    return ap


def _main(argv: list[str] | None) -> int:
    ns = build_parser().parse_args(argv)
    if not ns.no_doc:
        check_output_file(DOC, "document")
    rows = [run_case(name, f, ecu_backend=ns.backend) for name, f in CASES]
    md = render(rows)
    print(md)
    write_json(ns.json, rows)
    if not ns.no_doc:
        write_doc(md)
    bad = [r for r in rows if r["crash"] or r["max_abs_voltage_v"] > 350.0]
    return 1 if bad else 0


def main(argv: list[str] | None = None) -> int:
    """CLI entry point (exit 2 on bad input)."""
    return cli.run(lambda: _main(argv), "python -m bench.faults")


if __name__ == "__main__":
    sys.exit(main())
