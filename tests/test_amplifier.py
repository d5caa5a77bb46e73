"""The plant's piezo amplifier emulation acting on the ECU's discharge request (``ABS_Status.PzDischReq``,
``AmplifierParams.discharge_on_request``, on by default: the ECU sends its status in the period the
request changes, docs/can.md section 1.1).

Plant level, through the bytes on the wire (:class:`plant_sim.runtime.PlantRun` with the ECU's frames
encoded by the DBC codec, E2E protected): with the request held, the amplifier ignores the command and the
stacks bleed to 0 V through the discharge resistor, ``V0*exp(-t/discharge_tau_s)``; ``PzAmpState`` reports
DISCHARGING; withdrawn, the command is followed again (READY).  The request takes effect with the next
accepted ``ABS_PiezoCmd`` (plant_sim/io.py), as on every transport.
"""

from __future__ import annotations

import math

import pytest

from dbc.codec import Codec
from dbc.codes import AmpState
from plant_sim.params import AmplifierParams, PlantParams
from plant_sim.runtime import PlantRun, Scenario

WHEELS = ("FL", "FR", "RL", "RR")
COMMAND_V = 300.0
ON_REQUEST = PlantParams(amplifier=AmplifierParams(discharge_on_request=True))
OFF = PlantParams(amplifier=AmplifierParams(discharge_on_request=False))


class _Ecu:
    """The ECU's two frames the plant reads, encoded as the ECU does (E2E counter and CRC)."""

    def __init__(self, codec: Codec) -> None:
        self.cmd = codec.message("ABS_PiezoCmd")
        self.status = codec.message("ABS_Status")

    def send(self, run: PlantRun, volts: float, discharge: bool | None) -> None:
        """The period's ABS_PiezoCmd, then ABS_Status (none: ``discharge`` None)."""
        c, s = self.cmd, self.status
        for w in WHEELS:
            c.values[c.index(f"PzCmdVolt_{w}")] = volts
            c.values[c.index(f"VlvMode_{w}")] = 1.0
        c.pack_protected(c.values, c.buf)
        if discharge is None:
            assert run.io.on_frame(c.frame_id, bytes(c.buf), c.length)
            return
        s.values[s.index("PzDischReq")] = 1.0 if discharge else 0.0
        s.pack_protected(s.values, s.buf)
        # the node's order: the command first, then the status (docs/can.md)
        assert run.io.on_frame(c.frame_id, bytes(c.buf), c.length)
        assert not run.io.on_frame(s.frame_id, bytes(s.buf), s.length)


def _amp_state(run: PlantRun) -> float | None:
    """PzAmpState of the PIEZO_AmpStatus frame encoded this period (None when not due)."""
    for i in range(run.io.n_tx):
        m = run.io.tx[i]
        if m.name == "PIEZO_AmpStatus":
            return m.values[m.index("PzAmpState")]
    return None


def _period(run: PlantRun, ecu: _Ecu, volts: float,
            discharge: bool | None) -> tuple[list[float], float | None]:
    assert run.begin_period() > 0
    state = _amp_state(run)
    ecu.send(run, volts, discharge)
    run.end_period()
    return list(run.plant.amplifier.voltage_v), state


