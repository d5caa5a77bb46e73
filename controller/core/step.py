"""The controller core: ``step(params, state, inputs, outputs)``, once per period T (default 1 ms).

Pure and allocation-free: no I/O, no clock, no containers, no exceptions, no numpy; it reads
``params`` and ``inputs``, updates ``state`` and writes ``outputs`` in place, so it ports line by
line to C (docs/porting.md).  Order of work in one period:

1. reference speed and slip / slip-rate estimates (:mod:`controller.core.estimator`);
2. activation: braking (pedal switch or master-cylinder pressure) above ``abs_on_speed_mps``
   engages ABS, which hands back to conventional braking below ``abs_off_speed_mps`` or when the
   driver releases the brake (hysteresis avoids toggling);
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


def _slew(previous: float, target: float, max_step: float) -> float:
    if target > previous + max_step:
        return previous + max_step
    if target < previous - max_step:
        return previous - max_step
    return target


def step(p: ControllerParams, s: State, inp: Inputs, out: Outputs) -> None:
    """Run one control period.  See the module docstring for the contract."""
    n = p.plant
    speed = estimator.reference_speed(p, s, inp)
    ax = inp.accel_mps2 if inp.accel_valid else 0.0
    if ax != ax:  # NaN
        ax = 0.0
    estimator.slip_and_rate(p, s, inp, out, speed, ax)
    s.initialised = 1
    s.steps = s.steps + 1
    out.speed_estimate_mps = speed

    # --- activation with hysteresis
    pedal = inp.pedal_pressed != 0 or (
        inp.master_valid != 0 and inp.master_pressure_pa > p.brake_on_pressure_pa
    )
    was_braking = s.braking
    s.braking = 1 if pedal else 0
    engage = pedal and speed > p.abs_on_speed_mps
    hold = pedal and speed > p.abs_off_speed_mps

    # --- nominal normal loads from the measured deceleration (eqs. 16-17)
    k = n.mass_kg / (2.0 * (n.l_front_m + n.l_rear_m))
    fn_front = k * (n.g_mps2 * n.l_rear_m - ax * n.h_cg_m)
    fn_rear = k * (n.g_mps2 * n.l_front_m + ax * n.h_cg_m)
    v_model = speed if speed > p.min_model_speed_mps else p.min_model_speed_mps
    g = smc.control_gain(p, v_model)
    phi = smc.boundary_layer(p, v_model)
    p_mc = inp.master_pressure_pa if inp.master_valid else 0.0
    max_step = p.slew_rate_vps * p.period_s

    for i in range(4):
        usable = inp.wheel_speed_valid[i] != 0 and inp.pressure_valid[i] != 0
        active = usable and (engage or (hold and s.abs_active[i] != 0 and was_braking != 0))
        s.abs_active[i] = 1 if active else 0
        out.abs_active[i] = s.abs_active[i]
        lam = out.slip[i]
        lam_dot = out.slip_rate_per_s[i]
        sv = smc.surface(p, lam, lam_dot)
        out.sliding_surface[i] = sv
        if active:
            fn = fn_front if i < 2 else fn_rear
            f = smc.drift_term(p, v_model, ax, lam, lam_dot, fn, inp.brake_pressure_pa[i], p_mc)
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
