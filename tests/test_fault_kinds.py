"""Every ``FaultKind`` triggered directly at the ECU's inputs: DTC, mode, lamp, reaction, and its clearing.

The expected DTC, reaction and latching come from the hand-written :mod:`expectations` (docs/reliability.md's
fault table), the thresholds from the same document; the trigger is a plant-side condition on the
:mod:`ecu_bench` braking scene (every channel modulating), and the result is read from the ECU's frames
decoded with cantools. Thresholds are approached from both sides where the document gives one (3 periods,
0.1 s, 0.2 s, 0.3 s, 3 frames, 5 misses). The COM kinds are in test_supervision_spec.py, per message.
"""

from __future__ import annotations

from collections.abc import Callable

import pytest
from ecu_bench import BRAKING, DB, MS, SNA, WHEELS, EcuBench, dtc_code
from expectations import AMP_CODES, FAULTS, MODE, dtc_text

import controller.node as runtime
from controller.safety.dtc import FaultKind

#: every node built here runs on each safety backend, Python and the board's C (tests/conftest.py)
pytestmark = pytest.mark.usefixtures("safety_backend")

ST_TEST_FAILED, ST_WARNING = 0x01, 0x80
HEAL_PERIODS = 128  # FDC +127 -> -128 at -2 per passing period


def test_every_fault_kind_has_an_expectation() -> None:
    assert {k.name for k in FaultKind} == set(FAULTS)


def test_the_amplifier_codes_are_the_dbcs_value_table() -> None:
    for w in WHEELS:
        sig = DB.get_message_by_name("PIEZO_AmpFault").get_signal_by_name(f"PzFault_{w}")
        assert {int(k) for k in sig.choices} == set(AMP_CODES), w


def test_the_fault_table_of_the_doc_is_the_expectation() -> None:
    """docs/reliability.md's fault table: reaction, latched and DTC columns as in :data:`FAULTS`."""
    from pathlib import Path

    text = (Path(__file__).resolve().parents[1] / "docs" / "reliability.md").read_text()
    rows = {}
    for line in text.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) == 7 and cells[0] in FAULTS:
            rows[cells[0]] = cells
    assert set(rows) == set(FAULTS)
    for kind, (reaction, latched, _, ft) in FAULTS.items():
        _, _, _, doc_reaction, doc_latched, doc_dtc, lamp = rows[kind]
        assert doc_reaction == reaction and doc_latched == ("yes" if latched else "no"), kind
        assert doc_dtc.endswith(f"-{ft}") and lamp == "on", kind


# ---------------------------------------------------------------------------------- helpers
def started(**wheels: float) -> EcuBench:
    """Braking scene, ACTIVE, no DTC, every channel modulating; ``wheels``: WhlSpd_* overrides (rad/s)."""
    b = EcuBench(BRAKING)
    front = {k: v for k, v in wheels.items() if k in ("WhlSpd_FL", "WhlSpd_FR")}
    rear = {k: v for k, v in wheels.items() if k in ("WhlSpd_RL", "WhlSpd_RR")}
    b.set("WSS_WhlSpdFront", **front)
    b.set("WSS_WhlSpdRear", **rear)
    b.start(60)
    assert all(b.valve(i) == 1 for i in range(4)), b.cmd
    return b


def failed(b: EcuBench, kind: str, index: int = 0) -> bool:
    return dtc_text(kind, index) in b.active_dtcs()


def to_status(b: EcuBench, **kw: object) -> None:
    """Run 3 periods (a safe-state slew of 350 V takes 2) and on to the next ABS_Status frame."""
    b.run(3, **kw)  # type: ignore[arg-type]
    b.run(10, until=lambda x: x.k % 10 == 1, **kw)  # type: ignore[arg-type]


