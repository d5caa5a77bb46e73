"""ECU and plant as two OS processes over python-can-remote (127.0.0.1), and over the virtual bus.

* lockstep over CAN == the in-process codec loop, bit for bit (``==`` on floats), and a replay of the
  plant's log into a fresh ECU reproduces every ABS_PiezoCmd byte for byte;
* real time within 1 % of lockstep in stopping distance;
* SIGTERM of either process leaves the other in a defined state, logs readable to the last frame;
* clean start: only safe commands before the inputs are valid.

No timed asserts: waits have generous timeouts, children are always killed.  Real-time runs use
dry asphalt at 10 m/s (about 1 s of simulated braking) or 30 m/s for the SIGTERM cases.
"""

from __future__ import annotations

import json
import os
import select
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import can
import pytest

from controller import ecu_backend
from controller.runtime import EcuConfig, replay
from dbc import load_database
from plant_sim.runtime import Scenario
from sim import codec_loop
from sim.bus_run import run_virtual
from sim.hub import Hub

DB = load_database()
PY = sys.executable
WHEELS = ("FL", "FR", "RL", "RR")
CMD_ID, STATUS_ID = 0x010, 0x100
START_TIMEOUT_S = 60.0
# SCHED_FIFO for hub, ECU and plant where permitted (root / CAP_SYS_NICE); otherwise they warn and run at
# normal priority.  Only the real-time runs depend on it; every spin in them is bounded.
RT_PRIORITY = 10
RUN_TIMEOUT_S = 120.0


@pytest.fixture(scope="module")
def hub() -> Iterator[Hub]:
    h = Hub(rt_priority=RT_PRIORITY).start()
    try:
        yield h
    finally:
        h.stop()


class Procs:
    """Children of one test; all killed at teardown whatever happened."""

    def __init__(self) -> None:
        self.procs: list[subprocess.Popen[bytes]] = []

    def start(self, args: list[str], out: Path) -> subprocess.Popen[bytes]:
        p = subprocess.Popen([PY, *args], stdout=subprocess.PIPE, stderr=open(out, "wb"))  # noqa: SIM115
        self.procs.append(p)
        return p

    def kill_all(self) -> None:
        for p in self.procs:
            if p.poll() is None:
                p.kill()
            p.wait(30)


@pytest.fixture
def procs() -> Iterator[Procs]:
    ps = Procs()
    try:
        yield ps
    finally:
        ps.kill_all()


_pending: dict[int, bytes] = {}


def wait_line(p: subprocess.Popen[bytes], text: str, timeout_s: float = START_TIMEOUT_S) -> list[str]:
    """Read stdout lines until one contains ``text``; fail after ``timeout_s``.

    Reads the pipe with ``os.read`` (a buffered ``readline`` after ``select`` could hold the awaited
    line in Python's buffer while ``select`` waits for more).
    """
    assert p.stdout is not None
    fd = p.stdout.fileno()
    lines: list[str] = []
    end = time.monotonic() + timeout_s
    buf = _pending.pop(p.pid, b"")
    while True:
        while b"\n" in buf:
            line, buf = buf.split(b"\n", 1)
            lines.append(line.decode(errors="replace"))
            if text in lines[-1]:
                _pending[p.pid] = buf
                return lines
        if time.monotonic() > end:
            break
        r, _, _ = select.select([fd], [], [], 0.5)
        if r:
            chunk = os.read(fd, 65536)
            if not chunk:
                break
            buf += chunk
        elif p.poll() is not None:
            break
    raise AssertionError(f"'{text}' not seen; got {lines}")


def run_pair(procs: Procs, hub: Hub, tmp: Path, mode: str, plant: list[str],
             ecu: list[str] | None = None) -> tuple[dict, subprocess.Popen[bytes]]:
    e = procs.start(["-m", "controller", *hub.bus_args(), "--mode", mode, "--log", str(tmp / "ecu.log"),
                     "--stats", str(tmp / "ecu.json"), *(ecu or [])], tmp / "ecu.err")
    wait_line(e, "abs-ecu:")
    p = procs.start(["-m", "plant_sim", *hub.bus_args(), "--mode", mode, "--log", str(tmp / "plant.log"),
                     "--results", str(tmp / "result.json"), *plant], tmp / "plant.err")
    assert p.wait(RUN_TIMEOUT_S) == 0, (tmp / "plant.err").read_text()
    e.send_signal(signal.SIGTERM)
    assert e.wait(RUN_TIMEOUT_S) == 0, (tmp / "ecu.err").read_text()
    return json.loads((tmp / "result.json").read_text()), e


