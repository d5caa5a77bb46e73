"""Vehicle-speed reference, wheel-acceleration observer, slip and slip-rate estimates.

Production ABS does not measure vehicle speed: it builds a reference speed from the wheels and
an accelerometer.  Here (sample time T = ``ControllerParams.period_s``):

* Before braking the wheels roll freely: ``V_ref`` follows the mean of the wheel speeds without the
  fastest and the slowest (robust to one faulty sensor) through a first-order filter.
* While braking every wheel is held at the target slip, so no wheel shows the vehicle speed; the
  reference integrates the measured deceleration, ``V_ref += T*a_x``, and is never allowed below
  the second-fastest wheel (the car cannot be slower than a braked wheel; the second-fastest, so that
  one stuck-high sensor cannot drag the reference up).
* Wheel acceleration comes from a disturbance observer on each wheel (eq. 19), whose unknown
  input is the tyre torque ``R_w*F_t``:
  ``omega_hat' = (T_nom + tau_hat - K_B*P_B)/I_w + l1*(omega - omega_hat)``,
  ``tau_hat' = l2*I_w*(omega - omega_hat)``, where ``T_nom = R_w*mu_nom(lambda)*F_N`` is the nominal tyre
  torque and ``tau_hat`` the estimated residual.  ``omega_dot = (T_nom + tau_hat - K_B*P_B)/I_w``
  reacts at once to a measured pressure change and is far less noisy than differencing quantised
  tone-ring speeds.
* Slip (eq. 18) and slip rate ``((1 - lambda)*a_x - R_w*omega_dot)/V_ref``.
* Adaptive mode with realistic sensing, below ``lowspeed_max_speed_mps``: both from a model of the wheel speed
  now (:func:`tone_ring_now`), which runs eq. 19 and takes from the tone-ring reading only what it carries (an
  interval mean at an edge, an upper bound between edges), instead of the reading, a tooth interval old.

In ideal sensing (the paper's assumption) the harness's true vehicle speed and slip rate are used.
"""

from __future__ import annotations

from controller.core.params import ControllerParams
from controller.core.types import Inputs, Outputs, State

# State.wss_edge_state (tone_ring_now): what the model knows of the tone ring's last edge
WSS_EDGE_UNKNOWN = 0  # an edge seen, its time unknown
WSS_EDGE_UNKNOWN_FALL = 1  # the same, and a fall of the reading pending (edge or bound: decided next period)
WSS_EDGE_KNOWN = 2  # the last edge's time known (from the bound's value)
WSS_EDGE_NONE = 3  # no edge seen yet (the model is not used)
WSS_EDGE_NONE_FALL = 4  # the same, and a fall pending


def reference_speed(p: ControllerParams, s: State, inp: Inputs, ax_mps2: float) -> float:
    """Update and return the vehicle reference speed V_ref in m/s (``ax_mps2``: checked a_x)."""
    r = p.plant.wheel_radius_m
    fastest = 0.0
    second = 0.0
    slowest = p.derived.w_max_radps
    total = 0.0
    count = 0
    w_max = p.derived.w_max_radps
    for i in range(4):
        w = inp.wheel_speed_radps[i]
        # "w <= w_max" is False for NaN: a non-finite reading never enters the reference
        if inp.wheel_speed_valid[i] and 0.0 <= w <= w_max:
            total = total + w
            count = count + 1
            if w > fastest:
                second = fastest
                fastest = w
            elif w > second:
                second = w
            if w < slowest:
                slowest = w
    # One faulty sensor must not move the reference: a stuck-high wheel would drag it up and
    # release every brake.  Use the second-fastest wheel as the bound and the mean without the
    # extreme wheels (the median of three) as the free-rolling speed, as production ABS does.
    if count >= 3:
        mean = (total - fastest - slowest) * r / (count - 2)
        fastest = second
    elif count > 0:
        mean = total * r / count
    else:
        mean = 0.0
    fastest = fastest * r
    # The fastest wheel bounds the reference from below while braking; filter it first, since the
    # maximum of four noisy tone-ring readings is biased upwards by their noise.  Complementary
    # filter: the measured deceleration carries it between samples, so it does not lag (and so
    # overestimate) a decelerating wheel.
    if not s.initialised:
        s.fastest_filt_mps = fastest
    else:
        k = p.derived.ref_k
        predicted = s.fastest_filt_mps + p.period_s * ax_mps2 if s.braking else s.fastest_filt_mps
        s.fastest_filt_mps = predicted + (fastest - predicted) * k
    if p.ideal_sensing and inp.truth_valid and 0.0 <= inp.true_speed_mps <= p.max_speed_mps:
        v = inp.true_speed_mps
    elif not s.initialised:
        v = mean
    elif not s.braking:
        # Free rolling: every wheel shows the vehicle speed.  The mean, low-pass filtered, is
        # unbiased under tone-ring pitch errors, where the fastest of four noisy wheels is not:
        # a bias carried into the stop becomes a slip error growing as 1/V.
        v = s.speed_ref_mps + (mean - s.speed_ref_mps) * p.derived.ref_k
    else:
        v = s.speed_ref_mps + p.period_s * ax_mps2
        if v < s.fastest_filt_mps:  # the car is never slower than a braked wheel (accelerometer drift)
            v = s.fastest_filt_mps
    if not v >= 0.0:  # negative or NaN
        v = mean
    if v > p.max_speed_mps:
        v = p.max_speed_mps
    s.speed_ref_mps = v
    return v