def assert_reaction(b: EcuBench, kind: str, index: int, last: bool = True) -> None:
    """The reaction of the fault table, on the ECU's frames; ``last``: its DTC is ABS_StatusDtc's LastDtc."""
    reaction = FAULTS[kind][0]
    dtc = dtc_text(kind, index)
    assert dtc in b.active_dtcs(), (dtc, b.active_dtcs())
    assert b.lamp == 1, b.status
    inp = b.node.shell.inputs
    if reaction == "WHEEL":
        assert b.mode == MODE["DEGRADED"] and b.discharge == 0, b.status
        assert b.valve(index) == 0 and b.volt(index) == 0.0, b.cmd  # that channel conventional, 0 V
        assert all(b.valve(i) == 1 for i in range(4) if i != index), b.cmd  # the others keep ABS
        assert inp.wheel_speed_valid[index] == 0 and inp.pressure_valid[index] == 0
    elif reaction == "WARNING":  # lamp only
        assert b.mode == MODE["ACTIVE"] and b.discharge == 0, b.status
        assert all(b.valve(i) == 1 for i in range(4)), b.cmd
    elif reaction == "SENSOR":
        assert b.mode == MODE["DEGRADED"] and b.discharge == 0, b.status
        assert all(b.valve(i) == 1 for i in range(4)), b.cmd  # ABS continues without the input
        assert inp.accel_valid == 0
    else:
        assert b.mode == MODE[reaction] and b.discharge == 1, b.status
        assert all(b.valve(i) == 0 and b.volt(i) == 0.0 for i in range(4)), b.cmd
    if last:
        assert int(b.dtc["LastDtc"]) == dtc_code(dtc), hex(int(b.dtc["LastDtc"]))
        assert int(b.dtc["LastDtcStatus"]) & (ST_TEST_FAILED | ST_WARNING) == ST_TEST_FAILED | ST_WARNING
        assert int(b.dtc["NumDtcActive"]) >= 1


def assert_clearing(b: EcuBench, kind: str, index: int, **kw: object) -> None:
    """Condition gone (the caller restored the input): latched kinds keep DTC and mode until restart, the
    others pass after HEAL_PERIODS and the ECU is ACTIVE with the lamp off."""
    latched = FAULTS[kind][1]
    mode = b.mode
    b.run(HEAL_PERIODS + 40, **kw)  # type: ignore[arg-type]
    to_status(b, **kw)
    if latched:
        assert failed(b, kind, index) and b.mode == mode and b.lamp == 1, (b.active_dtcs(), b.status)
        mon = b.node.shell.monitor
        e = next(i for i, x in enumerate(mon.entries) if x.text == dtc_text(kind, index))
        assert mon.latched[e] == 1
    else:
        assert not b.active_dtcs(), b.active_dtcs()
        assert b.mode == MODE["ACTIVE"] and b.lamp == 0 and b.discharge == 0, b.status
        assert all(b.valve(i) == 1 for i in range(4)), b.cmd


def periods_until(b: EcuBench, kind: str, index: int, limit: int, **kw: object) -> int:
    """Periods run until ``kind``'s DTC fails (at most ``limit``; fails the test if it does not)."""
    n = b.run(limit, until=lambda x: failed(x, kind, index), **kw)  # type: ignore[arg-type]
    assert failed(b, kind, index), (kind, index, b.active_dtcs())
    return n


# ---------------------------------------------------------------------------------- signal range / SNA
@pytest.mark.parametrize(("kind", "message", "signal", "index", "value"), [
    ("WSS_SIGNAL", "WSS_WhlSpdRear", "WhlSpd_RL", 2, SNA["WhlSpd"]),
    ("MC_SIGNAL", "VEH_Sensors", "MstCylPrs", 0, SNA["MstCylPrs"]),
    ("ACC_SIGNAL", "VEH_Sensors", "VehAccLong", 0, SNA["VehAccLong"]),
])
def test_signal_sna_or_out_of_range_fails_on_the_third_period_and_clears(
        kind: str, message: str, signal: str, index: int, value: float) -> None:
    b = started()
    good = b.get(message, signal)
    cycle = int(DB.get_message_by_name(message).cycle_time)
    b.run(cycle, until=lambda x: x.k % cycle == 0)  # the next frame of the message carries the bad value
    b.set(message, **{signal: value})
    b.run(2)
    assert not failed(b, kind, index)  # FDC 0 -> 43 -> 86: not yet
    b.run(1)
    assert failed(b, kind, index)  # -> 127: failed on the third period (docs: 3 periods)
    to_status(b)
    assert_reaction(b, kind, index)
    b.set(message, **{signal: good})
    assert_clearing(b, kind, index)


