"""Supervision and fail-safe (issue 6): comma-style safety tests per received message, output invariant
properties, fault injection through the codec loop, the fuzz smoke run, docs in sync."""

from __future__ import annotations

import math
from pathlib import Path
from typing import ClassVar

import pytest
from ecu_bench import pack_frame
from expectations import SUPERVISED as EXPECTED_SUPERVISED
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from bench.fuzz import Fuzzer
from controller.core.types import Mode
from controller.io.shell import RX_MESSAGES
from controller.runtime import EcuConfig, EcuNode
from controller.safety.dtc import FaultKind, dtc_number, dtc_text
from dbc import e2e, load_database
from dbc.codec import Codec
from plant_sim.faults import FaultSpec
from plant_sim.runtime import Scenario
from sim import codec_loop

#: every node built here runs on each safety backend, Python and the board's C (tests/conftest.py)
pytestmark = pytest.mark.usefixtures("safety_backend")

DB = load_database()
MS = 1_000_000
ROOT = Path(__file__).resolve().parents[1]
WHEELS = ("FL", "FR", "RL", "RR")
SUPERVISED = tuple(EXPECTED_SUPERVISED)  # written by hand (tests/expectations.py), not the code's COM_SLOTS


class Traffic:
    """Plausible plant traffic at 1 ms (own codec = own E2E counters), frames per period by DBC cycle."""

    VALUES: ClassVar[dict[str, dict[str, float]]] = {
        "PIEZO_BrakePressure": {f"BrkPrs_{w}": 0.0 for w in WHEELS},
        "WSS_WhlSpdFront": {"WhlSpd_FL": 60.0, "WhlSpd_FR": 60.0},
        "WSS_WhlSpdRear": {"WhlSpd_RL": 60.0, "WhlSpd_RR": 60.0},
        "VEH_Sensors": {"VehAccLong": 0.0, "MstCylPrs": 0.0, "BrkPedalSw": 0.0},  # not braking
        "PIEZO_AmpStatus": {"PzAmpState": 2.0},
        "PIEZO_AmpFault": {"PzHvRailVolt": 400.0, "PzAmpTemp": 40.0},
        "SIM_Control": {"SimRunState": 2.0, "SimSensingMode": 0.0, "SimInitSpeed": 18.0, "SimCustomMu": 1.0},
        "SIM_TruthSpeed": {"SimVehSpd": 18.0},
        "SIM_TruthSlipRate": {},
    }

    def __init__(self) -> None:
        self.codec = Codec(DB)
        for name, sig in self.VALUES.items():
            m = self.codec.message(name)
            for k, v in sig.items():
                m.values[m.index(k)] = v

    def frame(self, name: str) -> tuple[int, bytes, int]:
        return pack_frame(self.codec.message(name))

    def due(self, k: int) -> list[str]:
        out = []
        for name in RX_MESSAGES:
            m = DB.get_message_by_name(name)
            cyc = max(1, int(m.cycle_time or 1))
            if k % cyc == 0:
                out.append(name)
        out.remove("PIEZO_BrakePressure")
        return [*out, "PIEZO_BrakePressure"]


def cmd_of(node: EcuNode) -> dict[str, float]:
    return DB.decode_message("ABS_PiezoCmd", bytes(node.shell.cmd.buf), decode_choices=False)


def status_of(node: EcuNode) -> dict[str, float]:
    return DB.decode_message("ABS_Status", bytes(node.shell.status.buf), decode_choices=False)


