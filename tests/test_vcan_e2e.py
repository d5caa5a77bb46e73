"""ECU and plant end to end on a real SocketCAN vcan0 (``python -m tools.vcan_guest``; marker ``vcan``).

One harness session for the whole module (a QEMU/TCG guest here, directly on a host with vcan) runs
``python -m tools.vcan_guest.e2e_run``: ``abs-ecu`` and ``abs-plant`` as two processes over ``-i socketcan
-c vcan0`` in lockstep mode, one full stop per road, while ``candump -L vcan0`` and ``python -m can.logger
-i socketcan -c vcan0`` record the whole session.  The host then checks the files:

* ``python -m cantools decode`` with the project's DBC decodes every candump line (and so does
  ``cantools.logreader`` + ``db.decode_message``);
* every message of the DBC schedule the run sends appears exactly as often as the number of lockstep
  periods and the DBC cycle times / start delays give (edges: see :func:`test_schedule_counts`);
* E2E P11C CRC, Data-ID nibble and alive counter are valid on every protected frame, no frame lost;
* the stopping result equals the host's in-process lockstep reference (``sim.codec_loop``) bit for bit,
  and so does every ``ABS_PiezoCmd`` payload on the bus;
* ``can.logger`` and the processes' own ``--log`` files agree with candump's capture.

``VCAN_E2E_OUT=DIR`` reuses the files of an earlier session in DIR instead of booting (development).
"""

from __future__ import annotations

import json
import math
import os
import re
import subprocess
import sys
import time
from collections import defaultdict
from dataclasses import dataclass, field
from pathlib import Path

import cantools.logreader
import pytest

from dbc import DBC_PATH, load_database
from dbc.codec import message_attribute
from dbc.e2e import E2EStatus, P11Receiver
from plant_sim.runtime import TRUTH_MESSAGES, TX_ORDER, Scenario
from sim import codec_loop

pytestmark = pytest.mark.vcan

REPO = Path(__file__).resolve().parents[1]
HARNESS = [sys.executable, "-m", "tools.vcan_guest"]
DB = load_database()
PERIOD_MS = 1
CMD, STATUS, DTC, DIAG, SIM_CONTROL = (
    "ABS_PiezoCmd", "ABS_Status", "ABS_StatusDtc", "ABS_Diag", "SIM_Control",
)  # fmt: skip
ECU_TX = (CMD, STATUS, DTC, DIAG)
#: the runs of tools.vcan_guest.e2e_run (its defaults): road, speed, sensing, seed
RUNS = (
    ("dry_asphalt", 5.0, "ideal", 0), ("wet_asphalt", 5.0, "realistic", 3), ("wet_jennite", 3.0, "ideal", 0),
)  # fmt: skip
GUEST_TIMEOUT_S = 420
# candump -L: "(ts) vcan0 123#DATA"; python-can's .log writer adds " R"/" T" (received/sent)
_FRAME_RE = re.compile(r"^\((\d+)\.(\d+)\)\s+(\S+)\s+([0-9A-Fa-f]+)#([0-9A-Fa-f]*)(?:\s+[RT])?\s*$")


@dataclass(frozen=True)
class Frame:
    """One frame line of a ``candump -L`` / python-can ``.log`` file."""

    ts_us: int  # timestamp in microseconds (as written)
    frame_id: int
    data: bytes

    @property
    def name(self) -> str:
        return DB.get_message_by_frame_id(self.frame_id).name


def read_frames(path: Path) -> list[Frame]:
    """Every line of ``path`` must be a frame line (a truncated or garbled line fails the test)."""
    frames = []
    for n, line in enumerate(path.read_text().splitlines(), 1):
        if not line.strip():
            continue
        m = _FRAME_RE.match(line)
        assert m, f"{path.name}:{n}: not a frame line: {line!r}"
        frac = m.group(2).ljust(6, "0")[:6]
        frames.append(Frame(int(m.group(1)) * 1_000_000 + int(frac), int(m.group(4), 16),
                            bytes.fromhex(m.group(5))))
    return frames


