"""The controller core: ``step(params, state, inputs, outputs)``, once per period T (default 1 ms).

Pure and allocation-free: no I/O, no clock, no containers, no exceptions, no numpy; it reads
``params`` and ``inputs``, updates ``state`` and writes ``outputs`` in place, so it ports line by
line to C (docs/porting.md).  Order of work in one period:

1. reference speed and slip / slip-rate estimates (:mod:`controller.core.estimator`);
2. activation: braking (pedal switch or master-cylinder pressure) that starts above
   ``abs_on_speed_mps`` arms ABS, which hands back to conventional braking below
   ``abs_off_speed_mps`` or when the driver releases the brake (hysteresis avoids toggling); an
   under-braking watchdog hands a single wheel back to conventional braking when its slip stays far
   below target while its pressure is below the driver's share (docs/controller.md);
3. per wheel with ABS active and valid inputs: sliding-mode voltage (:mod:`controller.core.smc`),
   valve mode MODULATE; otherwise PASS_THROUGH (conventional braking) and 0 V;
4. output invariant, whatever the inputs: the command is finite, within
   [voltage_min_v, voltage_max_v], and moves at most ``slew_rate_vps*T`` per period.

The supervisor (mode manager, DTCs) sits in the I/O shell and expresses its decisions through the
``*_valid`` input flags: a wheel whose signals are not valid is put in pass-through here.
"""

from __future__ import annotations

import math

from controller.core import estimator, smc
from controller.core.params import ControllerParams
from controller.core.types import Inputs, Outputs, State


def _slew(previous: float, target: float, max_step: float) -> float:
    if target > previous + max_step:
        return previous + max_step
    if target < previous - max_step:
        return previous - max_step
    return target


def step(p: ControllerParams, s: State, inp: Inputs, out: Outputs) -> None:
    """Run one control period.  See the module docstring for the contract."""
    n = p.plant
    ax = inp.accel_mps2 if inp.accel_valid else 0.0
    if not -p.max_accel_mps2 <= ax <= p.max_accel_mps2:  # also catches NaN
        ax = 0.0
    speed = estimator.reference_speed(p, s, inp, ax)
    estimator.slip_and_rate(p, s, inp, out, speed, ax)
    s.initialised = 1
    s.steps = s.steps + 1
    out.speed_estimate_mps = speed

    # --- activation: ABS is armed on the braking edge above abs_on_speed_mps and stays armed
    # until the driver releases the brake or the speed falls below abs_off_speed_mps.
    pedal = inp.pedal_pressed != 0 or (
        inp.master_valid != 0 and inp.master_pressure_pa > p.brake_on_pressure_pa
    )
    if pedal and s.braking == 0 and speed > p.abs_on_speed_mps:
        s.armed = 1
    if not pedal or speed < p.abs_off_speed_mps:
        s.armed = 0
    s.braking = 1 if pedal else 0

    # --- nominal normal loads from the measured deceleration (eqs. 16-17)
    k = n.mass_kg / (2.0 * (n.l_front_m + n.l_rear_m))
    fn_front = k * (n.g_mps2 * n.l_rear_m - ax * n.h_cg_m)
    fn_rear = k * (n.g_mps2 * n.l_front_m + ax * n.h_cg_m)
    v_model = speed if speed > p.min_model_speed_mps else p.min_model_speed_mps
    g = smc.control_gain(p, v_model)
    phi = smc.boundary_layer(p, v_model)
    p_mc = inp.master_pressure_pa if inp.master_valid else 0.0
    if not 0.0 <= p_mc <= p.max_pressure_pa:
        p_mc = 0.0
    max_step = p.slew_rate_vps * p.period_s
    w_max = p.max_speed_mps / n.wheel_radius_m
    decay = math.exp(-p.period_s / n.valve_tau_s)

    for i in range(4):
        w = inp.wheel_speed_radps[i]
        pb = inp.brake_pressure_pa[i]
        # non-finite or out-of-range readings make the channel unusable (NaN fails both tests)
        usable = (
            inp.wheel_speed_valid[i] != 0
            and inp.pressure_valid[i] != 0
            and 0.0 <= w <= w_max
            and 0.0 <= pb <= p.max_pressure_pa
        )
        lam = out.slip[i]
        if s.armed == 0:
            s.handed_back[i] = 0
            s.underbrake_s[i] = 0.0
        elif s.handed_back[i] != 0 and lam > p.road.target_slip:
            s.handed_back[i] = 0  # conventional pressure locks the wheel again: resume ABS
        active = usable and s.armed != 0 and s.handed_back[i] == 0
        if active:
            # Under-braking watchdog: holding the pressure below what the driver alone would get,
            # with the wheel far below target slip, is a model or actuator error (e.g. a stack
            # offset): hand the wheel back to conventional braking rather than release the brake.
            if lam < p.underbrake_slip_ratio * p.road.target_slip and (pb < n.eta_b * p_mc):
                s.underbrake_s[i] = s.underbrake_s[i] + p.period_s
            else:
                s.underbrake_s[i] = 0.0
            if s.underbrake_s[i] > p.underbrake_timeout_s:
                s.handed_back[i] = 1
                s.underbrake_s[i] = 0.0
                active = False
        s.abs_active[i] = 1 if active else 0
        out.abs_active[i] = s.abs_active[i]
        lam_dot = out.slip_rate_per_s[i]
        sv = smc.surface(p, lam, lam_dot)
        out.sliding_surface[i] = sv
        delta = 0.0
        if p.valve_error_filter_s > 0.0:
            delta = estimator.valve_model_error(p, s, i, pb, p_mc, decay)
        s.modulated_prev[i] = 1 if active else 0
        if active:
            fn = fn_front if i < 2 else fn_rear
            f = smc.drift_term(p, v_model, ax, lam, lam_dot, fn, pb, p_mc, delta)
            target = smc.smc_voltage(p, sv, lam_dot, f, g, phi)
            out.modulate[i] = 1
        else:
            target = 0.0
            out.modulate[i] = 0
        if target != target:  # NaN from a NaN input: fall back to 0 V
            target = 0.0
        if target > p.voltage_max_v:
            target = p.voltage_max_v
        elif target < p.voltage_min_v:
            target = p.voltage_min_v
        v_cmd = _slew(s.voltage_v[i], target, max_step)
        s.voltage_v[i] = v_cmd
        out.voltage_v[i] = v_cmd
    s.master_prev_pa = p_mc
