"""Watchdog faults of the ECU on the real-time loop: DEADLINE (5 deadline misses in a row, or one stall of
STALL_MAX_S after start-up) and INTERNAL (an exception in the ECU cycle).  Both are FAILSAFE, latched until
restart (docs/reliability.md).

:class:`EcuRuntime` runs on an injected fake clock and a fake bus that plays a braking plant (frames per
DBC cycle time, stack voltage echoed back); deadline misses are made by charging extra work time to chosen
cycles.  Everything is asserted on the frames the ECU sends, decoded with the DBC (cantools), and counted in
cycles: no real time, no sleeps.
"""

from __future__ import annotations

from collections.abc import Callable

import can
import pytest
from fakes import PERIOD_NS, TICK_NS, FakeClock, FakeClockBus

import controller.node as runtime
from controller.core.params import ControllerParams
from controller.core.types import Mode
from controller.io.shell import RX_MESSAGES
from controller.runtime import EcuConfig, EcuNode, EcuRuntime, LoopStats
from controller.safety.dtc import FDC_MIN, ST_TEST_FAILED, ST_WARNING_INDICATOR, FaultKind
from controller.safety.supervisor import STALL_MAX_S
from dbc import load_database
from dbc.codec import Codec

#: every node built here runs on each safety backend, Python and the board's C (tests/conftest.py)
pytestmark = pytest.mark.usefixtures("safety_backend")

DB = load_database()
NOMINAL = ControllerParams()  # the ECU's nominal valve: the fake plant's hydraulics
PERIOD = PERIOD_NS
TICK = TICK_NS  # each clock read of the fake clock advances 1 us, so spinning terminates
LATE = int(1.1 * PERIOD)  # work of a late cycle: a deadline miss, 0.1 T of drift, no overrun
WHEELS = ("FL", "FR", "RL", "RR")
CMD_ID = DB.get_message_by_name("ABS_PiezoCmd").frame_id
STATUS_ID = DB.get_message_by_name("ABS_Status").frame_id
DTC_ID = DB.get_message_by_name("ABS_StatusDtc").frame_id
FAULT_AT = 60  # first faulty cycle: ACTIVE since ~cycle 2, a stack at >= 300 V (see test_precondition)
DURATION_S = 0.12  # 120 cycles