def by_id(frames: list[Frame]) -> dict[int, list[bytes]]:
    out: dict[int, list[bytes]] = defaultdict(list)
    for f in frames:
        out[f.frame_id].append(f.data)
    return dict(out)


@dataclass
class Run:
    """One stop of the session: its spec, folder, result and its slice of the candump capture."""

    road: str
    speed: float
    sensing: str
    seed: int
    dir: Path
    record: dict
    frames: list[Frame] = field(default_factory=list)

    @property
    def result(self) -> dict:
        return json.loads((self.dir / "result.json").read_text())

    @property
    def scenario(self) -> Scenario:
        return Scenario(road=self.road, initial_speed_mps=self.speed, sensing=self.sensing, seed=self.seed)


@dataclass
class Session:
    out: Path
    proc: subprocess.CompletedProcess | None
    wall_s: float
    summary: dict
    candump: list[Frame]
    runs: list[Run]


@pytest.fixture(scope="module")
def session(tmp_path_factory: pytest.TempPathFactory) -> Session:
    reuse = os.environ.get("VCAN_E2E_OUT")
    t0 = time.monotonic()
    proc = None
    if reuse:
        out = Path(reuse).resolve()
    else:
        det = subprocess.run([*HARNESS, "detect"], cwd=REPO, capture_output=True, text=True, timeout=60,
                             check=False)  # fmt: skip
        if det.returncode == 2 and not os.environ.get("CI"):
            pytest.skip(f"no vcan0 and no QEMU guest here: {det.stderr.strip()}")
        out = tmp_path_factory.mktemp("vcan-e2e")
        runs = [f"--run={r}:{v:g}:{s}:{seed}" for r, v, s, seed in RUNS]
        proc = subprocess.run(
            [*HARNESS, "run", "--out", str(out), "--timeout", str(GUEST_TIMEOUT_S), "--",
             sys.executable, "-m", "tools.vcan_guest.e2e_run", str(out), *runs],
            cwd=REPO, capture_output=True, text=True, timeout=GUEST_TIMEOUT_S + 60, check=False,
        )  # fmt: skip
        assert proc.returncode == 0, proc.stdout + proc.stderr
    wall = time.monotonic() - t0
    summary = json.loads((out / "e2e.json").read_text())
    candump = read_frames(out / "candump.log")
    runs = []
    for (road, speed, sensing, seed), rec in zip(RUNS, summary["runs"], strict=True):
        assert rec["spec"] == {"road": road, "speed": speed, "sensing": sensing, "seed": seed}
        lo, hi = round(rec["t_begin"] * 1e6), round(rec["t_end"] * 1e6)
        run = Run(road, speed, sensing, seed, out / rec["dir"], rec,
                  [f for f in candump if lo <= f.ts_us <= hi])
        runs.append(run)
    return Session(out, proc, wall, summary, candump, runs)


def _run_ids() -> list[str]:
    return [f"{r}-{v:g}-{s}" for r, v, s, _ in RUNS]


@pytest.fixture(params=range(len(RUNS)), ids=_run_ids())
def run(request: pytest.FixtureRequest, session: Session) -> Run:
    return session.runs[request.param]


def test_session_passed(session: Session) -> None:
    s = session.summary
    assert s["ok"], s
    assert s["iface"] == "vcan0"
    assert s["recorders"]["rc"] == {"canlogger": 0, "candump": 0}
    # the runs are disjoint slices of the capture that cover all of it
    assert sum(len(r.frames) for r in session.runs) == len(session.candump)
    report = json.loads((session.out / "vcan-guest.json").read_text()) if session.proc else {}
    times = {k: report.get(k) for k in ("mode", "boot_s", "command_s", "total_s")}
    per_run = {r.dir.name: r.record["wall_s"] for r in session.runs}
    print(f"vcan e2e session: {times}, harness wall {session.wall_s:.1f} s; runs {per_run}")