@pytest.mark.parametrize("wheel", range(4))
def test_pressure_sna_is_prs_signal_on_that_wheel(wheel: int) -> None:
    b = started()
    b.pressure_fixed_bar[wheel] = SNA["BrkPrs"]
    periods_until(b, "PRS_SIGNAL", wheel, 4)
    to_status(b)
    assert_reaction(b, "PRS_SIGNAL", wheel)
    b.pressure_fixed_bar[wheel] = None
    assert_clearing(b, "PRS_SIGNAL", wheel)


# ---------------------------------------------------------------------------------- wheel-speed plausibility
def _wheel_frames(b: EcuBench, wheel: int, values: list[float]) -> list[int]:
    """Send ``values`` as consecutive frames of ``wheel``'s wheel speed (one per frame, 2 ms); returns the
    period of each frame."""
    name = "WSS_WhlSpdFront" if wheel < 2 else "WSS_WhlSpdRear"
    ks = []
    for v in values:
        b.run(2, until=lambda x: x.k % 2 == 0)
        b.set(name, **{f"WhlSpd_{WHEELS[wheel]}": v})
        ks.append(b.k)  # sent in the next period
    b.run(1)
    return ks


def first_failed_k(b: EcuBench, kind: str, index: int = 0) -> int:
    """The period in which ``kind``'s DTC first failed."""
    mon = b.node.shell.monitor
    e = next(i for i, x in enumerate(mon.entries) if x.text == dtc_text(kind, index))
    assert mon.first_failed_ns[e] >= 0, kind
    return mon.first_failed_ns[e] // MS


def test_wheel_speed_beyond_max_speed_is_wss_signal() -> None:
    """Beyond max_speed_mps / r = 90 m/s / 0.3 m = 300 rad/s (reached by a ramp: a jump would be erratic)."""
    b = started()
    _wheel_frames(b, 1, _ramp(45.0, 299.0, 5.0))
    assert not b.ever_failed()
    _wheel_frames(b, 1, [301.0])
    b.run(2)
    assert failed(b, "WSS_SIGNAL", 1)
    to_status(b)
    assert_reaction(b, "WSS_SIGNAL", 1)
    _wheel_frames(b, 1, _ramp(301.0, 45.0, 5.0))
    assert_clearing(b, "WSS_SIGNAL", 1)


def test_one_jump_beyond_the_physical_bound_is_erratic_at_once_and_latched() -> None:
    b = started()
    _wheel_frames(b, 1, [45.0 + 25.0])  # > 8437 rad/s^2 * 2 ms + 3 rad/s = 19.9 rad/s in one sample
    assert failed(b, "WSS_ERRATIC", 1)
    _wheel_frames(b, 1, [45.0])
    to_status(b)
    assert_reaction(b, "WSS_ERRATIC", 1)
    assert_clearing(b, "WSS_ERRATIC", 1)


def test_erratic_needs_three_gm_jumps_within_0_2_s() -> None:
    """Jumps of 10 rad/s: above the GM 20 km/h per 10 ms limit (1852 rad/s^2 * 2 ms + 3 = 6.7 rad/s), below
    the physical bound: the third within 0.2 s trips, two do not; spaced by more than 0.2 s they never do."""
    b = started()
    _wheel_frames(b, 0, [55.0, 45.0])
    b.run(50)
    assert not failed(b, "WSS_ERRATIC", 0)
    b.run(260)  # the count restarts after 0.2 s without a jump
    _wheel_frames(b, 0, [55.0])
    b.run(260)
    _wheel_frames(b, 0, [45.0])
    b.run(20)
    assert not b.ever_failed()
    _wheel_frames(b, 0, [55.0, 45.0, 55.0])
    assert failed(b, "WSS_ERRATIC", 0)
    _wheel_frames(b, 0, [45.0])
    to_status(b)
    assert_reaction(b, "WSS_ERRATIC", 0)