class PlantBus(FakeClockBus):
    """Fake bus + braking plant: after each ``ABS_PiezoCmd`` the next period's sensor frames are queued
    (measured stack voltage = the command, so AMP_TRACKING stays quiet); ``slow`` maps cycle -> extra
    work time (ns) charged right after that cycle's command.  ``sent``: (cycle, message)."""

    def __init__(self, clock: FakeClock) -> None:
        super().__init__(clock)
        self.sent: list[tuple[int, can.Message]] = []
        self.slow: dict[int, int] = {}
        self.cmds = 0
        self.codec = Codec(DB)
        self._values("VEH_Sensors", BrkPedalSw=1.0, MstCylPrs=100.0, VehAccLong=0.0)
        self._values("PIEZO_BrakePressure", **{f"BrkPrs_{w}": 80.0 for w in WHEELS})
        self.p_pa = [80.0e5] * 4
        self._values("WSS_WhlSpdFront", WhlSpd_FL=40.0, WhlSpd_FR=60.0)  # FL slipping: ABS is working
        self._values("WSS_WhlSpdRear", WhlSpd_RL=60.0, WhlSpd_RR=60.0)
        self._values("PIEZO_AmpStatus", PzAmpState=2.0)
        self._values("PIEZO_AmpFault", PzHvRailVolt=400.0, PzAmpTemp=40.0)
        self._values("SIM_Control", SimRunState=2.0, SimSensingMode=0.0, SimInitSpeed=18.0, SimCustomMu=1.0)
        self._values("SIM_TruthSpeed", SimVehSpd=18.0)

    def _values(self, name: str, **sig: float) -> None:
        m = self.codec.message(name)
        for k, v in sig.items():
            m.values[m.index(k)] = v

    def _queue_period(self, k: int) -> None:
        due = [n for n in RX_MESSAGES if k % max(1, int(DB.get_message_by_name(n).cycle_time or 1)) == 0]
        due.remove("PIEZO_BrakePressure")  # the set's trigger frame comes last, as from the real plant
        for name in [*due, "PIEZO_BrakePressure"]:
            m = self.codec.message(name)
            if m.pack_protected is not None:
                m.pack_protected(m.values, m.buf)
            else:
                m.pack(m.values, m.buf)
            self.rx.append(can.Message(arbitration_id=m.frame_id, data=bytes(m.buf), is_extended_id=False,
                                       dlc=m.length))

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        if msg.arbitration_id != CMD_ID:
            self.sent.append((self.cmds - 1, msg))
            return
        self.sent.append((self.cmds, msg))
        cmd = DB.decode_message("ABS_PiezoCmd", bytes(msg.data), decode_choices=False)
        self._values("PIEZO_AmpStatus", **{f"PzMeasVolt_{w}": cmd[f"PzCmdVolt_{w}"] for w in WHEELS})
        self._hydraulics(cmd)
        self.clock.t += self.slow.get(self.cmds, 0)
        self.cmds += 1
        self._queue_period(self.cmds)

    def _hydraulics(self, cmd: dict[str, float]) -> None:
        """Wheel pressures follow the command through the nominal valve (first order, one period): a live
        pressure, or PRS_STUCK would rightly find the readings frozen while the valves are told to move."""
        n = NOMINAL.plant
        pmc = 100.0e5
        for i, w in enumerate(WHEELS):
            if cmd[f"VlvMode_{w}"]:
                v = cmd[f"PzCmdVolt_{w}"]
                target = max(n.valve_gain_pa_per_v * v + n.valve_offset_pa + n.eta_b * pmc, 0.0)
                tau = n.valve_tau_s
            else:
                target, tau = pmc, 0.005
            self.p_pa[i] += NOMINAL.period_s / (tau + NOMINAL.period_s) * (target - self.p_pa[i])
        bar = {f"BrkPrs_{w}": p / 1e5 for w, p in zip(WHEELS, self.p_pa, strict=True)}
        self._values("PIEZO_BrakePressure", **bar)

    def decoded(self, frame_id: int, name: str) -> list[tuple[int, dict]]:
        return [(c, DB.decode_message(name, bytes(m.data), decode_choices=False))
                for c, m in self.sent if m.arbitration_id == frame_id]


def run(slow_cycles: range = range(0), duration_s: float = DURATION_S,
        patch: Callable[[EcuRuntime], None] | None = None,
        stalls: dict[int, int] | None = None) -> tuple[EcuRuntime, PlantBus, LoopStats]:
    """``slow_cycles``: cycles charged LATE work; ``stalls``: cycle -> extra work time (ns)."""
    clock = FakeClock()
    bus = PlantBus(clock)
    rt = EcuRuntime(EcuNode(EcuConfig(), Codec(DB)), bus, clock=clock, spin_s=2e-4, sync=False)
    bus.slow = {**dict.fromkeys(slow_cycles, LATE), **(stalls or {})}
    if patch is not None:
        patch(rt)
    stats = rt.run_realtime(duration_s=duration_s)
    bus.shutdown()
    return rt, bus, stats


def dtc_number_of(rt: EcuRuntime, kind: FaultKind) -> int:
    mon = rt.node.shell.monitor
    return mon.entries[mon.entry_index(kind)].number


def first_safe_cycle(bus: PlantBus) -> int:
    """First command after the start with every valve in PASS_THROUGH (the trip)."""
    for c, d in bus.decoded(CMD_ID, "ABS_PiezoCmd"):
        if c > 5 and all(d[f"VlvMode_{w}"] == 0 for w in WHEELS):
            return c
    raise AssertionError("never went safe")


