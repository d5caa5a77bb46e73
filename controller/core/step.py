"""The controller core: ``step(params, state, inputs, outputs)``, once per period T (default 1 ms).

Pure and allocation-free: no I/O, no clock, no containers, no exceptions, no numpy; it reads
``params`` and ``inputs``, updates ``state`` and writes ``outputs`` in place, so it ports line by
line to C (docs/porting.md).  Order of work in one period:

1. reference speed and slip / slip-rate estimates (:mod:`controller.core.estimator`);
2. activation: braking (pedal switch or master-cylinder pressure) that starts above
   ``abs_on_speed_mps`` arms ABS, which hands back to conventional braking below
   ``abs_off_speed_mps`` or when the driver releases the brake (hysteresis avoids toggling); an
   under-braking watchdog hands a single wheel back to conventional braking when its slip stays far
   below target while its pressure is below the driver's share (docs/model.md, section 7);
3. per wheel with ABS active and valid inputs: sliding-mode voltage (:mod:`controller.core.smc`),
   valve mode MODULATE; otherwise PASS_THROUGH (conventional braking) and 0 V.  Lock release (adaptive
   mode only, so paper mode stays the paper's law): a wheel whose slip estimate is more than
   ``release_slip_margin`` above its target gets ``voltage_min_v`` (the most pressure release).  Below
   about 3 m/s the tone-ring speed lags the wheel by a tooth interval (25 ms at 1.6 m/s), the wheel is
   locked before the estimate shows it, and the sliding-mode voltage, whose model terms grow as 1/V,
   held 25-30 bar on a locked wheel (snow, 1.6 m/s: locked for 0.42 s) or even raised it.  The release
   ends early, at the first tone-ring edge (:func:`lock_release`): the pressure is then held, since the
   reading of the wheel spinning up again shows one tooth over the whole lock until the next edge;
   With ``rear_select_low`` (off by default) both rear wheels get the lower of their two commands while
   both are under ABS (split-mu: the high-mu rear wheel brakes like the low-mu one; docs/model.md section 7
   has its measured cost);
4. output invariant, whatever the inputs: the command is finite, within
   [voltage_min_v, voltage_max_v], and moves at most ``slew_rate_vps*T`` per period.

Each part is one function, and controller/core/c/abs_core.c ports them one for one under the same names
(``activation``, ``hand_back``, ``underbrake_watchdog``, ``lock_release``, ``output_invariant``, ``step``);
the double build of the C is bit-identical to this code (tests/test_core_backends.py), so a change here is
made there in the same commit.  Time is counted in integer periods (``State.underbrake_ticks``), never
accumulated as float seconds.

The supervisor (mode manager, DTCs) sits in the I/O shell and expresses its decisions through the
``*_valid`` input flags: a wheel whose signals are not valid is put in pass-through here.
"""

from __future__ import annotations

from controller.core import estimator, smc
from controller.core.params import ControllerParams
from controller.core.types import Inputs, Outputs, State


def activation(p: ControllerParams, s: State, inp: Inputs, speed_mps: float) -> None:
    """Arm ABS on the braking edge above ``abs_on_speed_mps``; disarm on release or below the off speed.

    Braking is the pedal switch or a valid master-cylinder pressure above ``brake_on_pressure_pa``.
    """
    pedal = inp.pedal_pressed != 0 or (
        inp.master_valid != 0 and inp.master_pressure_pa > p.brake_on_pressure_pa
    )
    on_speed = p.adaptive_on_speed_mps if p.derived.adaptive != 0 else p.abs_on_speed_mps
    if pedal and s.braking == 0 and speed_mps > on_speed:
        s.armed = 1
    if not pedal or speed_mps < p.abs_off_speed_mps:
        s.armed = 0
    s.braking = 1 if pedal else 0


def hand_back(p: ControllerParams, s: State, i: int, slip: float, target_slip: float) -> None:
    """Wheel ``i``: forget a hand-back when disarmed; resume ABS once conventional braking locks it."""
    if s.armed == 0:
        s.handed_back[i] = 0
        s.underbrake_ticks[i] = 0
    elif s.handed_back[i] != 0 and slip > target_slip:
        s.handed_back[i] = 0


