"""``abs-buscheck``: clean traffic conforms, every injected fault is reported where it is and nowhere else.

Traffic used:

* a *synthetic bus* built from the DBC alone (every message at its ``GenMsgCycleTime`` and start delay,
  start values packed by :mod:`dbc.codec` with E2E): exact timing, independent of the machine's load;
* a clean **lockstep** run of ECU + plant on python-can's virtual bus (:func:`sim.bus_run.run_virtual`),
  its ``ecu.log`` / ``plant.log`` (timestamps not real time: ``--no-timing``);
* a clean **real-time** ``abs-launch`` run (two processes over the local hub), its logs, timing checked;
* a lockstep run with the **plant's fault kinds** injected (:mod:`plant_sim.faults`), and the clean
  lockstep log with **crafted frames** (wrong CRC, wrong Data-ID nibble, counter 0xF, skipped and repeated
  counter, wrong DLC, out-of-range value, SNA, unknown ID) and the synthetic bus with a message at half
  its rate.

Each fault test compares the whole per-message finding table with the expected one, so a finding on
the wrong message, a wrong count or an extra finding anywhere fails.
"""

from __future__ import annotations

import json
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any

import can
import pytest

from buscheck.check import Checker
from buscheck.cli import main
from buscheck.report import Options, build_report, format_report
from dbc import e2e, load_database
from dbc.bus import bitrate, frame_bits_worst_case
from dbc.codec import Codec, message_attribute
from plant_sim.faults import parse_fault
from plant_sim.runtime import Scenario
from sim.bus_run import run_virtual

REPO = Path(__file__).resolve().parents[1]
DB = load_database()
COUNT_KEYS = ("dlc_mismatch", "crc_error", "wrong_data_id", "invalid_counter", "repeated", "skipped",
              "wrong_sequence", "lost")  # fmt: skip