def slip_and_rate(
    p: ControllerParams, s: State, inp: Inputs, out: Outputs, speed_mps: float, ax_mps2: float,
    fn_front_n: float, fn_rear_n: float,
) -> None:
    """Fill ``out.slip`` and ``out.slip_rate_per_s`` for all wheels (one observer step each).

    ``fn_front_n`` / ``fn_rear_n``: the period's nominal normal load per front / rear wheel (N, eqs. 16-17),
    computed once per period by :func:`controller.core.step.step`.

    Observer per wheel: ``model_torque = R_w*mu_nom(lambda)*F_N`` is the nominal tyre torque, so the
    observer only estimates the residual and follows the fast torque build-up at brake onset.
    """
    n = p.plant
    d = p.derived
    r = n.wheel_radius_m
    t = p.period_s
    v = speed_mps if speed_mps > p.min_model_speed_mps else p.min_model_speed_mps
    inv_v = 1.0 / v
    # A tone-ring speed is the mean over the last tooth interval, held until the next edge: it is
    # about age_angle/omega old, i.e. higher than now by the wheel's deceleration, which under ABS
    # control is (1 - lambda_d)*a_x/R.  Open-loop correction (no observer feedback).
    age_shift = (1.0 - p.road.target_slip) * ax_mps2 / r * d.age_angle_rad
    use_truth = p.ideal_sensing and inp.truth_valid != 0
    first = s.initialised == 0
    w_max = d.w_max_radps
    p_max = p.max_pressure_pa
    for i in range(4):
        omega = inp.wheel_speed_radps[i]
        if age_shift != 0.0 and omega > 1.0:
            omega = omega + age_shift / omega
        fn = fn_front_n if i < 2 else fn_rear_n
        now = 0
        if d.now_on != 0:
            # the wheel speed of now, from a model of the tone-ring reading; used at walking speed, where the
            # reading's age (a tooth interval, 13 ms at 3 m/s) hides a lock and a spin-up
            w_now = tone_ring_now(p, s, i, inp.wheel_speed_radps[i], inp.brake_pressure_pa[i], fn, speed_mps,
                                  v)
            if speed_mps < p.lowspeed_max_speed_mps and s.wss_edge_state[i] < WSS_EDGE_NONE:
                omega = w_now
                now = 1
        lam = (speed_mps - r * omega) * inv_v
        if speed_mps <= 0.0:
            lam = 0.0
        model_torque = r * nominal_mu(p, s, i, lam) * fn
        w_meas = inp.wheel_speed_radps[i]
        pb = inp.brake_pressure_pa[i]
        brake = n.brake_gain_nm_per_pa * pb
        # A NaN, infinite or out-of-range reading would stay in the observer's integrators for good (and
        # the wheel's slip rate with it): the observer holds its state through such a period.
        plausible = 0.0 <= w_meas <= w_max and 0.0 <= pb <= p_max
        if first:
            s.omega_hat_radps[i] = w_meas if plausible else 0.0
            s.torque_hat_nm[i] = 0.0
            s.force_omega_hat_radps[i] = s.omega_hat_radps[i]
            s.force_torque_hat_nm[i] = 0.0
        if plausible:
            err = w_meas - s.omega_hat_radps[i]
            accel = (model_torque + s.torque_hat_nm[i] - brake) * d.inv_inertia
            s.omega_hat_radps[i] = s.omega_hat_radps[i] + t * (accel + d.obs_l1 * err)
            s.torque_hat_nm[i] = s.torque_hat_nm[i] + t * d.obs_l2_i * err
            # The same observer without a nominal tyre curve estimates the whole tyre torque R*F_t (eq. 19):
            # the true one through a fixed second-order lag whatever the slip does (with a nominal curve the
            # estimate would be biased in proportion to the slip rate times the curve's error slope).
            err = w_meas - s.force_omega_hat_radps[i]
            accel = (s.force_torque_hat_nm[i] - brake) * d.inv_inertia
            s.force_omega_hat_radps[i] = s.force_omega_hat_radps[i] + t * (accel + d.obs_l1 * err)
            s.force_torque_hat_nm[i] = s.force_torque_hat_nm[i] + t * d.obs_l2_i * err
        wdot = (model_torque + s.torque_hat_nm[i] - brake) * d.inv_inertia
        if now != 0:
            # the slip rate of the same model: the observer's residual is fitted to the reading of a tooth ago
            wdot = (model_torque - brake) * d.inv_inertia
        # friction estimate: tyre force over the normal load (eq. 15)
        out.mu_estimate[i] = s.force_torque_hat_nm[i] / (r * fn)
        out.slip[i] = lam
        if use_truth:
            out.slip_rate_per_s[i] = inp.true_slip_rate_per_s[i]
        else:
            out.slip_rate_per_s[i] = ((1.0 - lam) * ax_mps2 - r * wdot) * inv_v