@pytest.mark.parametrize(("low", "erratic"), [(2.0, False), (45.0, True)])
def test_a_rise_from_a_low_reading_is_judged_over_the_tooth_interval(low: float, erratic: bool) -> None:
    """Jumps of +-8 rad/s three times within 0.2 s. From 2 rad/s (a wheel spinning up after a lock) the
    tooth interval is 2 pi / 48 / 2 = 65 ms > two 2-ms frames: the reading may be that old, so the limit is
    taken over WSS_GAP_S (1852 rad/s^2 * 50 ms + 3 = 96 rad/s): no erratic. At 45 rad/s the interval is
    2.9 ms < 4 ms: the GM limit over the 2 ms frame (6.7 rad/s) applies and the third jump trips."""
    b = started()
    _wheel_frames(b, 0, _ramp(45.0, low, 5.0) if low < 45.0 else [])
    b.run(300)
    assert not b.ever_failed()
    _wheel_frames(b, 0, [low + 8.0, low, low + 8.0, low, low + 8.0])
    assert failed(b, "WSS_ERRATIC", 0) is erratic, b.ever_failed()


def _ramp(start: float, stop: float, step: float) -> list[float]:
    n = int(abs(stop - start) / step)
    sign = 1.0 if stop > start else -1.0
    return [start + sign * step * (j + 1) for j in range(n)] + [stop]


def test_dropout_one_wheel_at_zero_for_0_2_s_while_the_others_move() -> None:
    """WSS_DROPOUT: FL falls to 0 at 5 rad/s per sample (below the erratic limit), RL/RR/FR stay at 60 rad/s
    (18 m/s, above 8 km/h and within 11 km/h of each other): failed after 0.2 s at zero, not before."""
    b = started(WhlSpd_FL=60.0, WhlSpd_FR=60.0)
    ramp = _ramp(60.0, 0.0, 5.0)
    k_zero = _wheel_frames(b, 0, ramp)[ramp.index(0.0)]
    assert not b.ever_failed()  # no erratic on the way down
    periods_until(b, "WSS_DROPOUT", 0, 400)
    assert first_failed_k(b, "WSS_DROPOUT", 0) == k_zero + 200  # 0.2 s at zero: not one period earlier
    to_status(b)
    assert_reaction(b, "WSS_DROPOUT", 0)
    _wheel_frames(b, 0, _ramp(0.0, 60.0, 5.0))
    assert_clearing(b, "WSS_DROPOUT", 0)


def test_no_dropout_when_the_others_disagree() -> None:
    """The others more than 11 km/h apart (a real lock-up on a split road): a zero wheel is no dropout."""
    b = started(WhlSpd_FL=60.0, WhlSpd_FR=60.0, WhlSpd_RL=60.0, WhlSpd_RR=48.0)  # 3.6 m/s > 3.06 m/s apart
    _wheel_frames(b, 0, _ramp(60.0, 0.0, 5.0))
    b.run(400)
    assert dtc_text("WSS_DROPOUT", 0) not in b.ever_failed()


def test_spread_one_wheel_faster_than_all_others_for_0_3_s() -> None:
    """WSS_SPREAD: RR rises to 90 rad/s, the others stay at 60 (18 m/s): (90 - 60) * 0.3 = 9 m/s > 2 m/s
    + 30 % of 18 m/s = 7.4 m/s; failed 0.3 s after RR passes 84.7 rad/s, not before."""
    b = started(WhlSpd_FL=60.0, WhlSpd_FR=60.0)
    _wheel_frames(b, 3, _ramp(60.0, 84.0, 4.0))  # 84 rad/s: 7.2 m/s ahead, below the threshold
    b.run(400)
    assert not b.ever_failed()
    k_fast = _wheel_frames(b, 3, [88.0, 90.0])[0]
    periods_until(b, "WSS_SPREAD", 3, 600)
    assert first_failed_k(b, "WSS_SPREAD", 3) == k_fast + 300  # 0.3 s beyond the spread: not one earlier
    to_status(b)
    assert_reaction(b, "WSS_SPREAD", 3)
    _wheel_frames(b, 3, _ramp(90.0, 60.0, 4.0))
    assert_clearing(b, "WSS_SPREAD", 3)