def assert_failsafe_from(rt: EcuRuntime, bus: PlantBus, stats: LoopStats, trip: int, kind: FaultKind) -> None:
    """From cycle ``trip`` on: safe commands (ramp to 0 V in 2 periods, then 0 V), FAILSAFE, lamp, discharge,
    the DTC of ``kind`` reported in ABS_StatusDtc, latched."""
    mon = rt.node.shell.monitor
    cmds = bus.decoded(CMD_ID, "ABS_PiezoCmd")
    before = cmds[trip - 1][1]
    assert cmds[trip - 1][0] == trip - 1
    assert max(abs(before[f"PzCmdVolt_{w}"]) for w in WHEELS) >= 300.0  # a charged stack to discharge
    after = [d for c, d in cmds if c >= trip]
    assert len(after) >= stats.cycles - trip  # the loop kept commanding to its end (+ the stop's frames)
    for j, d in enumerate(after):
        assert all(d[f"VlvMode_{w}"] == 0 for w in WHEELS), (trip + j, d)
        prev = before if j == 0 else after[j - 1]
        for w in WHEELS:
            assert abs(d[f"PzCmdVolt_{w}"] - prev[f"PzCmdVolt_{w}"]) <= 200.0 + 0.25  # slew limit
            if j >= 1:
                assert d[f"PzCmdVolt_{w}"] == 0.0, (trip + j, d)  # 0 V from the 2nd period on
    statuses = [d for c, d in bus.decoded(STATUS_ID, "ABS_Status") if c > trip]
    assert statuses
    for d in statuses:
        assert d["EcuMode"] == int(Mode.FAILSAFE) and d["WarnLamp"] == 1 and d["PzDischReq"] == 1, d
    dtcs = [d for c, d in bus.decoded(DTC_ID, "ABS_StatusDtc") if c > trip]
    first = dtcs[0]  # first DTC frame after the trip (a later fault may become LastDtc afterwards)
    assert first["LastDtc"] == dtc_number_of(rt, kind) and first["NumDtcActive"] >= 1
    assert int(first["LastDtcStatus"]) & (ST_TEST_FAILED | ST_WARNING_INDICATOR) == \
        ST_TEST_FAILED | ST_WARNING_INDICATOR
    assert rt.node.mode == Mode.FAILSAFE and mon.failsafe_latched
    assert mon.latched[mon.entry_index(kind)] == 1
    assert kind in {e.kind for e in mon.active()}


def test_precondition_active_and_charged_without_faults() -> None:
    rt, bus, stats = run()
    assert stats.deadline_misses == 0 and stats.cycles == 120
    statuses = [d for c, d in bus.decoded(STATUS_ID, "ABS_Status") if 10 <= c < stats.cycles]
    assert statuses and all(d["EcuMode"] == int(Mode.ACTIVE) and d["WarnLamp"] == 0 for d in statuses)
    cmds = dict(bus.decoded(CMD_ID, "ABS_PiezoCmd"))
    assert all(max(abs(cmds[c][f"PzCmdVolt_{w}"]) for w in WHEELS) >= 300.0
               for c in range(FAULT_AT - 5, FAULT_AT + 10))
    assert not rt.node.shell.monitor.active()


def test_four_misses_in_a_row_do_not_trip() -> None:
    rt, bus, stats = run(range(FAULT_AT, FAULT_AT + 4))
    mon = rt.node.shell.monitor
    assert stats.deadline_misses == 4 and stats.overruns == 0
    assert not mon.failed(FaultKind.DEADLINE) and not mon.failsafe_latched
    statuses = [d for c, d in bus.decoded(STATUS_ID, "ABS_Status") if 10 <= c < stats.cycles]
    assert all(d["EcuMode"] == int(Mode.ACTIVE) and d["WarnLamp"] == 0 for d in statuses)
    assert statuses[-1]["DlMissCnt"] == 4
    assert all(d["LastDtc"] != dtc_number_of(rt, FaultKind.DEADLINE) for _, d in
               bus.decoded(DTC_ID, "ABS_StatusDtc"))
    cmds = [d for c, d in bus.decoded(CMD_ID, "ABS_PiezoCmd") if 5 < c < stats.cycles]
    assert all(any(d[f"VlvMode_{w}"] for w in WHEELS) for d in cmds)  # never went safe


