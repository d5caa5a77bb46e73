"""Seeded fuzz of the ECU receive path: random frames into shell + supervisor + core, invariants checked.

``python -m bench.fuzz --frames 1000000 --json out/fuzz.json [--seed 0]`` prints and writes
``{"frames", "crashes", "max_abs_voltage_v", "modes_seen", "violations", "frames_per_s", ...}``.

Traffic mix per frame (seeded ``random.Random``): plausible protected frames of every message the ECU
reads (so the ECU gets to ACTIVE and the core runs), the same with random signal values but valid
CRC/counter, single bit flips, wrong DLCs, repeated / skipped counters, random payloads on the ECU's IDs,
and random 11-bit IDs with random DLC 0..8.  After every ``FRAMES_PER_CYCLE`` frames the node runs one
period.  Checked after every period (``violations``): the sent voltages are finite, within +-350 V and
moved at most the slew step; in INIT / PASSIVE / FAILSAFE every valve is PASS_THROUGH.  An exception
anywhere is a crash (counted, the node is rebuilt).  Every ``RESET_CYCLES`` periods the ECU restarts (new
node, E2E state reset) so INIT and the latched modes are explored again.
"""

from __future__ import annotations

import argparse
import json
import math
import random
import sys
import time
from typing import Any

from bench.common import write_json
from common import cli
from common.outputs import output_file
from controller.core.types import Mode
from controller.io.shell import RX_MESSAGES
from controller.node import EcuConfig, EcuNode
from dbc import e2e
from dbc.codec import Codec
from dbc.codes import AmpState, PedalSwitch, RunState, SensingMode, ValveMode

FRAMES_PER_CYCLE = 8
RESET_CYCLES = 3000
PLAUSIBLE = {
    "PIEZO_BrakePressure": {"BrkPrs_FL": 50.0, "BrkPrs_FR": 50.0, "BrkPrs_RL": 40.0, "BrkPrs_RR": 40.0},
    "WSS_WhlSpdFront": {"WhlSpd_FL": 60.0, "WhlSpd_FR": 60.0},
    "WSS_WhlSpdRear": {"WhlSpd_RL": 60.0, "WhlSpd_RR": 60.0},
    "VEH_Sensors": {"VehAccLong": -8.0, "MstCylPrs": 120.0, "BrkPedalSw": float(PedalSwitch.PRESSED)},
    "PIEZO_AmpStatus": {"PzAmpState": float(AmpState.READY)},
    "PIEZO_AmpFault": {"PzHvRailVolt": 400.0, "PzAmpTemp": 40.0},
    "SIM_Control": {"SimRunState": float(RunState.RUNNING), "SimSensingMode": float(SensingMode.REALISTIC),
                    "SimInitSpeed": 20.0, "SimCustomMu": 1.0},
    "SIM_TruthSpeed": {"SimVehSpd": 18.0},
    "SIM_TruthSlipRate": {},
}