class SafetyTest:
    """comma/opendbc ``SafetyTest`` style: every received message inherits these generic tests.

    Subclasses set ``MESSAGE``; ``SUPERVISED`` is True for vehicle messages (their loss is a fault), False for
    the SIM_* harness frames (only counted, never a reason to leave ACTIVE).
    """

    MESSAGE: ClassVar[str] = ""

    @property
    def supervised(self) -> bool:
        return self.MESSAGE in SUPERVISED

    def setup_method(self) -> None:
        self.traffic = Traffic()
        self.node = EcuNode(EcuConfig(), Codec(DB))
        self.k = 0
        self.msg = DB.get_message_by_name(self.MESSAGE)

    def run(self, periods: int, mutate=None, drop: bool = False) -> None:
        for _ in range(periods):
            now = self.k * MS
            for name in self.traffic.due(self.k):
                f = self.traffic.frame(name)
                if name == self.MESSAGE:
                    if drop:
                        continue
                    if mutate is not None:
                        f = mutate(f)
                self.node.on_frame(*f, now)
            self.node.cycle(now)
            self.k += 1

    def start(self) -> None:
        self.run(30)
        assert self.node.mode == Mode.ACTIVE

    def assert_safe_when_not_operational(self) -> None:
        if self.node.mode in (Mode.PASSIVE, Mode.FAILSAFE, Mode.INIT):
            self.run(3)
            c = cmd_of(self.node)
            assert all(c[f"VlvMode_{w}"] == 0 and c[f"PzCmdVolt_{w}"] == 0 for w in WHEELS)
            assert status_of(self.node)["PzDischReq"] == 1 and status_of(self.node)["WarnLamp"] == 1

    def test_spam_every_11bit_id_and_dlc(self) -> None:
        """Every foreign 11-bit ID with every DLC is ignored (counted); the ECU stays ACTIVE."""
        self.start()
        ours = {DB.get_message_by_name(n).frame_id for n in RX_MESSAGES}
        before = self.node.shell.frames_unknown
        n = 0
        for fid in range(0x800):
            if fid in ours:
                continue
            for dlc in (0, 3, 8):
                assert self.node.on_frame(fid, bytes(range(dlc)), dlc, self.k * MS) == -1
                n += 1
        assert self.node.shell.frames_unknown - before == n
        self.run(5)
        assert self.node.mode == Mode.ACTIVE

    def test_every_wrong_dlc_is_rejected(self) -> None:
        self.start()
        sup = self.node.shell.supervisor
        slot = RX_MESSAGES.index(self.MESSAGE)
        for dlc in range(9):
            if dlc == self.msg.length:
                continue
            before = sup.dlc_errors[slot]
            fid, data, _ = self.traffic.frame(self.MESSAGE)
            self.node.on_frame(fid, (data + bytes(8))[:dlc], dlc, self.k * MS)
            assert sup.dlc_errors[slot] == before + 1

    def test_bad_crc_rejected_then_reaction_then_recovery(self) -> None:
        if self.msg.dbc is None or "E2E_DataID" not in self.msg.dbc.attributes:
            pytest.skip("unprotected message")
        self.start()

        def bad(f: tuple[int, bytes, int]) -> tuple[int, bytes, int]:
            b = bytearray(f[1])
            b[0] ^= 0x5A
            return f[0], bytes(b), f[2]

        self.run(60, mutate=bad)
        slot = RX_MESSAGES.index(self.MESSAGE)
        assert self.node.shell.supervisor.crc_errors[slot] > 0
        if self.supervised:
            assert self.node.mode == Mode.PASSIVE
            self.assert_safe_when_not_operational()
            self.run(400)  # good frames again: E2E_SM VALID, DTC passes, ABS back
            assert self.node.mode == Mode.ACTIVE
        else:
            assert self.node.mode == Mode.ACTIVE

    def test_frozen_counter_reaction(self) -> None:
        m = self.traffic.codec.message(self.MESSAGE)
        if m.e2e_data_id is None:
            pytest.skip("unprotected message")
        self.start()
        frozen = self.traffic.frame(self.MESSAGE)  # a valid frame, sent again and again

        self.run(80, mutate=lambda f: frozen)
        if self.supervised:
            assert self.node.mode == Mode.PASSIVE
            assert self.node.shell.monitor.failed(FaultKind.COM_TIMEOUT, RX_MESSAGES.index(self.MESSAGE)) or \
                self.node.shell.monitor.failed(FaultKind.COM_COUNTER, RX_MESSAGES.index(self.MESSAGE))
            self.assert_safe_when_not_operational()
        else:
            assert self.node.mode == Mode.ACTIVE

    def test_silence_detected_within_3_cycles_of_timeout(self) -> None:
        self.start()
        slot = RX_MESSAGES.index(self.MESSAGE)
        sup = self.node.shell.supervisor
        last_ok = sup.last_ok_ns[slot]
        # the hand-written timeout (tests/expectations.py); unsupervised messages have none
        timeout_ns = EXPECTED_SUPERVISED[self.MESSAGE][2] * MS if self.supervised else 0
        cycle_ns = max(1, int(self.msg.cycle_time or 1)) * MS
        self.run(200, drop=True)
        mon = self.node.shell.monitor
        if self.supervised:
            e = mon.entry_index(FaultKind.COM_TIMEOUT, slot)
            detected = mon.first_failed_ns[e]
            assert detected > 0
            assert detected - last_ok <= timeout_ns + 3 * cycle_ns
            assert self.node.mode == Mode.PASSIVE  # fail-safe in the same period as the detection
            self.assert_safe_when_not_operational()
        else:
            assert self.node.mode == Mode.ACTIVE


class TestPressure(SafetyTest):
    MESSAGE = "PIEZO_BrakePressure"


class TestWssFront(SafetyTest):
    MESSAGE = "WSS_WhlSpdFront"


