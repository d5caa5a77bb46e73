"""The shared real-time and bus layer: common.realtime.Ratekeeper on the fake clock (absolute schedule,
deadline misses, skip-ahead, hybrid wait, stop), the plant runtime on it, and common.canbus (send-and-log,
bus opening).  No real time, no sleeps."""

from __future__ import annotations

import argparse

import can
import can.cli
import pytest
from fakes import PERIOD_NS, TICK_NS, FakeClock, FakeClockBus

from common.canbus import BusLink, check_interface, open_bus
from common.cli import UsageError
from common.realtime import Ratekeeper, percentiles_us
from dbc import load_database
from plant_sim.runtime import PlantRun, PlantRuntime, Scenario

DB = load_database()
PERIOD_S = PERIOD_NS / 1e9
BRAKE_PRESSURE_ID = DB.get_message_by_name("PIEZO_BrakePressure").frame_id


def test_schedule_is_absolute_and_lateness_is_recorded(fake_clock: FakeClock) -> None:
    rk = Ratekeeper(PERIOD_S, fake_clock, spin_s=2e-4)
    t0 = rk.start()
    starts = []
    for _ in range(200):
        starts.append(rk.begin())
        fake_clock.t += 300_000  # 0.3 ms of work
        assert rk.end() < 0
        rk.wait()
    assert rk.release_ns == t0 + 200 * PERIOD_NS  # no drift: the releases are t0 + k*T
    assert all(0 < s - (t0 + k * PERIOD_NS) <= 3 * TICK_NS for k, s in enumerate(starts))
    assert rk.deadline_misses == rk.overruns == 0 and rk.cycles == 200
    p50, p99, mx = rk.lateness_us()
    assert 0 < p50 <= p99 <= mx <= 3 * TICK_NS / 1e3
    assert rk.work_us()[0] == pytest.approx(300.0 + TICK_NS / 1e3)


def test_late_cycle_is_a_miss_and_a_lost_period_skips_ahead(fake_clock: FakeClock) -> None:
    rk = Ratekeeper(PERIOD_S, fake_clock, spin_s=2e-4)
    t0 = rk.start()
    rk.begin()
    fake_clock.t += int(1.2 * PERIOD_NS)  # ends 0.2 T after the next release: a miss, no skip
    assert rk.end() > 0 and rk.deadline_misses == 1 and rk.last_skipped == 0
    assert rk.release_ns == t0 + PERIOD_NS
    rk.begin()
    fake_clock.t += int(3.5 * PERIOD_NS)  # two whole periods lost: skipped, the phase is kept
    assert rk.end() > 0 and rk.deadline_misses == 2 and rk.last_skipped == 2 and rk.overruns == 2
    # the next release is the last one already due: one cycle at once, no burst of catch-up cycles
    assert (rk.release_ns - t0) % PERIOD_NS == 0 and fake_clock.t - PERIOD_NS < rk.release_ns <= fake_clock.t


def test_wait_idles_then_spins_and_a_stop_returns_at_once(fake_clock: FakeClock) -> None:
    rk = Ratekeeper(PERIOD_S, fake_clock, spin_s=2e-4)
    rk.start()
    rk.advance()
    idled: list[float] = []
    rk.wait(idled.append)  # an idle that returns at once is called again until the spin phase

    assert len(idled) > 1 and idled[0] == pytest.approx((PERIOD_NS - TICK_NS - 200_000) / 1e9)
    assert rk.release_ns <= fake_clock.t <= rk.release_ns + 2 * TICK_NS
    rk.advance()
    rk.request_stop()
    before = fake_clock.t
    rk.wait()
    assert fake_clock.t - before <= TICK_NS  # returned at the first clock read


def test_ring_must_be_a_power_of_two_and_percentiles_of_nothing_are_zero() -> None:
    with pytest.raises(ValueError, match="power of two"):
        Ratekeeper(PERIOD_S, ring=1000)
    assert percentiles_us(Ratekeeper(PERIOD_S, ring=4)._late, 0) == (0.0, 0.0, 0.0)


class RecordingBus(FakeClockBus):
    """Fake-clock bus that keeps ``(t_ns, frame id)`` of every frame sent."""

    def __init__(self, clock: FakeClock) -> None:
        super().__init__(clock)
        self.sent: list[tuple[int, int]] = []

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        self.sent.append((self.clock.t, msg.arbitration_id))


def test_plant_runtime_keeps_an_absolute_schedule_on_an_injected_clock(fake_clock: FakeClock) -> None:
    """The plant's real-time loop runs on the clock it is given: period k's sensor set goes out at
    t0 + k*T (a few clock reads of work per period), with no drift over a whole stop."""
    run = PlantRun(Scenario(initial_speed_mps=4.0, controller=False))  # no ECU: the plant free-runs
    bus = RecordingBus(fake_clock)
    rt = PlantRuntime(run, bus, clock=fake_clock, spin_s=2e-4)
    t0 = fake_clock.t
    result = rt.execute("realtime")
    times = [t for t, fid in bus.sent if fid == BRAKE_PRESSURE_ID]
    assert result.stopped and len(times) == result.periods > 100
    offsets = [t - times[0] - k * PERIOD_NS for k, t in enumerate(times)]
    assert min(offsets) >= 0 and max(offsets) < 20 * TICK_NS  # jitter of clock reads only, no drift
    assert times[0] - t0 < 20 * TICK_NS
    assert rt.rk.overruns == 0
    assert result.wall_time_s == pytest.approx(result.periods * PERIOD_S, rel=0.01)  # on the fake clock


class FullBus(FakeClockBus):
    """TX queue always full."""

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        raise can.CanError("queue full")


class BrokenLog:
    """A log writer that fails on every frame (disk full) and counts its stops."""

    def __init__(self) -> None:
        self.stops = 0

    def on_message_received(self, msg: can.Message) -> None:
        raise OSError("disk full")

    def stop(self) -> None:
        self.stops += 1


def test_bus_link_loses_frames_and_log_errors_without_raising(fake_clock: FakeClock) -> None:
    log = BrokenLog()
    full = BusLink(FullBus(fake_clock), log, channel="x")
    assert full.send(0x010, b"\x00" * 8, 8) is False and full.frames_tx == 0 and full.log_errors == 0
    bus = RecordingBus(fake_clock)
    link = BusLink(bus, log, channel="x")
    assert link.send(0x010, b"\x01" * 8, 8) is True and link.frames_tx == 1 and bus.sent[0][1] == 0x010
    assert link.log_errors == 1  # sent, and the failing writer counted, not raised
    link.record(can.Message(arbitration_id=0x020, data=b"", is_extended_id=False))
    assert link.log_errors == 2
    link.close_log()
    link.close_log()
    assert log.stops == 1 and link.log is None


def test_open_bus_refuses_udp_multicast_and_names_a_bus_that_cannot_open() -> None:
    ns = argparse.Namespace(interface="udp_multicast", channel=None)
    with pytest.raises(UsageError, match="udp_multicast is not supported"):
        check_interface(ns)
    with pytest.raises(UsageError, match="udp_multicast is not supported"):
        open_bus(ns)
    ap = argparse.ArgumentParser()
    can.cli.add_bus_arguments(ap)
    bad = ap.parse_args(["-i", "socketcan", "-c", "nosuchcan9"])
    expected = r"^cannot open the CAN bus \(interface socketcan, channel nosuchcan9\)"
    with pytest.raises(UsageError, match=expected):
        open_bus(bad)