def underbrake_watchdog(
    p: ControllerParams, s: State, i: int, slip: float, target_slip: float, pressure_pa: float,
    driver_share_pa: float
) -> bool:
    """Under-braking watchdog of an active wheel ``i``; False when it hands the wheel back this period.

    Holding the pressure below what the driver alone would get, with the wheel far below target slip, is
    a model or actuator error (e.g. a stack offset): after ``underbrake_timeout_ticks`` such periods in a
    row the wheel goes back to conventional braking rather than releasing the brake.  Not while the wheel is
    in the low-speed re-apply of :func:`lock_release` (a pressure loop on the measured pressure, on purpose
    below the lock pressure).
    """
    # the low-speed re-apply (lock_release) holds a learned pressure on purpose, in a loop on the measured
    # pressure: not a valve-model error
    if (slip < p.underbrake_slip_ratio * target_slip and pressure_pa < driver_share_pa
            and s.apply_pressure_pa[i] == 0.0):
        s.underbrake_ticks[i] = s.underbrake_ticks[i] + 1
        if s.underbrake_ticks[i] >= p.derived.underbrake_timeout_ticks:
            s.handed_back[i] = 1
            s.underbrake_ticks[i] = 0
            return False
    else:
        s.underbrake_ticks[i] = 0
    return True


def output_invariant(p: ControllerParams, s: State, i: int, target_v: float) -> float:
    """Command of wheel ``i``: finite (NaN -> 0 V), within the voltage limits, slew-limited; kept in ``s``."""
    target = target_v
    if target != target:  # NaN from a NaN input: fall back to 0 V
        target = 0.0
    elif target > p.voltage_max_v:
        target = p.voltage_max_v
    elif target < p.voltage_min_v:
        target = p.voltage_min_v
    max_step = p.derived.max_step_v
    v_cmd = s.voltage_v[i]
    if target > v_cmd + max_step:
        v_cmd = v_cmd + max_step
    elif target < v_cmd - max_step:
        v_cmd = v_cmd - max_step
    else:
        v_cmd = target
    s.voltage_v[i] = v_cmd
    return v_cmd


def pressure_voltage(p: ControllerParams, pressure_pa: float, master_pa: float, delta_pa: float) -> float:
    """The voltage whose eq. 12 steady state is ``pressure_pa`` (nominal valve plus its error estimate)."""
    n = p.plant
    return (pressure_pa - n.eta_b * master_pa - n.valve_offset_pa - delta_pa) / n.valve_gain_pa_per_v


def lowspeed_reapply(
    p: ControllerParams, s: State, i: int, slip: float, target_slip: float, pressure_pa: float,
    master_pa: float, delta_pa: float, smc_v: float
) -> float:
    """Low-speed pressure mode: the command of wheel ``i`` re-applied after a lock release.

    A pressure loop drives the measured pressure towards ``s.apply_pressure_pa[i]`` (the voltage whose eq. 12
    steady state is ``P + lowspeed_pressure_gain*(P_cmd - P)``).  The sliding-mode voltage ``smc_v`` may only
    lower that, and only while the slip estimate is at or above its target (low mu: the wheel past the peak
    without reaching the release threshold), never below ``lowspeed_floor_ratio`` x the lock pressure: below
    target at walking speed its slip-rate term (a tone-ring speed change over V) released a wheel that was
    nowhere near its peak (dry asphalt, 3.5 m/s: 120 -> 20 bar at slip 0.05).
    """
    gain = p.lowspeed_pressure_gain
    cmd_pa = pressure_pa + gain * (s.apply_pressure_pa[i] - pressure_pa)
    ceiling = pressure_voltage(p, cmd_pa, master_pa, delta_pa)
    if smc_v > ceiling or slip < target_slip:
        return ceiling
    floor_pa = p.lowspeed_floor_ratio * s.lock_pressure_pa[i]
    floor = pressure_voltage(p, pressure_pa + gain * (floor_pa - pressure_pa), master_pa, delta_pa)
    return floor if smc_v < floor else smc_v