def frames(path: Path) -> list[can.Message]:
    """All frames of a log (the reader fails on a truncated or garbled line)."""
    msgs = list(can.LogReader(str(path)))
    n_lines = sum(1 for line in path.read_text().splitlines() if line.strip())
    assert len(msgs) == n_lines  # every line, including the last one, is a complete frame
    return msgs


def is_safe_cmd(msg: can.Message) -> bool:
    d = DB.decode_message(CMD_ID, bytes(msg.data), decode_choices=False)
    return all(d[f"PzCmdVolt_{w}"] == 0 and d[f"VlvMode_{w}"] == 0 for w in WHEELS)


def status(msg: can.Message) -> dict:
    return DB.decode_message(STATUS_ID, bytes(msg.data), decode_choices=False)


#: node backends a lockstep log is replayed into (both forms reproduce the log byte for byte)
NODE_BACKENDS = ("python", "c") if ecu_backend.available() else ("python",)
SC_IDEAL = Scenario(road="dry_asphalt", initial_speed_mps=10.0, sensing="ideal")
SC_REAL = Scenario(road="dry_asphalt", initial_speed_mps=10.0, sensing="realistic", seed=3)


@pytest.mark.parametrize("sc", [SC_IDEAL, SC_REAL], ids=["ideal", "realistic"])
def test_lockstep_two_processes_bit_identical(procs: Procs, hub: Hub, tmp_path: Path, sc: Scenario) -> None:
    ref = codec_loop.run(sc)
    res, _ = run_pair(procs, hub, tmp_path, "lockstep",
                      ["--road", sc.road, "--speed", str(sc.initial_speed_mps), "--sensing", sc.sensing,
                       "--seed", str(sc.seed)])
    assert res["stopped"] and not res["ecu_timeout"]
    assert res["stop_distance_m"] == ref.stop_distance_m
    assert res["stop_time_s"] == ref.stop_time_s
    assert res["slip_rms"] == ref.slip_rms
    assert res["periods"] == ref.periods and res["cmds_rejected"] == 0

    # replay of the plant's log (its own frames + the ECU's) into a fresh ECU: same commands, byte for byte
    for backend in NODE_BACKENDS:
        produced, logged = replay(str(tmp_path / "plant.log"), EcuConfig(ecu_backend=backend))
        assert len(logged) == res["periods"] and produced == logged, backend

    # clean start: every command sent before the first rear wheel-speed frame (the last input to become
    # valid) is the safe one
    ecu_log = frames(tmp_path / "ecu.log")
    first_rear = next(i for i, m in enumerate(ecu_log) if m.arbitration_id == 0x031)
    early = [m for m in ecu_log[:first_rear] if m.arbitration_id == CMD_ID]
    assert early and all(is_safe_cmd(m) for m in early)
    assert not all(is_safe_cmd(m) for m in ecu_log if m.arbitration_id == CMD_ID)


REALTIME_ATTEMPTS = 3


def test_realtime_two_processes_within_1_percent(procs: Procs, hub: Hub, tmp_path: Path) -> None:
    """Real time follows the wall clock, so a loaded machine can delay single commands past the plant's
    step (the SMC then loses a wheel for a moment).  Up to three attempts; every figure is reported."""
    ref = codec_loop.run(SC_IDEAL)  # == the lockstep result (test above)
    diffs = []
    for attempt in range(REALTIME_ATTEMPTS):
        d = tmp_path / f"attempt{attempt}"
        d.mkdir()
        prio = ["--rt-priority", str(RT_PRIORITY)]
        res, _ = run_pair(procs, hub, d, "realtime",
                          ["--road", "dry_asphalt", "--speed", "10", "--ecu-timeout", "0.25", *prio], prio)
        assert res["stopped"] and res["mode"] == "realtime"
        diffs.append(res["stop_distance_m"] / ref.stop_distance_m - 1.0)
        if abs(diffs[-1]) < 0.01 and not res["ecu_timeout"]:
            break
    print(f"real time vs lockstep distance: {[f'{x:+.3%}' for x in diffs]}")
    assert abs(diffs[-1]) < 0.01, diffs
    tmp_path = d
    stats = json.loads((tmp_path / "ecu.json").read_text())
    assert stats["cycles"] > 500 and stats["frames_rejected"] == 0
    last = frames(tmp_path / "ecu.log")
    assert is_safe_cmd([m for m in last if m.arbitration_id == CMD_ID][-1])


