"""The PIEZO_AMP node's safety logic: the Python reference (piezo_amp.safety) and its C port
(piezo_amp/c/amp_safety.c through piezo_amp._camp), one set of tests for both, and both against the
plant's amplifier emulation.

* Behaviour, on every backend (the ``amp`` fixture): E2E acceptance, the 50 ms command timeout to the period
  and across the uint32 clock wrap, the latched fallback (PASS_THROUGH, outputs disabled, PzAmpState OFF),
  the discharge on ABS_Status.PzDischReq and after more than 3 ABS_Status cycles (30 commands) without one
  (0 V, discharge path on, PzAmpState DISCHARGING, with the next command, not latched), SATURATION reported
  only while clipping, command limiting (NaN holds, rails, -0.0, infinities).
* Parity: hypothesis sequences of frames (ABS_PiezoCmd and ABS_Status, every E2E status, heartbeat limits
  1..65535), voltages (+-0.0, +-inf, NaN), stage faults and
  limits, the clock starting anywhere (wraps included): every state and output field compared as IEEE bits
  after every call.
* Conformance with the plant (the behaviour the C must have, tests/test_fault_kinds.py & co. keep the plant
  itself unchanged): ``plant_sim.io.PlantIO`` accepts exactly the frames the reference accepts and
  holds the same command, and with ABS_Status frames (requests, corrupted, lost for more than 3 cycles)
  holds the same discharge; in the in-process loop (``sim.codec_loop``) with a silent ECU the reference times
  out in the same period as the plant falls back; with an injected saturation the reported PzFault codes
  are the reference's.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Sequence

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from dbc.codec import Codec
from dbc.codes import AmpFault, AmpState
from dbc.e2e import E2EStatus, status_accepted
from piezo_amp import backend, safety
from plant_sim.faults import FaultSpec
from plant_sim.runtime import PlantRun, Scenario
from sim import codec_loop

needs_c = pytest.mark.skipif(not backend.available("c"), reason=backend.unavailable_reason())
BACKENDS = ["python", pytest.param("c", marks=needs_c)]
TIMEOUT_US = 50_000
PERIOD_US = 1000
WRAP = 1 << 32
OK = int(E2EStatus.OK)
ZERO4 = [0, 0, 0, 0]
INF4 = [math.inf] * 4


@pytest.fixture(params=BACKENDS)
def amp_backend(request: pytest.FixtureRequest) -> str:
    return str(request.param)


def _amp(name: str, now_us: int = 0) -> backend.AmpSafety:
    a = backend.amp_safety(TIMEOUT_US, name)
    a.init(now_us)
    return a


def _out(a: backend.AmpSafety) -> dict[str, object]:
    return dict(zip(backend.SNAPSHOT_FIELDS, a.snapshot(), strict=True))


def _bits(x: object) -> object:
    """Floats as IEEE bits (NaN == NaN, -0.0 != 0.0), recursively; everything else as it is."""
    if isinstance(x, float):
        return struct.pack("<d", x) if x == x else b"nan"
    if isinstance(x, tuple):
        return tuple(_bits(y) for y in x)
    return x


# ------------------------------------------------------------------------------------------- behaviour
def test_backend_selection_reports_the_c_build() -> None:
    assert backend.BACKEND in ("c", "python") and backend.BACKEND_REASON
    assert backend.resolve_backend("python") == "python"
    with pytest.raises(ValueError, match="expected auto, c or python"):
        backend.resolve_backend("rust")
    if backend.available("c"):
        from piezo_amp import _camp

        assert backend.c_sources_hash() == _camp.SOURCE_HASH


@pytest.mark.parametrize("timeout", [0, -1, 1 << 31, 2.5])
def test_bad_timeout_refused(amp_backend: str, timeout: float) -> None:
    with pytest.raises(ValueError, match="command_timeout_us"):
        backend.amp_safety(timeout, amp_backend)  # type: ignore[arg-type]


@pytest.mark.parametrize("start_us", [0, WRAP - 20_000, WRAP - 1])
def test_timeout_to_the_period_latches_pass_through_and_discharge(amp_backend: str, start_us: int) -> None:
    a = _amp(amp_backend, start_us)
    cmd_v, modes = [100.0, -50.5, 0.0, 350.0], [1, 1, 0, 1]
    for k in range(10):  # 10 ms of commands, one per 1 ms tick
        now = (start_us + k * PERIOD_US) % WRAP
        assert a.on_command(OK, cmd_v, modes, now)
        a.step(now, ZERO4, INF4)
        o = _out(a)
        assert o["out.enable"] and o["out.amp_state"] == AmpState.READY
        assert o["out.voltage_v"] == tuple(cmd_v) and o["out.modulate"] == (True, True, False, True)
    last = start_us + 9 * PERIOD_US
    # silence: still enabled 50 ms after the last command, off at the first tick beyond
    for dt in range(PERIOD_US, TIMEOUT_US + PERIOD_US + 1, PERIOD_US):
        a.step((last + dt) % WRAP, ZERO4, INF4)
        assert _out(a)["out.timed_out"] is (dt > TIMEOUT_US), dt
    o = _out(a)
    assert not o["out.enable"] and o["out.amp_state"] == AmpState.OFF
    assert o["out.modulate"] == (False,) * 4 and o["out.voltage_v"] == (0.0,) * 4
    # latched: a good command afterwards is held (and counted) but does not re-enable the stages
    now = (last + 2 * TIMEOUT_US) % WRAP
    assert a.on_command(OK, cmd_v, modes, now)
    a.step(now, ZERO4, INF4)
    assert not _out(a)["out.enable"] and _out(a)["accepted"] == 11


def test_timeout_runs_from_power_up(amp_backend: str) -> None:
    a = _amp(amp_backend, 123)
    a.step(123 + TIMEOUT_US, ZERO4, INF4)
    assert not _out(a)["out.timed_out"]
    a.step(123 + TIMEOUT_US + 1, ZERO4, INF4)
    assert _out(a)["out.timed_out"]


@pytest.mark.parametrize("status", [s for s in E2EStatus if not status_accepted(s)])
def test_refused_frames_neither_change_the_command_nor_refresh_the_timeout(amp_backend: str,
                                                                            status: E2EStatus) -> None:
    a = _amp(amp_backend)
    assert a.on_command(OK, [10.0] * 4, [1] * 4, 0)
    for k in range(1, 60):
        assert not a.on_command(int(status), [300.0] * 4, [0] * 4, k * PERIOD_US)
        a.step(k * PERIOD_US, ZERO4, INF4)
    o = _out(a)
    assert o["voltage_v"] == (10.0,) * 4 and o["modulate"] == (True,) * 4
    assert o["timed_out"] and o["rejected"] == 59 and o["accepted"] == 1


def _discharging(a: backend.AmpSafety, cmd_v: list[float]) -> bool:
    """The outputs after a step: discharging (0 V, path on, DISCHARGING) or driving ``cmd_v`` (READY); the
    valves keep their held modes and the stages stay enabled either way."""
    o = _out(a)
    assert o["out.enable"] and o["out.modulate"] == o["modulate"]
    if o["out.discharge"]:
        assert o["out.voltage_v"] == (0.0,) * 4 and o["out.amp_state"] == AmpState.DISCHARGING
        return True
    assert o["out.voltage_v"] == tuple(cmd_v) and o["out.amp_state"] == AmpState.READY
    return False


def test_a_discharge_request_takes_effect_with_the_next_command_and_is_withdrawn(amp_backend: str) -> None:
    a = _amp(amp_backend)
    cmd_v, modes = [100.0, -50.0, 20.0, 0.0], [1, 0, 1, 0]
    seen = []
    for k in range(40):
        now = k * PERIOD_US
        if k in (10, 20):  # ABS_Status after the period's command, as the ECU sends it
            assert a.on_status(OK, 1 if k == 10 else 0)
        if k == 30:
            assert not a.on_status(int(E2EStatus.WRONG_CRC), 1)  # refused: nothing changes
        assert a.on_command(OK, cmd_v, modes, now)
        a.step(now, ZERO4, INF4)
        seen.append(_discharging(a, cmd_v))
        if k == 10:
            assert _out(a)["discharge_requested"] and _out(a)["cmds_since_status"] == 1
    assert seen == [False] * 10 + [True] * 10 + [False] * 20
    assert not _out(a)["timed_out"] and not _out(a)["status_lost"]


def test_a_lost_abs_status_discharges_after_more_than_3_cycles_until_one_comes(amp_backend: str) -> None:
    """After an ABS_Status, 30 accepted commands (3 cycles of 10 ms) keep the command, the 31st discharges,
    refused commands do not count; the next accepted ABS_Status restores the command with the next one."""
    a = _amp(amp_backend)
    cmd_v, modes = [10.0, 20.0, 30.0, 40.0], [1, 1, 1, 1]
    for k in range(5):  # no ABS_Status yet: no heartbeat to lose
        assert a.on_command(OK, cmd_v, modes, k * PERIOD_US)
    assert _out(a)["cmds_since_status"] == -1 and not _out(a)["status_lost"]
    assert a.on_status(OK, 0)
    now = 5 * PERIOD_US
    seen = []
    for n in range(1, 41):
        now += PERIOD_US
        if n == 20:
            assert not a.on_command(int(E2EStatus.REPEATED), cmd_v, modes, now)  # not counted
        assert a.on_command(OK, cmd_v, modes, now)
        a.step(now, ZERO4, INF4)
        seen.append(_discharging(a, cmd_v))
    assert seen == [False] * 30 + [True] * 10
    assert _out(a)["status_lost"] and _out(a)["cmds_since_status"] == 31  # saturated one past the limit
    assert a.on_status(OK, 0)
    assert _discharging(a, cmd_v)  # held with the command until the next one
    assert a.on_command(OK, cmd_v, modes, now + PERIOD_US)
    a.step(now + PERIOD_US, ZERO4, INF4)
    assert not _discharging(a, cmd_v) and not _out(a)["status_lost"]


def test_the_command_timeout_overrides_a_discharge(amp_backend: str) -> None:
    a = _amp(amp_backend)
    a.on_status(OK, 1)
    a.on_command(OK, [100.0] * 4, [1] * 4, 0)
    a.step(TIMEOUT_US + 1, ZERO4, INF4)
    o = _out(a)
    assert not o["out.enable"] and not o["out.discharge"] and o["out.amp_state"] == AmpState.OFF
    assert o["discharge"]  # the held command still carries it


@pytest.mark.parametrize("status_timeout", [0, -1, 1 << 16, 2.5])
def test_bad_status_timeout_refused(amp_backend: str, status_timeout: float) -> None:
    with pytest.raises(ValueError, match="status_timeout_cmds"):
        backend.amp_safety(TIMEOUT_US, amp_backend, status_timeout)  # type: ignore[arg-type]


@pytest.mark.parametrize("status", [E2EStatus.OK, E2EStatus.OK_SOME_LOST, E2EStatus.INITIAL])
def test_accepted_statuses(amp_backend: str, status: E2EStatus) -> None:
    a = _amp(amp_backend)
    assert a.on_command(int(status), [1.0, 2.0, 3.0, 4.0], [0, 1, 0, 1], 5)
    assert _out(a)["voltage_v"] == (1.0, 2.0, 3.0, 4.0) and _out(a)["last_command_us"] == 5


def test_saturation_reported_only_while_clipping(amp_backend: str) -> None:
    a = _amp(amp_backend)
    a.on_command(OK, [100.0, -100.0, 100.0, 0.0], [1] * 4, 0)
    sat, lim = AmpFault.SATURATION, [150.0, 50.0, 100.0, 10.0]
    a.step(0, [sat, sat, sat, 2], lim)
    # FL within its limit, FR clipped (|-100| > 50), RL exactly at it (not clipped), RR a short is a short
    assert _out(a)["out.fault"] == (0, sat, 0, 2)


@pytest.mark.parametrize(("cmd", "held", "limit", "want"), [
    (100.3, 0.0, math.inf, 100.3), (400.0, 0.0, math.inf, 350.0), (-400.0, 0.0, math.inf, -350.0),
    (math.nan, 42.0, math.inf, 42.0), (math.nan, 420.0, math.inf, 350.0), (math.inf, 0.0, math.inf, 350.0),
    (-math.inf, 0.0, math.inf, -350.0), (200.0, 0.0, 120.0, 120.0), (-200.0, 0.0, 120.0, -120.0),
    (-0.0, 1.0, math.inf, -0.0), (5.0, 0.0, 0.0, 0.0), (-5.0, 0.0, 0.0, -0.0),
])
def test_limit_command(amp_backend: str, cmd: float, held: float, limit: float, want: float) -> None:
    got = backend.limit_command(amp_backend)(cmd, held, -350.0, 350.0, limit)
    assert _bits(got) == _bits(want)


# --------------------------------------------------------------------------------------------- parity
_volt = st.one_of(st.floats(allow_nan=True, allow_infinity=True, width=64),
                  st.sampled_from([0.0, -0.0, 350.0, -350.0, 349.5, math.inf, -math.inf]))
_event = st.one_of(
    st.tuples(st.just("cmd"), st.sampled_from([int(s) for s in E2EStatus]), st.lists(_volt, min_size=4,
              max_size=4), st.lists(st.integers(0, 1), min_size=4, max_size=4)),
    st.tuples(st.just("tick"), st.lists(st.sampled_from([0, 1, 2, 5, 6, 15]), min_size=4, max_size=4),
              st.lists(st.one_of(st.floats(0.0, 400.0), st.just(math.inf), st.just(math.nan)), min_size=4,
                       max_size=4)),
    st.tuples(st.just("gap"), st.integers(1, 120_000)),
    st.tuples(st.just("status"), st.sampled_from([int(s) for s in E2EStatus]), st.integers(0, 1)),
)


@needs_c
@given(start=st.integers(0, WRAP - 1), events=st.lists(_event, max_size=80),
       timeout=st.sampled_from([1, 1000, TIMEOUT_US, (1 << 31) - 1]),
       status_timeout=st.sampled_from([1, 2, 5, 30, 0xFFFF]))
@settings(max_examples=200, deadline=None)
def test_c_equals_python_bit_for_bit(start: int, events: list[tuple], timeout: int,
                                     status_timeout: int) -> None:
    py = backend.amp_safety(timeout, "python", status_timeout)
    c = backend.amp_safety(timeout, "c", status_timeout)
    for a in (py, c):
        a.init(start)
    assert _bits(py.snapshot()) == _bits(c.snapshot())
    now = start
    for ev in events:
        if ev[0] == "cmd":
            assert py.on_command(ev[1], ev[2], ev[3], now) == c.on_command(ev[1], ev[2], ev[3], now)
        elif ev[0] == "status":
            assert py.on_status(ev[1], ev[2]) == c.on_status(ev[1], ev[2])
        elif ev[0] == "tick":
            now = (now + PERIOD_US) % WRAP
            py.step(now, ev[1], ev[2])
            c.step(now, ev[1], ev[2])
        else:
            now = (now + ev[1]) % WRAP
        assert _bits(py.snapshot()) == _bits(c.snapshot()), ev


@needs_c
@given(cmd=_volt, held=_volt, lo=_volt, hi=_volt, lim=st.one_of(st.floats(0.0, 500.0), st.just(math.inf)))
@settings(max_examples=300)
def test_limit_command_c_equals_python(cmd: float, held: float, lo: float, hi: float, lim: float) -> None:
    assert _bits(backend.limit_command("c")(cmd, held, lo, hi, lim)) == _bits(safety.limit_command(
        cmd, held, lo, hi, lim))


@pytest.mark.parametrize("bad", [([1.0] * 3, [0] * 4, 0), ([1.0] * 4, [0] * 5, 0), ([1.0] * 4, [0] * 4, -1),
                                 ([1.0] * 4, [0] * 4, WRAP), ([1.0] * 4, [0, 2, 0, 0], 0)])
def test_bad_arguments_change_nothing(amp_backend: str,
                                      bad: tuple[Sequence[float], Sequence[int], int]) -> None:
    a = _amp(amp_backend)
    before = a.snapshot()
    with pytest.raises(ValueError):
        a.on_command(OK, *bad)
    with pytest.raises(ValueError):
        a.on_command(256, [1.0] * 4, [0] * 4, 0)
    for faults, limits in (([0, 0, 16, 0], INF4), ([0, 0, 0], INF4), (ZERO4, [1.0] * 5)):
        with pytest.raises(ValueError):
            a.step(1000, faults, limits)
    for status, req in ((256, 1), (-1, 0), (OK, 2), (OK, -1)):
        with pytest.raises(ValueError):
            a.on_status(status, req)
    assert a.snapshot() == before


# ------------------------------------------------------------------------- the plant's amplifier emulation
def test_plant_accepts_exactly_what_the_reference_accepts() -> None:
    """Valid, corrupted, repeated and skipped ABS_PiezoCmd frames into the plant's PlantIO and into the
    reference (status and values from a decoder of its own, as the amplifier board's abs_e2e_p11_check and
    decode): same decisions, same held command."""
    ecu = Codec.from_path().message("ABS_PiezoCmd")
    run = PlantRun(Scenario(road="dry_asphalt"), Codec.from_path())
    io = run.io
    ref = safety.State()
    params = safety.Params()
    safety.init(ref, 0)
    dec = Codec.from_path().message("ABS_PiezoCmd")  # the amplifier board's own decoder and E2E receiver
    volt_ix = [ecu.index(f"PzCmdVolt_{w}") for w in ("FL", "FR", "RL", "RR")]
    mode_ix = [ecu.index(f"VlvMode_{w}") for w in ("FL", "FR", "RL", "RR")]
    decisions = []
    for k in range(200):
        for i in range(4):
            ecu.values[volt_ix[i]] = (k * 7.3 + i * 50.0) % 700.0 - 350.0
            ecu.values[mode_ix[i]] = float((k + i) % 2)
        ecu.pack_protected(ecu.values, ecu.buf)
        frame = bytearray(ecu.buf)
        if k % 13 == 5:
            frame[3] ^= 0x10  # corrupted payload: wrong CRC
        frames = [frame]
        if k % 17 == 3:
            frames.append(bytearray(frame))  # repeated counter
        if k % 29 == 11:
            frames = []  # lost
        for f in frames:
            plant_ok = io.on_frame(ecu.frame_id, bytes(f), ecu.length)
            status = dec.unpack(bytes(f), ecu.length, dec.values)
            ref_ok = safety.on_command(params, ref, status, [dec.values[j] for j in volt_ix],
                                       [dec.values[j] >= 0.5 for j in mode_ix], k * PERIOD_US)
            assert plant_ok == ref_ok, (k, status)
            assert io.cmd.voltage_v == ref.voltage_v and io.cmd.modulate == ref.modulate
            decisions.append(ref_ok)
    assert io.cmds_accepted == ref.accepted and io.cmds_rejected == ref.rejected
    assert True in decisions and False in decisions


def test_plant_discharges_exactly_when_the_reference_does() -> None:
    """ABS_Status frames (PzDischReq on and off, corrupted, and a gap of more than 3 cycles) after the
    period's ABS_PiezoCmd into PlantIO and into the reference: after every frame the plant's
    ``cmd.discharge`` (what its amplifier acts on) is the reference's held discharge."""
    codec = Codec.from_path()
    ecu_cmd, ecu_status = codec.message("ABS_PiezoCmd"), codec.message("ABS_Status")
    io = PlantRun(Scenario(road="dry_asphalt"), Codec.from_path()).io
    ref, params = safety.State(), safety.Params()
    safety.init(ref, 0)
    amp = Codec.from_path()  # the amplifier board's own decoders and E2E receivers
    dec_cmd, dec_status = amp.message("ABS_PiezoCmd"), amp.message("ABS_Status")
    i_req = ecu_status.index("PzDischReq")
    volt_ix = [dec_cmd.index(f"PzCmdVolt_{w}") for w in ("FL", "FR", "RL", "RR")]
    mode_ix = [dec_cmd.index(f"VlvMode_{w}") for w in ("FL", "FR", "RL", "RR")]
    held = []
    for k in range(400):
        ecu_cmd.pack_protected(ecu_cmd.values, ecu_cmd.buf)
        frames = [(ecu_cmd, bytearray(ecu_cmd.buf))]
        silent = 150 <= k < 200  # 50 ms without ABS_Status: more than 3 cycles
        if k % 10 == 0 and not silent:
            ecu_status.values[i_req] = 1.0 if 60 <= k < 100 or 300 <= k < 330 else 0.0
            ecu_status.pack_protected(ecu_status.values, ecu_status.buf)
            st_frame = bytearray(ecu_status.buf)
            if k in (100, 110):
                st_frame[0] ^= 0xFF  # corrupted: the request to withdraw is not heard
            frames.append((ecu_status, st_frame))
        for m, f in frames:
            io.on_frame(m.frame_id, bytes(f), m.length)
            if m is ecu_cmd:
                status = dec_cmd.unpack(bytes(f), m.length, dec_cmd.values)
                safety.on_command(params, ref, status, [dec_cmd.values[j] for j in volt_ix],
                                  [dec_cmd.values[j] >= 0.5 for j in mode_ix], k * PERIOD_US)
            else:
                status = dec_status.unpack(bytes(f), m.length, dec_status.values)
                safety.on_status(ref, status, dec_status.values[i_req] >= 0.5)
            assert io.cmd.discharge == ref.discharge, (k, m.name)
            assert io.status_lost == ref.status_lost, k
        held.append(ref.discharge)
    on = [k for k, d in enumerate(held) if d]
    # requested from the command after the status at 60 to the one after 130: 100 and 110 corrupted, and 120
    # (counter 3 past the last accepted) refused by the E2E sequence check on both sides; lost from the 31st
    # command after the status at 140 (k = 171) to the command after the one at 200
    runs = [k for k in on if k - 1 not in on], [k for k in on if k + 1 not in on]
    assert on == [*range(61, 131), *range(171, 201), *range(301, 331)], runs