def nominal_mu(p: ControllerParams, s: State, i: int, slip: float) -> float:
    """Nominal friction of wheel ``i`` at ``slip``: the calibrated curve (paper mode), or in adaptive mode
    that curve's shape moved to the estimated peak, ``k_mu*mu_cal(slip*k_slip)`` with ``k_slip =
    lambda_cal/lambda_d`` and ``k_mu = mu_max/mu_cal(lambda_cal)`` (kept in ``s.nominal_*_scale`` by
    :func:`peak_search`; ``k_slip = 0``: not under ABS, the calibrated curve)."""
    return scaled_mu(p, s.nominal_slip_scale[i], s.nominal_mu_scale[i], slip)


def scaled_mu(p: ControllerParams, slip_scale: float, mu_scale: float, slip: float) -> float:
    """The calibrated curve moved by ``slip_scale`` (k_slip; 0: not moved) and ``mu_scale`` (k_mu), at
    ``slip``."""
    if p.derived.adaptive == 0 or slip_scale == 0.0:
        return p.road.mu(slip)
    x = slip * slip_scale
    if x > 1.0:  # beyond the calibrated curve's locked end (k_slip = 4 on jennite): flat, not extrapolated
        x = 1.0
    return mu_scale * p.road.mu(x)


def nominal_dmu_dslip(p: ControllerParams, s: State, i: int, slip: float) -> float:
    """Slope of :func:`nominal_mu` at ``slip`` (the tyre term of f, eq. 25)."""
    if p.derived.adaptive == 0 or s.nominal_slip_scale[i] == 0.0:
        return p.road.dmu_dslip(slip)
    k = s.nominal_slip_scale[i]
    x = slip * k
    if x > 1.0:
        return 0.0
    return s.nominal_mu_scale[i] * k * p.road.dmu_dslip(x)