def test_discharge_request_bleeds_the_stacks_through_the_resistor_and_is_withdrawn() -> None:
    codec = Codec.from_path()
    run = PlantRun(Scenario(road="dry_asphalt", initial_speed_mps=20.0), codec, ON_REQUEST)
    ecu = _Ecu(codec)
    tau = ON_REQUEST.amplifier.discharge_tau_s
    period = run.scenario.period_s
    for _ in range(20):  # charged to the command (2 kHz lag: settled within 20 ms)
        v, state = _period(run, ecu, COMMAND_V, False)
    assert v == pytest.approx([COMMAND_V] * 4, abs=1e-6)
    states = []
    # the request arrives after period k's command: that period still follows the command
    v, state = _period(run, ecu, COMMAND_V, True)
    assert v == pytest.approx([COMMAND_V] * 4, abs=1e-6)
    v0 = v[0]
    curve = []
    for n in range(1, 31):  # held 30 ms, the command still at 300 V
        v, state = _period(run, ecu, COMMAND_V, True)
        states.append(state)
        curve.append(v[0])
        assert v == [v[0]] * 4
        # the RC decay (0.35 A from 350 V, far inside the slew limit: the exponential itself)
        assert v[0] == pytest.approx(v0 * math.exp(-n * period / tau), rel=1e-9), n
    assert curve[9] < COMMAND_V / math.e * 1.0001  # one time constant: 1/e left
    assert curve[-1] < 0.05 * COMMAND_V  # 3 tau: < 5 %
    assert float(AmpState.DISCHARGING) in states and float(AmpState.READY) not in states[1:]
    # withdrawn: the next command is followed again and the status says READY
    for _ in range(20):
        v, state = _period(run, ecu, COMMAND_V, False)
        states.append(state)
    assert v == pytest.approx([COMMAND_V] * 4, abs=1e-6)
    assert states[-20:].count(float(AmpState.READY)) >= 1
    assert float(AmpState.DISCHARGING) not in states[-19:]


def test_discharge_is_bounded_by_the_slew_limit_never_a_short() -> None:
    """A stack is never shorted: with a discharge time constant below the current limit's, the fall per
    sub-step is the slew limit (I_max / C), not the exponential."""
    from plant_sim.amplifier import Amplifier

    # a near short: 350 V gone in microseconds
    p = AmplifierParams(discharge_tau_s=1e-5, discharge_on_request=True)
    h = 0.5e-3
    amp = Amplifier(p, h)
    amp.voltage_v = [350.0, -350.0, 100.0, 0.0]
    amp.step([350.0, -350.0, 100.0, 0.0], True, h, discharge=True)
    step_v = p.slew_rate_vps * h
    assert amp.voltage_v[:2] == [350.0 - step_v, -350.0 + step_v]  # 100 V per 0.5 ms: 2 A into 10 uF
    assert amp.voltage_v[2] == pytest.approx(0.0, abs=1e-9) and amp.voltage_v[3] == 0.0  # within one step


def test_switched_off_the_request_changes_nothing() -> None:
    """``discharge_on_request`` off: the same frames, the request held for 60 ms, and the stacks hold the
    command, ``PzAmpState`` READY (the plant before the ECU sent its status on a change)."""
    assert PlantParams().amplifier.discharge_on_request  # on by default
    codec = Codec.from_path()
    run = PlantRun(Scenario(road="dry_asphalt", initial_speed_mps=20.0), codec, OFF)
    ecu = _Ecu(codec)
    states = []
    for _ in range(60):
        v, state = _period(run, ecu, COMMAND_V, True)
        states.append(state)
    assert v == pytest.approx([COMMAND_V] * 4, abs=1e-6)
    assert run.io.discharge_requested and run.io.cmd.discharge
    assert {s for s in states if s is not None} == {float(AmpState.READY)}


def test_the_ecus_stopping_cycles_end_with_discharged_stacks() -> None:
    """The ECU node (default backend) against the plant acting on the request: mid-stop the node's stopping
    cycles (safe command, PzDischReq every period) leave the stacks at 0 V, ``PzAmpState`` DISCHARGING and
    every valve PASS_THROUGH, and they stay so after the node has gone quiet."""
    from controller.node import EcuConfig, EcuNode

    codec = Codec.from_path()
    run = PlantRun(Scenario(road="dry_asphalt", initial_speed_mps=20.0, sensing="realistic"), codec,
                   ON_REQUEST)
    node = EcuNode(EcuConfig(period_s=run.scenario.period_s), codec)
    period_ns = round(run.scenario.period_s * 1e9)
    peak = 0.0
    states = []

    def period(stopping: bool | None) -> None:
        n = run.begin_period()
        assert n > 0
        states.append(_amp_state(run))
        if stopping is not None:
            now = node.k * period_ns
            for i in range(n):
                m = run.io.tx[i]
                node.on_frame(m.frame_id, bytes(m.buf), m.length, now)
            for j in range(node.cycle(now, stopping)):
                m = node.tx[j]
                run.io.on_frame(m.frame_id, bytes(m.buf), m.length)
        run.end_period()

    for _ in range(400):  # under ABS
        period(False)
        peak = max(peak, *(abs(v) for v in run.plant.amplifier.voltage_v))
    assert peak > 100.0 and not run.io.cmd.discharge
    for _ in range(8):  # the runtime's stopping cycles (at most 8)
        period(True)
    for _ in range(40):  # the ECU is gone; the plant has not timed out yet (50 ms)
        period(None)
    assert run.io.cmd.discharge and not any(run.io.cmd.modulate) and not run.ecu_timeout
    assert max(abs(v) for v in run.plant.amplifier.voltage_v) < 0.01 * peak
    assert [x for x in states[-20:] if x is not None][-1] == float(AmpState.DISCHARGING)


