"""``abs-ecu-c`` on a real vcan0, meant to run *inside* the harness (guest or vcan host).

``python -m tools.vcan_guest.ecu_c_run OUT_DIR [--run ROAD:SPEED[:SENSING[:SEED]]] [--ecu-c PATH]`` does on
``vcan0``, with ``candump -L vcan0 > OUT/candump.log`` recording the whole session:

1. **lockstep**: ``abs-ecu-c --mode lockstep`` against the Python ``abs-plant --mode lockstep`` (one stop,
   :func:`tools.vcan_guest.e2e_run.run_one` with the C ECU's command line; folder ``OUT/lockstep``);
2. **realtime**: the plant's own frames of that stop, from its ``--log``, re-timed to one sensor set per
   millisecond (``OUT/realtime/replay.log``, candump format: every frame of period k at t0 + k ms), are
   replayed onto vcan0 by ``canplayer`` while ``abs-ecu-c --mode realtime`` runs on its own 1 kHz
   schedule; the ECU is stopped with SIGTERM once the replay has ended (folder ``OUT/realtime``);
3. **refusal**: ``abs-ecu-c --mode lockstep --target paper`` sent, by ``canplayer``, the stop's first sensor
   set with ``SIM_Control`` saying SimSurface = CUSTOM (what abs-plant sends for a surface file, segments or
   split-mu): it must refuse the calibration as ``abs-ecu`` does, end in the safe state by itself and exit 2
   with the one-line message (folder ``OUT/refusal``, its stderr in ``ecu.err``);

and writes ``OUT/ecu_c.json`` (exit codes, time windows, frames replayed).  The ECU's exit statistics are
``RUN/ecu_stats.json``.  Exit status 0 when every process exited 0 and the plant stopped.  The host-side
assertions are in tests/test_vcan_ecu_c.py.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import asdict
from pathlib import Path

from tools.vcan_guest.e2e_run import (
    BUS_ARGS,
    IFACE,
    RunSpec,
    _guest_rcvbuf,
    _stop,
    _tool,
    _wait_output,
    run_one,
)

DEFAULT_RUN = "dry_asphalt:5:realistic:0"
START_TIMEOUT_S = 60.0
REPLAY_TIMEOUT_S = 120.0
SET_TRIGGER_ID = 0x020  # PIEZO_BrakePressure: the last frame of a sensor set (controller.io.shell)
REFUSAL_TIMEOUT_S = 30.0


def ecu_c_command(ecu_c: list[str], mode: str) -> Callable[[Path], list[str]]:
    """The C ECU's command line for a run folder (its exit statistics there)."""

    def command(d: Path) -> list[str]:
        return [*ecu_c, *BUS_ARGS, "--mode", mode, "--stats", str(d / "ecu_stats.json")]
    return command


def plant_frames(plant_log: Path, ecu_ids: set[int]) -> list[tuple[int, str]]:
    """The plant's own frames of a python-can ``.log`` file, in order: ``(id, "ID#DATA")``."""
    out = []
    for line in plant_log.read_text().splitlines():
        parts = line.split()
        if len(parts) < 3 or not line.startswith("(") or "#" not in parts[2]:
            continue
        frame = parts[2]
        fid = int(frame.partition("#")[0], 16)
        if fid not in ecu_ids:
            out.append((fid, frame))
    return out


def write_replay(frames: list[tuple[int, str]], path: Path, t0_s: float = 1000.0) -> int:
    """A candump ``-L`` file with one sensor set per millisecond: a set ends with its trigger frame, so
    period k holds the frames after trigger k-1 up to trigger k. Returns the number of periods."""
    k = 0
    lines = []
    for fid, frame in frames:
        t_us = round(t0_s * 1e6) + 1000 * k
        lines.append(f"({t_us // 1_000_000}.{t_us % 1_000_000:06d}) {IFACE} {frame}")
        if fid == SET_TRIGGER_ID:
            k += 1
    path.write_text("\n".join(lines) + "\n")
    return k


