"""Plant-side frame faults (plant_sim/faults.py ``FaultInjector.frames``) on the plant's own clock.

The plant's time is a float summed sub-step by sub-step (``t + h``), so it drifts from ``k * T``; the
injector counts whole periods (replays) and integer nanoseconds (delays), so a fault acts on the period
it names for the whole of a long run.  The frames the faults take off the bus, corrupt or add are counted
and reported with the run's result (``PlantResult.extra["fault_frames"]``).
"""

from __future__ import annotations

from dataclasses import replace

import pytest

from dbc.codec import Codec
from plant_sim.faults import FaultInjector, FaultSpec
from plant_sim.runtime import PlantRun, Scenario

PERIOD_S = 1e-3
H_S = 0.5e-3  # the plant's sub-step: its clock is t + h, twice a period


def _clock(n_periods: int) -> list[float]:
    """The plant's time at the start of each period, summed as plant_sim.plant does."""
    out, t = [], 0.0
    for _ in range(n_periods):
        out.append(t)
        t = t + H_S
        t = t + H_S
    return out


def _frame(k: int) -> tuple[int, bytes, int]:
    return (0x123, k.to_bytes(4, "little"), 4)


def test_a_delay_is_exactly_its_periods_late_over_a_long_run() -> None:
    """3 ms delay, no jitter, over 60 s of plant clock: every frame leaves exactly 3 periods later."""
    fi = FaultInjector((FaultSpec("delay", value=0.003),), 1, PERIOD_S, Codec.from_path())
    times = _clock(60_000)
    assert max(abs(t - k * PERIOD_S) for k, t in enumerate(times)) > 1e-12  # the clock really drifts
    for k, t in enumerate(times):
        out = fi.frames(t, [_frame(k)])
        assert [int.from_bytes(f[1], "little") for f in out] == ([k - 3] if k >= 3 else []), k
    assert fi.counts() == {"lost": 3, "corrupted": 0, "injected": 0}  # the last 3 are still in flight


def test_a_replay_sends_the_frames_of_exactly_value_periods_ago() -> None:
    fi = FaultInjector((FaultSpec("replay", start_s=1.0, value=0.2),), 1, PERIOD_S, Codec.from_path())
    for k, t in enumerate(_clock(3000)):
        out = fi.frames(t, [_frame(k)])
        want = [k] + ([k - 200] if k >= 1000 else [])  # active from period 1000 = start_s / T
        assert [int.from_bytes(f[1], "little") for f in out] == want, k
    assert fi.counts() == {"lost": 0, "corrupted": 0, "injected": 2000}


@pytest.mark.parametrize("kind", ["ecu_silent", "sensor_dropout", "amp_open", "frame_loss"])
def test_a_fault_at_1_s_is_active_from_period_1000_on_the_plants_clock(kind: str) -> None:
    """start_s = 1.0, end_s = 1.5 at T = 1 ms: active in periods 1000..1499 exactly, counted in whole periods
    (FaultSpec.periods), although the plant's summed clock (here: two 0.5 ms sub-steps a period) reads
    0.9999999999999062 at k = 1000 (a float comparison started it in period 1001)."""
    spec = FaultSpec(kind, start_s=1.0, end_s=1.5)
    assert spec.periods(PERIOD_S) == (1000, 1500)
    assert [k for k in range(2000) if spec.active(k, PERIOD_S)] == list(range(1000, 1500))
    clock = _clock(2000)
    assert clock[1000] < 1.0  # the clock really is early there
    fi = FaultInjector((spec,), 1, PERIOD_S, Codec.from_path())
    on = []
    for k, t in enumerate(clock):
        ws, prs = [10.0] * 4, [1.0e6] * 4
        fi.apply_sample(t, ws, prs)
        fi.update_amplifier(t)
        lost = not fi.frames(t, [_frame(k)])
        if {"ecu_silent": fi.ecu_silent(t), "sensor_dropout": ws[0] == 0.0, "amp_open": fi.amp_fault[0] != 0,
                "frame_loss": lost}[kind]:
            on.append(k)
    assert on == list(range(1000, 1500))


def test_a_fault_window_between_period_starts_rounds_up_to_the_next_period() -> None:
    """start 0.5004 s, end 0.7001 s at 1 ms: periods 501 (the first start at or after 0.5004 s) to 700."""
    assert FaultSpec("ecu_silent", start_s=0.5004, end_s=0.7001).periods(PERIOD_S) == (501, 701)


@pytest.mark.parametrize(("spec", "key"), [
    (FaultSpec("frame_loss", start_s=0.2, message="WSS_WhlSpdFront"), "lost"),
    (FaultSpec("corrupt_crc", start_s=0.2, message="PIEZO_BrakePressure"), "corrupted"),
    (FaultSpec("replay", start_s=0.2, value=0.1), "injected"),
])
def test_the_run_reports_the_frames_its_faults_touched(spec: FaultSpec, key: str) -> None:
    """Without an ECU (conventional braking), 0.3 s of one fault: the count in the result, the JSON and
    the summary line; the other counts stay 0 (frame loss, CRC corruption, replay of 0.1 s old frames)."""
    run = PlantRun(Scenario(road="dry_asphalt", initial_speed_mps=10.0, controller=False,
                            faults=(replace(spec, end_s=0.5),)), Codec.from_path())
    sent = 0
    while True:
        n = run.begin_period()
        if n == 0 and run.done:
            break
        t = run.plant.time_s
        out = run.outgoing()
        ids = {run.io.codec.message(spec.message).frame_id} if spec.message else None
        if 0.2 <= t < 0.5:
            sent += sum(1 for i in range(n) if ids is None or run.io.tx[i].frame_id in ids)
        assert out is not None
        run.end_period()
    res = run.result("offline")
    counts = res.extra["fault_frames"]
    assert counts[key] > 0 and all(v == 0 for k, v in counts.items() if k != key), counts
    if key != "injected":  # rate 1.0 on every frame of that message in the window
        assert counts[key] == sent
    assert f"fault frames lost {counts['lost']} / corrupted {counts['corrupted']}" in res.line()
    assert '"fault_frames"' in res.to_json()