def test_virtual_bus_one_process() -> None:
    ref = codec_loop.run(SC_IDEAL)
    lock = run_virtual(SC_IDEAL, "lockstep")
    assert (lock.stop_distance_m, lock.stop_time_s, lock.slip_rms) == (ref.stop_distance_m, ref.stop_time_s,
                                                                       ref.slip_rms)
    # Real time follows the wall clock: on a loaded 2-core machine a stall of a few ms can cost a wheel
    # for a moment, so up to REALTIME_ATTEMPTS runs, as for the two-process test; all are reported.
    errors = []
    for _ in range(REALTIME_ATTEMPTS):
        rt = run_virtual(SC_IDEAL, "realtime")
        assert rt.stopped and not rt.ecu_timeout
        errors.append(rt.stop_distance_m / ref.stop_distance_m - 1.0)
        if abs(errors[-1]) < 0.01:
            break
    assert abs(errors[-1]) < 0.01, f"real-time distance errors of the attempts: {errors}"


def test_sigterm_ecu_plant_falls_back_to_pass_through(procs: Procs, hub: Hub, tmp_path: Path) -> None:
    e = procs.start(["-m", "controller", *hub.bus_args(), "--log", str(tmp_path / "ecu.log")],
                    tmp_path / "e.err")
    wait_line(e, "abs-ecu:")
    p = procs.start(["-m", "plant_sim", *hub.bus_args(), "--road", "dry_asphalt", "--speed", "30",
                     "--results", str(tmp_path / "result.json"), "--log", str(tmp_path / "plant.log")],
                    tmp_path / "p.err")
    wait_line(p, "abs-plant: running")
    time.sleep(0.5)  # somewhere inside the ~3 s stop; the outcome does not depend on the exact moment
    e.send_signal(signal.SIGTERM)
    assert e.wait(RUN_TIMEOUT_S) == 0
    assert p.wait(RUN_TIMEOUT_S) == 0
    res = json.loads((tmp_path / "result.json").read_text())
    assert res["ecu_timeout"] and res["stopped"] and not res["aborted"]
    ecu_log = frames(tmp_path / "ecu.log")
    cmds = [m for m in ecu_log if m.arbitration_id == CMD_ID]
    assert not all(is_safe_cmd(m) for m in cmds) and is_safe_cmd(cmds[-1])  # was active, ended safe
    last_status = status([m for m in ecu_log if m.arbitration_id == STATUS_ID][-1])
    assert last_status["PzDischReq"] == 1
    plant_log = frames(tmp_path / "plant.log")
    assert is_safe_cmd([m for m in plant_log if m.arbitration_id == CMD_ID][-1])


def test_sigterm_plant_ecu_commands_safe_state(procs: Procs, hub: Hub, tmp_path: Path) -> None:
    e = procs.start(["-m", "controller", *hub.bus_args(), "--log", str(tmp_path / "ecu.log")],
                    tmp_path / "e.err")
    wait_line(e, "abs-ecu:")
    p = procs.start(["-m", "plant_sim", *hub.bus_args(), "--road", "dry_asphalt", "--speed", "30",
                     "--results", str(tmp_path / "result.json"), "--log", str(tmp_path / "plant.log")],
                    tmp_path / "p.err")
    wait_line(p, "abs-plant: running")
    time.sleep(0.5)
    p.send_signal(signal.SIGTERM)
    assert p.wait(RUN_TIMEOUT_S) == 0
    res = json.loads((tmp_path / "result.json").read_text())
    assert res["aborted"] and not res["stopped"]
    plant_log = frames(tmp_path / "plant.log")
    last_plant_ts = max(m.timestamp for m in plant_log if m.arbitration_id != CMD_ID and not m.is_rx)
    time.sleep(0.5)  # the ECU keeps running without inputs
    assert e.poll() is None
    e.send_signal(signal.SIGTERM)
    assert e.wait(RUN_TIMEOUT_S) == 0
    ecu_log = frames(tmp_path / "ecu.log")
    cmds = [m for m in ecu_log if m.arbitration_id == CMD_ID]
    # once the inputs timed out (<= 20 ms plus slew), every command is the safe one
    after = [m for m in cmds if m.timestamp > last_plant_ts + 0.1]
    assert len(after) > 100 and all(is_safe_cmd(m) for m in after)
    st = [status(m) for m in ecu_log if m.arbitration_id == STATUS_ID and m.timestamp > last_plant_ts + 0.1]
    assert st and all(s["EcuMode"] in (3, 4) for s in st)  # PASSIVE (or FAILSAFE)
    assert st[-1]["PzDischReq"] == 1