def valve_model_error(p: ControllerParams, s: State, i: int, pressure_pa: float) -> float:
    """Estimate of the valve's steady-state pressure error vs the nominal model (eq. 12), in Pa.

    The stack's gain and offset are uncertain (eq. 6): the true steady state is
    ``K_v*V + P_off + delta`` with an unknown ``delta``.  The measured brake pressure shows it: over
    one period with the command held, eq. 12 predicts ``P_pred = tgt + (P_prev - tgt)*decay``
    (``decay = exp(-T/tau)``), so ``(P - P_pred)/(1 - decay)`` is a sample of ``delta``; a first-order
    filter (``valve_error_filter_s``) removes the sensor noise it amplifies.  Only updated while the
    wheel modulated in the previous and the current period; the drift term f then uses
    ``P_off + delta`` (docs/model.md, section 7).
    """
    n = p.plant
    d = p.derived
    if s.abs_active[i] != 0 and s.modulated_prev[i] != 0:
        tgt = n.valve_gain_pa_per_v * s.voltage_v[i] + n.eta_b * s.master_prev_pa + n.valve_offset_pa
        if tgt < 0.0:
            tgt = 0.0
        pred = tgt + (s.pressure_prev_pa[i] - tgt) * d.decay
        sample = (pressure_pa - pred) * d.inv_one_minus_decay
        bound = p.valve_error_max_pa
        if sample > bound:
            sample = bound
        elif sample < -bound:
            sample = -bound
        s.valve_error_pa[i] = s.valve_error_pa[i] + (sample - s.valve_error_pa[i]) * d.valve_k
    s.pressure_prev_pa[i] = pressure_pa
    return s.valve_error_pa[i]


def peak_search(
    p: ControllerParams, s: State, i: int, slip: float, mu: float, speed_mps: float, normal_load_n: float
) -> float:
    """Slip target lambda_d of wheel ``i`` in adaptive mode: a search for the peak of the mu-slip curve.

    Sliding-mode-style optimum search (Drakunov et al. 1995), driven by the friction estimate ``mu`` (the
    wheel observer's tyre force over the normal load): the target moves at ``+-search_rate_per_s*lambda_d``
    and reverses when the low-passed ``mu`` falls ``search_drop_ratio`` (at least ``search_drop_min``) below
    the best it has seen since the last reversal -- which happens only past the peak going up, or below it
    going down, and also when the road changes under the wheel. It needs no model of the curve (any peak
    shape, tables included) and no derivative of noisy signals. It moves only while the wheel follows the
    target (``|lambda - lambda_d| <= search_track_ratio*lambda_d + 0.01``); a wheel that was not under ABS
    in the previous period restarts at ``search_initial_slip`` going up. ``s.peak_slip[i]`` keeps the target
    at which the best ``mu`` was seen: the estimate of the peak's slip. Relative steps keep the search's
    resolution proportional to the peak (0.017 on ice, 0.2 on dry asphalt). Going down, a rise of ``mu``
    ``search_jump_ratio`` (at least ``search_jump_min``) above its level at the last reversal (or at the end
    of the start's hold) means a grippier road: the search restarts upwards, from ``search_initial_slip`` if
    the target is below it.

    The search also moves the nominal curve of the wheel observer and of f (:func:`nominal_mu`); where it
    moves the curve's level, the observer's residual torque takes the difference at the wheel's slip
    (``normal_load_n``: its normal load, N), so the observer's tyre torque, and with it the slip-rate
    estimate, does not jump (:func:`_carry_curve_change`).
    """
    k_slip = s.nominal_slip_scale[i]
    k_mu = s.nominal_mu_scale[i]
    target = _search(p, s, i, slip, mu, speed_mps)
    # where the level moves (its steps: the end of a hold, a new best estimate); the peak's slip alone moves
    # by the search's steps, and carrying those too dithered the snow peak estimate (test_adaptive: front-left
    # median 1.162 x the peak against 1.134). Only the search's own curves: not its first of a stop, which
    # replaces the calibrated one at a slip near 0, where both vanish, nor the calibrated curve's return
    if s.nominal_mu_scale[i] != k_mu and k_slip != 0.0 and s.nominal_slip_scale[i] != 0.0:
        _carry_curve_change(p, s, i, slip, normal_load_n, k_slip, k_mu)
    return target


def _carry_curve_change(
    p: ControllerParams, s: State, i: int, slip: float, normal_load_n: float, k_slip: float, k_mu: float
) -> None:
    """Bumpless change of wheel ``i``'s nominal curve from ``(k_slip, k_mu)`` to the one in ``s``.

    The wheel observer estimates the tyre torque as ``R*mu_nom(lambda)*F_N + tau_hat``; a step of the nominal
    curve with ``tau_hat`` held is a step of that estimate that the tyre did not make: a false wheel
    acceleration, a slip-rate error of 20-40 1/s (dry asphalt, 10 m/s: the level set from the lagging friction
    estimate at the end of the hold halved the nominal torque, the sliding-mode law read the slip as rising
    fast and released a wheel at slip 0.09 under its target 0.12, which then crept back for 200 ms). The
    residual takes the difference at the present slip, so only the curve's slope (how the torque moves with
    the slip from now on) changes.  Not for an implausible slip (NaN, a wheel-speed fault): the residual
    would keep it for good.
    """
    if not -1.0 <= slip <= 1.0:
        return
    before = scaled_mu(p, k_slip, k_mu, slip)
    after = scaled_mu(p, s.nominal_slip_scale[i], s.nominal_mu_scale[i], slip)
    s.torque_hat_nm[i] = s.torque_hat_nm[i] + p.plant.wheel_radius_m * (before - after) * normal_load_n