def test_four_misses_twice_with_a_gap_do_not_trip() -> None:
    """"In a row": one on-time cycle between two bursts of 4 resets the count."""
    slow = [*range(FAULT_AT, FAULT_AT + 4), *range(FAULT_AT + 5, FAULT_AT + 9)]
    rt, _, stats = run(slow)  # type: ignore[arg-type]
    assert stats.deadline_misses == 8
    assert rt.node.shell.monitor.mode == Mode.ACTIVE and not rt.node.shell.monitor.failed(FaultKind.DEADLINE)


def test_five_misses_in_a_row_trip_failsafe() -> None:
    rt, bus, stats = run(range(FAULT_AT, FAULT_AT + 5))
    assert stats.deadline_misses == 5 and stats.overruns == 0
    trip = first_safe_cycle(bus)
    # the 5th miss is counted after cycle FAULT_AT+4; the next cycle's supervision sees it and trips
    assert trip == FAULT_AT + 5
    assert_failsafe_from(rt, bus, stats, trip, FaultKind.DEADLINE)
    st = next(d for c, d in bus.decoded(STATUS_ID, "ABS_Status") if c > trip)
    assert st["DlMissCnt"] == 5


def test_deadline_failsafe_is_latched_after_the_misses_stop() -> None:
    rt, bus, stats = run(range(FAULT_AT, FAULT_AT + 5), duration_s=0.5)
    mon = rt.node.shell.monitor
    e = mon.entry_index(FaultKind.DEADLINE)
    assert stats.cycles == 500 and stats.deadline_misses == 5  # ~430 on-time cycles after the burst
    trip = first_safe_cycle(bus)
    assert_failsafe_from(rt, bus, stats, trip, FaultKind.DEADLINE)
    # the monitor itself has passed again (FDC healed to -128, testFailed cleared): only the latch holds
    assert mon.fdc[e] == FDC_MIN and not mon.status[e] & ST_TEST_FAILED
    assert mon.latched[e] == 1 and rt.node.mode == Mode.FAILSAFE
    # a restart (new node) starts clean (supervisor mode: the node reports PASSIVE after the stop)
    rt2, _, _ = run()
    assert rt2.node.shell.monitor.mode == Mode.ACTIVE and not rt2.node.shell.monitor.failsafe_latched


STALL_NS = round(STALL_MAX_S * 1e9)


class SilentBus(FakeClockBus):
    """A bus on the fake clock that receives nothing (the ECU free-runs) and drops what it sends."""

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        pass


def test_one_long_stall_after_start_trips_failsafe() -> None:
    """A cycle that ends STALL_MAX_S after its deadline is a DEADLINE at once (one miss, not five)."""
    rt, bus, stats = run(stalls={FAULT_AT: STALL_NS + PERIOD})  # ends ~STALL_MAX_S after the next release
    assert stats.deadline_misses == 1 and stats.stalls == 1 and stats.overruns == STALL_NS // PERIOD
    trip = first_safe_cycle(bus)
    assert trip == FAULT_AT + 1  # the first cycle after the stall sends the safe command
    assert_failsafe_from(rt, bus, stats, trip, FaultKind.DEADLINE)


def test_a_stall_just_below_the_limit_does_not_trip() -> None:
    rt, _, stats = run(stalls={FAULT_AT: STALL_NS + PERIOD - 100 * TICK})  # 0.1 ms short of the limit
    mon = rt.node.shell.monitor
    assert stats.deadline_misses == 1 and stats.stalls == 0
    assert not mon.failed(FaultKind.DEADLINE) and not mon.failsafe_latched and mon.mode != Mode.FAILSAFE
    # The 2 ms wheel-speed frames are ~11 ms old by then: COM_TIMEOUT (PASSIVE, recoverable) is right.
    assert {e.kind for e in mon.active()} == {FaultKind.COM_TIMEOUT}