def test_bad_cli_input_exits_2_with_one_line(tmp_path: Path) -> None:
    for args in (["-m", "controller", "--road", "mars"],
                 ["-m", "controller", "-i", "socketcan", "-c", "nope0"],
                 ["-m", "plant_sim", "-i", "virtual", "--speed", "-1"],
                 ["-m", "plant_sim", "-i", "virtual", "--scenario", str(tmp_path / "missing.toml")],
                 ["-m", "controller", "--replay", str(tmp_path / "missing.log")],
                 ["-m", "plant_sim", "-i", "udp_multicast"]):
        r = subprocess.run([PY, *args], capture_output=True, timeout=60, check=False)
        err = r.stderr.decode().strip()
        assert r.returncode == 2 and len(err.splitlines()) == 1 and "Traceback" not in err, (args, err)


@pytest.mark.parametrize("ext", [".asc", ".blf", ".log"])
def test_log_formats_and_replay(tmp_path: Path, ext: str) -> None:
    """python-can writers by extension; each log replays into a fresh ECU with identical commands."""
    res = run_virtual(SC_IDEAL, "lockstep", ecu_log=tmp_path / f"ecu{ext}",
                      plant_log=tmp_path / f"plant{ext}")
    assert res.stopped
    msgs = list(can.LogReader(str(tmp_path / f"plant{ext}")))
    assert msgs[-1].arbitration_id == 0x700  # the final SIM_Control (run state STOPPED) made it to disk
    # the log's ECU ran on the default node backend (the C node where built); a fresh ECU of each backend
    # reproduces its commands byte for byte
    for backend in NODE_BACKENDS:
        produced, logged = replay(str(tmp_path / f"plant{ext}"), EcuConfig(ecu_backend=backend))
        assert len(logged) == res.periods and produced == logged, backend


def test_sim_cli_virtual_bus(tmp_path: Path) -> None:
    r = subprocess.run([PY, "-m", "sim.cli", "--bus", "virtual", "--speed", "10", "--no-plots",
                        "--out", str(tmp_path)], capture_output=True, timeout=120, check=False)
    assert r.returncode == 0, r.stderr.decode()
    res = json.loads((tmp_path / "result.json").read_text())
    assert res["stop_distance_m"] == codec_loop.run(SC_IDEAL).stop_distance_m


def test_can_player_replay_into_lockstep_ecu(procs: Procs, hub: Hub, tmp_path: Path) -> None:
    """``python -m can.player`` of a lockstep plant log's sensor frames into a fresh lockstep ECU process
    reproduces its commands byte for byte."""
    run_virtual(SC_IDEAL, "lockstep", plant_log=tmp_path / "plant.log")
    ecu_ids = {CMD_ID, STATUS_ID, 0x101, 0x300}
    logged = [bytes(m.data) for m in frames(tmp_path / "plant.log") if m.arbitration_id == CMD_ID]
    with can.Logger(str(tmp_path / "sensors.log")) as w:  # the plant's frames only
        for m in frames(tmp_path / "plant.log"):
            if m.arbitration_id not in ecu_ids:
                w.on_message_received(m)
    e = procs.start(["-m", "controller", *hub.bus_args(), "--mode", "lockstep"], tmp_path / "e.err")
    wait_line(e, "abs-ecu:")
    with can.Bus(interface="remote", channel=hub.channel) as monitor:
        subprocess.run([PY, "-m", "can.player", *hub.bus_args(), str(tmp_path / "sensors.log")],
                       check=True, timeout=RUN_TIMEOUT_S, capture_output=True)
        produced: list[bytes] = []
        end = time.monotonic() + RUN_TIMEOUT_S
        while len(produced) < len(logged) and time.monotonic() < end:
            m = monitor.recv(1.0)
            if m is not None and m.arbitration_id == CMD_ID:
                produced.append(bytes(m.data))
    e.send_signal(signal.SIGTERM)
    assert e.wait(RUN_TIMEOUT_S) == 0
    assert produced == logged