# ---------------------------------------------------------------------------------- pressure plausibility
@pytest.mark.parametrize("wheel", range(4))
def test_pressure_sensor_reading_zero_is_prs_plausibility_after_0_1_s(wheel: int) -> None:
    """The sensor reads 0 bar while the valve model (command + master cylinder) expects far more: residual
    beyond 40 bar + 0.3 K_v |V| for 0.1 s -> PRS_PLAUSIBILITY (the fault table's "pressure dropout")."""
    b = started(WhlSpd_FL=60.0, WhlSpd_FR=60.0)  # no wheel slips: every channel applies, 129 bar expected
    assert min(b.get("PIEZO_BrakePressure", f"BrkPrs_{w}") for w in WHEELS) > 120.0
    b.pressure_fixed_bar[wheel] = 0.0
    k_zero = b.k  # the next pressure frame (1 ms) carries the reading
    periods_until(b, "PRS_PLAUSIBILITY", wheel, 300)
    assert first_failed_k(b, "PRS_PLAUSIBILITY", wheel) == k_zero + 100  # 0.1 s: not one period earlier
    to_status(b)
    assert_reaction(b, "PRS_PLAUSIBILITY", wheel)
    b.pressure_fixed_bar[wheel] = None
    assert_clearing(b, "PRS_PLAUSIBILITY", wheel)


def test_pressure_offset_below_the_residual_bound_is_no_fault() -> None:
    b = started()
    b.pressure_offset_bar[1] = 35.0  # < 40 bar fixed part of the bound
    b.run(400)
    assert not b.ever_failed()


# ---------------------------------------------------------------------------------- stuck pressure reading
STUCK_SWING_BAR = 20.0  # docs/reliability.md: the command-driven valve model swings beyond 20 bar ...
STUCK_BAND_BAR = 0.5  # ... while the reading stays inside 0.5 bar ...
STUCK_PERIODS = 100  # ... for 0.1 s after that


def _reapply(b: EcuBench, wheel: int) -> None:
    """A front wheel that stops slipping (45 -> 60 rad/s, the rears' speed): the core takes its channel
    from -350 V to +350 V, the nominal valve from ~0 to ~129 bar."""
    b.set("WSS_WhlSpdFront", **{f"WhlSpd_{WHEELS[wheel]}": 60.0})


@pytest.mark.parametrize("wheel", [0, 1])
def test_a_reading_frozen_through_a_valve_change_is_prs_stuck_0_1_s_after_a_20_bar_swing(wheel: int) -> None:
    """PRS_STUCK: the reading frozen at its value, then the command swings the valve by far more than 20 bar:
    failed 0.1 s after the valve pressure (the bench's nominal hydraulics behind the frozen reading) first
    lies 20 bar beyond the frozen value, not before (+-1 period: the bench's valve runs one period ahead of
    the monitor's model of it). PRS_PLAUSIBILITY (40 bar + 0.3 K_v |V| = 64 bar at 350 V) would need 0.1 s
    beyond 64 bar: PRS_STUCK is first."""
    b = started()
    b.run(100)  # the slipping front channels settle near 0 bar
    frozen = b.get("PIEZO_BrakePressure", f"BrkPrs_{WHEELS[wheel]}")
    b.pressure_fixed_bar[wheel] = frozen
    _reapply(b, wheel)
    b.run(200, until=lambda x: x._p_bar[wheel] > frozen + STUCK_SWING_BAR)
    k_swing = b.k
    assert not b.ever_failed()
    periods_until(b, "PRS_STUCK", wheel, 200)
    assert abs(first_failed_k(b, "PRS_STUCK", wheel) - (k_swing + STUCK_PERIODS)) <= 1
    assert b.ever_failed() == {dtc_text("PRS_STUCK", wheel)}
    to_status(b)
    assert_reaction(b, "PRS_STUCK", wheel)
    b.pressure_fixed_bar[wheel] = None
    assert_clearing(b, "PRS_STUCK", wheel)


def test_a_live_reading_through_the_same_valve_change_is_no_fault() -> None:
    b = started()
    b.run(100)
    _reapply(b, 1)
    b.run(500)
    assert b.node.mode == runtime.Mode.ACTIVE and not b.ever_failed(), b.ever_failed()


def test_a_frozen_reading_of_a_steady_valve_is_no_fault() -> None:
    """Without a valve change a frozen reading equals the true pressure: nothing to detect, nothing wrong."""
    b = started()
    b.run(100)
    for w in range(4):
        b.pressure_fixed_bar[w] = b.get("PIEZO_BrakePressure", f"BrkPrs_{WHEELS[w]}")
    b.run(1000)
    assert not b.ever_failed(), b.ever_failed()