def _search(p: ControllerParams, s: State, i: int, slip: float, mu: float, speed_mps: float) -> float:
    """The search of :func:`peak_search` (target, peak estimate and nominal curve in ``s``)."""
    d = p.derived
    if s.abs_active[i] == 0 or s.target_slip[i] == 0.0:
        s.target_slip[i] = p.search_initial_slip
        s.search_dir[i] = 1.0
        s.mu_filt[i] = 0.0
        s.mu_max[i] = 0.0
        s.mu_ref[i] = 0.0
        s.peak_slip[i] = p.search_initial_slip
        s.search_hold_ticks[i] = 0
        s.nominal_slip_scale[i] = 0.0
        s.nominal_mu_scale[i] = 1.0
        return s.target_slip[i]
    target = s.target_slip[i]
    if speed_mps < p.search_min_speed_mps:
        # Slow: slip is noisy (a speed error divided by V) and a dither step locks a wheel in a few ms; hold
        # the best target found (the starts from 3-6 m/s never search: they keep search_initial_slip).
        s.target_slip[i] = s.peak_slip[i]
        return s.peak_slip[i]
    if -1.0 <= mu <= 3.0:  # False for NaN: an implausible estimate leaves the search where it is
        s.mu_filt[i] = s.mu_filt[i] + (mu - s.mu_filt[i]) * d.mu_k
        err = slip - target
        if err < 0.0:
            err = -err
        if err <= p.search_track_ratio * target + 0.01:
            mf = s.mu_filt[i]
            drop = p.search_drop_ratio * s.mu_max[i]
            if drop < p.search_drop_min:
                drop = p.search_drop_min
            jump = p.search_jump_ratio * s.mu_ref[i]
            if jump < p.search_jump_min:
                jump = p.search_jump_min
            if s.search_dir[i] < 0.0 and mf > s.mu_ref[i] + jump:
                # going down, friction rose far more than the curve's own rise beyond its peak: the road
                # got grippier (a surface change). What the search learnt is void: it restarts as at the
                # start of a stop, from search_initial_slip (between the surfaces' peaks) if below it, going
                # up. Also during the hold after a reversal, against the level at the reversal: the change
                # itself reverses the search (the estimate dips while the wheel spins up on the grippier
                # road), and with the reference taken during that hold the rise went into it unseen
                s.search_dir[i] = 1.0
                s.mu_max[i] = mf
                s.search_hold_ticks[i] = 0
                if target < p.search_initial_slip:
                    target = p.search_initial_slip
                    s.peak_slip[i] = target
            elif s.search_hold_ticks[i] < d.search_hold_ticks:
                # right after a start or a reversal the estimate still shows the old slip: no maximum yet
                # (and, going up, the reference of the jump test is the level at the end of the hold)
                s.mu_max[i] = mf
                if s.search_dir[i] > 0.0:
                    s.mu_ref[i] = mf
                s.peak_slip[i] = target
            elif mf > s.mu_max[i]:
                s.mu_max[i] = mf
                s.peak_slip[i] = target
            elif mf < s.mu_max[i] - drop:
                s.search_dir[i] = -s.search_dir[i]
                s.mu_max[i] = mf
                s.mu_ref[i] = mf
                s.search_hold_ticks[i] = 0
            target = target + d.search_k * s.search_dir[i] * target
            if target > p.search_max_slip:
                target = p.search_max_slip
            elif target < p.search_min_slip:
                target = p.search_min_slip
            s.target_slip[i] = target
    if s.search_hold_ticks[i] < d.search_hold_ticks:
        s.search_hold_ticks[i] = s.search_hold_ticks[i] + 1
    # the nominal curve of the observer and of f follows the estimate (nominal_mu).  Its level only once the
    # hold after the start or a reversal is over: until then mu_max is the lagging estimate of a tyre force
    # still building up (0.07 on dry asphalt 25 ms into a stop), and a nominal curve scaled to it tells the
    # sliding-mode law that the tyre barely resists the brake: it then creeps towards the target for 250 ms
    s.nominal_slip_scale[i] = p.road.target_slip / s.peak_slip[i]
    if s.search_hold_ticks[i] >= d.search_hold_ticks and s.mu_max[i] > p.search_mu_min:
        s.nominal_mu_scale[i] = s.mu_max[i] * d.inv_road_mu_peak
    return target


