"""ECU runtime with an injected clock and a fake bus: absolute schedule, deadline/overrun counting,
clean stop, lockstep stepping, gc policy.  No real time, no sleeps."""

from __future__ import annotations

import gc

import can
from fakes import PERIOD_NS, TICK_NS, FakeClock, FakeClockBus

from controller.runtime import EcuConfig, EcuNode, EcuRuntime
from dbc import load_database
from dbc.codec import Codec

DB = load_database()
PERIOD = PERIOD_NS
TICK = TICK_NS  # each clock read of the fake clock advances 1 us, so spinning terminates


class FakeBus(FakeClockBus):
    """Records sent frames; ``recv`` waits on the fake clock; ``slow`` maps cycle -> extra work (ns)."""

    def __init__(self, clock: FakeClock) -> None:
        super().__init__(clock)
        self.sent: list[tuple[int, can.Message]] = []
        self.slow: dict[int, int] = {}
        self.cmds = 0

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        self.sent.append((self.clock.t, msg))
        if msg.arbitration_id == 0x010:
            self.clock.t += self.slow.get(self.cmds, 0)
            self.cmds += 1


def make(sync: bool = False) -> tuple[FakeClock, FakeBus, EcuRuntime]:
    """Runtime on a fake clock and bus (phase lock off unless ``sync``)."""
    clock = FakeClock()
    bus = FakeBus(clock)
    rt = EcuRuntime(EcuNode(EcuConfig(), Codec(DB)), bus, clock=clock, spin_s=2e-4, sync=sync)
    return clock, bus, rt


def cmd_times(bus: FakeBus) -> list[int]:
    return [t for t, m in bus.sent if m.arbitration_id == 0x010]


def test_absolute_schedule_does_not_drift() -> None:
    clock, bus, rt = make()
    t0 = clock.t
    stats = rt.run_realtime(duration_s=0.5)
    times = cmd_times(bus)[:-2]  # the last two are the stop's safe commands
    assert stats.cycles == 500 and len(times) == 500
    # every cycle starts within a few clock reads of t0 + k*T: the error does not accumulate
    errors = [t - (t0 + k * PERIOD) for k, t in enumerate(times)]
    assert max(errors) < 50 * TICK and max(errors[-50:]) <= max(errors[:50]) + 5 * TICK
    assert stats.deadline_misses == 0 and stats.overruns == 0


def test_deadline_miss_and_overrun_keep_the_phase() -> None:
    clock, bus, rt = make()
    t0 = clock.t
    bus.slow = {100: int(1.2 * PERIOD), 200: int(3.5 * PERIOD)}
    stats = rt.run_realtime(duration_s=0.4)
    assert stats.deadline_misses == 2
    # 1.2 T of work: the next release is merely late (a miss, no release lost); 3.5 T: the releases
    # at +1 T and +2 T are lost (overruns), the one at +3 T runs late
    assert stats.overruns == 2
    times = cmd_times(bus)[:-2]
    # after the overruns the releases are still on the original grid t0 + k*T
    assert all((t - t0) % PERIOD < 50 * TICK for t in times[-20:])
    st = DB.decode_message("ABS_Status", bytes(
        [m for _, m in bus.sent if m.arbitration_id == 0x100][-1].data), decode_choices=False)
    assert st["DlMissCnt"] == 2 and st["OverrunCnt"] == 2 and st["PzDischReq"] == 1


def test_gc_restored_after_the_loop() -> None:
    _, _, rt = make()
    assert gc.isenabled()
    rt.run_realtime(duration_s=0.01)
    assert gc.isenabled() and gc.get_freeze_count() == 0


def test_stop_request_commands_safe_state() -> None:
    _clock, bus, rt = make()
    bus.slow = {5: 0}
    orig = bus.send

    def send(msg: can.Message, timeout: float | None = None) -> None:
        orig(msg, timeout)
        if bus.cmds == 20:
            rt.request_stop()

    bus.send = send  # type: ignore[method-assign]
    rt.run_realtime()
    last_cmd = [m for _, m in bus.sent if m.arbitration_id == 0x010][-1]
    dec = DB.decode_message("ABS_PiezoCmd", bytes(last_cmd.data), decode_choices=False)
    assert all(dec[f"PzCmdVolt_{w}"] == 0 and dec[f"VlvMode_{w}"] == 0 for w in ("FL", "FR", "RL", "RR"))


def _plant_frames(codec: Codec, k: int) -> list[can.Message]:
    out = []
    for name in ("WSS_WhlSpdFront" if k % 2 == 0 else "WSS_WhlSpdRear", "PIEZO_BrakePressure"):
        m = codec.message(name)
        m.pack_protected(m.values, m.buf)
        out.append(can.Message(arbitration_id=m.frame_id, data=bytes(m.buf), is_extended_id=False))
    return out


def test_lockstep_steps_once_per_sensor_set() -> None:
    _clock, bus, rt = make()
    plant = Codec(DB)
    for k in range(25):
        bus.rx.extend(_plant_frames(plant, k))
    orig = bus.recv

    def recv(timeout: float | None = None) -> can.Message | None:
        if not bus.rx:
            rt.request_stop()
        return orig(timeout)

    bus.recv = recv  # type: ignore[method-assign]
    rt.run_lockstep()
    # 25 sets -> 25 commands, plus the two safe commands of the stop
    assert len(cmd_times(bus)) == 25 + 2
    assert rt.node.k == 25 + 2


def test_phase_lock_moves_the_cycle_after_the_sensor_set() -> None:
    clock, bus, rt = make(sync=True)
    plant = Codec(DB)
    t0 = clock.t
    phase = int(0.6 * PERIOD)  # the plant's frames arrive 0.6 ms after the ECU's original grid
    orig = bus.recv
    state = {"next": t0 + phase, "k": 0}

    def recv(timeout: float | None = None) -> can.Message | None:
        if bus.rx:
            return bus.rx.popleft()
        deadline = clock.t + int((timeout or 0) * 1e9)
        if state["next"] <= deadline:
            clock.t = max(clock.t, state["next"])
            bus.rx.extend(_plant_frames(plant, state["k"]))
            state["k"] += 1
            state["next"] += PERIOD
            return bus.rx.popleft()
        return orig(timeout)

    bus.recv = recv  # type: ignore[method-assign]
    rt.run_realtime(duration_s=0.3)
    times = cmd_times(bus)[-40:-2]
    lag = [(t - t0 - phase) % PERIOD for t in times]
    # locked: each cycle runs shortly (about SYNC_LEAD_S) after its sensor set
    assert all(lag_ns < 0.3 * PERIOD for lag_ns in lag), lag