class Fuzzer:
    """One seeded fuzz campaign (reusable from tests with a small frame count)."""

    def __init__(self, seed: int = 0, ecu_backend: str | None = None) -> None:
        """``ecu_backend``: the node's backend (controller.ecu_backend; None = ABS_ECU_BACKEND)."""
        self.rng = random.Random(seed)
        self.ecu_backend = ecu_backend
        self.ecu_codec = Codec.from_path()
        self.tx = Codec.from_path()  # the "plant": its own E2E sender counters
        self.msgs = [self.tx.message(n) for n in RX_MESSAGES]
        self.ids = [m.frame_id for m in self.msgs]
        for m in self.msgs:
            for k, v in PLAUSIBLE[m.name].items():
                m.values[m.index(k)] = v
        self.node = self._new_node()
        self.frames = 0
        self.cycles = 0
        self.crashes = 0
        self.violations = 0
        self.max_abs_v = 0.0
        self.modes: set[str] = set()
        self.crash_examples: list[str] = []

    def _new_node(self) -> EcuNode:
        self.ecu_codec.reset_e2e()
        node = EcuNode(EcuConfig(ecu_backend=self.ecu_backend), self.ecu_codec)
        self.backend = node.backend
        self._max_step = node._max_step_v
        self._prev = [0.0] * 4
        return node

    def _plausible(self, m: Any) -> tuple[int, bytes, int]:
        if m.name.startswith("WSS"):
            for j in (3, 4):
                m.values[j] = min(max(m.values[j] + self.rng.uniform(-0.5, 0.4), 0.0), 120.0)
        if m.pack_protected is not None:
            m.pack_protected(m.values, m.buf)
        else:
            m.pack(m.values, m.buf)
        return m.frame_id, bytes(m.buf), m.length

    def frame(self) -> tuple[int, bytes, int]:
        """One fuzz frame from the traffic mix."""
        rng = self.rng
        r = rng.random()
        m = self.msgs[rng.randrange(len(self.msgs))]
        if r < 0.45:
            return self._plausible(m)
        if r < 0.55:  # random payload, valid E2E (exercises range, SNA and plausibility)
            b = bytearray(rng.getrandbits(8) for _ in range(m.length))
            if m.tx is not None:
                m.tx.protect(b)
            return m.frame_id, bytes(b), m.length
        if r < 0.65:  # single bit flip of a good frame
            fid, data, dlc = self._plausible(m)
            b = bytearray(data)
            bit = rng.randrange(8 * dlc)
            b[bit // 8] ^= 1 << (bit % 8)
            return fid, bytes(b), dlc
        if r < 0.72:  # wrong DLC (0..8 on the ECU's ID)
            dlc = rng.randrange(9)
            return m.frame_id, bytes(rng.getrandbits(8) for _ in range(dlc)), dlc
        if r < 0.80 and m.e2e_data_id is not None:  # repeated / skipped / invalid counter, CRC valid
            fid, data, dlc = self._plausible(m)
            b = bytearray(data)
            e2e.p11_protect(b, dlc, m.e2e_data_id, rng.randrange(16))
            return fid, bytes(b), dlc
        if r < 0.88:  # random payload on the ECU's ID
            return m.frame_id, bytes(rng.getrandbits(8) for _ in range(m.length)), m.length
        dlc = rng.randrange(9)  # any 11-bit ID, any DLC
        return rng.randrange(0x800), bytes(rng.getrandbits(8) for _ in range(dlc)), dlc

    def _check(self) -> None:
        node = self.node
        sent = node.shell.sent_v
        safe = node.mode in (Mode.INIT, Mode.PASSIVE, Mode.FAILSAFE)
        mod = node.shell.sent_mod  # the valve mode just encoded into ABS_PiezoCmd (1 MODULATE)
        for i in range(4):
            x = sent[i]
            ax = abs(x)
            if not math.isfinite(x) or ax > 350.0 or abs(x - self._prev[i]) > self._max_step + 1e-9:
                self.violations += 1
            if safe and mod[i] != ValveMode.PASS_THROUGH:
                self.violations += 1
            if ax > self.max_abs_v:
                self.max_abs_v = ax
            self._prev[i] = x

    def run(self, n_frames: int) -> None:
        """Feed ``n_frames`` frames, one ECU period per ``FRAMES_PER_CYCLE`` frames."""
        period = round(self.node.config.period_s * 1e9)
        for _ in range(n_frames):
            fid, data, dlc = self.frame()
            now = self.cycles * period
            try:
                self.node.on_frame(fid, data, dlc, now)
                self.frames += 1
                if self.frames % FRAMES_PER_CYCLE == 0:
                    self.node.cycle(now)
                    self.cycles += 1
                    self.modes.add(Mode(self.node.mode).name)
                    self._check()
                    if self.cycles % RESET_CYCLES == 0:
                        self.node = self._new_node()
            except Exception as exc:  # a crash: count it, keep one example, restart the ECU
                self.crashes += 1
                if len(self.crash_examples) < 5:
                    self.crash_examples.append(f"{type(exc).__name__}: {exc} (id 0x{fid:03X}, dlc {dlc})")
                self.node = self._new_node()

    def result(self) -> dict[str, Any]:
        return {"backend": self.backend, "frames": self.frames, "crashes": self.crashes,
                "max_abs_voltage_v": self.max_abs_v,
                "modes_seen": sorted(self.modes, key=lambda n: Mode[n].value), "violations": self.violations,
                "cycles": self.cycles, "crash_examples": self.crash_examples}


def build_parser() -> argparse.ArgumentParser:
    ap = cli.ArgumentParser(prog="python -m bench.fuzz", description=__doc__.split("\n")[0])
    ap.add_argument("--frames", type=cli.number(1, 10**9, integer=True), default=1_000_000)
    ap.add_argument("--seed", type=cli.number(0, 2**63 - 1, integer=True), default=0)
    ap.add_argument("--backend", choices=("auto", "c", "python"), default=None,
                    help="the ECU node's backend (default: ABS_ECU_BACKEND, the C node where built)")
    ap.add_argument("--json", type=output_file((".json",)), default=None, help="write the result as JSON")
    return ap


def _main(argv: list[str] | None) -> int:
    ns = build_parser().parse_args(argv)
    fz = Fuzzer(ns.seed, ns.backend)
    t0 = time.perf_counter()
    fz.run(ns.frames)
    dt = time.perf_counter() - t0
    res = fz.result()
    res["seed"] = ns.seed
    res["wall_s"] = round(dt, 2)
    res["frames_per_s"] = round(fz.frames / dt) if dt > 0 else 0
    print(json.dumps(res))
    write_json(ns.json, res)
    return 0 if res["crashes"] == 0 and res["violations"] == 0 else 1


def main(argv: list[str] | None = None) -> int:
    """CLI entry point (exit 2 on bad input)."""
    return cli.run(lambda: _main(argv), "python -m bench.fuzz")


if __name__ == "__main__":
    sys.exit(main())
