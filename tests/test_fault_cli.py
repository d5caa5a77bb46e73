"""``--fault SPEC`` on the command line: parse_fault / format_fault, abs-plant, abs-launch, abs-sim.

No process is started here: abs-launch's hub and processes are replaced by fakes, abs-sim runs its
``--bus virtual`` loop in this process (dry asphalt, 10 m/s, lockstep: well under a second).
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import can
import pytest

import plant_sim.__main__ as plant_main
import sim.cli
import sim.launch
from controller.core.types import Mode
from dbc import load_database
from plant_sim.faults import FAULT_KEYS, FAULT_KINDS, FaultSpec, format_fault, parse_fault
from plant_sim.runtime import Scenario, ScenarioError
from sim import codec_loop

KEYS = ", ".join(FAULT_KEYS)
KINDS = ", ".join(FAULT_KINDS)

# one representative command line per kind, with the spec it stands for
EXAMPLES: list[tuple[str, FaultSpec]] = [
    ("frame_loss,message=WSS_WhlSpdFront,rate=1.0,start_s=0.5,end_s=0.8",
     FaultSpec("frame_loss", 0.5, 0.8, message="WSS_WhlSpdFront", rate=1.0)),
    ("delay,value=0.003,jitter_s=0.002,start_s=0.5", FaultSpec("delay", 0.5, value=0.003, jitter_s=0.002)),
    ("corrupt_crc,message=PIEZO_BrakePressure,rate=0.7",
     FaultSpec("corrupt_crc", message="PIEZO_BrakePressure", rate=0.7)),
    ("frozen_counter,message=VEH_Sensors,start_s=0.5",
     FaultSpec("frozen_counter", 0.5, message="VEH_Sensors")),
    ("sensor_dropout,wheel=FL,signal=pressure", FaultSpec("sensor_dropout", wheel=0, signal="pressure")),
    ("sensor_stuck,wheel=RL,start_s=0.5", FaultSpec("sensor_stuck", 0.5, wheel=2)),
    ("sensor_jump,wheel=fr,value=40", FaultSpec("sensor_jump", wheel=1, value=40.0)),
    ("sensor_noise,wheel=3,value=15,start_s=0.5,end_s=0.7",
     FaultSpec("sensor_noise", 0.5, 0.7, wheel=3, value=15.0)),
    ("amp_open,wheel=Rr", FaultSpec("amp_open", wheel=3)),
    ("amp_short,wheel=FR,start_s=0.4", FaultSpec("amp_short", 0.4, wheel=1)),
    ("amp_saturation,wheel=RL,value=50", FaultSpec("amp_saturation", wheel=2, value=50.0)),
    ("bus_flood,flood_id=0x010,value=3", FaultSpec("bus_flood", flood_id=0x10, value=3.0)),
    ("replay,value=0.2,start_s=0.5,end_s=inf", FaultSpec("replay", 0.5, value=0.2)),
    ("ecu_silent,start_s=0.4", FaultSpec("ecu_silent", 0.4)),
]


# ------------------------------------------------------------------------------ parse_fault / format_fault
def test_examples_cover_every_kind() -> None:
    assert sorted({spec.kind for _, spec in EXAMPLES}) == sorted(FAULT_KINDS)


@pytest.mark.parametrize(("text", "spec"), EXAMPLES, ids=[s.kind for _, s in EXAMPLES])
def test_parse_fault_every_kind(text: str, spec: FaultSpec) -> None:
    assert parse_fault(text) == spec


def test_parse_fault_number_forms_and_whitespace() -> None:
    assert parse_fault("bus_flood,flood_id=0x7FF,value=3").flood_id == 0x7FF
    assert parse_fault("bus_flood,flood_id=16").flood_id == 16
    assert parse_fault("bus_flood,flood_id=010").flood_id == 10  # decimal, not octal
    spaced = " sensor_stuck , wheel = rl , start_s = 5e-1 "
    assert parse_fault(spaced) == FaultSpec("sensor_stuck", 0.5, wheel=2)
    assert parse_fault("frame_loss,message=") == FaultSpec("frame_loss")  # "" = every plant frame


@pytest.mark.parametrize(("text", "spec"), EXAMPLES, ids=[s.kind for _, s in EXAMPLES])
def test_round_trip(text: str, spec: FaultSpec) -> None:
    line = format_fault(spec)
    assert parse_fault(line) == spec
    assert format_fault(parse_fault(line)) == line


def test_format_fault_writes_only_non_default_fields() -> None:
    assert format_fault(FaultSpec("ecu_silent")) == "ecu_silent"
    assert format_fault(FaultSpec("sensor_stuck", 0.5, wheel=2)) == "sensor_stuck,start_s=0.5,wheel=RL"
    flood = FaultSpec("bus_flood", value=3.0, flood_id=0x10)
    assert format_fault(flood) == "bus_flood,value=3.0,flood_id=0x010"
    odd = FaultSpec("delay", 1e-3, 0.1 + 0.2, value=1 / 3)  # floats written exactly
    assert parse_fault(format_fault(odd)) == odd
    with pytest.raises(ValueError, match="has ',' or '='"):
        format_fault(FaultSpec("frame_loss", message="a,b"))


@pytest.mark.parametrize(("text", "fragments"), [
    ("", ["bad fault spec ''", "expected KIND[,key=value]...", KINDS]),
    ("gremlins,wheel=RL", ["bad fault spec 'gremlins,wheel=RL'", "unknown fault kind 'gremlins'", KINDS]),
    ("wheel=RL,sensor_stuck", ["must start with the fault kind", KINDS]),
    ("sensor_stuck,whele=RL", ["unknown key 'whele'", f"(valid keys: {KEYS})"]),
    ("sensor_stuck,kind=amp_open", ["the kind is the first item", f"(valid keys: {KEYS})"]),
    ("sensor_stuck,RL", ["'RL' is not key=value", f"(valid keys: {KEYS})"]),
    ("sensor_stuck,wheel=RL,", ["empty item", f"(valid keys: {KEYS})"]),
    ("sensor_stuck,wheel=RL,wheel=FL", ["duplicate key 'wheel'"]),
    ("sensor_stuck,start_s=half", ["bad value for start_s: 'half' (expected a number)"]),
    ("sensor_stuck,start_s=nan", ["bad value for start_s: 'nan'"]),
    ("sensor_stuck,wheel=XL", ["bad value for wheel: 'XL' (expected FL, FR, RL, RR or 0..3)"]),
    ("bus_flood,flood_id=0xZZ", ["bad value for flood_id: '0xZZ' (expected an integer)"]),
    # FaultSpec.validate()
    ("sensor_stuck,wheel=4", ["wheel = 4: expected an integer within [0, 3]"]),
    ("frame_loss,rate=1.5", ["rate = 1.5: expected a finite number within [0, 1]"]),
    ("frame_loss,start_s=0.8,end_s=0.5", ["needs start_s < end_s (start_s = 0.8, end_s = 0.5)"]),
    ("sensor_noise,signal=torque", ["signal = 'torque': expected one of 'wheel_speed', 'pressure'"]),
    ("bus_flood,flood_id=0x800", ["flood_id = 2048: expected an integer within [0, 2047]"]),
    ("frame_loss,message=WSS_Nope", ["message 'WSS_Nope' is not in the DBC", "WSS_WhlSpdFront"]),
])
def test_parse_fault_errors(text: str, fragments: list[str]) -> None:
    with pytest.raises(ValueError) as exc:
        parse_fault(text)
    msg = str(exc.value)
    assert "\n" not in msg and msg.startswith(f"bad fault spec '{text}': ")
    for f in fragments:
        assert f in msg, msg


# ---------------------------------------------------------------------------------- abs-plant
def test_abs_plant_help_shows_syntax_and_kinds() -> None:
    text = " ".join(plant_main.build_parser().format_help().split())
    assert "--fault SPEC" in text and "KIND[,key=value]..." in text and "sensor_stuck,wheel=RL" in text
    assert all(kind in text for kind in FAULT_KINDS)


def test_abs_plant_faults_after_the_scenario_files(tmp_path: Path) -> None:
    toml = tmp_path / "f.toml"
    toml.write_text('road = "wet_asphalt"\n[[faults]]\nkind = "amp_open"\nwheel = 1\n')
    ap = plant_main.build_parser()
    ns = ap.parse_args(["--scenario", str(toml), "--speed", "15",
                        "--fault", "sensor_stuck,wheel=RL,start_s=0.5", "--fault", "ecu_silent,start_s=0.9"])
    sc = plant_main.scenario_from_args(ns)
    assert (sc.road, sc.initial_speed_mps) == ("wet_asphalt", 15.0)
    assert sc.faults == (FaultSpec("amp_open", wheel=1), FaultSpec("sensor_stuck", 0.5, wheel=2),
                         FaultSpec("ecu_silent", 0.9))
    no_file = plant_main.scenario_from_args(ap.parse_args(["--fault", "amp_short,wheel=FL"]))
    assert no_file == Scenario(faults=(FaultSpec("amp_short"),))
    assert plant_main.scenario_from_args(ap.parse_args([])).faults == ()
    with pytest.raises(ScenarioError, match="argument --fault: bad fault spec 'amp_short,wheel=9'"):
        plant_main.scenario_from_args(ap.parse_args(["--fault", "amp_short,wheel=9"]))


def test_abs_plant_bad_fault_exits_2_with_one_line(capsys: pytest.CaptureFixture[str]) -> None:
    assert plant_main.main(["-i", "virtual", "--fault", "sensor_stuck,whele=RL"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err
    assert err.startswith("abs-plant: error: argument --fault: bad fault spec 'sensor_stuck,whele=RL'")
    assert f"unknown key 'whele' (valid keys: {KEYS})" in err


def test_abs_plant_unknown_message_in_the_scenario_file_exits_2(tmp_path: Path,
                                                               capsys: pytest.CaptureFixture[str]) -> None:
    toml = tmp_path / "f.toml"
    toml.write_text('[[faults]]\nkind = "frame_loss"\nmessage = "NO_SUCH_MSG"\n')
    assert plant_main.main(["-i", "virtual", "--scenario", str(toml)]) == 2
    err = capsys.readouterr().err.strip()
    assert "Traceback" not in err and "NO_SUCH_MSG" in err and err.startswith("abs-plant: error:")


# ---------------------------------------------------------------------------------- abs-launch
class _NoHub:
    """Stands in for sim.hub.Hub: records that it was used, never starts anything."""

    started = 0
    channel = "ws://127.0.0.1:1/"

    def __init__(self, **_: Any) -> None:
        pass

    def start(self) -> _NoHub:
        _NoHub.started += 1
        return self

    def bus_args(self) -> list[str]:
        return ["-i", "remote", "-c", self.channel]

    def stop(self) -> None:
        pass


class _LaunchedError(BaseException):
    """Raised by the fake run_two_processes once it has seen the arguments (not an Exception: it passes
    common.cli.run, which turns every Exception into an internal error)."""


@pytest.fixture
def no_processes(monkeypatch: pytest.MonkeyPatch) -> list[list[str]]:
    """abs-launch without processes: the hub is a fake, run_two_processes records plant_args and stops."""
    calls: list[list[str]] = []

    def fake_run(bus_args: list[str], plant_args: list[str], *_: Any, **__: Any) -> tuple[int, int]:
        calls.append(plant_args)
        raise _LaunchedError

    def no_popen(*_: Any, **__: Any) -> None:
        raise AssertionError("abs-launch started a process")

    _NoHub.started = 0
    monkeypatch.setattr(sim.launch, "Hub", _NoHub)
    monkeypatch.setattr(sim.launch, "run_two_processes", fake_run)
    monkeypatch.setattr(sim.launch.subprocess, "Popen", no_popen)
    return calls


def test_abs_launch_bad_fault_exits_2_before_anything_starts(
    no_processes: list[list[str]], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "run"
    assert sim.launch.main(["--bus", "hub", "--out", str(out), "--fault", "sensor_stuck,wheel=RL",
                            "--fault", "frame_loss,rate=2"]) == 2
    err = capsys.readouterr().err.strip()
    assert err == ("abs-launch: error: argument --fault: bad fault spec 'frame_loss,rate=2': "
                   "rate = 2.0: expected a finite number within [0, 1]")
    assert no_processes == [] and _NoHub.started == 0 and not out.exists()


def test_abs_launch_forwards_faults_to_the_plant(no_processes: list[list[str]], tmp_path: Path) -> None:
    with pytest.raises(_LaunchedError):
        sim.launch.main(["--bus", "hub", "--out", str(tmp_path), "--speed", "12",
                         "--fault", "sensor_stuck, wheel=rl, start_s=0.5", "--fault", "bus_flood,value=3"])
    (plant_args,) = no_processes
    assert plant_args == ["--speed", "12.0", "--fault", "sensor_stuck,start_s=0.5,wheel=RL",
                          "--fault", "bus_flood,value=3.0"]
    sc = plant_main.scenario_from_args(plant_main.build_parser().parse_args(plant_args))
    assert sc.faults == (FaultSpec("sensor_stuck", 0.5, wheel=2), FaultSpec("bus_flood", value=3.0))


# ---------------------------------------------------------------------------------- abs-sim
def test_abs_sim_fault_needs_the_virtual_bus(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert sim.cli.main(["--fault", "sensor_stuck,wheel=RL", "--out", str(tmp_path / "o"), "--no-plots"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("abs-sim: error: --fault needs --bus virtual") and len(err.splitlines()) == 1
    assert not (tmp_path / "o").exists()


def test_abs_sim_bad_fault_exits_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert sim.cli.main(["--bus", "virtual", "--fault", "sensor_stuck,wheel=RL,start_s=later",
                         "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "abs-sim: error: argument --fault: bad fault spec" in err
    assert "bad value for start_s: 'later'" in err


def test_abs_sim_virtual_bus_with_a_stuck_wheel_sensor(tmp_path: Path) -> None:
    """The fault reaches the plant: the ECU goes DEGRADED with a DTC, the rear-left wheel locks.

    10 m/s rather than 8: from 8 m/s the car stops before the stuck sensor is detected.
    """
    args = ["--bus", "virtual", "--mode", "lockstep", "--speed", "10", "--no-compare", "--no-plots",
            "--out", str(tmp_path), "--fault", "sensor_stuck,wheel=RL,start_s=0.3"]
    assert sim.cli.main(args) == 0
    res = json.loads((tmp_path / "result.json").read_text())
    assert res["stopped"] and not res["ecu_timeout"]
    fl, fr, rl, rr = res["slip_rms"]
    assert rl > 0.3 and max(fl, fr, rr) < 0.05  # RL in pass-through (DEGRADED), the others under ABS
    # same as the in-process codec loop with the fault in the scenario (lockstep is bit-identical)
    ref = codec_loop.run(Scenario(initial_speed_mps=10.0, faults=(FaultSpec("sensor_stuck", 0.3, wheel=2),)))
    assert res["stop_distance_m"] == ref.stop_distance_m and math.isclose(res["slip_rms"][2], ref.slip_rms[2])
    # the ECU said so on the bus
    db = load_database()
    status, dtc = db.get_message_by_name("ABS_Status"), db.get_message_by_name("ABS_StatusDtc")
    modes, dtcs = set(), set()
    for m in can.LogReader(str(tmp_path / "ecu.log")):
        if m.arbitration_id == status.frame_id:
            modes.add(status.decode(m.data, decode_choices=False)["EcuMode"])
        elif m.arbitration_id == dtc.frame_id:
            dtcs.add(dtc.decode(m.data, decode_choices=False)["LastDtc"])
    assert Mode.DEGRADED in modes
    rl_wss = {d for d in dtcs if d >> 22 == "PCBU".index("C") and (d >> 8) & 0x3FFF == 0x0045}
    assert rl_wss, [f"{d:06X}" for d in dtcs]  # a C0045-xx DTC: the rear-left wheel-speed sensor
