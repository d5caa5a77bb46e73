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

from controller.core import estimator, smc
from controller.core.params import ControllerParams
from controller.core.types import Inputs, Outputs, State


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
    d = p.derived
    fn_front = d.load_k * (n.g_mps2 * n.l_rear_m - ax * n.h_cg_m)
    fn_rear = d.load_k * (n.g_mps2 * n.l_front_m + ax * n.h_cg_m)
    v_model = speed if speed > p.min_model_speed_mps else p.min_model_speed_mps
    g = smc.control_gain(p, v_model)
    phi = smc.boundary_layer(p, v_model)
    p_mc = inp.master_pressure_pa if inp.master_valid else 0.0
    if not 0.0 <= p_mc <= p.max_pressure_pa:
        p_mc = 0.0
    max_step = d.max_step_v
    w_max = d.w_max_radps
    target_slip = p.road.target_slip
    estimate_valve = d.valve_k > 0.0
    p_max = p.max_pressure_pa
    c_lambda = p.c_lambda_per_s
    v_hi = p.voltage_max_v
    v_lo = p.voltage_min_v
    underbrake_slip = p.underbrake_slip_ratio * target_slip
    driver_share = n.eta_b * p_mc
    armed = s.armed != 0
    # local names for the per-wheel arrays (an attribute lookup costs as much as the arithmetic)
    wheel_speed = inp.wheel_speed_radps
    wheel_valid = inp.wheel_speed_valid
    pressure = inp.brake_pressure_pa
    pressure_valid = inp.pressure_valid
    handed_back = s.handed_back
    underbrake_s = s.underbrake_s
    voltage = s.voltage_v
    slip = out.slip
    slip_rate = out.slip_rate_per_s

    for i in range(4):
        w = wheel_speed[i]
        pb = pressure[i]
        # non-finite or out-of-range readings make the channel unusable (NaN fails both tests)
        usable = wheel_valid[i] != 0 and pressure_valid[i] != 0 and 0.0 <= w <= w_max and 0.0 <= pb <= p_max
        lam = slip[i]
        if not armed:
            handed_back[i] = 0
            underbrake_s[i] = 0.0
        elif handed_back[i] != 0 and lam > target_slip:
            handed_back[i] = 0  # conventional pressure locks the wheel again: resume ABS
        active = usable and armed and handed_back[i] == 0
        if active:
            # Under-braking watchdog: holding the pressure below what the driver alone would get,
            # with the wheel far below target slip, is a model or actuator error (e.g. a stack
            # offset): hand the wheel back to conventional braking rather than release the brake.
            if lam < underbrake_slip and pb < driver_share:
                underbrake_s[i] = underbrake_s[i] + p.period_s
                if underbrake_s[i] > p.underbrake_timeout_s:
                    handed_back[i] = 1
                    underbrake_s[i] = 0.0
                    active = False
            else:
                underbrake_s[i] = 0.0
        flag = 1 if active else 0
        s.abs_active[i] = flag
        out.abs_active[i] = flag
        lam_dot = slip_rate[i]
        sv = c_lambda * (lam - target_slip) + lam_dot  # s = C*e1 + e2 (eq. 26)
        out.sliding_surface[i] = sv
        delta = estimator.valve_model_error(p, s, i, pb) if estimate_valve else 0.0
        s.modulated_prev[i] = flag
        out.modulate[i] = flag
        if active:
            f = smc.drift_term(p, v_model, ax, lam, lam_dot, fn_front if i < 2 else fn_rear, pb, p_mc, delta)
            target = smc.smc_voltage(p, sv, lam_dot, f, g, phi)
            if target != target:  # NaN from a NaN input: fall back to 0 V
                target = 0.0
            elif target > v_hi:
                target = v_hi
            elif target < v_lo:
                target = v_lo
        else:
            target = 0.0
        v_cmd = voltage[i]  # slew limit
        if target > v_cmd + max_step:
            v_cmd = v_cmd + max_step
        elif target < v_cmd - max_step:
            v_cmd = v_cmd - max_step
        else:
            v_cmd = target
        voltage[i] = v_cmd
        out.voltage_v[i] = v_cmd
    s.master_prev_pa = p_mc