def lock_release(
    p: ControllerParams, s: State, i: int, slip: float, target_slip: float, w_radps: float,
    pressure_pa: float, master_pa: float, delta_pa: float, smc_v: float, speed_mps: float
) -> float:
    """Adaptive mode: the command of active wheel ``i`` given its sliding-mode voltage ``smc_v``.

    A slip estimate ``release_slip_margin`` above target releases with ``voltage_min_v``.  The tone-ring
    reading of a locked wheel falls each period (the sensor's bound ``pitch/(t - t_edge)``, no edge); the
    first period it stops falling an edge has arrived: the wheel turns again, though the reading (one tooth
    over the whole lock) still says locked.  From then on the pressure is held (the voltage whose eq. 12
    steady state is the measured pressure) instead of released further, until the slip estimate comes back
    under the release threshold or the reading falls again (the wheel stopped again).

    Low speed (``speed_mps`` below ``lowspeed_max_speed_mps``): the release ends in the pressure mode of
    :func:`lowspeed_reapply`: the pressure goes straight to ``lowspeed_reapply_ratio`` x the pressure measured
    when the release began (``s.lock_pressure_pa``, the pressure that locked the wheel) and rises by
    ``lowspeed_ramp_per_s`` x that pressure per second until the next release; outside it, a slip estimate
    under target holds at least the measured pressure (no release on the slip-rate term alone).

    Entry (``s.lowspeed_entered``): in a stop whose wheel has been active only below the low-speed range and
    not released yet, the first period the slip estimate reaches its target enters the same pressure mode
    without a lock: the measured pressure becomes the lock pressure and the command
    ``lowspeed_entry_ratio`` x it, ramping as after a release.  The estimate lags the wheel by a tooth
    interval, so by then the pressure is at about the lock pressure; the +350 V apply of the sliding-mode law
    went on to 145 bar and locked the wheel (dry asphalt, 3.5 m/s).
    """
    falling = 1 if w_radps < s.wss_prev_radps[i] else 0
    target = smc_v
    over = slip > target_slip + p.release_slip_margin
    low = speed_mps < p.lowspeed_max_speed_mps
    if not low:
        s.lowspeed_entered[i] = 1  # active above the low-speed range: no entry in this stop
    if s.apply_pressure_pa[i] > 0.0 and (over or not low):
        s.apply_pressure_pa[i] = 0.0  # a new incipient lock (or above the low-speed range): release as usual
    if over:
        if s.releasing[i] == 0:
            s.lock_pressure_pa[i] = pressure_pa  # the release begins: the pressure that locked the wheel
        s.releasing[i] = 1
        s.lowspeed_entered[i] = 1
        if falling != 0:
            s.release_hold[i] = 0
        elif s.wss_falling[i] != 0:
            s.release_hold[i] = 1
        target = p.voltage_min_v
        if s.release_hold[i] != 0:
            target = pressure_voltage(p, pressure_pa, master_pa, delta_pa)
    else:
        if low:
            if s.releasing[i] != 0:  # the release is over: re-apply by pressure
                s.apply_pressure_pa[i] = p.lowspeed_reapply_ratio * s.lock_pressure_pa[i]
            elif s.lowspeed_entered[i] == 0 and slip >= target_slip:
                # the first apply reaches the target: enter the pressure mode at about the lock pressure
                s.lowspeed_entered[i] = 1
                s.lock_pressure_pa[i] = pressure_pa
                s.apply_pressure_pa[i] = p.lowspeed_entry_ratio * pressure_pa
            elif s.apply_pressure_pa[i] > 0.0:
                rise = p.derived.lowspeed_ramp_k * s.lock_pressure_pa[i]
                s.apply_pressure_pa[i] = s.apply_pressure_pa[i] + rise
            if s.apply_pressure_pa[i] > 0.0:
                target = lowspeed_reapply(p, s, i, slip, target_slip, pressure_pa, master_pa, delta_pa, smc_v)
            elif slip < target_slip:
                # under target at walking speed: the slip-rate term alone does not release the brake
                hold = pressure_voltage(p, pressure_pa, master_pa, delta_pa)
                if target < hold:
                    target = hold
        s.release_hold[i] = 0
        s.releasing[i] = 0
    s.wss_falling[i] = falling
    return target


