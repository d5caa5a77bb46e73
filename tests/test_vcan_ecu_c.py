"""``abs-ecu-c`` (the C node as its own process) on a real SocketCAN vcan0 (marker ``vcan``).

One harness session (a QEMU/TCG guest here, about 35 s; directly on a host with vcan) runs
``python -m tools.vcan_guest.ecu_c_run``: ``abs-ecu-c --mode lockstep`` against the Python ``abs-plant``
(one stop, dry asphalt from 5 m/s, realistic sensing), then ``abs-ecu-c --mode realtime`` fed by
``canplayer`` replaying that stop's plant frames onto vcan0 at one sensor set per millisecond, while
``candump -L vcan0`` records the session.  The host checks:

* lockstep, **the same stop as the Python ECU**: the plant's result (periods, stopping distance and time,
  slip RMS per wheel) equals, with ``==``, the in-process lockstep reference :func:`sim.codec_loop.run`
  with the Python ``EcuNode`` (tests/test_vcan_e2e.py shows that reference equals the Python ``abs-ecu``
  process over vcan0 bit for bit), and every ``ABS_PiezoCmd`` payload on the wire equals the reference's,
  byte for byte (E2E counter and CRC included);
* ``python -m cantools decode`` decodes every line of the candump capture (no unknown id, no error);
* every frame the C node sent passes the E2E P11 check with no counter gap, in both runs;
* SIGTERM ends each run in the safe state: the last ``ABS_PiezoCmd`` is PASS_THROUGH at 0 V on every
  wheel and the last ``ABS_Status`` requests the discharge;
* realtime: the exit statistics (JSON) report cycles, deadline misses, overruns and the lateness
  percentiles, consistent with each other and with the frames replayed; timing itself is never asserted
  (a TCG guest on a shared machine);
* refusal: ``abs-ecu-c --target paper`` sent a sensor set whose SIM_Control says CUSTOM road exits by itself
  with status 2 and abs-ecu's CalibrationRefusedError message as its one stderr line, after commanding the
  safe state on the wire (FAILSAFE, PASS_THROUGH at 0 V, the discharge request), as abs-ecu does.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest
from test_vcan_e2e import Frame, read_frames

from controller import ecu_c
from controller.core.types import Mode
from controller.node import CALIBRATION_REFUSED
from dbc import DBC_PATH, load_database
from dbc.codec import message_attribute
from dbc.e2e import E2EStatus, P11Receiver
from plant_sim.runtime import Scenario
from sim import codec_loop

pytestmark = pytest.mark.vcan

REPO = Path(__file__).resolve().parents[1]
HARNESS = [sys.executable, "-m", "tools.vcan_guest"]
DB = load_database()
RUN = ("dry_asphalt", 5.0, "realistic", 0)
ECU_TX = ("ABS_PiezoCmd", "ABS_Status", "ABS_StatusDtc", "ABS_Diag")
GUEST_TIMEOUT_S = 300


@dataclass
class Session:
    out: Path
    summary: dict
    candump: list[Frame]

    def window(self, run: str) -> list[Frame]:
        rec = self.summary[run]
        lo, hi = round(rec["t_begin"] * 1e6), round(rec["t_end"] * 1e6)
        return [f for f in self.candump if lo <= f.ts_us <= hi]

    def stats(self, run: str) -> dict:
        return json.loads((self.out / self.summary[run]["dir"] / "ecu_stats.json").read_text())


@pytest.fixture(scope="module")
def session(tmp_path_factory: pytest.TempPathFactory) -> Session:
    reuse = os.environ.get("VCAN_ECU_C_OUT")  # development: the files of an earlier session
    if reuse:
        out = Path(reuse).resolve()
    else:
        problem = ecu_c.binary_problem()
        if problem and not os.environ.get("CI"):
            pytest.skip(problem)
        assert not problem, problem
        det = subprocess.run([*HARNESS, "detect"], cwd=REPO, capture_output=True, text=True, timeout=60,
                             check=False)  # fmt: skip
        if det.returncode == 2 and not os.environ.get("CI"):
            pytest.skip(f"no vcan0 and no QEMU guest here: {det.stderr.strip()}")
        out = tmp_path_factory.mktemp("vcan-ecu-c")
        road, speed, sensing, seed = RUN
        proc = subprocess.run(
            [*HARNESS, "run", "--out", str(out), "--timeout", str(GUEST_TIMEOUT_S), "--",
             sys.executable, "-m", "tools.vcan_guest.ecu_c_run", str(out),
             f"--run={road}:{speed:g}:{sensing}:{seed}"],
            cwd=REPO, capture_output=True, text=True, timeout=GUEST_TIMEOUT_S + 60, check=False,
        )  # fmt: skip
        print(proc.stdout)
        assert proc.returncode == 0, proc.stdout + proc.stderr
    summary = json.loads((out / "ecu_c.json").read_text())
    return Session(out, summary, read_frames(out / "candump.log"))


def test_session_passed(session: Session) -> None:
    s = session.summary
    assert s["ok"] and s["iface"] == "vcan0", s
    assert s["lockstep"]["rc"] == {"plant": 0, "ecu": 0}
    assert s["realtime"]["rc"] == {"canplayer": 0, "ecu": 0}
    assert s["refusal"]["rc"] == {"canplayer": 0, "ecu": 2}
    print(f"abs-ecu-c session: wall {s['wall_s']} s, lockstep {s['lockstep']['wall_s']}, realtime "
          f"{s['realtime']['wall_s']}, refusal {s['refusal']['wall_s']}")


def test_lockstep_stop_equals_the_python_ecu(session: Session) -> None:
    road, speed, sensing, seed = RUN
    trace: list[bytes] = []
    scenario = Scenario(road=road, initial_speed_mps=speed, sensing=sensing, seed=seed)
    ref = codec_loop.run(scenario, trace=trace)
    res = json.loads((session.out / session.summary["lockstep"]["dir"] / "result.json").read_text())
    assert res["mode"] == "lockstep" and res["stopped"] and not res["ecu_timeout"] and not res["aborted"]
    assert res["periods"] == ref.periods
    assert res["stop_distance_m"] == ref.stop_distance_m
    assert res["stop_time_s"] == ref.stop_time_s
    assert all(math.isfinite(x) for x in ref.slip_rms) and res["slip_rms"] == ref.slip_rms
    assert res["cmds_accepted"] == ref.periods and res["cmds_rejected"] == 0
    cmd_id = DB.get_message_by_name("ABS_PiezoCmd").frame_id
    on_wire = [f.data for f in session.window("lockstep") if f.frame_id == cmd_id]
    assert on_wire[: ref.periods] == trace  # every command of the stop, byte for byte
    stats = session.stats("lockstep")
    assert stats["mode"] == "lockstep" and stats["cycles"] == ref.periods
    assert len(on_wire) == ref.periods + stats["safe_cycles"]  # then the stopping cycles after SIGTERM
    print(f"lockstep: {ref.periods} periods, stop {res['stop_distance_m']:.4f} m == Python ECU; "
          f"{len(on_wire)} ABS_PiezoCmd ({len(on_wire) - ref.periods} after the stop), heartbeats "
          f"{stats['heartbeats']}")


def test_cantools_decode_cli_decodes_every_line(session: Session) -> None:
    text = (session.out / "candump.log").read_text()
    res = subprocess.run([sys.executable, "-m", "cantools", "decode", "--single-line", str(DBC_PATH)],
                         input=text, capture_output=True, text=True, timeout=300, check=True)  # fmt: skip
    lines_in, lines_out = text.splitlines(), res.stdout.splitlines()
    assert len(lines_out) == len(lines_in) == len(session.candump) > 1000
    bad = [dec for frame, src, dec in zip(session.candump, lines_in, lines_out, strict=True)
           if not (dec.startswith(f"{src} :: {frame.name}(") and dec.endswith(")"))]
    assert not bad, f"{len(bad)} lines not decoded, e.g. {bad[:3]}"
    assert "Unknown frame id" not in res.stdout


@pytest.mark.parametrize("run", ["lockstep", "realtime"])
def test_node_frames_pass_e2e_without_gaps(session: Session, run: str) -> None:
    frames = session.window(run)
    protected = [n for n in ECU_TX
                 if message_attribute(DB.get_message_by_name(n), "E2E_Profile", "NONE") == "P11C"]
    assert "ABS_PiezoCmd" in protected and "ABS_Status" in protected
    for name in protected:
        m = DB.get_message_by_name(name)
        rx = P11Receiver(int(message_attribute(m, "E2E_DataID", -1)), m.length, 1)
        seen = [rx.check(f.data, len(f.data)) for f in frames if f.frame_id == m.frame_id]
        assert len(seen) > 5, (run, name)
        assert seen[0] == E2EStatus.INITIAL
        assert [E2EStatus(s).name for s in seen[1:] if s != E2EStatus.OK] == [], (run, name)


@pytest.mark.parametrize("run", ["lockstep", "realtime"])
def test_sigterm_ends_in_the_safe_state(session: Session, run: str) -> None:
    frames = session.window(run)
    cmd = DB.get_message_by_name("ABS_PiezoCmd")
    last_cmd = DB.decode_message(cmd.frame_id, [f for f in frames if f.frame_id == cmd.frame_id][-1].data,
                                 decode_choices=False)
    assert [last_cmd[f"VlvMode_{w}"] for w in ("FL", "FR", "RL", "RR")] == [0, 0, 0, 0]
    assert [last_cmd[f"PzCmdVolt_{w}"] for w in ("FL", "FR", "RL", "RR")] == [0.0] * 4
    status = DB.get_message_by_name("ABS_Status")
    last_status = DB.decode_message(status.frame_id,
                                    [f for f in frames if f.frame_id == status.frame_id][-1].data,
                                    decode_choices=False)
    assert last_status["PzDischReq"] == 1
    assert session.stats(run)["safe_cycles"] >= 2


def test_realtime_reports_deadline_misses_and_lateness(session: Session) -> None:
    st = session.stats("realtime")
    rec = session.summary["realtime"]
    print(f"realtime under canplayer: {st}")
    assert st["mode"] == "realtime" and st["period_us"] == 1000
    for key in ("cycles", "deadline_misses", "overruns", "stalls", "frames_rx", "frames_tx"):
        assert isinstance(st[key], int) and st[key] >= 0, key
    assert st["cycles"] > 0 and st["stalls"] <= st["deadline_misses"] <= st["cycles"]
    lat = (st["lateness_p50_us"], st["lateness_p99_us"], st["lateness_max_us"])
    work = (st["work_p50_us"], st["work_p99_us"], st["work_max_us"])
    for q in (lat, work):
        assert all(math.isfinite(x) and x >= 0.0 for x in q) and q[0] <= q[1] <= q[2], q
    # every replayed frame reached the node (8 MiB socket buffers in the guest: nothing dropped)
    assert st["frames_rx"] == rec["frames_replayed"] > 1000
    cmd_id = DB.get_message_by_name("ABS_PiezoCmd").frame_id
    n_cmd = sum(1 for f in session.window("realtime") if f.frame_id == cmd_id)
    assert n_cmd == st["cycles"] + st["safe_cycles"]  # one command per cycle, stopping cycles included


def test_paper_target_on_a_custom_road_is_refused_like_abs_ecu(session: Session) -> None:
    rec = session.summary["refusal"]
    assert rec["ok"] and rec["rc"] == {"canplayer": 0, "ecu": 2}, rec
    assert rec["stderr"] == f"abs-ecu-c: error: {CALIBRATION_REFUSED}\n"  # abs-ecu's words, one line
    assert not rec["stats_written"]  # as abs-ecu, which writes its statistics only after a clean stop
    frames = session.window("refusal")
    cmd, status = DB.get_message_by_name("ABS_PiezoCmd"), DB.get_message_by_name("ABS_Status")
    cmds = [DB.decode_message(cmd.frame_id, f.data, decode_choices=False) for f in frames
            if f.frame_id == cmd.frame_id]
    assert cmds and all(c[f"VlvMode_{w}"] == 0 and c[f"PzCmdVolt_{w}"] == 0.0
                        for c in cmds for w in ("FL", "FR", "RL", "RR"))  # nothing but the safe command
    last = DB.decode_message(status.frame_id, [f for f in frames if f.frame_id == status.frame_id][-1].data,
                             decode_choices=False)
    assert last["EcuMode"] == Mode.FAILSAFE and last["PzDischReq"] == 1