def _follow(faults: tuple[FaultSpec, ...]) -> tuple[list[tuple[int, bool, bool]], list[tuple[int, ...]]]:
    """codec_loop with ``faults``; per period: (k, plant fell back, reference timed out), and the plant's
    reported PzFault codes next to the reference's."""
    params = safety.Params(command_timeout_us=codec_loop.ECU_TIMEOUT_PERIODS * PERIOD_US)
    ref, inp, out = safety.State(), safety.Inputs(), safety.Outputs()
    safety.init(ref, 0)
    seen = {"accepted": 0}
    timeline: list[tuple[int, bool, bool]] = []
    codes: list[tuple[int, ...]] = []

    def obs(k_next: int, _node: object, run: PlantRun) -> None:
        k = k_next - 1  # the period just integrated
        io, fi = run.io, run.faults
        if fi is not None:  # reported at the start of period k, from the command held before it
            want = tuple(safety.fault_code(fi.amp_fault[i], ref.voltage_v[i], fi.amp_limit_v[i])
                         for i in range(4))
            codes.append((*io.amp_codes, *want))
        if io.cmds_accepted != seen["accepted"]:
            seen["accepted"] = io.cmds_accepted
            safety.on_command(params, ref, OK, io.cmd.voltage_v, io.cmd.modulate, k * PERIOD_US)
        inp.now_us = k * PERIOD_US
        safety.step(params, ref, inp, out)
        timeline.append((k, run.ecu_timeout, out.timed_out))

    codec_loop.run(Scenario(road="dry_asphalt", initial_speed_mps=15.0, faults=faults), observer=obs)
    return timeline, codes


def test_silent_ecu_times_out_in_the_same_period_as_the_plant() -> None:
    timeline, _ = _follow((FaultSpec("ecu_silent", 0.4),))
    plant_at = next(k for k, plant, _ in timeline if plant)
    ref_at = next(k for k, _, r in timeline if r)
    assert plant_at == ref_at
    assert 400 < plant_at <= 400 + codec_loop.ECU_TIMEOUT_PERIODS + 1
    assert all(plant == r for _, plant, r in timeline)


def test_saturation_codes_equal_the_plants() -> None:
    _, codes = _follow((FaultSpec("amp_saturation", 0.3, wheel=1, value=20.0),))
    assert codes and all(c[:4] == c[4:] for c in codes)
    assert any(c[1] == AmpFault.SATURATION for c in codes) and any(c[1] == 0 for c in codes)