@pytest.mark.parametrize("ecu_backend", ["python", "c"])
def test_the_stale_request_after_init_costs_one_command(ecu_backend: str) -> None:
    """A whole CAN-loop stop on the default plant (acting on the request) against each node backend: the
    node leaves INIT at once and sends ABS_Status with the request withdrawn in that period
    (spontaneously, between its 10 ms cycles), so the amplifier ignores exactly one command, the first
    active one (the request is taken with the next accepted ABS_PiezoCmd), and never again before the
    stop's end (with ABS_Status every 10 ms only: ten, up to the next status cycle)."""
    from controller import ecu_backend as backends
    from controller.node import EcuConfig
    from sim import codec_loop

    if ecu_backend == "c" and not backends.available():
        pytest.skip(backends.unavailable_reason())
    scenario = Scenario(road="dry_asphalt", sensing="realistic", initial_speed_mps=25.0, seed=1)
    ecu = EcuConfig(ecu_backend=ecu_backend)
    held: list[int] = []
    left_init: list[int] = []

    def observe(k: int, node: object, run: PlantRun) -> None:
        if run.io.cmd.discharge:
            held.append(k)
        if not left_init and node.discharge == 0:  # type: ignore[attr-defined]
            left_init.append(k)

    res = codec_loop.run(scenario, ecu, observer=observe)
    assert res.stopped and not res.ecu_timeout
    assert len(left_init) == 1 and held == left_init, (left_init, held)


@pytest.mark.parametrize("params", [None, OFF], ids=["default", "off"])
def test_the_amplifier_discharges_on_its_own_when_abs_status_stops(params: PlantParams | None) -> None:
    """The ECU heartbeat lost: commands keep coming but no ABS_Status for more than 3 of its cycles (the
    DBC's 10 ms / 1 ms: 30 commands) -> the amplifier discharges as if requested (DISCHARGING, the stacks
    bleed with tau), before the plant's command timeout; a status again (no request) -> the command is
    followed again. Switched off (``discharge_on_request`` False) the loss changes nothing."""
    codec = Codec.from_path()
    run = PlantRun(Scenario(road="dry_asphalt", initial_speed_mps=20.0), codec, params)
    on = params is None
    assert run.io.status_timeout_cmds == 3 * 10
    ecu = _Ecu(codec)
    for _ in range(40):
        v, _s = _period(run, ecu, COMMAND_V, False)
    assert v == pytest.approx([COMMAND_V] * 4, abs=1e-6)
    held = []
    states = []
    for _ in range(60):  # commands only
        v, state = _period(run, ecu, COMMAND_V, None)
        held.append(run.io.cmd.discharge)
        states.append(state)
    assert held == [j > 30 for j in range(1, 61)]
    assert not run.ecu_timeout
    if on:
        # discharging for 30 periods (the first sub-steps slew-limited): well below 300 V * exp(-2)
        assert max(v) < COMMAND_V * math.exp(-2.0) and min(v) > 0.0
        assert float(AmpState.DISCHARGING) in states[31:]
    else:
        assert v == pytest.approx([COMMAND_V] * 4, abs=1e-6)
        assert float(AmpState.DISCHARGING) not in states
    for _ in range(30):  # the heartbeat is back, no request
        v, _s = _period(run, ecu, COMMAND_V, False)
    assert not run.io.cmd.discharge and v == pytest.approx([COMMAND_V] * 4, abs=1.0)