# ----------------------------------------------------------------------------------------------- helpers
def run_cli(args: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    try:
        rc = main(args)
    except SystemExit as exc:  # argparse's errors exit from parse_args (status 2), as the console script
        rc = int(exc.code or 0)
    out, err = capsys.readouterr()
    return rc, out, err


def check(frames: list[can.Message], timing: bool = True, **kw: Any) -> dict[str, Any]:
    chk = Checker(DB, kw.pop("node", None))
    for f in frames:
        chk.feed(f)
    return build_report(chk, Options(timing=timing, **kw))


def findings(rep: dict[str, Any]) -> dict[str, dict[str, Any]]:
    """Per message: the non-zero counts, ranges and SNA (the whole table, for exact comparisons)."""
    out: dict[str, dict[str, Any]] = {}
    for m in rep["messages"]:
        f: dict[str, Any] = {k: m[k] for k in COUNT_KEYS if m[k]}
        if m["out_of_range"]:
            f["out_of_range"] = m["out_of_range"]
        if m["sna"]:
            f["sna"] = m["sna"]
        if f:
            out[m["name"]] = f
    return out


def violating(rep: dict[str, Any]) -> dict[str, list[str]]:
    return {m["name"]: m["violations"] for m in rep["messages"] if m["violations"]}


def read_log(path: Path) -> list[can.Message]:
    return list(can.LogReader(str(path)))


def write_log(path: Path, frames: list[can.Message]) -> Path:
    with can.Logger(str(path)) as log:
        for f in frames:
            log.on_message_received(f)
    return path


def synthetic_bus(duration_s: float = 2.0, cycle_override_ms: dict[str, int] | None = None,
                  names: set[str] | None = None) -> list[can.Message]:
    """Every DBC message at its GenMsgCycleTime (start delay honoured), start values, E2E by dbc.codec."""
    codec = Codec.from_path()
    frames: list[tuple[float, int, can.Message]] = []
    t0 = 1_700_000_000.0
    for m in codec.messages:
        if names is not None and m.name not in names:
            continue
        msg = DB.get_message_by_name(m.name)
        cycle_ms = (cycle_override_ms or {}).get(m.name, msg.cycle_time)
        delay_ms = int(message_attribute(msg, "GenMsgStartDelayTime", 0))
        n = round((duration_s * 1000 - delay_ms) / cycle_ms)
        for i in range(n):
            if m.pack_protected is not None:
                m.pack_protected(m.values, m.buf)
            else:
                m.pack(m.values, m.buf)
            t = t0 + (delay_ms + i * cycle_ms) / 1000.0
            frame = can.Message(timestamp=t, arbitration_id=m.frame_id, data=bytes(m.buf),
                                is_extended_id=False, dlc=m.length)
            frames.append((t, m.frame_id, frame))
    return [f for _, _, f in sorted(frames, key=lambda x: (x[0], x[1]))]


def reprotect(frame: can.Message, *, data_id: int | None = None, counter: int | None = None,
              **raw: int) -> can.Message:
    """A copy of ``frame`` with raw signal values changed and P11C redone (same counter by default)."""
    msg = DB.get_message_by_frame_id(frame.arbitration_id)
    values = msg.decode(bytes(frame.data), decode_choices=False, scaling=False)
    values.update(raw)
    buf = bytearray(msg.encode(values, scaling=False, strict=False, padding=False))
    if message_attribute(msg, "E2E_Profile", "NONE") == "P11C":
        did = int(message_attribute(msg, "E2E_DataID", 0)) if data_id is None else data_id
        cnt = (frame.data[1] & 0x0F) if counter is None else counter
        buf[1] = (((did >> 8) & 0x0F) << 4) | (cnt & 0x0F)
        buf[0] = e2e.p11_crc(buf, len(buf), did)
    return can.Message(timestamp=frame.timestamp, arbitration_id=frame.arbitration_id, data=bytes(buf),
                       is_extended_id=False, dlc=len(buf))


def nth(frames: list[can.Message], name: str, k: int) -> int:
    """Index in ``frames`` of the k-th (0-based) frame of message ``name``."""
    fid = DB.get_message_by_name(name).frame_id
    return [i for i, f in enumerate(frames) if f.arbitration_id == fid][k]


# ---------------------------------------------------------------------------------------------- fixtures
@pytest.fixture(scope="module")
def lockstep(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A clean lockstep stop (IDEAL sensing: every DBC message is on the bus), both processes' logs."""
    d = tmp_path_factory.mktemp("lockstep")
    res = run_virtual(Scenario(road="dry_asphalt", initial_speed_mps=5.0, sensing="ideal"), "lockstep",
                      ecu_log=d / "ecu.log", plant_log=d / "plant.log")
    assert res.stopped and not res.ecu_timeout
    return d


REALTIME_ATTEMPTS = 3
REALTIME_SLACK = 1.05  # the plant kept real time: wall time <= 1.05 x its simulated time


@pytest.fixture(scope="module")
def realtime(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, list[str]]:
    """A clean real-time ``abs-launch`` run (ECU and plant processes, local hub): its folder.

    On a busy machine the plant can fall behind real time (it then sends its 1 ms frames every 1.3 ms,
    which the checker rightly reports); such a run is recorded and repeated, up to 3 runs.
    """
    tried: list[str] = []
    for attempt in range(REALTIME_ATTEMPTS):
        d = tmp_path_factory.mktemp(f"realtime{attempt}")
        proc = subprocess.run([sys.executable, "-m", "sim.launch", "--bus", "hub", "--mode", "realtime",
                               "--road", "dry_asphalt", "--speed", "10", "--no-plots", "--out", str(d)],
                              cwd=REPO, capture_output=True, text=True, timeout=300, check=False)  # fmt: skip
        assert proc.returncode == 0, proc.stdout + proc.stderr
        res = json.loads((d / "result.json").read_text())
        ratio = res["wall_time_s"] / (res["periods"] * 1e-3)
        tried.append(f"run {attempt + 1}: plant wall time {ratio:.2f} x simulated time")
        if ratio <= REALTIME_SLACK:
            return d, tried
    # Not the checker's fault: without a real-time log there is nothing to judge.  Its timing verdicts on
    # traffic of known timing (half rate, jitter, gaps, out-of-order stamps) are tested on synthetic buses.
    pytest.skip("the plant never kept real time on this machine (overloaded?): " + "; ".join(tried))


# ------------------------------------------------------------------------------------------ clean traffic
def test_synthetic_bus_conforms_with_timing_and_the_dbc_bus_load() -> None:
    frames = synthetic_bus()
    rep = check(frames, jitter=True)
    assert rep["conforms"], format_report(rep)
    assert {m["name"]: m["verdict"] for m in rep["messages"]} == {m.name: "ok" for m in DB.messages}
    for m in rep["messages"]:
        assert m["period"]["median_ms"] == pytest.approx(m["cycle_ms"], abs=1e-3)
    # the observed load is the DBC schedule's: sum of bits(DLC) / cycle over all messages
    nominal = sum(frame_bits_worst_case(m.length) * 1000.0 / m.cycle_time for m in DB.messages)
    load = rep["bus_load"]
    assert load["bitrate"] == bitrate(DB) == 1_000_000
    assert load["load_percent"] == pytest.approx(100.0 * nominal / 1e6, rel=0.01)


def _first_diag_sna(frames: list[can.Message]) -> list[can.Message]:
    """The log with its first ``ABS_Diag`` as the ECU sends it while its estimate is not valid (every signal
    SNA, the frame of an INIT / safe period). Since ``ABS_Diag``'s 5 ms phase (never in the status pair's
    period, none while stopping) a clean lockstep stop has no diag in such a period, so it is made here."""
    diag = DB.get_message_by_name("ABS_Diag")
    sna = {s.name: next(k for k, v in (s.choices or {}).items() if str(v) == "SNA") for s in diag.signals}
    i = next(j for j, f in enumerate(frames) if f.arbitration_id == diag.frame_id)
    return [*frames[:i], reprotect(frames[i], **sna), *frames[i + 1:]]


def test_clean_lockstep_logs_conform_without_timing(lockstep: Path, capsys: pytest.CaptureFixture[str],
                                                    tmp_path: Path) -> None:
    for name in ("ecu.log", "plant.log"):
        out_json = tmp_path / f"{name}.json"
        log = write_log(tmp_path / f"sna_{name}", _first_diag_sna(read_log(lockstep / name)))
        args = ["--log", str(log), "--no-timing", "--json", str(out_json)]
        rc, out, err = run_cli(args, capsys)
        assert rc == 0, out + err
        assert "timing NOT checked" in out and "CONFORMS" in out and err == ""
        rep = json.loads(out_json.read_text())
        assert rep["conforms"] and not rep["timing_checked"] and rep["bus_load"]["load_percent"] is None
        assert {m["name"]: m["verdict"] for m in rep["messages"]} == {m.name: "ok" for m in DB.messages}
        assert all(m["period"] is None for m in rep["messages"])
        # the ECU's ABS_Diag carries SNA before its estimate is valid: reported, not a violation
        diag = next(m for m in rep["messages"] if m["name"] == "ABS_Diag")
        assert diag["sna"] and not diag["violations"] and diag["notes"]


def test_lockstep_timestamps_fail_the_timing_check(lockstep: Path) -> None:
    """Why --no-timing exists: a lockstep run is faster than real time, so its periods are not the DBC's."""
    rep = check(read_log(lockstep / "ecu.log"))
    assert not rep["conforms"]
    assert any("period median" in v for vs in violating(rep).values() for v in vs)
    assert findings(rep) == findings(check(read_log(lockstep / "ecu.log"), timing=False))


def test_strict_sna_makes_the_diag_sna_a_violation(lockstep: Path) -> None:
    assert violating(check(read_log(lockstep / "ecu.log"), timing=False, strict_sna=True)) == {}
    rep = check(_first_diag_sna(read_log(lockstep / "ecu.log")), timing=False, strict_sna=True)
    assert list(violating(rep)) == ["ABS_Diag"]


def test_clean_realtime_launch_logs_pass_the_timing_checks(realtime: tuple[Path, list[str]], tmp_path: Path,
                                                           capsys: pytest.CaptureFixture[str]) -> None:
    folder, tried = realtime
    print("; ".join(tried))
    res = json.loads((folder / "result.json").read_text())
    assert res["stopped"] and res["mode"] == "realtime"
    for name in ("ecu.log", "plant.log"):
        rc, out, err = run_cli(["--log", str(folder / name), "--json", str(tmp_path / "r.json")], capsys)
        rep = json.loads((tmp_path / "r.json").read_text())
        assert rc == 0, f"{name}: {out}{err}\n{tried}"
        assert rep["timing_checked"] and "timing NOT checked" not in out
        for m in rep["messages"]:
            assert m["verdict"] == "ok", m
            tol = m["cycle_ms"] * 0.1
            assert abs(m["period"]["median_ms"] - m["cycle_ms"]) <= tol, m
        assert 20.0 < rep["bus_load"]["load_percent"] < 80.0


# ------------------------------------------------------------------------------------------ crafted faults
def test_crafted_frames_each_reported_on_its_message_only(lockstep: Path, tmp_path: Path,
                                                          capsys: pytest.CaptureFixture[str]) -> None:
    frames = read_log(lockstep / "ecu.log")
    # (replace frame) wrong CRC, wrong Data-ID nibble (a valid CRC over another message's Data ID),
    # counter 0xF with a valid CRC, an out-of-range voltage, an SNA pressure, a wrong DLC
    i = nth(frames, "ABS_Status", 20)
    bad = bytearray(frames[i].data)
    bad[0] ^= 0x5A
    frames[i] = can.Message(timestamp=frames[i].timestamp, arbitration_id=frames[i].arbitration_id,
                            data=bytes(bad), is_extended_id=False, dlc=len(bad))
    i = nth(frames, "WSS_WhlSpdFront", 40)
    frames[i] = reprotect(frames[i], data_id=int(message_attribute(
        DB.get_message_by_name("VEH_Sensors"), "E2E_DataID", 0)))
    i = nth(frames, "PIEZO_AmpStatus", 30)
    frames[i] = reprotect(frames[i], counter=0xF)
    i = nth(frames, "ABS_PiezoCmd", 100)
    frames[i] = reprotect(frames[i], PzCmdVolt_FL=800)  # 0.5 V/bit: 400 V > 350 V
    i = nth(frames, "PIEZO_BrakePressure", 200)
    frames[i] = reprotect(frames[i], BrkPrs_RR=4095)  # the SNA code
    i = nth(frames, "PIEZO_AmpFault", 10)
    frames[i] = can.Message(timestamp=frames[i].timestamp, arbitration_id=frames[i].arbitration_id,
                            data=bytes(frames[i].data[:5]), is_extended_id=False, dlc=5)
    # (insert) a repeated counter, an unknown ID; (remove) one frame: a skipped counter
    i = nth(frames, "VEH_Sensors", 30)
    frames.insert(i + 1, frames[i])
    frames.insert(nth(frames, "ABS_PiezoCmd", 300), can.Message(
        timestamp=frames[0].timestamp, arbitration_id=0x123, data=b"\x01\x02", is_extended_id=False))
    del frames[nth(frames, "WSS_WhlSpdRear", 50)]
    log = write_log(tmp_path / "crafted.log", frames)
    rc, out, err = run_cli(["--log", str(log), "--no-timing", "--json", str(tmp_path / "c.json")], capsys)
    assert rc == 1 and err == ""
    rep = json.loads((tmp_path / "c.json").read_text())
    clean = findings(check(read_log(lockstep / "ecu.log"), timing=False))
    assert clean == {}  # a clean stop: no ABS_Diag in an INIT / safe period since its 5 ms phase
    expected = {
        **clean,
        "ABS_Status": {"crc_error": 1},
        "WSS_WhlSpdFront": {"wrong_data_id": 1},
        "PIEZO_AmpStatus": {"invalid_counter": 1},
        "ABS_PiezoCmd": {"out_of_range": {"PzCmdVolt_FL": 1}},
        "PIEZO_BrakePressure": {"sna": {"BrkPrs_RR": 1}},
        "PIEZO_AmpFault": {"dlc_mismatch": 1},
        "VEH_Sensors": {"repeated": 1},
        "WSS_WhlSpdRear": {"skipped": 1, "lost": 1},
    }
    assert findings(rep) == expected
    # the SNA is an observation; everything else is a violation of its own message
    assert set(violating(rep)) == set(expected) - {"ABS_Diag", "PIEZO_BrakePressure"}
    assert rep["unknown"] == [{"frame_id": 0x123, "extended": False, "count": 1, "dlc_seen": [2],
                               "first_frame": rep["unknown"][0]["first_frame"]}]
    assert rep["violations"] == 7 + 1  # seven messages, one bus finding (the unknown ID)
    assert "PzCmdVolt_FL out of range (400 V, DBC -350..350" in out
    assert "(not in the DBC)     0x123" in out


def test_half_rate_is_a_period_violation_of_that_message_only() -> None:
    """ABS_Status sent every 20 ms instead of 10 (counter still +1 per frame: only the rate is wrong)."""
    rep = check(synthetic_bus(cycle_override_ms={"ABS_Status": 20}))
    assert findings(rep) == {}
    bad = violating(rep)
    assert list(bad) == ["ABS_Status"] and len(bad["ABS_Status"]) == 1
    assert "period median 20.000 ms, DBC 10 ms +-10 %" in bad["ABS_Status"][0]
    # a wider tolerance accepts it; --no-timing does not look
    assert check(synthetic_bus(cycle_override_ms={"ABS_Status": 20}), tolerance=1.01)["conforms"]
    assert check(synthetic_bus(cycle_override_ms={"ABS_Status": 20}), timing=False)["conforms"]


def with_extra_frames(frames: list[can.Message], name: str, extra_s: list[float]) -> list[can.Message]:
    """``frames`` with frames of ``name`` added at ``extra_s`` [s after the first frame], its counters
    renumbered in time order (a sender whose E2E counter advances on every frame it sends)."""
    fid = DB.get_message_by_name(name).frame_id
    own = [f for f in frames if f.arbitration_id == fid]
    t0 = frames[0].timestamp
    added = [can.Message(timestamp=t0 + dt, arbitration_id=fid, data=own[0].data, is_extended_id=False,
                         dlc=own[0].dlc) for dt in extra_s]
    mine = sorted(own + added, key=lambda f: f.timestamp)
    mine = [reprotect(f, counter=i % 15) for i, f in enumerate(mine)]
    rest = [f for f in frames if f.arbitration_id != fid]
    return sorted(rest + mine, key=lambda f: f.timestamp)


def test_spontaneous_abs_status_frames_are_not_a_period_violation() -> None:
    """ABS_Status is CyclicAndSpontan (the ECU sends it also in the period its discharge request changes):
    frames between its cycles are counted as spontaneous and left out of the period, with --jitter too;
    the same frames in ABS_StatusDtc (Cyclic) fail the jitter check; ABS_Status at twice its rate is a
    violation (as many spontaneous frames as cyclic ones), at half its rate still one."""
    assert DB.get_message_by_name("ABS_Status").send_type == "CyclicAndSpontan"
    extra = [0.103, 0.507, 1.0095]  # 3 ms and 7 ms after a cyclic frame, 0.5 ms before one
    frames = with_extra_frames(synthetic_bus(), "ABS_Status", extra)
    for jitter in (False, True):
        rep = check(frames, jitter=jitter)
        assert rep["conforms"], violating(rep)
        st = next(m for m in rep["messages"] if m["name"] == "ABS_Status")
        assert st["spontaneous"] == 3 and st["skipped"] == 0
        assert st["period"]["median_ms"] == pytest.approx(10.0, abs=1e-3)
        assert st["period"]["p1_ms"] >= 9.0 and st["period"]["p99_ms"] <= 11.0
        assert st["notes"] == ["3 spontaneous frame(s) between the cycles (CyclicAndSpontan), "
                               "not in the period statistics"]
    bad = violating(check(with_extra_frames(synthetic_bus(), "ABS_StatusDtc", extra), jitter=True))
    assert list(bad) == ["ABS_StatusDtc"] and bad["ABS_StatusDtc"][0].startswith("period p1/p99 3.000/")
    bad = violating(check(synthetic_bus(cycle_override_ms={"ABS_Status": 5})))
    assert list(bad) == ["ABS_Status"] and bad["ABS_Status"] == [
        "200 spontaneous frame(s) between the cycles (CyclicAndSpontan), not in the period statistics: "
        "as many as cyclic frames, sent faster than its cycle"]
    assert list(violating(check(synthetic_bus(cycle_override_ms={"ABS_Status": 20})))) == ["ABS_Status"]


def test_dropping_every_other_frame_of_an_unprotected_message(tmp_path: Path) -> None:
    """Half the ABS_Diag frames lost (no E2E there): the period shows it, nothing else does."""
    frames = synthetic_bus()
    fid = DB.get_message_by_name("ABS_Diag").frame_id
    idx = [i for i, f in enumerate(frames) if f.arbitration_id == fid]
    keep = set(range(len(frames))) - set(idx[1::2])
    rep = check([f for i, f in enumerate(frames) if i in keep])
    assert findings(rep) == {} and list(violating(rep)) == ["ABS_Diag"]
    diag = next(m for m in rep["messages"] if m["name"] == "ABS_Diag")
    assert diag["period"]["median_ms"] == pytest.approx(40.0, abs=1e-3)


def test_jitter_option_flags_late_frames_and_a_missing_one() -> None:
    frames = synthetic_bus(duration_s=1.0)
    fid = DB.get_message_by_name("VEH_Sensors").frame_id
    idx = [i for i, f in enumerate(frames) if f.arbitration_id == fid]
    for i in idx[5::10]:
        frames[i].timestamp += 0.002  # every 10th frame 2 ms late of 5: 10 % of the gaps 7 ms, 10 % 3 ms
    assert check(frames)["conforms"]  # the median is still 5 ms
    bad = violating(check(frames, jitter=True))
    assert list(bad) == ["VEH_Sensors"] and bad["VEH_Sensors"] == [
        "period p1/p99 3.000/7.000 ms outside 4.5..5.5 ms"]
    # one unprotected frame missing: no E2E to see it, the gap of two cycles does
    diag = DB.get_message_by_name("ABS_Diag").frame_id
    frames = synthetic_bus(duration_s=1.0)
    del frames[[i for i, f in enumerate(frames) if f.arbitration_id == diag][20]]
    assert check(frames)["conforms"]
    bad = violating(check(frames, jitter=True))
    assert list(bad) == ["ABS_Diag"] and bad["ABS_Diag"] == [
        "period p1/p99 20.000/40.000 ms outside 18..22 ms",
        "max gap 40.000 ms >= 1.5 cycles (a frame missing)"]


def test_frames_are_checked_in_timestamp_order() -> None:
    """Two ABS_Status frames read swapped but stamped in bus order (vcan on SMP): no finding; the same
    frames really sent in the wrong order (stamps swapped too): counters n-1, n+1, n, n+2 seen, i.e. a
    skip of one, a step back, a skip of one."""
    frames = synthetic_bus(1.0)
    fid = DB.get_message_by_name("ABS_Status").frame_id
    a, b = [i for i, f in enumerate(frames) if f.arbitration_id == fid][40:42]
    frames[a], frames[b] = frames[b], frames[a]
    assert check(frames, jitter=True)["conforms"]
    ta, tb = frames[a].timestamp, frames[b].timestamp
    frames[a].timestamp, frames[b].timestamp = tb, ta
    assert findings(check(frames, timing=False)) == {"ABS_Status": {"skipped": 2, "lost": 2,
                                                                    "wrong_sequence": 1}}


# ------------------------------------------------------------------------------------------- plant faults
PLANT_FAULTS = (
    "frame_loss,message=WSS_WhlSpdFront,start_s=0.0995,end_s=0.1005",  # one frame lost
    "corrupt_crc,message=VEH_Sensors,start_s=0.1995,end_s=0.2005",  # one frame's CRC inverted
    "frozen_counter,message=PIEZO_AmpStatus,start_s=0.2995,end_s=0.3405",  # 5 frames, one counter
    "delay,message=PIEZO_AmpFault,value=0.025,start_s=0.3995,end_s=0.4005",  # one frame 2.5 cycles late
    # one WSS_WhlSpdRear frame of ~10 ms ago sent again (0.0099 s: the plant matches recorded frames
    # within half a period but stops at the first one later than exactly t - value, see the report)
    "replay,message=WSS_WhlSpdRear,value=0.0099,start_s=0.5005,end_s=0.5025",
    "bus_flood,value=1,start_s=0.6005,end_s=0.6035",  # 3 periods, 1 flood frame each, no plant loss
    "sensor_stuck,wheel=RL,start_s=0.1",  # values stay in range: invisible on the wire, by design
)


def test_plant_fault_kinds_each_reported_on_its_message(tmp_path: Path) -> None:
    sc = Scenario(road="dry_asphalt", initial_speed_mps=8.0, sensing="realistic", seed=1,
                  faults=tuple(parse_fault(s) for s in PLANT_FAULTS))
    res = run_virtual(sc, "lockstep", ecu_log=tmp_path / "ecu.log", plant_log=tmp_path / "plant.log")
    assert res.stop_time_s > 0.65  # every fault window lies inside the stop
    for name in ("ecu.log", "plant.log"):
        rep = check(read_log(tmp_path / name), timing=False)
        got = findings(rep)
        assert set(got.pop("ABS_Diag")["sna"]) == {"VehSpdEst", "Slip_FL", "Slip_FR", "Slip_RL", "Slip_RR"}
        assert got == {
            "WSS_WhlSpdFront": {"skipped": 1, "lost": 1},
            "VEH_Sensors": {"crc_error": 1},  # the next frame's counter step is explained by it
            # frozen: 4 frames repeat the first one's counter, then the sender's real counter is 5 ahead
            "PIEZO_AmpStatus": {"repeated": 4, "wrong_sequence": 1},
            # delayed: its successor skips it, it then arrives 2 frames later (a step back), and the
            # frame after it steps forward again past the two already seen
            "PIEZO_AmpFault": {"skipped": 1, "lost": 1, "wrong_sequence": 2},
            # replayed: the old counter (a step back), then the next real frame (a jump ahead)
            "WSS_WhlSpdRear": {"wrong_sequence": 2},
        }, name
        assert rep["unknown"] == [{"frame_id": 0x001, "extended": False, "count": 3, "dlc_seen": [8],
                                   "first_frame": rep["unknown"][0]["first_frame"]}]
        assert set(violating(rep)) == {"WSS_WhlSpdFront", "VEH_Sensors", "PIEZO_AmpStatus",
                                       "PIEZO_AmpFault", "WSS_WhlSpdRear"}
        # the ECU reacts to the faults (DTCs, modes), but its own traffic stays conforming
        assert all(m["verdict"] == "ok" for m in rep["messages"] if "ABS_ECU" in m["senders"])


# ---------------------------------------------------------------------------------- scope and log formats
def test_node_option_checks_only_that_senders_messages(lockstep: Path) -> None:
    frames = read_log(lockstep / "ecu.log")
    rep = check(frames, timing=False, node="PIEZO_AMP")
    names = [m["name"] for m in rep["messages"]]
    by_id = sorted(DB.messages, key=lambda m: m.frame_id)
    assert names == [m.name for m in by_id if "PIEZO_AMP" in m.senders]
    assert rep["conforms"] and rep["other_node_frames"] > 0
    # the node under test is required on the bus: silent, its cyclic messages are absent
    rep = check([f for f in frames if DB.get_message_by_frame_id(f.arbitration_id).senders != ["PIEZO_AMP"]],
                timing=False, node="PIEZO_AMP")
    assert {m["name"]: m["verdict"] for m in rep["messages"]} == {n: "absent" for n in names}
    assert not rep["conforms"]


def test_absent_cyclic_message_of_a_present_sender_is_a_violation() -> None:
    diag = DB.get_message_by_name("ABS_Diag").frame_id
    frames = [f for f in synthetic_bus(1.0) if f.arbitration_id != diag]
    rep = check(frames)
    assert list(violating(rep)) == ["ABS_Diag"]
    assert next(m for m in rep["messages"] if m["name"] == "ABS_Diag")["verdict"] == "absent"
    # a CyclicIfActive message that is never sent is only an observation (IDEAL-run truth frames)
    truth = DB.get_message_by_name("SIM_TruthSpeed").frame_id
    rep = check([f for f in synthetic_bus(1.0) if f.arbitration_id != truth])
    assert rep["conforms"]
    assert next(m for m in rep["messages"] if m["name"] == "SIM_TruthSpeed")["verdict"] == "inactive"


@pytest.mark.parametrize("suffix", [".log", ".asc", ".blf"])
def test_log_formats_give_the_same_report(suffix: str, tmp_path: Path,
                                          capsys: pytest.CaptureFixture[str]) -> None:
    frames = synthetic_bus(1.0)
    frames.append(can.Message(timestamp=frames[-1].timestamp + 1e-4, arbitration_id=0x1ABCDE, data=b"\x00",
                              is_extended_id=True))
    log = write_log(tmp_path / f"bus{suffix}", frames)
    rc, out, err = run_cli(["--log", str(log), "--json", str(tmp_path / "r.json")], capsys)
    rep = json.loads((tmp_path / "r.json").read_text())
    assert rc == 1 and rep["frames"] == len(frames) and err == ""
    assert findings(rep) == {} and violating(rep) == {}
    assert rep["unknown"][0]["frame_id"] == 0x1ABCDE and rep["unknown"][0]["extended"]
    assert all(m["verdict"] == "ok" for m in rep["messages"])
    assert "0x001ABCDEx" in out


def test_duration_limits_a_log(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    log = write_log(tmp_path / "bus.log", synthetic_bus(2.0))
    rc, out, _ = run_cli(["--log", str(log), "--duration", "0.5", "--json", str(tmp_path / "r.json")], capsys)
    rep = json.loads((tmp_path / "r.json").read_text())
    assert rc == 0 and "CONFORMS" in out
    cmd = next(m for m in rep["messages"] if m["name"] == "ABS_PiezoCmd")
    assert cmd["count"] == 501  # t = 0 .. 0.5 s at 1 ms


# ------------------------------------------------------------------------------------------------- live
def _feed_virtual(channel: str, frames: list[can.Message], start: threading.Event) -> None:
    bus = can.Bus(interface="virtual", channel=channel)
    try:
        start.wait(10)
        time.sleep(0.2)
        for f in frames:
            bus.send(f)
    finally:
        bus.shutdown()


@pytest.mark.parametrize("tty", [False, True])
def test_live_mode_on_a_virtual_bus(tty: bool, tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                    monkeypatch: pytest.MonkeyPatch) -> None:
    channel = f"buscheck-{tty}-{time.monotonic_ns()}-virtual"
    frames = synthetic_bus(0.5)
    start = threading.Event()
    th = threading.Thread(target=_feed_virtual, args=(channel, frames, start), daemon=True)
    th.start()
    monkeypatch.setattr(sys.stdout, "isatty", lambda: tty)
    orig_bus = can.Bus

    def bus(*a: Any, **kw: Any) -> can.BusABC:  # the listener is up: let the sender start
        b = orig_bus(*a, **kw)
        start.set()
        return b

    monkeypatch.setattr(can, "Bus", bus)
    rc, out, err = run_cli(["-i", "virtual", "-c", channel, "--duration", "1.5", "--refresh", "0.5",
                            "--no-timing", "--json", str(tmp_path / "live.json")], capsys)
    th.join(10)
    rep = json.loads((tmp_path / "live.json").read_text())
    assert rc == 0, out + err
    assert rep["frames"] == len(frames) and rep["conforms"] and rep["source"].startswith("live ")
    assert "listening on" in out
    if tty:
        assert "\x1b[H\x1b[2J" in out  # the table redrawn in place
    else:
        assert "\x1b[" not in out
        assert sum(1 for line in out.splitlines() if line.startswith("[") and "CONFORMS" in line) >= 1


def test_live_adapter_failure_ends_the_run_with_the_report(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                                          monkeypatch: pytest.MonkeyPatch) -> None:
    frames = synthetic_bus(0.2)

    class Unplugged:
        channel_info = "fake adapter"

        def __init__(self) -> None:
            self.frames = iter(frames)

        def recv(self, timeout: float | None = None) -> can.Message:
            try:
                return next(self.frames)
            except StopIteration:
                raise can.CanOperationError("adapter gone") from None

        def shutdown(self) -> None:
            pass

    monkeypatch.setattr(can.cli, "create_bus_from_namespace", lambda ns: Unplugged())
    args = ["-i", "virtual", "-c", "x", "--duration", "30", "--json", str(tmp_path / "r.json")]
    rc, out, err = run_cli(args, capsys)
    rep = json.loads((tmp_path / "r.json").read_text())
    assert rc == 1 and err == "" and rep["frames"] == len(frames) and "receiving stopped" in out
    assert rep["bus_violations"] == ["receiving stopped: CanOperationError: adapter gone"]
    assert findings(rep) == {} and violating(rep) == {}


# ---------------------------------------------------------------------------------------------- bad input
@pytest.mark.parametrize("args, message", [
    (["--log", "/nonexistent/x.log"], "no such file"),
    (["--log", "x.txt"], "unsupported log type"),
    (["--log", "x.log", "-i", "virtual"], "do not apply"),
    (["--node", "NOPE", "--log", "{log}"], "not a node of the DBC"),
    (["--tolerance", "0", "--log", "{log}"], "tolerance"),
    (["--duration", "-1", "--log", "{log}"], "positive"),
    (["--duration", "nan", "--log", "{log}"], "positive"),
    (["--json", "/proc/x.json", "--log", "{log}"], "--json"),
    (["--json", "{log}.txt", "--log", "{log}"], "unsupported file type"),
    (["--dbc", "/nonexistent.dbc", "--log", "{log}"], "no such file"),
    (["--dbc", "{garbage}", "--log", "{log}"], "cannot load"),
    (["--log", "{garbage_log}"], "unreadable"),
    (["--log", "{garbage_blf}"], "unreadable"),
    (["-i", "udp_multicast"], "udp_multicast"),
    (["-i", "no_such_interface", "-c", "x"], "invalid choice"),
    (["-i", "socketcan", "-c", "nosuchcan9"], "cannot open the CAN bus"),
    (["--frobnicate"], "unrecognized arguments"),
])  # fmt: skip
def test_bad_input_is_one_line_and_exit_2(args: list[str], message: str, tmp_path: Path,
                                          capsys: pytest.CaptureFixture[str]) -> None:
    log = write_log(tmp_path / "ok.log", synthetic_bus(0.05))
    garbage = tmp_path / "garbage.dbc"
    garbage.write_text("this is not a DBC\n")
    garbage_log = tmp_path / "garbage.log"
    garbage_log.write_text("(1.0) vcan0 010#00\nnot a frame line at all\n")
    garbage_blf = tmp_path / "garbage.blf"
    garbage_blf.write_bytes(b"not a BLF file\n")
    files = {"log": log, "garbage": garbage, "garbage_log": garbage_log, "garbage_blf": garbage_blf}
    args = [a.format(**files) for a in args]
    rc, out, err = run_cli(args, capsys)
    assert rc == 2, out + err
    assert len(err.strip().splitlines()) == 1 and err.startswith("abs-buscheck: error: ") and message in err
    assert "Traceback" not in out + err


def test_console_script_is_installed() -> None:
    exe = Path(sys.executable).with_name("abs-buscheck")
    assert exe.exists(), "pip install -e . registers abs-buscheck"
    r = subprocess.run([str(exe), "--help"], capture_output=True, text=True, timeout=60, check=False)
    assert r.returncode == 0 and "--no-timing" in r.stdout and "--log" in r.stdout