def test_cantools_decode_cli_decodes_every_line(session: Session) -> None:
    """``python -m cantools decode --single-line DBC < candump.log``: one decoded message per line."""
    text = (session.out / "candump.log").read_text()
    res = subprocess.run([sys.executable, "-m", "cantools", "decode", "--single-line", str(DBC_PATH)],
                         input=text, capture_output=True, text=True, timeout=300, check=True)  # fmt: skip
    lines_in = text.splitlines()
    lines_out = res.stdout.splitlines()
    assert len(lines_out) == len(lines_in) == len(session.candump)
    bad = []
    for frame, src, dec in zip(session.candump, lines_in, lines_out, strict=True):
        # decoded: "<the candump line> :: <Message>(<Signal>: <value>, ...)"
        head, sep, tail = dec.partition(" :: ")
        if not (sep and head == src and tail.startswith(f"{frame.name}(") and tail.endswith(")")):
            bad.append(dec)
    assert not bad, f"{len(bad)} lines not decoded, e.g. {bad[:3]}"
    assert "Unknown frame id" not in res.stdout


def test_cantools_logreader_and_strict_decode(session: Session) -> None:
    with (session.out / "candump.log").open() as fh:
        parsed = [f for _, f in cantools.logreader.Parser(fh).iterlines(keep_unknowns=True)]
    assert len(parsed) == len(session.candump) and None not in parsed
    for f, mine in zip(parsed, session.candump, strict=True):
        assert (f.frame_id, bytes(f.data)) == (mine.frame_id, mine.data)
        msg = DB.get_message_by_frame_id(f.frame_id)
        assert len(f.data) == msg.length
        DB.decode_message(f.frame_id, f.data, decode_choices=False)  # strict: raises on a bad frame


def _schedule(name: str) -> tuple[int, int]:
    """(divisor, offset) in periods from the DBC's GenMsgCycleTime / GenMsgStartDelayTime."""
    m = DB.get_message_by_name(name)
    assert m.cycle_time is not None and m.cycle_time % PERIOD_MS == 0
    delay = int(message_attribute(m, "GenMsgStartDelayTime", 0))
    return m.cycle_time // PERIOD_MS, delay // PERIOD_MS


def _due(periods: int, div: int, off: int = 0) -> int:
    """Number of k in [0, periods) with k >= off and (k - off) % div == 0."""
    return 0 if periods <= off else (periods - 1 - off) // div + 1