def step(p: ControllerParams, s: State, inp: Inputs, out: Outputs) -> None:
    """Run one control period.  See the module docstring for the contract."""
    n = p.plant
    ax = inp.accel_mps2 if inp.accel_valid else 0.0
    if not -p.max_accel_mps2 <= ax <= p.max_accel_mps2:  # also catches NaN
        ax = 0.0
    # nominal normal loads from the measured deceleration (eqs. 16-17), once per period: the slip
    # observer and the control law both use them
    d = p.derived
    fn_front = d.load_k * (n.g_mps2 * n.l_rear_m - ax * n.h_cg_m)
    fn_rear = d.load_k * (n.g_mps2 * n.l_front_m + ax * n.h_cg_m)
    speed = estimator.reference_speed(p, s, inp, ax)
    estimator.slip_and_rate(p, s, inp, out, speed, ax, fn_front, fn_rear)
    s.initialised = 1
    out.speed_estimate_mps = speed

    activation(p, s, inp, speed)
    v_model = speed if speed > p.min_model_speed_mps else p.min_model_speed_mps
    g = smc.control_gain(p, v_model)
    phi = smc.boundary_layer(p, v_model)
    p_mc = inp.master_pressure_pa if inp.master_valid else 0.0
    if not 0.0 <= p_mc <= p.max_pressure_pa:
        p_mc = 0.0
    estimate_valve = d.valve_k > 0.0
    driver_share = n.eta_b * p_mc
    w_max = d.w_max_radps
    p_max = p.max_pressure_pa
    select_low = p.rear_select_low
    target_rl = 0.0  # rear-left's command, held until rear-right's is known (select-low)

    for i in range(4):
        w = inp.wheel_speed_radps[i]
        pb = inp.brake_pressure_pa[i]
        # non-finite or out-of-range readings make the channel unusable (NaN fails both tests)
        usable = (
            inp.wheel_speed_valid[i] != 0
            and inp.pressure_valid[i] != 0
            and 0.0 <= w <= w_max
            and 0.0 <= pb <= p_max
        )
        lam = out.slip[i]
        lam_dot = out.slip_rate_per_s[i]
        # the slip target: the road's (paper mode) or the peak search's, from last period's activity
        tgt = p.road.target_slip
        if d.adaptive != 0:
            fn_wheel = fn_front if i < 2 else fn_rear
            tgt = estimator.peak_search(p, s, i, lam, out.mu_estimate[i], speed, fn_wheel)
        out.target_slip[i] = tgt
        out.peak_slip_estimate[i] = s.peak_slip[i]
        hand_back(p, s, i, lam, tgt)
        active = usable and s.armed != 0 and s.handed_back[i] == 0
        if active:
            active = underbrake_watchdog(p, s, i, lam, tgt, pb, driver_share)
        flag = 1 if active else 0
        s.abs_active[i] = flag
        out.abs_active[i] = flag
        sv = smc.surface(p, lam, lam_dot, tgt)  # s = C*e1 + e2 (eq. 26)
        out.sliding_surface[i] = sv
        delta = estimator.valve_model_error(p, s, i, pb) if estimate_valve else 0.0
        s.modulated_prev[i] = flag
        out.modulate[i] = flag
        if active:
            slope = estimator.nominal_dmu_dslip(p, s, i, lam)
            fn = fn_front if i < 2 else fn_rear
            f = smc.drift_term(p, v_model, ax, lam_dot, fn, pb, p_mc, delta, slope)
            target = smc.smc_voltage(p, sv, lam_dot, f, g, phi)
            if d.adaptive != 0:
                target = lock_release(p, s, i, lam, tgt, inp.wheel_speed_radps[i], pb, p_mc, delta, target,
                                      speed)
        else:
            target = 0.0
            s.release_hold[i] = 0
            s.releasing[i] = 0
            s.apply_pressure_pa[i] = 0.0
            s.lowspeed_entered[i] = 0
        s.wss_prev_radps[i] = inp.wheel_speed_radps[i]
        if select_low:
            if i == 2:
                target_rl = target
                continue
            if i == 3:
                if active and s.abs_active[2] != 0:
                    if target_rl < target:
                        target = target_rl
                    else:
                        target_rl = target
                out.voltage_v[2] = output_invariant(p, s, 2, target_rl)
        out.voltage_v[i] = output_invariant(p, s, i, target)
    s.master_prev_pa = p_mc