def run_realtime(out: Path, frames: list[tuple[int, str]], ecu_c: list[str], env: dict[str, str]) -> dict:
    """abs-ecu-c in real time while canplayer replays ``frames`` at one set per millisecond."""
    d = out / "realtime"
    d.mkdir(parents=True, exist_ok=True)
    replay = d / "replay.log"
    periods = write_replay(frames, replay)
    rec: dict = {"dir": d.name, "frames_replayed": len(frames), "periods_replayed": periods, "rc": {},
                 "errors": [], "t_begin": time.time()}
    t0 = time.monotonic()
    with (d / "ecu.out").open("wb") as fh:
        ecu = subprocess.Popen(ecu_c_command(ecu_c, "realtime")(d), stdout=fh, stderr=subprocess.STDOUT,
                               stdin=subprocess.DEVNULL, env=env)
    try:
        if not _wait_output(ecu, d / "ecu.out", "abs-ecu-c: realtime on", START_TIMEOUT_S):
            rec["errors"].append("abs-ecu-c did not start")
            return rec
        time.sleep(0.05)  # a few cycles before the first frame
        with (d / "canplayer.out").open("wb") as fh:
            player = subprocess.run(["canplayer", "-I", str(replay)], stdout=fh, stderr=subprocess.STDOUT,
                                    stdin=subprocess.DEVNULL, timeout=REPLAY_TIMEOUT_S, check=False)
        rec["rc"]["canplayer"] = player.returncode
        rec["wall_s_replay"] = round(time.monotonic() - t0, 3)
        time.sleep(0.05)  # the last frames are read
        rec["rc"]["ecu"] = _stop(ecu, signal.SIGTERM)
    except subprocess.TimeoutExpired:
        rec["errors"].append(f"canplayer did not finish within {REPLAY_TIMEOUT_S:g} s")
    finally:
        if ecu.poll() is None:
            _stop(ecu, signal.SIGKILL)
        rec["t_end"] = time.time()
        rec["wall_s"] = round(time.monotonic() - t0, 3)
    if rec["rc"].get("ecu") != 0 or rec["rc"].get("canplayer") != 0:
        rec["errors"].append(f"exit codes {rec['rc']}")
    rec["ok"] = not rec["errors"]
    return rec


def custom_road_set(frames: list[tuple[int, str]]) -> list[tuple[int, str]]:
    """The first sensor set of ``frames`` (up to its trigger) with SIM_Control's SimSurface set to CUSTOM."""
    from dbc import load_database
    from dbc.codes import Surface

    db = load_database()
    ctl = db.get_message_by_name("SIM_Control")
    out = []
    for fid, frame in frames:
        if fid == ctl.frame_id:
            values = db.decode_message(fid, bytes.fromhex(frame.partition("#")[2]), decode_choices=False)
            data = ctl.encode({**values, "SimSurface": int(Surface.CUSTOM)})
            frame = f"{fid:03X}#{data.hex().upper()}"
        out.append((fid, frame))
        if fid == SET_TRIGGER_ID:
            break
    return out


def run_refusal(out: Path, frames: list[tuple[int, str]], ecu_c: list[str], env: dict[str, str]) -> dict:
    """abs-ecu-c with ``--target paper`` told a custom road: it must exit 2 on its own, in the safe state."""
    d = out / "refusal"
    d.mkdir(parents=True, exist_ok=True)
    replay = d / "replay.log"
    write_replay(custom_road_set(frames), replay)
    rec: dict = {"dir": d.name, "rc": {}, "errors": [], "t_begin": time.time()}
    t0 = time.monotonic()
    with (d / "ecu.out").open("wb") as fh, (d / "ecu.err").open("wb") as err:
        ecu = subprocess.Popen([*ecu_c, *BUS_ARGS, "--mode", "lockstep", "--target", "paper", "--stats",
                                str(d / "ecu_stats.json")], stdout=fh, stderr=err, stdin=subprocess.DEVNULL,
                               env=env)  # fmt: skip
    try:
        if not _wait_output(ecu, d / "ecu.out", "abs-ecu-c: lockstep on", START_TIMEOUT_S):
            rec["errors"].append("abs-ecu-c did not start")
            return rec
        with (d / "canplayer.out").open("wb") as fh:
            rec["rc"]["canplayer"] = subprocess.run(["canplayer", "-I", str(replay)], stdout=fh,
                                                    stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                                                    timeout=REPLAY_TIMEOUT_S, check=False).returncode
        rec["rc"]["ecu"] = ecu.wait(timeout=REFUSAL_TIMEOUT_S)
    except subprocess.TimeoutExpired:
        rec["errors"].append(f"abs-ecu-c did not exit within {REFUSAL_TIMEOUT_S:g} s of the custom road")
    finally:
        if ecu.poll() is None:
            _stop(ecu, signal.SIGKILL)
        rec["t_end"] = time.time()
        rec["wall_s"] = round(time.monotonic() - t0, 3)
    rec["stderr"] = (d / "ecu.err").read_text(errors="replace")
    rec["stats_written"] = (d / "ecu_stats.json").exists()
    if rec["rc"] != {"canplayer": 0, "ecu": 2}:
        rec["errors"].append(f"exit codes {rec['rc']} (canplayer 0, abs-ecu-c 2 expected)")
    rec["ok"] = not rec["errors"]
    return rec