def test_schedule_counts(run: Run) -> None:
    """Every scheduled message, count derived from the lockstep periods P and the DBC cycle times.

    Plant frames (sensor set of period k when due): exact, plus one ``SIM_Control`` (STOPPED) at the end.
    ECU frames: cycle k sends ``ABS_PiezoCmd`` every period, ``ABS_Status``/``ABS_StatusDtc`` when
    k % 10 == 0, ``ABS_Status`` alone in a period whose discharge request changed (leaving INIT) and
    ``ABS_Diag`` when k % 20 == 5 (its DBC start delay) -- exact for the P in-run cycles.
    Edges, measured and bounded instead of guessed: the start edge adds H >= 1 ``ABS_Status`` heartbeats
    (the ECU announces itself every 10 ms of wall time until the plant's first set; H depends on process
    start-up time);
    the stop edge adds S safe-state cycles (2 after SIGTERM, 2 more if the plant was silent for 3 s
    before), each sending cmd + status + DTC (no diag: at most 3 frames a period).
    """
    P = run.result["periods"]
    assert P > 300
    counts = defaultdict(int)
    for f in run.frames:
        counts[f.name] += 1
    ideal = run.sensing == "ideal"
    expected: dict[str, int] = {}
    for name in TX_ORDER:
        if name in TRUTH_MESSAGES and not ideal:
            continue
        expected[name] = _due(P, *_schedule(name))
    expected[SIM_CONTROL] += 1
    # start edge: frames before the plant's first frame are ECU heartbeats only; heartbeats go on
    # (while the ECU waits for the first complete set) until its first cycle, which sends a command first
    first_plant = next(i for i, f in enumerate(run.frames) if f.name not in ECU_TX)
    assert {f.name for f in run.frames[:first_plant]} == {STATUS}
    first_cmd = next(i for i, f in enumerate(run.frames) if f.name == CMD)
    H = sum(1 for f in run.frames[:first_cmd] if f.name == STATUS)
    assert H >= first_plant >= 1
    ecu_cycles = json.loads((run.dir / "ecu_stats.json").read_text())["cycles"]
    S = ecu_cycles - P
    assert S in (2, 4), (ecu_cycles, P)
    div_status, _ = _schedule(STATUS)
    div_diag, off_diag = _schedule(DIAG)
    assert _schedule(CMD) == (1, 0) and _schedule(DTC) == (div_status, 0)
    # spontaneous ABS_Status (DBC CyclicAndSpontan): in an in-run period k % div_status != 0 whose
    # discharge request changed, each with the request the previous status frame did not carry
    spontaneous = 0
    k = -1
    last_disch = None
    for f in run.frames[first_cmd:]:
        if f.name == CMD:
            k += 1
        elif f.name == STATUS:
            disch = DB.decode_message(f.frame_id, f.data)["PzDischReq"]
            if k < P and k % div_status:
                assert disch != last_disch, k
                spontaneous += 1
            last_disch = disch
    assert spontaneous <= 4  # leaving INIT, and a PASSIVE / FAILSAFE entry or exit at most
    expected[CMD] = P + S
    expected[STATUS] = H + _due(P, div_status) + spontaneous + S
    expected[DTC] = _due(P, div_status) + S
    expected[DIAG] = _due(P, div_diag, off_diag)
    assert dict(counts) == expected
    # the nominal rate check the exact formula implies: count = P * T / cycle time, +-1 (phase)
    for name in TX_ORDER:
        if name in expected:
            nominal = P * PERIOD_MS / DB.get_message_by_name(name).cycle_time
            assert abs(counts[name] - nominal) <= 2, (name, counts[name], nominal)
    scheduled = {m.name for m in DB.messages if m.cycle_time}
    assert set(counts) == scheduled - (set() if ideal else set(TRUTH_MESSAGES))


def test_every_dbc_message_seen(session: Session) -> None:
    assert {f.name for f in session.candump} == {m.name for m in DB.messages}


def test_e2e_valid_on_every_protected_frame(run: Run) -> None:
    """P11C check with MaxDeltaCounter = 1: first frame INITIAL, every later frame OK (no loss)."""
    rx: dict[int, P11Receiver] = {}
    for m in DB.messages:
        if message_attribute(m, "E2E_Profile", "NONE") == "P11C":
            rx[m.frame_id] = P11Receiver(int(message_attribute(m, "E2E_DataID", -1)), m.length, 1)
    assert len(rx) == 9
    statuses: dict[int, list[int]] = defaultdict(list)
    for f in run.frames:
        if f.frame_id in rx:
            statuses[f.frame_id].append(rx[f.frame_id].check(f.data, len(f.data)))
    assert set(statuses) == set(rx)
    for fid, st in statuses.items():
        assert st[0] == E2EStatus.INITIAL, hex(fid)
        bad = [(i, E2EStatus(s).name) for i, s in enumerate(st[1:], 1) if s != E2EStatus.OK]
        assert not bad, (DB.get_message_by_frame_id(fid).name, bad[:5])


def test_result_equals_host_lockstep_bit_for_bit(run: Run) -> None:
    trace: list[bytes] = []
    ref = codec_loop.run(run.scenario, trace=trace)
    res = run.result
    assert res["mode"] == "lockstep" and res["stopped"] and not res["ecu_timeout"] and not res["aborted"]
    assert res["periods"] == ref.periods
    assert res["stop_distance_m"] == ref.stop_distance_m
    assert res["stop_time_s"] == ref.stop_time_s
    assert all(math.isfinite(x) for x in ref.slip_rms)
    assert res["slip_rms"] == ref.slip_rms
    assert res["cmds_accepted"] == ref.periods and res["cmds_rejected"] == 0
    # every ABS_PiezoCmd of the run on the wire == the reference's, byte for byte
    cmds = by_id(run.frames)[DB.get_message_by_name(CMD).frame_id]
    assert cmds[: ref.periods] == trace