class TestWssRear(SafetyTest):
    MESSAGE = "WSS_WhlSpdRear"


class TestVehSensors(SafetyTest):
    MESSAGE = "VEH_Sensors"


class TestAmpStatus(SafetyTest):
    MESSAGE = "PIEZO_AmpStatus"


class TestAmpFault(SafetyTest):
    MESSAGE = "PIEZO_AmpFault"


class TestSimControl(SafetyTest):
    MESSAGE = "SIM_Control"


class TestTruthSpeed(SafetyTest):
    MESSAGE = "SIM_TruthSpeed"


class TestTruthSlip(SafetyTest):
    MESSAGE = "SIM_TruthSlipRate"


def test_every_received_message_has_a_safety_test() -> None:
    covered = {c.MESSAGE for c in SafetyTest.__subclasses__()}
    assert covered == set(RX_MESSAGES)


# ---------------------------------------------------------------------------------- output invariant
frame_st = st.one_of(
    st.tuples(st.integers(0, 0x7FF), st.binary(min_size=0, max_size=8)),
    st.tuples(st.sampled_from([DB.get_message_by_name(n).frame_id for n in RX_MESSAGES]),
              st.binary(min_size=0, max_size=8)),
)


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(st.tuples(st.lists(frame_st, max_size=6), st.booleans()), min_size=1, max_size=60),
       st.integers(0, 2**16))
def test_output_invariant_whatever_comes_in(plan: list, seed: int) -> None:
    """Random frames mixed into good traffic: command finite, within +-350 V, slew-limited; safe is safe."""
    traffic, node = Traffic(), EcuNode(EcuConfig(), Codec(DB))
    prev = [0.0] * 4
    step = node._max_step_v
    for k, (junk, good) in enumerate(plan):
        if good or k < 5:
            for name in traffic.due(k):
                node.on_frame(*traffic.frame(name), k * MS)
        for fid, data in junk:
            node.on_frame(fid, data, len(data), k * MS)
        node.cycle(k * MS)
        c = cmd_of(node)
        for i, w in enumerate(WHEELS):
            v = node.shell.sent_v[i]
            assert math.isfinite(v) and abs(v) <= 350.0 and abs(v - prev[i]) <= step + 1e-9
            assert abs(c[f"PzCmdVolt_{w}"] - v) <= 0.25 + 1e-9
            prev[i] = v
        if node.mode in (Mode.INIT, Mode.PASSIVE, Mode.FAILSAFE):
            assert all(c[f"VlvMode_{w}"] == 0 for w in WHEELS)


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(st.sampled_from(["PIEZO_BrakePressure", "WSS_WhlSpdFront", "WSS_WhlSpdRear",
                                           "VEH_Sensors", "PIEZO_AmpStatus", "PIEZO_AmpFault"]),
                          st.binary(min_size=8, max_size=8)), min_size=1, max_size=200))
def test_valid_e2e_random_payload_keeps_invariant(frames: list) -> None:
    """Frames with valid CRC and counter but arbitrary signal values (range / SNA / plausibility paths)."""
    tx, node = Codec(DB), EcuNode(EcuConfig(), Codec(DB))
    traffic = Traffic()
    for k in range(10):
        for name in traffic.due(k):
            node.on_frame(*traffic.frame(name), k * MS)
        node.cycle(k * MS)
    prev = list(node.shell.sent_v)
    for j, (name, payload) in enumerate(frames):
        m = tx.message(name)
        b = bytearray(payload[: m.length])
        m.tx.protect(b)
        node.on_frame(m.frame_id, bytes(b), m.length, (10 + j) * MS)
        node.cycle((10 + j) * MS)
        for i in range(4):
            v = node.shell.sent_v[i]
            assert math.isfinite(v) and abs(v) <= 350.0 and abs(v - prev[i]) <= node._max_step_v + 1e-9
            prev[i] = v
        if node.mode in (Mode.PASSIVE, Mode.FAILSAFE):
            assert all(node.shell.sent_mod[i] == 0 for i in range(4))


def test_fuzz_smoke_20000_frames() -> None:
    fz = Fuzzer(seed=1)
    fz.run(20_000)
    res = fz.result()
    assert res["crashes"] == 0 and res["violations"] == 0, res
    assert res["max_abs_voltage_v"] <= 350.0
    assert {"INIT", "ACTIVE"} <= set(res["modes_seen"])


