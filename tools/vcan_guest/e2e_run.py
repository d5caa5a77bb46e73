"""ECU and plant end to end on a real vcan0, meant to run *inside* the harness (guest or vcan host).

``python -m tools.vcan_guest.e2e_run OUT_DIR [--run ROAD:SPEED:SENSING[:SEED]] ...`` does on ``vcan0``
(``-i socketcan -c vcan0``):

1. starts the session recorders ``candump -L vcan0 > OUT/candump.log`` and ``python -m can.logger -i
   socketcan -c vcan0 -f OUT/canlogger.log`` and waits until the logger is connected (candump, a C
   program, is up long before);
2. per run, one after the other: starts ``abs-ecu --mode lockstep --log RUN/ecu.log --stats
   RUN/ecu_stats.json`` and ``abs-plant --mode lockstep --road ROAD --speed SPEED --sensing SENSING --seed
   SEED --log RUN/plant.log --results RUN/result.json`` as two separate processes (the plant waits for
   the ECU's heartbeat), waits for the plant to finish the stop and SIGTERMs the ECU (it commands the
   safe state and flushes its log); ``t_begin``/``t_end`` in ``e2e.json`` bracket the run's frames;
3. stops the recorders;

and writes ``OUT/e2e.json`` (runs, exit codes, time windows, wall times).  Each process's output goes
to ``RUN/ecu.out`` / ``RUN/plant.out``.  Exit status 0 when every process of every run exited 0 and
every plant stopped.  The host-side assertions are in tests/test_vcan_e2e.py.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import select
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path

IFACE = "vcan0"
BUS_ARGS = ("-i", "socketcan", "-c", IFACE)
#: Default runs: one short stop per road; both sensing modes (ideal adds the SIM_Truth* frames).
DEFAULT_RUNS = ("dry_asphalt:5:ideal:0", "wet_asphalt:5:realistic:3", "wet_jennite:3:ideal:0")
START_TIMEOUT_S = 120.0
RUN_TIMEOUT_S = 300.0
RCVBUF = 8 << 20


def _guest_rcvbuf() -> None:
    """Inside the guest only (never on a user's host): 8 MiB default socket receive buffers.  On a loaded
    host the guest's recorders can be descheduled long enough to overflow the default (~200 KiB) and
    drop frames (seen once: candump 11130 frames vs can.logger 13184 while the full suite ran)."""
    if os.environ.get("VCAN_GUEST_MODE") != "vm":
        return
    for name in ("rmem_max", "rmem_default"):
        with contextlib.suppress(OSError):
            Path(f"/proc/sys/net/core/{name}").write_text(f"{RCVBUF}\n")


@dataclass(frozen=True)
class RunSpec:
    """One stop: road, initial speed, sensing, seed; ``name`` is its folder under OUT."""

    road: str
    speed: float
    sensing: str = "ideal"
    seed: int = 0

    @property
    def name(self) -> str:
        return f"{self.road}-{self.speed:g}-{self.sensing}"

    @classmethod
    def parse(cls, text: str) -> RunSpec:
        parts = text.split(":")
        if not 2 <= len(parts) <= 4:
            raise argparse.ArgumentTypeError(f"expected ROAD:SPEED[:SENSING[:SEED]], got '{text}'")
        try:
            speed = float(parts[1])
            seed = int(parts[3]) if len(parts) > 3 else 0
        except ValueError:
            raise argparse.ArgumentTypeError(f"bad speed or seed in '{text}'") from None
        sensing = parts[2] if len(parts) > 2 else "ideal"
        if sensing not in ("ideal", "realistic"):
            raise argparse.ArgumentTypeError(f"sensing must be ideal or realistic, got '{sensing}'")
        return cls(parts[0], speed, sensing, seed)


@dataclass
class RunRecord:
    """What ``e2e.json`` records about one run."""

    spec: dict[str, object]
    dir: str
    ok: bool = False
    rc: dict[str, int | None] = field(default_factory=dict)
    wall_s: dict[str, float] = field(default_factory=dict)
    errors: list[str] = field(default_factory=list)
    t_begin: float = 0.0
    t_end: float = 0.0


def _tool(name: str, module: str) -> list[str]:
    """The console script next to our interpreter (``abs-ecu``), else ``python -m module``."""
    script = Path(sys.executable).parent / name
    if script.is_file() and os.access(script, os.X_OK):
        return [str(script)]
    found = shutil.which(name)
    return [found] if found else [sys.executable, "-m", module]


def _wait_output(proc: subprocess.Popen[bytes], path: Path, text: str, timeout_s: float) -> bool:
    """Poll the child's output file until it contains ``text`` (False on exit or timeout)."""
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        with contextlib.suppress(OSError):
            if text in path.read_text(errors="replace"):
                return True
        if proc.poll() is not None:
            return False
        select.select([], [], [], 0.05)
    return False


def _stop(proc: subprocess.Popen[bytes], sig: int, timeout_s: float = 30.0) -> int:
    if proc.poll() is None:
        proc.send_signal(sig)
        try:
            proc.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
    return int(proc.returncode)


def start_recorders(out: Path, env: dict[str, str]) -> tuple[list[subprocess.Popen[bytes]], str | None]:
    """``candump -L`` and ``python -m can.logger`` on vcan0 for the whole session; waits for both."""
    procs: list[subprocess.Popen[bytes]] = []
    with (out / "candump.log").open("wb") as fh, (out / "candump.err").open("wb") as err:
        procs.append(subprocess.Popen(["candump", "-L", IFACE], stdout=fh, stderr=err,
                                      stdin=subprocess.DEVNULL))
    with (out / "canlogger.out").open("wb") as fh:
        procs.append(subprocess.Popen(
            [sys.executable, "-m", "can.logger", *BUS_ARGS, "-f", str(out / "canlogger.log")],
            stdout=fh, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, env=env))
    if not _wait_output(procs[1], out / "canlogger.out", "Connected to", START_TIMEOUT_S):
        return procs, "can.logger did not connect"
    if procs[0].poll() is not None:
        return procs, f"candump exited early ({procs[0].returncode})"
    return procs, None


def stop_recorders(procs: list[subprocess.Popen[bytes]]) -> dict[str, int]:
    time.sleep(0.3)  # the recorders have read the ECU's last frames
    rc = {}
    if len(procs) > 1:
        rc["canlogger"] = _stop(procs[1], signal.SIGINT)  # closes its file on KeyboardInterrupt
    if procs:
        rc["candump"] = _stop(procs[0], signal.SIGTERM)  # flushes and exits 0 on SIGTERM
    return rc


def python_ecu(d: Path) -> list[str]:
    """The Python ECU's command line for a run folder ``d`` (its own log and statistics there)."""
    return [*_tool("abs-ecu", "controller"), *BUS_ARGS, "--mode", "lockstep", "--log", str(d / "ecu.log"),
            "--stats", str(d / "ecu_stats.json")]


def run_one(spec: RunSpec, out: Path, env: dict[str, str],
            ecu: Callable[[Path], list[str]] = python_ecu) -> RunRecord:
    """One stop: the ECU (``ecu(run_folder)``: its command line, default :func:`python_ecu`) and abs-plant
    started together (the plant waits for the ECU's heartbeat).

    ``t_begin`` / ``t_end`` (``time.time()``, the clock of the kernel's frame timestamps) bracket every
    frame of the run, so the session captures can be split per run; runs are seconds apart.
    """
    d = out / spec.name
    d.mkdir(parents=True, exist_ok=True)
    rec = RunRecord(spec=asdict(spec), dir=spec.name)
    procs: list[subprocess.Popen[bytes]] = []
    t0 = time.monotonic()
    rec.t_begin = time.time()

    def start(args: list[str], name: str) -> subprocess.Popen[bytes]:
        with (d / f"{name}.out").open("wb") as fh:
            p = subprocess.Popen(args, stdout=fh, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, env=env)
        procs.append(p)
        return p

    try:
        ecu_proc = start(ecu(d), "ecu")
        plant = start([*_tool("abs-plant", "plant_sim"), *BUS_ARGS, "--mode", "lockstep",
                       "--road", spec.road, "--speed", repr(spec.speed), "--sensing", spec.sensing,
                       "--seed", str(spec.seed), "--wait-ecu", str(START_TIMEOUT_S),
                       "--log", str(d / "plant.log"), "--results", str(d / "result.json")], "plant")
        try:
            rec.rc["plant"] = plant.wait(timeout=RUN_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            rec.errors.append(f"abs-plant did not finish within {RUN_TIMEOUT_S:g} s")
            return rec
        rec.wall_s["plant"] = round(time.monotonic() - t0, 3)
        rec.rc["ecu"] = _stop(ecu_proc, signal.SIGTERM)  # safe state commanded, log flushed, exit 0
    finally:
        for p in procs:
            if p.poll() is None:
                _stop(p, signal.SIGKILL)
        rec.t_end = time.time()
        rec.wall_s["total"] = round(time.monotonic() - t0, 3)
    if rec.rc.get("plant") != 0 or rec.rc.get("ecu") != 0:
        rec.errors.append(f"exit codes {rec.rc}")
    result_path = d / "result.json"
    if result_path.exists():
        if not json.loads(result_path.read_text()).get("stopped"):
            rec.errors.append("the plant did not stop")
    else:
        rec.errors.append("no result.json")
    rec.ok = not rec.errors
    return rec


def main(argv: list[str] | None = None) -> int:
    """``python -m tools.vcan_guest.e2e_run OUT_DIR [--run ROAD:SPEED[:SENSING[:SEED]]]...``."""
    ap = argparse.ArgumentParser(prog="python -m tools.vcan_guest.e2e_run", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)  # fmt: skip
    ap.add_argument("out", type=Path, help="results folder (one sub-folder per run, e2e.json)")
    ap.add_argument("--run", dest="runs", action="append", type=RunSpec.parse,
                    metavar="ROAD:SPEED[:SENS[:SEED]]",
                    help=f"a stop to run (repeatable; default {' '.join(DEFAULT_RUNS)})")
    args = ap.parse_args(argv)
    runs = args.runs or [RunSpec.parse(r) for r in DEFAULT_RUNS]
    out = args.out
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.monotonic()
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    records: list[RunRecord] = []
    _guest_rcvbuf()
    # warm the guest's page cache with the ECU's and plant's imports while can.logger starts (the first
    # import of numpy/cantools over 9p under TCG costs ~10 s more than a warm one)
    warm = subprocess.Popen([sys.executable, "-c", "import numpy, cantools, can, controller.__main__, "
                             "plant_sim.__main__"], stdin=subprocess.DEVNULL, env=env)
    recorders, error = start_recorders(out, env)
    try:
        warm.wait(timeout=START_TIMEOUT_S)
    except subprocess.TimeoutExpired:
        warm.kill()
        warm.wait()
    t_ready = time.monotonic() - t0
    try:
        if error is None:
            for spec in runs:
                rec = run_one(spec, out, env)
                records.append(rec)
                state = "ok" if rec.ok else "FAIL: " + "; ".join(rec.errors)
                print(f"e2e {spec.name}: {state}; wall {rec.wall_s}", flush=True)
    finally:
        recorder_rc = stop_recorders(recorders)
    if error is None and any(recorder_rc.values()):
        error = f"recorder exit codes {recorder_rc}"
    summary = {
        "iface": IFACE,
        "mode": os.environ.get("VCAN_GUEST_MODE", "?"),
        "python": sys.executable,
        "runs": [asdict(r) for r in records],
        "recorders": {"rc": recorder_rc, "ready_s": round(t_ready, 3), "error": error},
        "ok": error is None and len(records) == len(runs) and all(r.ok for r in records),
        "wall_s": round(time.monotonic() - t0, 3),
    }
    (out / "e2e.json").write_text(json.dumps(summary, indent=1) + "\n")
    print(f"e2e on {IFACE} ({summary['mode']}): {'PASS' if summary['ok'] else 'FAIL'}; "
          f"{len(records)} runs in {summary['wall_s']:.1f} s", flush=True)
    return 0 if summary["ok"] else 1


if __name__ == "__main__":
    sys.exit(main())