def test_launcher_two_processes_on_self_started_hub(tmp_path: Path) -> None:
    """The README's main command: own hub (no kernel CAN here), result, logs and a headless plot."""
    r = subprocess.run([PY, "-m", "sim.launch", "--bus", "hub", "--mode", "lockstep", "--speed", "10",
                        "--out", str(tmp_path)], capture_output=True, timeout=RUN_TIMEOUT_S, check=False)
    out = r.stdout.decode()
    assert r.returncode == 0, out + r.stderr.decode()
    assert "python-can-remote hub ws://127.0.0.1:" in out and "plant.png" in out
    res = json.loads((tmp_path / "result.json").read_text())
    assert res["stop_distance_m"] == codec_loop.run(SC_IDEAL).stop_distance_m
    assert (tmp_path / "plant.png").stat().st_size > 10_000 and frames(tmp_path / "ecu.log")


def test_scenario_files_load(tmp_path: Path) -> None:
    from plant_sim.runtime import ScenarioError, load_scenario

    files = sorted((Path(__file__).resolve().parents[1] / "plant_sim" / "scenarios").glob("*.toml"))
    assert files
    for f in files:
        load_scenario(f).surface()
    assert load_scenario(files[0], initial_speed_mps=12.5).initial_speed_mps == 12.5  # flags override
    bad = tmp_path / "bad.toml"
    bad.write_text('[scenario]\nroad = "dry_asphalt"\nspeed = 3\n')
    with pytest.raises(ScenarioError, match="unknown key 'speed'"):
        load_scenario(bad)


def _complete_lines(path: Path) -> list[can.Message]:
    """Frames of a log whose writer was SIGKILLed: every complete line parses (a torn last line is
    what an OS-level kill can leave; nothing before it may be lost or garbled)."""
    text = path.read_text()
    lines = [ln for ln in text.splitlines(keepends=True) if ln.endswith("\n") and ln.strip()]
    clean = path.with_suffix(".complete.log")
    clean.write_text("".join(lines))
    return frames(clean)


def test_sigkill_ecu_plant_falls_back_to_pass_through(procs: Procs, hub: Hub, tmp_path: Path) -> None:
    e = procs.start(["-m", "controller", *hub.bus_args(), "--log", str(tmp_path / "ecu.log")],
                    tmp_path / "e.err")
    wait_line(e, "abs-ecu:")
    p = procs.start(["-m", "plant_sim", *hub.bus_args(), "--road", "dry_asphalt", "--speed", "30",
                     "--results", str(tmp_path / "result.json"), "--log", str(tmp_path / "plant.log")],
                    tmp_path / "p.err")
    wait_line(p, "abs-plant: running")
    time.sleep(0.5)
    e.send_signal(signal.SIGKILL)  # no safe command from the ECU: the plant must notice on its own
    e.wait(RUN_TIMEOUT_S)
    assert p.wait(RUN_TIMEOUT_S) == 0
    res = json.loads((tmp_path / "result.json").read_text())
    assert res["ecu_timeout"] and res["stopped"] and not res["aborted"]
    plant_log = frames(tmp_path / "plant.log")  # the surviving process's log is complete
    assert any(m.arbitration_id == CMD_ID for m in plant_log)
    _complete_lines(tmp_path / "ecu.log")


def test_sigkill_plant_ecu_commands_safe_state(procs: Procs, hub: Hub, tmp_path: Path) -> None:
    e = procs.start(["-m", "controller", *hub.bus_args(), "--log", str(tmp_path / "ecu.log")],
                    tmp_path / "e.err")
    wait_line(e, "abs-ecu:")
    p = procs.start(["-m", "plant_sim", *hub.bus_args(), "--road", "dry_asphalt", "--speed", "30",
                     "--log", str(tmp_path / "plant.log")], tmp_path / "p.err")
    wait_line(p, "abs-plant: running")
    time.sleep(0.5)
    p.send_signal(signal.SIGKILL)
    p.wait(RUN_TIMEOUT_S)
    t_kill = time.time()
    time.sleep(0.5)
    assert e.poll() is None
    e.send_signal(signal.SIGTERM)
    assert e.wait(RUN_TIMEOUT_S) == 0
    ecu_log = frames(tmp_path / "ecu.log")
    cmds = [m for m in ecu_log if m.arbitration_id == CMD_ID and m.timestamp > t_kill + 0.1]
    assert len(cmds) > 100 and all(is_safe_cmd(m) for m in cmds)
    st = [status(m) for m in ecu_log if m.arbitration_id == STATUS_ID and m.timestamp > t_kill + 0.1]
    assert st and all(s["EcuMode"] in (3, 4) and s["PzDischReq"] == 1 and s["WarnLamp"] == 1 for s in st)
    _complete_lines(tmp_path / "plant.log")