def tone_ring_now(
    p: ControllerParams, s: State, i: int, reading_radps: float, pressure_pa: float, fn_n: float,
    speed_mps: float, v_model_mps: float
) -> float:
    """Wheel ``i``'s speed now (rad/s) from a model of what its tone-ring sensor reports.

    The reading (plant_sim/sensors.py) is the mean speed over the last tooth interval, reported in the period
    of the edge that closes it and held until the next edge; while no edge arrives it is the falling bound
    ``pitch/(t - t_edge)`` once that is lower.  So it is a tooth interval old (13 ms at 3 m/s): a lock is seen
    late, and after a release the reading says "locked" until the second edge.  This estimate runs eq. 19
    forward every period (measured brake torque ``K_B P_B``, nominal tyre torque at the estimate's own slip,
    linearly implicit: the tyre term is stiff at walking speed) and is corrected by the reading only as the
    reading informs:

    * at an edge the interval is ``pitch/reading`` long and ended ``age - pitch/reading`` before now
      (``age``: time since the previous edge); the model's trajectory is shifted so that its angle over that
      interval is one pitch, i.e. its mean equals the reading;
    * without an edge the wheel turned less than one pitch since the last edge: a model angle beyond it is
      shifted back down (an upper bound, never a lower one), and a share ``now_bound_gain`` of that shift per
      period goes into a tyre-torque correction ``s.wss_torque_nm`` (the tyre past the nominal curve's peak:
      the wheel locks where the model still rolls), which the next edge clears.

    Which report closed a tooth interval is inferred from the reading alone (nothing else is on the wire), as
    :func:`controller.core.step.lock_release` infers the first edge after a lock: a rise is an edge; a fall is
    an edge with a lower mean or the bound.  The bound's value gives the edge time exactly
    (``t - pitch/reading``), and from then on the chain of edge times stays exact (the sensor's interval is
    the difference of its own time stamps), so a fall that matches it within ``now_bound_tol_s`` (and the
    reading's resolution ``wss_resolution_radps``) is the bound;
    before, a fall is decided one period later (a bound falls again or an edge follows; an edge is held), and
    a hold where the bound would have shown means that the last fall was an edge.
    Above ``pitch/(2T)`` (then a report may close more than one interval), on implausible inputs and until the
    first change of the reading, the estimate is the reading.
    """
    n = p.plant
    d = p.derived
    t = p.period_s
    r = n.wheel_radius_m
    pitch = d.pitch_rad
    prev = s.wss_prev_radps[i]
    if (s.initialised == 0 or not 0.0 <= reading_radps < d.now_max_radps
            or not 0.0 <= pressure_pa <= p.max_pressure_pa):
        # no model: the reading, and no edge seen yet
        s.wss_now_radps[i] = reading_radps if 0.0 <= reading_radps < d.w_max_radps else 0.0
        s.wss_angle_rad[i] = 0.0
        s.wss_edge_ticks[i] = 0
        s.wss_edge_offset_s[i] = 0.0
        s.wss_edge_state[i] = WSS_EDGE_NONE
        s.wss_torque_nm[i] = 0.0
        return s.wss_now_radps[i]
    # predict: eq. 19 over one period, the tyre torque at the estimate's own slip (linearly implicit Euler)
    w = s.wss_now_radps[i]
    inv_v = 1.0 / v_model_mps
    lam = (speed_mps - r * w) * inv_v
    torque = r * nominal_mu(p, s, i, lam) * fn_n + s.wss_torque_nm[i] - n.brake_gain_nm_per_pa * pressure_pa
    stiff = r * r * fn_n * nominal_dmu_dslip(p, s, i, lam) * inv_v * d.inv_inertia
    if stiff < 0.0:
        stiff = 0.0
    w_new = w + t * torque * d.inv_inertia / (1.0 + t * stiff)
    if w_new < 0.0:  # a friction brake does not drive the wheel backwards
        w_new = 0.0
    ang = s.wss_angle_rad[i] + 0.5 * (w + w_new) * t
    ticks = s.wss_edge_ticks[i] + 1
    if ticks > d.now_max_ticks:
        ticks = d.now_max_ticks
    offset = s.wss_edge_offset_s[i]
    age = ticks * t + offset  # time since the last edge (s)
    res = s.wss_torque_nm[i]
    st = s.wss_edge_state[i]  # WSS_EDGE_*
    edge = 0  # 1: an edge in this period, 2: the pending fall of the last period was an edge
    anchor = 0
    if st == WSS_EDGE_UNKNOWN_FALL or st == WSS_EDGE_NONE_FALL:  # noqa: SIM109 (`in` builds a tuple per step)
        st = WSS_EDGE_UNKNOWN if st == WSS_EDGE_UNKNOWN_FALL else WSS_EDGE_NONE
        if reading_radps == prev and prev > 0.0:
            edge = 2  # held after the fall: it was an edge
        elif prev > 0.0 and st == WSS_EDGE_UNKNOWN:
            age = pitch / prev + t  # fell again (or rose): it was the bound, whose value gives the edge time
            anchor = 1
            st = WSS_EDGE_KNOWN
    if edge == 0 and reading_radps != prev and reading_radps > 0.0:
        if reading_radps > prev:
            edge = 1
        elif st == WSS_EDGE_KNOWN:
            diff = reading_radps - pitch / age
            if diff < 0.0:
                diff = -diff
            # the bound of the known edge time, within the reading's resolution (twice: the edge time came
            # from a reading too) and the timer's
            if diff <= d.now_res_radps + reading_radps * d.now_bound_tol_s / age:
                age = pitch / reading_radps  # the bound: no edge
                anchor = 1
            else:
                edge = 1
        else:
            st = st + 1  # a fall, the edge time unknown: decided next period (UNKNOWN / NONE -> *_FALL)
    elif (st == WSS_EDGE_KNOWN and reading_radps == prev
          and pitch < (prev - d.now_res_radps) * (age - d.now_bound_tol_s)):
        # held, where the sensor would have shown its lower bound: the fall of the last period, taken for the
        # bound, was an edge that fell within now_bound_tol_s of the report
        edge = 2
    if anchor != 0:
        if age > d.now_max_ticks * t:  # a reading far below the sensor's minimum: the count's bound
            age = d.now_max_ticks * t
        ticks = int(age / t)
        offset = age - ticks * t
    if edge != 0:
        interval = pitch / reading_radps
        offset = age - interval  # the edge fell this long before now
        low = 0.0 if edge == 1 else t  # a fall decided late: the edge fell in the period before the last
        slack = d.now_bound_tol_s + interval * d.now_res_radps / reading_radps
        if st == WSS_EDGE_KNOWN and not low - slack <= offset <= low + t + slack:
            st = WSS_EDGE_UNKNOWN  # inconsistent with the known edge time: forget it
        if offset < low:
            offset = low
        elif offset > low + t:
            offset = low + t
        if st == WSS_EDGE_NONE:
            # the first edge: the model's angle since the edge before is unknown, so start at the reading
            w_new = reading_radps
            st = WSS_EDGE_UNKNOWN
        else:
            # the model's angle over the interval just closed against one pitch: its mean against the reading
            w_new = w_new + (pitch - (ang - w_new * offset)) / interval
            if w_new < 0.0:
                w_new = 0.0
        res = 0.0
        ang = w_new * offset
        ticks = 0
        if offset >= t:
            ticks = 1
            offset = offset - t
    elif st < WSS_EDGE_NONE and ang > pitch:
        # no edge yet: the wheel turned less than one pitch since the last one
        shift = (ang - pitch) / age
        w_new = w_new - shift
        if w_new < 0.0:
            w_new = 0.0
        ang = pitch
        res = res - d.now_torque_k * shift
        if res < -r * fn_n:
            res = -r * fn_n
    s.wss_torque_nm[i] = res
    s.wss_now_radps[i] = w_new
    s.wss_angle_rad[i] = ang
    s.wss_edge_ticks[i] = ticks
    s.wss_edge_offset_s[i] = offset
    s.wss_edge_state[i] = st
    return w_new