def test_a_long_stall_during_start_up_does_not_trip() -> None:
    """The first cycles of a real-time start are slow (imports, caches, first frames): not armed in INIT."""
    rt, bus, stats = run(stalls={0: 5 * STALL_NS})
    mon = rt.node.shell.monitor
    assert stats.stalls == 1
    assert bus.decoded(STATUS_ID, "ABS_Status")[0][1]["EcuMode"] == int(Mode.INIT)  # the stall was in INIT
    assert not mon.failed(FaultKind.DEADLINE) and not mon.failsafe_latched and mon.mode == Mode.ACTIVE


def test_long_periods_do_not_count_as_stalls() -> None:
    """At a 20 ms period (the longest the ECU accepts) on-time cycles are no stall, a 10 ms late one is."""
    period = 20 * PERIOD
    clock = FakeClock()
    node = EcuNode(EcuConfig(period_s=period / 1e9), Codec(DB))
    bus = SilentBus(clock)
    try:
        rt = EcuRuntime(node, bus, clock=clock, spin_s=2e-4, sync=False)
        stats = rt.run_realtime(duration_s=0.5)
        assert stats.cycles == 25 and stats.deadline_misses == 0 and stats.stalls == 0
        real_cycle = node.cycle

        def late_cycle(now_ns: int, stopping: bool = False) -> int:
            if node.k == 30:
                clock.t += period + STALL_NS  # this cycle ends STALL_MAX_S after its deadline
            return real_cycle(now_ns, stopping)

        node.cycle = late_cycle  # type: ignore[method-assign]
        stats = rt.run_realtime(duration_s=0.5)
        assert node.stalls == 1 and node.deadline_misses == 1
    finally:
        bus.shutdown()


def _raise_once_in_core(rt: EcuRuntime, monkeypatch: pytest.MonkeyPatch) -> None:
    # Seam: controller.runtime's module-level ``core_step`` (the name EcuNode.cycle calls); there is no
    # public hook for the core step. The C node's core step is inside its one C cycle call, whose Python
    # binding (``_c_cycle``) is the seam there: the exception then leaves node.cycle and the runtime's guard
    # takes it (internal error, safe command).
    node = rt.node
    if node.backend == "c":
        real_cycle = node._c_cycle

        def cycle(now_ns: int, stopping: bool) -> int:
            k = node.k
            n = real_cycle(now_ns, stopping)  # the period ran (k advanced), then failed: its frames not sent
            if k == FAULT_AT:
                raise ZeroDivisionError("injected core fault")
            return n

        monkeypatch.setattr(node, "_c_cycle", cycle)
        return
    real = runtime.core_step

    def step(*args: object) -> None:
        if node.k == FAULT_AT:
            raise ZeroDivisionError("injected core fault")
        real(*args)  # type: ignore[arg-type]

    monkeypatch.setattr(runtime, "core_step", step)


def _raise_once_in_decode(rt: EcuRuntime, monkeypatch: pytest.MonkeyPatch) -> None:
    # Seam: the shell's public decode ``EcuShell.on_frame``, replaced on this instance only (on the C node the
    # node's on_frame is the shell's C decode itself: replaced there).
    node = rt.node
    shell = node if node.backend == "c" else node.shell
    real = shell.on_frame
    done = []

    def on_frame(frame_id: int, data: bytes | bytearray, dlc: int, now_ns: int) -> int:
        if node.k == FAULT_AT and not done:
            done.append(1)
            raise ValueError("injected decoder fault")
        return real(frame_id, data, dlc, now_ns)

    monkeypatch.setattr(shell, "on_frame", on_frame)


@pytest.mark.parametrize("inject", [_raise_once_in_core, _raise_once_in_decode], ids=["core_step", "decode"])
def test_exception_in_the_cycle_is_a_latched_internal_failsafe(inject: Callable,
                                                               monkeypatch: pytest.MonkeyPatch) -> None:
    rt, bus, stats = run(patch=lambda r: inject(r, monkeypatch))  # must return: the runtime does not crash
    assert stats.cycles == 120 and stats.deadline_misses == 0  # the loop ran to its end
    trip = first_safe_cycle(bus)
    assert FAULT_AT <= trip <= FAULT_AT + 1  # safe in the faulty cycle or the next one
    assert_failsafe_from(rt, bus, stats, trip, FaultKind.INTERNAL)