@pytest.mark.parametrize(("step_bar", "stuck"), [(STUCK_BAND_BAR - 0.1, True), (STUCK_BAND_BAR + 0.1, False)])
def test_a_reading_that_moves_beyond_the_band_is_not_stuck(step_bar: float, stuck: bool) -> None:
    """The frozen reading toggles by ``step_bar`` every 50 ms through the same valve change: inside the
    0.5 bar band it is still stuck, beyond it each move restarts the band (and the 0.1 s): no PRS_STUCK.
    The reading is ~125 bar wrong either way, so PRS_PLAUSIBILITY follows (0.1 s beyond 64 bar)."""
    b = started()
    b.run(100)
    frozen = b.get("PIEZO_BrakePressure", "BrkPrs_FR")
    _reapply(b, 1)

    def toggle(x: EcuBench) -> None:
        x.pressure_fixed_bar[1] = frozen + (step_bar if (x.k // 50) % 2 else 0.0)

    for _ in range(400):
        toggle(b)
        b.run(1)
    assert failed(b, "PRS_STUCK", 1) is stuck, b.ever_failed()
    assert b.ever_failed() <= {dtc_text("PRS_STUCK", 1), dtc_text("PRS_PLAUSIBILITY", 1)}
    if stuck:
        assert first_failed_k(b, "PRS_STUCK", 1) < first_failed_k(b, "PRS_PLAUSIBILITY", 1)
    else:
        assert failed(b, "PRS_PLAUSIBILITY", 1)


# ---------------------------------------------------------------------------------- amplifier
@pytest.mark.parametrize("meas_v", [0.0, SNA["PzMeasVolt"]])
def test_measured_stack_voltage_far_from_the_command_for_3_frames_is_amp_tracking(meas_v: float) -> None:
    b = started()
    assert abs(b.volt(3)) >= 300.0
    b.run(10, until=lambda x: x.k % 10 == 0)
    b.meas_fixed_v[3] = meas_v  # from the next AmpStatus frame on (10 ms)
    b.run(11)
    assert not failed(b, "AMP_TRACKING", 3)  # two frames
    b.run(10)
    assert failed(b, "AMP_TRACKING", 3)  # the third (30 ms)
    to_status(b)
    assert_reaction(b, "AMP_TRACKING", 3)
    b.meas_fixed_v[3] = None
    assert_clearing(b, "AMP_TRACKING", 3)


@pytest.mark.parametrize("code", sorted(AMP_CODES))
def test_every_amplifier_fault_code_of_the_dbc(code: int) -> None:
    kind = AMP_CODES[code]
    wheel = code % 4
    b = started()
    b.set("PIEZO_AmpFault", **{f"PzFault_{WHEELS[wheel]}": float(code)})
    if kind is None:
        b.run(100)
        assert not b.ever_failed() and b.node.mode == MODE["ACTIVE"]
        return
    periods_until(b, kind, wheel, 13)  # the next frame (<= 10 ms) + 3 periods
    to_status(b)
    assert_reaction(b, kind, wheel)
    b.set("PIEZO_AmpFault", **{f"PzFault_{WHEELS[wheel]}": 0.0})
    assert_clearing(b, kind, wheel)


# ---------------------------------------------------------------------------------- own timing, internal
def _misses(n: int, start: int) -> Callable[[EcuBench], None]:
    def late(b: EcuBench) -> None:
        if start <= b.k < start + n:
            b.node.deadline_misses += 1

    return late


def test_four_deadline_misses_in_a_row_are_tolerated_five_are_failsafe() -> None:
    b = started()
    b.run(40, before_cycle=_misses(4, b.k + 2))
    assert not b.ever_failed()
    k0 = b.k + 2
    b.run(40, before_cycle=_misses(5, k0), until=lambda x: failed(x, "DEADLINE"))
    assert failed(b, "DEADLINE") and b.k - 1 == k0 + 4  # on the fifth
    to_status(b)
    assert_reaction(b, "DEADLINE", 0)
    assert_clearing(b, "DEADLINE", 0)


def test_one_stall_after_start_is_failsafe() -> None:
    b = started()

    def stall(x: EcuBench) -> None:
        if x.k == 80:
            x.node.stalls += 1

    b.run(30, before_cycle=stall)
    assert failed(b, "DEADLINE")
    to_status(b)
    assert_reaction(b, "DEADLINE", 0)


def _can(state: int, start: int, end: int) -> Callable[[EcuBench], None]:
    """Report CAN controller ``state`` for periods ``start`` .. ``end - 1``, error active otherwise."""
    def report(b: EcuBench) -> None:
        b.node.can_status(state if start <= b.k < end else runtime.CAN_ACTIVE, b.k * MS)

    return report


def test_error_passive_is_a_warning_dtc_at_once_and_heals() -> None:
    b = started()
    k0 = b.k + 2
    b.run(5, before_cycle=_can(runtime.CAN_PASSIVE, k0, 10**9),
          until=lambda x: failed(x, "CAN_ERROR_PASSIVE"))
    assert b.k - 1 == k0  # in the period the controller reports it
    assert b.active_dtcs() == {dtc_text("CAN_ERROR_PASSIVE")}
    to_status(b, before_cycle=_can(runtime.CAN_PASSIVE, k0, 10**9))
    assert_reaction(b, "CAN_ERROR_PASSIVE", 0)
    assert_clearing(b, "CAN_ERROR_PASSIVE", 0, before_cycle=_can(runtime.CAN_PASSIVE, 0, 0))


@pytest.mark.parametrize("recovering", [False, True])
def test_bus_off_is_the_safe_state_at_once_with_its_dtc_and_heals(recovering: bool) -> None:
    """Bus-off: U0001-88 (and U0001-8F) and the safe command in the period it is reported; nothing is
    received while off; back on the bus (directly, or through RECOVERING), everything heals to ACTIVE."""
    b = started()
    k0, k1 = b.k + 2, b.k + 150

    def bus(x: EcuBench) -> None:
        state = runtime.CAN_BUS_OFF if k0 <= x.k < k1 - (20 if recovering else 0) else (
            runtime.CAN_RECOVERING if k0 <= x.k < k1 else runtime.CAN_ACTIVE)
        x.node.can_status(state, x.k * MS)

    everything = tuple({n for k in range(20) for n in b.due(k)})  # every received message
    b.run(k0 - b.k, before_cycle=bus)
    b.run(1, before_cycle=bus, drop=everything)
    assert failed(b, "CAN_BUS_OFF") and failed(b, "CAN_ERROR_PASSIVE")
    assert all(b.valve(i) == 0 for i in range(4)), b.cmd  # pass-through in that very period
    assert b.node.mode == MODE["PASSIVE"] and b.node.safety_out.mode == MODE["PASSIVE"]
    assert b.node.safety_out.last_dtc == dtc_code(dtc_text("CAN_BUS_OFF"))
    b.run(k1 - b.k, before_cycle=bus, drop=everything)
    assert failed(b, "CAN_BUS_OFF") and b.node.mode == MODE["PASSIVE"]
    assert all(b.valve(i) == 0 and b.volt(i) == 0.0 for i in range(4)), b.cmd
    assert dtc_text("COM_TIMEOUT", 1) in b.active_dtcs()  # nothing received while off
    mon = b.node.shell.monitor
    e = next(i for i, x in enumerate(mon.entries) if x.text == dtc_text("CAN_BUS_OFF"))
    assert mon.status[e] & 0x08  # confirmed: the trace stays after it heals
    to_status(b, before_cycle=bus)
    assert_clearing(b, "CAN_BUS_OFF", 0, before_cycle=bus)
    assert mon.status[e] & 0x08 and dtc_text("CAN_BUS_OFF") in b.ever_failed()


def test_an_exception_in_the_core_is_internal_failsafe(monkeypatch: pytest.MonkeyPatch) -> None:
    b = started()
    real = runtime.core_step
    k_fail = b.k + 5

    def step(*args: object) -> None:
        if b.k == k_fail:
            raise FloatingPointError("injected")
        real(*args)  # type: ignore[arg-type]

    def flag(x: EcuBench) -> None:  # the C node's core step cannot raise: the latch the runtime / board sets
        if x.k == k_fail:
            x.node.safety.internal_error = 1

    c_node = b.node.backend == "c"
    if not c_node:
        monkeypatch.setattr(runtime, "core_step", step)
    b.run(5, before_cycle=flag if c_node else None)
    assert not b.ever_failed()
    b.run(2, before_cycle=flag if c_node else None)
    assert failed(b, "INTERNAL")
    to_status(b)
    assert_reaction(b, "INTERNAL", 0)
    assert_clearing(b, "INTERNAL", 0)