def bus_order(frames: list[Frame], tie_us: int = 2) -> list[tuple[tuple[int, bytes], ...]]:
    """The frames in kernel-timestamp order, as groups of frames less than ``tie_us`` apart.

    The timestamp is taken when a frame enters the stack (``netif_rx``), i.e. in bus order.  The order
    in which one socket *reads* frames can differ from another's on an SMP kernel: vcan loops each frame
    back through the sending CPU's backlog, so a frame still being delivered to the sockets on CPU 0 can
    be overtaken, at some sockets, by a frame sent meanwhile from CPU 1 (seen here: candump read an
    ``ABS_PiezoCmd`` after the plant's next frames that it caused; the selftest's "42 vs 42" flake was
    a pong read before its ping).  Frames closer than ``tie_us`` (candump truncates to microseconds,
    python-can rounds) are compared as a set.
    """
    ordered = sorted(frames, key=lambda f: f.ts_us)
    groups: list[list[Frame]] = []
    for f in ordered:
        if groups and f.ts_us - groups[-1][-1].ts_us < tie_us:
            groups[-1].append(f)
        else:
            groups.append([f])
    return [tuple(sorted((f.frame_id, f.data) for f in g)) for g in groups]


def test_can_logger_agrees_with_candump(session: Session) -> None:
    """Same frames in the same (bus) order with the same kernel timestamps (candump truncates to
    microseconds, python-can rounds a float: 0 or +1 us)."""
    logged = read_frames(session.out / "canlogger.log")
    assert len(logged) == len(session.candump)
    assert bus_order(logged) == bus_order(session.candump)
    cand = sorted(session.candump, key=lambda f: (f.ts_us, f.frame_id, f.data))
    mine = sorted(logged, key=lambda f: (f.ts_us, f.frame_id, f.data))
    assert all(0 <= b.ts_us - a.ts_us <= 1 for a, b in zip(cand, mine, strict=True))
    # per ID the read order is the bus order at every socket
    assert by_id(logged) == by_id(session.candump)
    swapped = sum(1 for a, b in zip(logged, session.candump, strict=True) if (a.frame_id, a.data) !=
                  (b.frame_id, b.data))  # fmt: skip
    print(f"can.logger vs candump: {len(logged)} frames, {swapped} read in a different order (SMP)")


def test_ecu_log_agrees_with_candump(run: Run) -> None:
    """The ECU is on the bus for the whole run: per ID, its log has exactly candump's frames in
    candump's order.  (The interleaving across IDs differs by design: a process logs a frame it sends
    when it sends it, frames already queued for it when it reads them.)"""
    assert by_id(read_frames(run.dir / "ecu.log")) == by_id(run.frames)


def test_plant_log_agrees_with_candump(run: Run) -> None:
    """The plant's own frames: exactly candump's, per ID in order.  ECU frames: the plant joins after
    some heartbeats and leaves before the ECU's safe-state cycles, so per ID its log is a contiguous
    slice of candump's, holding every in-run command."""
    plant = by_id(read_frames(run.dir / "plant.log"))
    bus = by_id(run.frames)
    assert set(plant) == set(bus)
    ecu_ids = {DB.get_message_by_name(n).frame_id for n in ECU_TX}
    for fid, seq in bus.items():
        mine = plant[fid]
        if fid not in ecu_ids:
            assert mine == seq, DB.get_message_by_frame_id(fid).name
            continue
        starts = [i for i in range(len(seq) - len(mine) + 1) if seq[i] == mine[0]]
        assert any(seq[i : i + len(mine)] == mine for i in starts), DB.get_message_by_frame_id(fid).name
    assert len(plant[DB.get_message_by_name(CMD).frame_id]) >= run.result["periods"]