def wait_quiet(path: Path, quiet_s: float = 0.5, timeout_s: float = 20.0) -> None:
    """Until ``path`` has not grown for ``quiet_s``: candump has written what is queued on its socket.

    Under TCG, with the real-time ECU at SCHED_FIFO, candump can fall a second or more behind the bus; a
    SIGTERM then would lose the frames still in its socket buffer (seen: the last 0.4 s of a run missing)."""
    end = time.monotonic() + timeout_s
    size, since = -1, time.monotonic()
    while time.monotonic() < end:
        now_size = path.stat().st_size if path.exists() else 0
        if now_size != size:
            size, since = now_size, time.monotonic()
        elif time.monotonic() - since >= quiet_s:
            return
        time.sleep(0.05)


def main(argv: list[str] | None = None) -> int:
    """``python -m tools.vcan_guest.ecu_c_run OUT_DIR [--run ROAD:SPEED[:SENSING[:SEED]]]``."""
    ap = argparse.ArgumentParser(prog="python -m tools.vcan_guest.ecu_c_run", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)  # fmt: skip
    ap.add_argument("out", type=Path, help="results folder")
    ap.add_argument("--run", type=RunSpec.parse, default=RunSpec.parse(DEFAULT_RUN),
                    metavar="ROAD:SPEED[:SENS[:SEED]]", help=f"the lockstep stop (default {DEFAULT_RUN})")
    ap.add_argument("--ecu-c", help="the abs-ecu-c command (default: the console script next to python)")
    args = ap.parse_args(argv)
    out: Path = args.out
    out.mkdir(parents=True, exist_ok=True)
    ecu_c = [args.ecu_c] if args.ecu_c else _tool("abs-ecu-c", "controller.ecu_c")
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    _guest_rcvbuf()
    t0 = time.monotonic()
    with (out / "candump.log").open("wb") as fh, (out / "candump.err").open("wb") as err:
        candump = subprocess.Popen(["candump", "-L", IFACE], stdout=fh, stderr=err, stdin=subprocess.DEVNULL)
    time.sleep(0.3)  # candump is a C program: bound and reading long before this
    summary: dict = {"iface": IFACE, "mode": os.environ.get("VCAN_GUEST_MODE", "?"), "errors": []}
    try:
        spec = args.run
        lock = run_one(spec, out, env, ecu=ecu_c_command(ecu_c, "lockstep"))
        summary["lockstep"] = {**asdict(lock), "dir": spec.name}
        if lock.ok:
            from dbc import load_database

            db = load_database()
            ecu_ids = {db.get_message_by_name(n).frame_id
                       for n in ("ABS_PiezoCmd", "ABS_Status", "ABS_StatusDtc", "ABS_Diag")}
            frames = plant_frames(out / spec.name / "plant.log", ecu_ids)
            summary["realtime"] = run_realtime(out, frames, ecu_c, env)
            summary["refusal"] = run_refusal(out, frames, ecu_c, env)
        else:
            summary["errors"].append("lockstep run failed: " + "; ".join(lock.errors))
    finally:
        wait_quiet(out / "candump.log")
        summary["candump_rc"] = _stop(candump, signal.SIGTERM)
    rt = summary.get("realtime", {})
    summary["ok"] = (not summary["errors"] and summary["lockstep"]["ok"] and rt.get("ok", False)
                     and summary.get("refusal", {}).get("ok", False) and summary["candump_rc"] == 0)
    summary["wall_s"] = round(time.monotonic() - t0, 3)
    (out / "ecu_c.json").write_text(json.dumps(summary, indent=1) + "\n")
    print(f"abs-ecu-c on {IFACE} ({summary['mode']}): {'PASS' if summary['ok'] else 'FAIL'} in "
          f"{summary['wall_s']:.1f} s; lockstep {summary['lockstep'].get('wall_s')}, realtime "
          f"{rt.get('wall_s')} s, refusal {summary.get('refusal', {}).get('wall_s')} s", flush=True)
    return 0 if summary["ok"] else 1


if __name__ == "__main__":
    sys.exit(main())