# ---------------------------------------------------------------------------------- faults, end to end
def _run(faults: tuple[FaultSpec, ...], v0: float = 20.0) -> tuple[object, list[int], EcuNode]:
    modes: list[int] = []
    box: list[EcuNode] = []

    def obs(k: int, node: EcuNode, pr: object) -> None:
        if not box:
            box.append(node)
        if not modes or modes[-1] != node.mode:
            modes.append(node.mode)
        assert all(abs(x) <= 350.0 and math.isfinite(x) for x in node.shell.sent_v)

    r = codec_loop.run(Scenario(road="dry_asphalt", sensing="realistic", initial_speed_mps=v0, seed=2,
                                faults=faults), observer=obs)
    return r, modes, box[0]


@pytest.mark.parametrize("road", ["dry_asphalt", "wet_jennite"])
def test_fault_free_runs_raise_no_dtc(road: str) -> None:
    seen: set[str] = set()

    def obs(k: int, node: EcuNode, pr: object) -> None:
        seen.update(e.text for e in node.shell.monitor.active())
        assert node.mode in (Mode.INIT, Mode.ACTIVE)

    r = codec_loop.run(Scenario(road=road, sensing="realistic", initial_speed_mps=25.0, seed=4), observer=obs)
    assert r.stopped and not seen


@pytest.mark.parametrize(("fault", "mode", "kind"), [
    (FaultSpec("sensor_dropout", 0.4, wheel=0), Mode.DEGRADED, FaultKind.WSS_ERRATIC),
    (FaultSpec("sensor_stuck", 0.4, wheel=2), Mode.DEGRADED, FaultKind.WSS_SPREAD),
    (FaultSpec("amp_short", 0.4, wheel=1), Mode.FAILSAFE, FaultKind.AMP_SHORT),
    (FaultSpec("frame_loss", 0.4, message="VEH_Sensors"), Mode.PASSIVE, FaultKind.COM_TIMEOUT),
    (FaultSpec("corrupt_crc", 0.4, message="PIEZO_BrakePressure", rate=0.7), Mode.PASSIVE, FaultKind.COM_E2E),
])
def test_injected_fault_detected_and_braking_continues(fault: FaultSpec, mode: Mode, kind: FaultKind) -> None:
    r, modes, node = _run((fault,))
    assert r.stopped  # conventional braking still stops the car
    assert mode in modes
    assert any(e.kind == kind for e in node.shell.monitor.ever_failed())


def test_ecu_silent_plant_falls_back() -> None:
    r, _, _ = _run((FaultSpec("ecu_silent", 0.4),))
    assert r.ecu_timeout and r.stopped and 0.4 <= r.ecu_timeout_at_s <= 0.4 + 0.06


def test_scenario_toml_faults(tmp_path: Path) -> None:
    from plant_sim.runtime import ScenarioError, load_scenario

    p = tmp_path / "f.toml"
    p.write_text('road = "dry_asphalt"\n[[faults]]\nkind = "sensor_stuck"\nwheel = 2\nstart_s = 0.5\n')
    sc = load_scenario(p)
    assert sc.faults == (FaultSpec("sensor_stuck", 0.5, wheel=2),)
    p.write_text('[[faults]]\nkind = "gremlins"\n')
    with pytest.raises(ScenarioError):
        load_scenario(p)


def test_dtc_numbers_follow_uds() -> None:
    assert dtc_number("C", 0x0035, 0x18) == 0x403518
    assert dtc_text(0x403518) == "C0035-18"
    assert dtc_text(dtc_number("U", 0x1101, 0x87)) == "U1101-87"


def test_reliability_doc_lists_every_fault_kind() -> None:
    text = (ROOT / "docs" / "reliability.md").read_text()
    missing = [k.name for k in FaultKind if k.name not in text]
    assert not missing, missing
    assert "<!-- BEGIN bench.faults -->" in text and "<!-- END bench.faults -->" in text


def test_e2e_state_machine_window() -> None:
    """One CRC error in the window is tolerated, two make the message INVALID, 3 clean frames recover."""
    from controller.safety.rx import SM_INVALID, SM_VALID
    from controller.safety.rx import RxChecker as RxSupervisor

    sup = RxSupervisor([0.01])
    sup.on_status(0, int(e2e.E2EStatus.INITIAL), 0)
    assert sup.sm[0] == SM_VALID
    sup.on_status(0, int(e2e.E2EStatus.WRONG_CRC), 0)
    assert sup.sm[0] == SM_VALID
    sup.on_status(0, int(e2e.E2EStatus.WRONG_CRC), 0)
    assert sup.sm[0] == SM_INVALID
    for _ in range(3):
        sup.on_status(0, int(e2e.E2EStatus.OK), 0)
        assert sup.sm[0] == SM_INVALID
    sup.on_status(0, int(e2e.E2EStatus.OK), 0)
    assert sup.sm[0] == SM_VALID
