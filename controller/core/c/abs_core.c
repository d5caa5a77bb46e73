/*
 * abs_core.c - the controller core step, a line-by-line port of the Python package controller.core (see abs_core.h).
 *
 * Read it beside the Python: each static function carries the name of the Python function it ports
 * (params.py: RoadCalibration.mu / dmu_dslip; estimator.py: reference_speed, tone_ring_now, slip_and_rate,
 * valve_model_error; smc.py: control_gain, drift_term, surface, boundary_layer, smc_voltage; step.py:
 * activation, hand_back, underbrake_watchdog, lock_release, output_invariant, step), and every expression keeps the
 * Python's operand order and parenthesisation: with -ffp-contract=off the double build then rounds
 * exactly like CPython, which is what makes it bit-identical (tests/test_core_backends.py). Change the
 * two together, in the same commit.
 *
 * Style (MISRA C:2012 friendly): every literal has the type real_t (ABS_R), every int <-> real_t
 * conversion is an explicit cast, braces always, one return per function. NaN guards are written as
 * negated comparisons (!(a <= x) is true for NaN) exactly where the Python writes ``not a <= x``.
 */
#include "abs_core.h"

#include <math.h>

#ifdef ABS_CORE_REAL_FLOAT
#include "abs_expf.h"
#define ABS_R(x) (x##f)
#define ABS_EXP(x) abs_core_expf(x)
#else
#define ABS_R(x) (x)
#define ABS_EXP(x) exp(x)
#endif

#define WHEELS ABS_CORE_N_WHEELS
#define FRONT_WHEELS (2u)
/* abs_core_state_t.wss_edge_state (tone_ring_now), estimator.WSS_EDGE_*: what the model knows of the last edge */
#define WSS_EDGE_UNKNOWN (0u)      /* an edge seen, its time unknown */
#define WSS_EDGE_UNKNOWN_FALL (1u) /* the same, and a fall of the reading pending (edge or bound) */
#define WSS_EDGE_KNOWN (2u)        /* the last edge's time known (from the bound's value) */
#define WSS_EDGE_NONE (3u)         /* no edge seen yet (the model is not used) */
#define WSS_EDGE_NONE_FALL (4u)    /* the same, and a fall pending */

/* ------------------------------------------------------------------------------------------------ */
/* params.py: RoadCalibration                                                                         */
/* ------------------------------------------------------------------------------------------------ */

/* The last exponential of the nominal curve of one wheel within a step: the observer's mu (slip_and_rate) and
 * the control law's slope (the loop of abs_core_step) take exp(-c2 |slip|) of the same slip whenever the
 * target mode leaves the curve where it is (paper mode: always), so the slope reuses the observer's.  The same
 * argument gives the same result (exp is a function), so this changes no bit; the Python computes both (the
 * readable form), the C one exp per modulated wheel and period fewer. */
typedef struct {
    real_t arg; /* NaN: none yet (NaN equals nothing, a NaN argument included) */
    real_t value;
} road_exp_t;

static real_t road_exp(road_exp_t *memo, real_t arg)
{
    if (!(arg == memo->arg)) {
        memo->arg = arg;
        memo->value = ABS_EXP(arg);
    }
    return memo->value;
}

/* Nominal tyre friction mu(slip) (Burckhardt, odd extension below 0). */
static real_t road_mu(const abs_core_road_t *road, real_t slip, road_exp_t *memo)
{
    real_t mu;
    if (slip >= ABS_R(0.0)) {
        mu = (road->c1 * (ABS_R(1.0) - road_exp(memo, -road->c2 * slip))) - (road->c3 * slip);
    } else { /* c2*slip = (-c2)*(-slip) exactly: road_dmu_dslip's argument, the same memo */
        mu = -((road->c1 * (ABS_R(1.0) - road_exp(memo, road->c2 * slip))) + (road->c3 * slip));
    }
    return mu;
}

/* Slope mu'(slip) of the nominal curve, for the tyre term of f (eq. 25). */
static real_t road_dmu_dslip(const abs_core_road_t *road, real_t slip, road_exp_t *memo)
{
    const real_t a = (slip >= ABS_R(0.0)) ? slip : -slip;
    return ((road->c1 * road->c2) * road_exp(memo, -road->c2 * a)) - road->c3;
}

/* ------------------------------------------------------------------------------------------------ */
/* estimator.py                                                                                       */
/* ------------------------------------------------------------------------------------------------ */

/* Nominal friction of wheel i: the calibrated curve, or (adaptive) its shape moved to the estimated peak. */
/* The calibrated curve moved by slip_scale (k_slip, 0: not moved) and mu_scale (k_mu), at slip. */
static real_t scaled_mu(const abs_core_params_t *p, real_t slip_scale, real_t mu_scale, real_t slip,
                        road_exp_t *memo)
{
    real_t mu;
    if ((p->derived.adaptive == 0u) || (slip_scale == ABS_R(0.0))) {
        mu = road_mu(&p->road, slip, memo);
    } else {
        real_t x = slip * slip_scale;
        if (x > ABS_R(1.0)) { /* beyond the calibrated curve's locked end: flat, not extrapolated */
            x = ABS_R(1.0);
        }
        mu = mu_scale * road_mu(&p->road, x, memo);
    }
    return mu;
}

static real_t nominal_mu(const abs_core_params_t *p, const abs_core_state_t *s, uint32_t i, real_t slip,
                         road_exp_t *memo)
{
    return scaled_mu(p, s->nominal_slip_scale[i], s->nominal_mu_scale[i], slip, memo);
}

/* Slope of nominal_mu at slip (the tyre term of f, eq. 25). */
static real_t nominal_dmu_dslip(const abs_core_params_t *p, const abs_core_state_t *s, uint32_t i, real_t slip,
                                road_exp_t *memo)
{
    real_t slope;
    if ((p->derived.adaptive == 0u) || (s->nominal_slip_scale[i] == ABS_R(0.0))) {
        slope = road_dmu_dslip(&p->road, slip, memo);
    } else {
        const real_t k = s->nominal_slip_scale[i];
        const real_t x = slip * k;
        if (x > ABS_R(1.0)) {
            slope = ABS_R(0.0);
        } else {
            slope = (s->nominal_mu_scale[i] * k) * road_dmu_dslip(&p->road, x, memo);
        }
    }
    return slope;
}

/* Update and return the vehicle reference speed V_ref in m/s (ax_mps2: the checked a_x). */
static real_t reference_speed(const abs_core_params_t *p, abs_core_state_t *s, const abs_core_inputs_t *in,
                              real_t ax_mps2)
{
    const real_t r = p->plant.wheel_radius_m;
    const real_t w_max = p->derived.w_max_radps;
    real_t fastest = ABS_R(0.0);
    real_t second = ABS_R(0.0);
    real_t slowest = p->derived.w_max_radps;
    real_t total = ABS_R(0.0);
    uint32_t count = 0u;
    real_t mean;
    real_t v;
    uint32_t i;
    for (i = 0u; i < WHEELS; i++) {
        const real_t w = in->wheel_speed_radps[i];
        /* "w <= w_max" is false for NaN: a non-finite reading never enters the reference */
        if ((in->wheel_speed_valid[i] != 0u) && (ABS_R(0.0) <= w) && (w <= w_max)) {
            total = total + w;
            count = count + 1u;
            /* the top two without a data-dependent branch (the same values as "if w > fastest: second =
             * fastest, fastest = w; elif w > second: second = w"): the one of w and fastest that does not
             * become fastest competes for second */
            const real_t runner_up = (w > fastest) ? fastest : w;
            fastest = (w > fastest) ? w : fastest;
            second = (runner_up > second) ? runner_up : second;
            if (w < slowest) {
                slowest = w;
            }
        }
    }
    /* One faulty sensor must not move the reference: second-fastest as the bound, median of three as the
     * free-rolling speed (estimator.py). */
    if (count >= 3u) {
        mean = (((total - fastest) - slowest) * r) / (real_t)(count - 2u);
        fastest = second;
    } else if (count > 0u) {
        mean = (total * r) / (real_t)count;
    } else {
        mean = ABS_R(0.0);
    }
    fastest = fastest * r;
    if (s->initialised == 0u) {
        s->fastest_filt_mps = fastest;
    } else {
        const real_t k = p->derived.ref_k;
        const real_t predicted =
            (s->braking != 0u) ? (s->fastest_filt_mps + (p->period_s * ax_mps2)) : s->fastest_filt_mps;
        s->fastest_filt_mps = predicted + ((fastest - predicted) * k);
    }
    if ((p->ideal_sensing != 0u) && (in->truth_valid != 0u) && (ABS_R(0.0) <= in->true_speed_mps) &&
        (in->true_speed_mps <= p->max_speed_mps)) {
        v = in->true_speed_mps;
    } else if (s->initialised == 0u) {
        v = mean;
    } else if (s->braking == 0u) {
        v = s->speed_ref_mps + ((mean - s->speed_ref_mps) * p->derived.ref_k);
    } else {
        v = s->speed_ref_mps + (p->period_s * ax_mps2);
        if (v < s->fastest_filt_mps) { /* the car is never slower than a braked wheel */
            v = s->fastest_filt_mps;
        }
    }
    if (!(v >= ABS_R(0.0))) { /* negative or NaN */
        v = mean;
    }
    if (v > p->max_speed_mps) {
        v = p->max_speed_mps;
    }
    s->speed_ref_mps = v;
    return v;
}

/* Wheel i's speed now (rad/s) from a model of what its tone-ring sensor reports (estimator.py, tone_ring_now):
 * eq. 19 run forward on the measured brake pressure and the nominal tyre torque at the estimate's own slip
 * (linearly implicit), shifted at each inferred edge so that its mean over the closed interval equals the
 * reading, and pulled down while it claims more than one pitch since the last edge (the sensor's upper bound),
 * a share of that pull going into a tyre-torque correction that the next edge clears. */
static real_t tone_ring_now(const abs_core_params_t *p, abs_core_state_t *s, uint32_t i, real_t reading_radps,
                            real_t pressure_pa, real_t fn_n, real_t speed_mps, real_t v_model_mps)
{
    const abs_core_plant_t *n = &p->plant;
    const abs_core_derived_t *d = &p->derived;
    const real_t t = p->period_s;
    const real_t r = n->wheel_radius_m;
    const real_t pitch = d->pitch_rad;
    const real_t prev = s->wss_prev_radps[i];
    real_t result;
    if ((s->initialised == 0u) || !((ABS_R(0.0) <= reading_radps) && (reading_radps < d->now_max_radps)) ||
        !((ABS_R(0.0) <= pressure_pa) && (pressure_pa <= p->max_pressure_pa))) {
        /* no model: the reading, and no edge seen yet */
        s->wss_now_radps[i] =
            ((ABS_R(0.0) <= reading_radps) && (reading_radps < d->w_max_radps)) ? reading_radps : ABS_R(0.0);
        s->wss_angle_rad[i] = ABS_R(0.0);
        s->wss_edge_ticks[i] = 0u;
        s->wss_edge_offset_s[i] = ABS_R(0.0);
        s->wss_edge_state[i] = WSS_EDGE_NONE;
        s->wss_torque_nm[i] = ABS_R(0.0);
        result = s->wss_now_radps[i];
    } else {
        road_exp_t memo;
        const real_t w = s->wss_now_radps[i];
        const real_t inv_v = ABS_R(1.0) / v_model_mps;
        const real_t lam = (speed_mps - (r * w)) * inv_v;
        real_t torque;
        real_t stiff;
        real_t w_new;
        real_t ang;
        uint32_t ticks;
        real_t offset;
        real_t age;
        real_t res;
        uint8_t st;
        uint8_t edge = 0u; /* 1: an edge in this period, 2: the pending fall of the last period was an edge */
        uint8_t anchor = 0u;
        memo.arg = (real_t)NAN;
        memo.value = ABS_R(0.0);
        /* predict: eq. 19 over one period, the tyre torque at the estimate's own slip (linearly implicit Euler) */
        torque = (((r * nominal_mu(p, s, i, lam, &memo)) * fn_n) + s->wss_torque_nm[i]) -
                 (n->brake_gain_nm_per_pa * pressure_pa);
        stiff = ((((r * r) * fn_n) * nominal_dmu_dslip(p, s, i, lam, &memo)) * inv_v) * d->inv_inertia;
        if (stiff < ABS_R(0.0)) {
            stiff = ABS_R(0.0);
        }
        w_new = w + (((t * torque) * d->inv_inertia) / (ABS_R(1.0) + (t * stiff)));
        if (w_new < ABS_R(0.0)) { /* a friction brake does not drive the wheel backwards */
            w_new = ABS_R(0.0);
        }
        ang = s->wss_angle_rad[i] + ((ABS_R(0.5) * (w + w_new)) * t);
        ticks = s->wss_edge_ticks[i] + 1u;
        if (ticks > d->now_max_ticks) {
            ticks = d->now_max_ticks;
        }
        offset = s->wss_edge_offset_s[i];
        age = ((real_t)ticks * t) + offset; /* time since the last edge (s) */
        res = s->wss_torque_nm[i];
        st = s->wss_edge_state[i];
        if ((st == WSS_EDGE_UNKNOWN_FALL) || (st == WSS_EDGE_NONE_FALL)) {
            st = (st == WSS_EDGE_UNKNOWN_FALL) ? WSS_EDGE_UNKNOWN : WSS_EDGE_NONE;
            if ((reading_radps == prev) && (prev > ABS_R(0.0))) {
                edge = 2u; /* held after the fall: it was an edge */
            } else if ((prev > ABS_R(0.0)) && (st == WSS_EDGE_UNKNOWN)) {
                age = (pitch / prev) + t; /* fell again (or rose): the bound, whose value gives the edge time */
                anchor = 1u;
                st = WSS_EDGE_KNOWN;
            } else {
                /* no reading, or no edge seen yet: nothing learnt */
            }
        }
        if ((edge == 0u) && (reading_radps != prev) && (reading_radps > ABS_R(0.0))) {
            if (reading_radps > prev) {
                edge = 1u;
            } else if (st == WSS_EDGE_KNOWN) {
                real_t diff = reading_radps - (pitch / age);
                if (diff < ABS_R(0.0)) {
                    diff = -diff;
                }
                /* the bound of the known edge time, within twice the reading's resolution and the timer's */
                if (diff <= (d->now_res_radps + ((reading_radps * d->now_bound_tol_s) / age))) {
                    age = pitch / reading_radps; /* the bound: no edge */
                    anchor = 1u;
                } else {
                    edge = 1u;
                }
            } else {
                st = (uint8_t)(st + 1u); /* a fall, the edge time unknown: decided next period (-> *_FALL) */
            }
        } else if ((st == WSS_EDGE_KNOWN) && (reading_radps == prev) &&
                   (pitch < ((prev - d->now_res_radps) * (age - d->now_bound_tol_s)))) {
            edge = 2u; /* held where the bound would show: the last fall, taken for the bound, was an edge */
        } else {
            /* held, no news */
        }
        if (anchor != 0u) {
            if (age > ((real_t)d->now_max_ticks * t)) { /* a reading far below the sensor's minimum */
                age = (real_t)d->now_max_ticks * t;
            }
            ticks = (uint32_t)(age / t);
            offset = age - ((real_t)ticks * t);
        }
        if (edge != 0u) {
            const real_t interval = pitch / reading_radps;
            const real_t low = (edge == 1u) ? ABS_R(0.0) : t; /* a fall decided late: the period before */
            const real_t slack = d->now_bound_tol_s + ((interval * d->now_res_radps) / reading_radps);
            offset = age - interval; /* the edge fell this long before now */
            if ((st == WSS_EDGE_KNOWN) && !(((low - slack) <= offset) && (offset <= ((low + t) + slack)))) {
                st = WSS_EDGE_UNKNOWN; /* inconsistent with the known edge time: forget it */
            }
            if (offset < low) {
                offset = low;
            } else if (offset > (low + t)) {
                offset = low + t;
            } else {
                /* within the period of the edge */
            }
            if (st == WSS_EDGE_NONE) {
                w_new = reading_radps; /* the first edge: start at the reading */
                st = WSS_EDGE_UNKNOWN;
            } else {
                /* the model's angle over the interval just closed against one pitch */
                w_new = w_new + ((pitch - (ang - (w_new * offset))) / interval);
                if (w_new < ABS_R(0.0)) {
                    w_new = ABS_R(0.0);
                }
            }
            res = ABS_R(0.0);
            ang = w_new * offset;
            ticks = 0u;
            if (offset >= t) {
                ticks = 1u;
                offset = offset - t;
            }
        } else if ((st < WSS_EDGE_NONE) && (ang > pitch)) {
            /* no edge yet: the wheel turned less than one pitch since the last one */
            const real_t shift = (ang - pitch) / age;
            w_new = w_new - shift;
            if (w_new < ABS_R(0.0)) {
                w_new = ABS_R(0.0);
            }
            ang = pitch;
            res = res - (d->now_torque_k * shift);
            if (res < ((-r) * fn_n)) {
                res = (-r) * fn_n;
            }
        } else {
            /* nothing to correct */
        }
        s->wss_torque_nm[i] = res;
        s->wss_now_radps[i] = w_new;
        s->wss_angle_rad[i] = ang;
        s->wss_edge_ticks[i] = ticks;
        s->wss_edge_offset_s[i] = offset;
        s->wss_edge_state[i] = st;
        result = w_new;
    }
    return result;
}

/* Fill out->slip and out->slip_rate_per_s for all wheels (one disturbance-observer step each, eq. 19);
 * memo[i]: wheel i's curve exponential (road_exp_t). */
static void slip_and_rate(const abs_core_params_t *p, abs_core_state_t *s, const abs_core_inputs_t *in,
                          abs_core_outputs_t *out, real_t speed_mps, real_t ax_mps2, real_t fn_front,
                          real_t fn_rear, road_exp_t memo[WHEELS])
{
    const abs_core_plant_t *n = &p->plant;
    const abs_core_derived_t *d = &p->derived;
    const real_t r = n->wheel_radius_m;
    const real_t t = p->period_s;
    const real_t v = (speed_mps > p->min_model_speed_mps) ? speed_mps : p->min_model_speed_mps;
    const real_t inv_v = ABS_R(1.0) / v;
    /* tone-ring measurement age: open-loop correction by the expected wheel deceleration */
    const real_t age_shift = ((((ABS_R(1.0) - p->road.target_slip) * ax_mps2) / r) * d->age_angle_rad);
    const uint8_t use_truth = ((p->ideal_sensing != 0u) && (in->truth_valid != 0u)) ? 1u : 0u;
    const uint8_t first = (s->initialised == 0u) ? 1u : 0u;
    uint32_t i;
    for (i = 0u; i < WHEELS; i++) {
        real_t omega = in->wheel_speed_radps[i];
        real_t lam;
        real_t model_torque;
        real_t fn;
        real_t w_meas;
        real_t pb;
        real_t brake;
        uint8_t plausible;
        real_t wdot;
        uint8_t now = 0u;
        if ((age_shift != ABS_R(0.0)) && (omega > ABS_R(1.0))) {
            omega = omega + (age_shift / omega);
        }
        fn = (i < FRONT_WHEELS) ? fn_front : fn_rear;
        if (d->now_on != 0u) {
            /* the wheel speed of now, from a model of the tone-ring reading; used at walking speed */
            const real_t w_now =
                tone_ring_now(p, s, i, in->wheel_speed_radps[i], in->brake_pressure_pa[i], fn, speed_mps, v);
            if ((speed_mps < p->lowspeed_max_speed_mps) && (s->wss_edge_state[i] < WSS_EDGE_NONE)) {
                omega = w_now;
                now = 1u;
            }
        }
        lam = (speed_mps - (r * omega)) * inv_v;
        if (speed_mps <= ABS_R(0.0)) {
            lam = ABS_R(0.0);
        }
        model_torque = (r * nominal_mu(p, s, i, lam, &memo[i])) * fn;
        w_meas = in->wheel_speed_radps[i];
        pb = in->brake_pressure_pa[i];
        brake = n->brake_gain_nm_per_pa * pb;
        /* a NaN, infinite or out-of-range reading would stay in the integrators for good: hold instead */
        plausible = ((ABS_R(0.0) <= w_meas) && (w_meas <= d->w_max_radps) && (ABS_R(0.0) <= pb) &&
                     (pb <= p->max_pressure_pa))
                        ? 1u
                        : 0u;
        if (first != 0u) {
            s->omega_hat_radps[i] = (plausible != 0u) ? w_meas : ABS_R(0.0);
            s->torque_hat_nm[i] = ABS_R(0.0);
            s->force_omega_hat_radps[i] = s->omega_hat_radps[i];
            s->force_torque_hat_nm[i] = ABS_R(0.0);
        }
        if (plausible != 0u) {
            real_t err = w_meas - s->omega_hat_radps[i];
            real_t accel = ((model_torque + s->torque_hat_nm[i]) - brake) * d->inv_inertia;
            s->omega_hat_radps[i] = s->omega_hat_radps[i] + (t * (accel + (d->obs_l1 * err)));
            s->torque_hat_nm[i] = s->torque_hat_nm[i] + ((t * d->obs_l2_i) * err);
            /* the same observer without a nominal curve: the whole tyre torque, unbiased by the curve */
            err = w_meas - s->force_omega_hat_radps[i];
            accel = (s->force_torque_hat_nm[i] - brake) * d->inv_inertia;
            s->force_omega_hat_radps[i] = s->force_omega_hat_radps[i] + (t * (accel + (d->obs_l1 * err)));
            s->force_torque_hat_nm[i] = s->force_torque_hat_nm[i] + ((t * d->obs_l2_i) * err);
        }
        wdot = ((model_torque + s->torque_hat_nm[i]) - brake) * d->inv_inertia;
        if (now != 0u) { /* the slip rate of the same model (the observer is fitted to the old reading) */
            wdot = (model_torque - brake) * d->inv_inertia;
        }
        out->mu_estimate[i] = s->force_torque_hat_nm[i] / (r * fn);
        out->slip[i] = lam;
        if (use_truth != 0u) {
            out->slip_rate_per_s[i] = in->true_slip_rate_per_s[i];
        } else {
            out->slip_rate_per_s[i] = (((ABS_R(1.0) - lam) * ax_mps2) - (r * wdot)) * inv_v;
        }
    }
}

/* Adaptive slip target of wheel i: optimum search for the peak of the mu-slip curve (estimator.py). */
static real_t search(const abs_core_params_t *p, abs_core_state_t *s, uint32_t i, real_t slip, real_t mu,
                     real_t speed_mps)
{
    const abs_core_derived_t *d = &p->derived;
    real_t target;
    if ((s->abs_active[i] == 0u) || (s->target_slip[i] == ABS_R(0.0))) {
        s->target_slip[i] = p->search_initial_slip;
        s->search_dir[i] = ABS_R(1.0);
        s->mu_filt[i] = ABS_R(0.0);
        s->mu_max[i] = ABS_R(0.0);
        s->mu_ref[i] = ABS_R(0.0);
        s->peak_slip[i] = p->search_initial_slip;
        s->search_hold_ticks[i] = 0u;
        s->nominal_slip_scale[i] = ABS_R(0.0);
        s->nominal_mu_scale[i] = ABS_R(1.0);
        target = s->target_slip[i];
    } else if (speed_mps < p->search_min_speed_mps) {
        /* slow: hold the best target found (a dither step locks a wheel in a few ms) */
        s->target_slip[i] = s->peak_slip[i];
        target = s->peak_slip[i];
    } else {
        target = s->target_slip[i];
        if ((ABS_R(-1.0) <= mu) && (mu <= ABS_R(3.0))) { /* false for NaN: the search holds */
            real_t err;
            s->mu_filt[i] = s->mu_filt[i] + ((mu - s->mu_filt[i]) * d->mu_k);
            err = slip - target;
            if (err < ABS_R(0.0)) {
                err = -err;
            }
            if (err <= ((p->search_track_ratio * target) + ABS_R(0.01))) {
                const real_t mf = s->mu_filt[i];
                real_t drop = p->search_drop_ratio * s->mu_max[i];
                real_t jump = p->search_jump_ratio * s->mu_ref[i];
                if (drop < p->search_drop_min) {
                    drop = p->search_drop_min;
                }
                if (jump < p->search_jump_min) {
                    jump = p->search_jump_min;
                }
                if ((s->search_dir[i] < ABS_R(0.0)) && (mf > (s->mu_ref[i] + jump))) {
                    /* going down, friction rose beyond the curve's own rise past its peak: grippier road; the
                     * search restarts as at a stop's start (also during the hold: mu_ref is the level at the
                     * reversal, which the change itself may have caused) */
                    s->search_dir[i] = ABS_R(1.0);
                    s->mu_max[i] = mf;
                    s->search_hold_ticks[i] = 0u;
                    if (target < p->search_initial_slip) {
                        target = p->search_initial_slip;
                        s->peak_slip[i] = target;
                    }
                } else if (s->search_hold_ticks[i] < d->search_hold_ticks) {
                    s->mu_max[i] = mf;
                    if (s->search_dir[i] > ABS_R(0.0)) { /* going up: the jump reference is the hold's end */
                        s->mu_ref[i] = mf;
                    }
                    s->peak_slip[i] = target;
                } else if (mf > s->mu_max[i]) {
                    s->mu_max[i] = mf;
                    s->peak_slip[i] = target;
                } else if (mf < (s->mu_max[i] - drop)) {
                    s->search_dir[i] = -s->search_dir[i];
                    s->mu_max[i] = mf;
                    s->mu_ref[i] = mf;
                    s->search_hold_ticks[i] = 0u;
                } else {
                    /* keep going */
                }
                target = target + ((d->search_k * s->search_dir[i]) * target);
                if (target > p->search_max_slip) {
                    target = p->search_max_slip;
                } else if (target < p->search_min_slip) {
                    target = p->search_min_slip;
                } else {
                    /* inside the search range */
                }
                s->target_slip[i] = target;
            }
        }
        if (s->search_hold_ticks[i] < d->search_hold_ticks) {
            s->search_hold_ticks[i] = s->search_hold_ticks[i] + 1u;
        }
        /* the level only after the hold: before it mu_max is the lagging estimate of a force still building */
        s->nominal_slip_scale[i] = p->road.target_slip / s->peak_slip[i];
        if ((s->search_hold_ticks[i] >= d->search_hold_ticks) && (s->mu_max[i] > p->search_mu_min)) {
            s->nominal_mu_scale[i] = s->mu_max[i] * d->inv_road_mu_peak;
        }
    }
    return target;
}

/* Bumpless change of wheel i's nominal curve from (k_slip, k_mu) to the one in s: the observer's residual
 * torque takes the difference at the present slip, so its tyre torque (and the slip-rate estimate) does not
 * jump; not for an implausible slip (NaN, a wheel-speed fault), which the residual would keep for good. */
static void carry_curve_change(const abs_core_params_t *p, abs_core_state_t *s, uint32_t i, real_t slip,
                               real_t normal_load_n, real_t k_slip, real_t k_mu)
{
    if ((ABS_R(-1.0) <= slip) && (slip <= ABS_R(1.0))) {
        road_exp_t memo;
        real_t before;
        real_t after;
        memo.arg = (real_t)NAN;
        memo.value = ABS_R(0.0);
        before = scaled_mu(p, k_slip, k_mu, slip, &memo);
        after = scaled_mu(p, s->nominal_slip_scale[i], s->nominal_mu_scale[i], slip, &memo);
        s->torque_hat_nm[i] =
            s->torque_hat_nm[i] + ((p->plant.wheel_radius_m * (before - after)) * normal_load_n);
    }
}

/* Slip target of wheel i in adaptive mode (estimator.peak_search): the search, and a bumpless move of the
 * nominal curve's level it sets. */
static real_t peak_search(const abs_core_params_t *p, abs_core_state_t *s, uint32_t i, real_t slip, real_t mu,
                          real_t speed_mps, real_t normal_load_n)
{
    const real_t k_slip = s->nominal_slip_scale[i];
    const real_t k_mu = s->nominal_mu_scale[i];
    const real_t target = search(p, s, i, slip, mu, speed_mps);
    /* where the level moves (not the peak's slip alone: carrying those steps dithered the snow peak estimate);
     * only the search's own curves: not its first of a stop (it replaces the calibrated one at a slip near 0,
     * where both vanish), nor the calibrated curve's return when ABS ends */
    if ((s->nominal_mu_scale[i] != k_mu) && (k_slip != ABS_R(0.0)) && (s->nominal_slip_scale[i] != ABS_R(0.0))) {
        carry_curve_change(p, s, i, slip, normal_load_n, k_slip, k_mu);
    }
    return target;
}

/* Estimate of the valve's steady-state pressure error vs the nominal model (eq. 12), in Pa. */
static real_t valve_model_error(const abs_core_params_t *p, abs_core_state_t *s, uint32_t i, real_t pressure_pa)
{
    const abs_core_plant_t *n = &p->plant;
    const abs_core_derived_t *d = &p->derived;
    if ((s->abs_active[i] != 0u) && (s->modulated_prev[i] != 0u)) {
        real_t tgt = ((n->valve_gain_pa_per_v * s->voltage_v[i]) + (n->eta_b * s->master_prev_pa)) +
                     n->valve_offset_pa;
        real_t pred;
        real_t sample;
        const real_t bound = p->valve_error_max_pa;
        if (tgt < ABS_R(0.0)) {
            tgt = ABS_R(0.0);
        }
        pred = tgt + ((s->pressure_prev_pa[i] - tgt) * d->decay);
        sample = (pressure_pa - pred) * d->inv_one_minus_decay;
        if (sample > bound) {
            sample = bound;
        } else if (sample < -bound) {
            sample = -bound;
        } else {
            /* within the bound */
        }
        s->valve_error_pa[i] = s->valve_error_pa[i] + ((sample - s->valve_error_pa[i]) * d->valve_k);
    }
    s->pressure_prev_pa[i] = pressure_pa;
    return s->valve_error_pa[i];
}

/* ------------------------------------------------------------------------------------------------ */
/* smc.py                                                                                             */
/* ------------------------------------------------------------------------------------------------ */

/* Saturation function replacing sgn (paper, after eq. 31). */
static real_t sat(real_t x)
{
    real_t y = x;
    if (x > ABS_R(1.0)) {
        y = ABS_R(1.0);
    } else if (x < ABS_R(-1.0)) {
        y = ABS_R(-1.0);
    } else {
        /* linear inside the boundary layer */
    }
    return y;
}

/* Nominal g of eq. 25 in 1/(V*s^2). */
static real_t control_gain(const abs_core_params_t *p, real_t speed_mps)
{
    return p->derived.gain_num / speed_mps;
}

/* Nominal f of eq. 25 in 1/s^2 (a_x constant over the step, eq. 24), valve error added to P_off. */
static real_t drift_term(const abs_core_params_t *p, real_t speed_mps, real_t ax_mps2, real_t slip_rate,
                         real_t normal_load_n, real_t pressure_pa, real_t master_pressure_pa, real_t valve_error_pa,
                         real_t dmu_dslip)
{
    const abs_core_plant_t *n = &p->plant;
    const abs_core_derived_t *d = &p->derived;
    const real_t p_off = ((n->eta_b * master_pressure_pa) + n->valve_offset_pa) + valve_error_pa;
    return ((-((ABS_R(2.0) * ax_mps2) + ((d->f_load * normal_load_n) * dmu_dslip)) *
             slip_rate) +
            (d->f_pressure * (p_off - pressure_pa))) /
           speed_mps;
}

/* Sliding variable s = C*e1 + e2 (eq. 26), in 1/s. */
static real_t surface(const abs_core_params_t *p, real_t slip, real_t slip_rate, real_t target_slip)
{
    return (p->c_lambda_per_s * (slip - target_slip)) + slip_rate;
}

/* Phi in 1/s: constant, or widened as knee/V (at most boundary_layer_max_factor) below the knee. */
static real_t boundary_layer(const abs_core_params_t *p, real_t speed_mps)
{
    real_t phi = p->boundary_layer_per_s;
    if (speed_mps < p->boundary_layer_knee_mps) {
        real_t factor = p->boundary_layer_knee_mps / speed_mps;
        if (factor > p->boundary_layer_max_factor) {
            factor = p->boundary_layer_max_factor;
        }
        phi = phi * factor;
    }
    return phi;
}

/* Unlimited voltage command of eq. 32 (or its discrete-time realisation), in V. */
static real_t smc_voltage(const abs_core_params_t *p, real_t s, real_t slip_rate, real_t f, real_t g, real_t phi)
{
    const real_t x = sat(s / phi);
    const real_t feedback = ((p->c_lambda_per_s * slip_rate) + (p->k_lambda_per_s2 * x)) * p->derived.reach_scale;
    real_t v = ABS_R(0.0);
    if (g > ABS_R(1.0e-9)) { /* g > 0 for any plausible V; false for NaN */
        v = (-f - feedback) / g;
    }
    return v;
}

/* ------------------------------------------------------------------------------------------------ */
/* step.py                                                                                            */
/* ------------------------------------------------------------------------------------------------ */

/* Arm ABS on the braking edge above abs_on_speed_mps (adaptive mode: adaptive_on_speed_mps); disarm on
 * release or below abs_off_speed_mps. */
static void activation(const abs_core_params_t *p, abs_core_state_t *s, const abs_core_inputs_t *in,
                       real_t speed_mps)
{
    const uint8_t pedal =
        ((in->pedal_pressed != 0u) || ((in->master_valid != 0u) && (in->master_pressure_pa > p->brake_on_pressure_pa)))
            ? 1u
            : 0u;
    const real_t on_speed = (p->derived.adaptive != 0u) ? p->adaptive_on_speed_mps : p->abs_on_speed_mps;
    if ((pedal != 0u) && (s->braking == 0u) && (speed_mps > on_speed)) {
        s->armed = 1u;
    }
    if ((pedal == 0u) || (speed_mps < p->abs_off_speed_mps)) {
        s->armed = 0u;
    }
    s->braking = pedal;
}

/* Per wheel: clear the hand-back when disarmed; resume ABS when conventional pressure locks the wheel. */
static void hand_back(abs_core_state_t *s, uint32_t i, real_t slip, real_t target_slip)
{
    if (s->armed == 0u) {
        s->handed_back[i] = 0u;
        s->underbrake_ticks[i] = 0u;
    } else if ((s->handed_back[i] != 0u) && (slip > target_slip)) {
        s->handed_back[i] = 0u;
    } else {
        /* keep */
    }
}

/* Under-braking watchdog of an active wheel: returns 0 when it hands the wheel back this period. */
static uint8_t underbrake_watchdog(const abs_core_params_t *p, abs_core_state_t *s, uint32_t i, real_t slip,
                                   real_t target_slip, real_t pressure_pa, real_t driver_share_pa)
{
    uint8_t active = 1u;
    /* the low-speed re-apply (lock_release) holds a learned pressure on purpose, in a loop on the measured
     * pressure: not a valve-model error */
    if ((slip < (p->underbrake_slip_ratio * target_slip)) && (pressure_pa < driver_share_pa) &&
        (s->apply_pressure_pa[i] == ABS_R(0.0))) {
        s->underbrake_ticks[i] = s->underbrake_ticks[i] + 1u;
        if (s->underbrake_ticks[i] >= p->derived.underbrake_timeout_ticks) {
            s->handed_back[i] = 1u;
            s->underbrake_ticks[i] = 0u;
            active = 0u;
        }
    } else {
        s->underbrake_ticks[i] = 0u;
    }
    return active;
}

/* Output invariant: finite (NaN -> 0 V), within the voltage limits, slew-limited; stores the command. */
static real_t output_invariant(const abs_core_params_t *p, abs_core_state_t *s, uint32_t i, real_t target_v)
{
    const real_t max_step = p->derived.max_step_v;
    real_t target = target_v;
    real_t v_cmd = s->voltage_v[i];
    if (isnan(target)) {
        target = ABS_R(0.0);
    } else if (target > p->voltage_max_v) {
        target = p->voltage_max_v;
    } else if (target < p->voltage_min_v) {
        target = p->voltage_min_v;
    } else {
        /* within the limits */
    }
    if (target > (v_cmd + max_step)) {
        v_cmd = v_cmd + max_step;
    } else if (target < (v_cmd - max_step)) {
        v_cmd = v_cmd - max_step;
    } else {
        v_cmd = target;
    }
    s->voltage_v[i] = v_cmd;
    return v_cmd;
}

/* The voltage whose eq. 12 steady state is pressure_pa (nominal valve plus its error estimate)
 * (controller/core/step.py, pressure_voltage). */
static real_t pressure_voltage(const abs_core_params_t *p, real_t pressure_pa, real_t master_pa, real_t delta_pa)
{
    const abs_core_plant_t *n = &p->plant;
    return (((pressure_pa - (n->eta_b * master_pa)) - n->valve_offset_pa) - delta_pa) / n->valve_gain_pa_per_v;
}

/* Low-speed pressure mode: the command of wheel i re-applied after a lock release (controller/core/step.py,
 * lowspeed_reapply).  A pressure loop towards s->apply_pressure_pa[i]; the sliding-mode voltage may only lower
 * it while the slip estimate is at or above target, and never below lowspeed_floor_ratio x the lock pressure. */
static real_t lowspeed_reapply(const abs_core_params_t *p, const abs_core_state_t *s, uint32_t i, real_t slip,
                               real_t target_slip, real_t pressure_pa, real_t master_pa, real_t delta_pa,
                               real_t smc_v)
{
    const real_t gain = p->lowspeed_pressure_gain;
    const real_t cmd_pa = pressure_pa + (gain * (s->apply_pressure_pa[i] - pressure_pa));
    const real_t ceiling = pressure_voltage(p, cmd_pa, master_pa, delta_pa);
    real_t command = ceiling;
    if (!((smc_v > ceiling) || (slip < target_slip))) { /* negated as written in Python: NaN-identical */
        const real_t floor_pa = p->lowspeed_floor_ratio * s->lock_pressure_pa[i];
        const real_t floor_v =
            pressure_voltage(p, pressure_pa + (gain * (floor_pa - pressure_pa)), master_pa, delta_pa);
        command = (smc_v < floor_v) ? floor_v : smc_v;
    }
    return command;
}

/* Adaptive mode: the command of active wheel i given its sliding-mode voltage smc_v (controller/core/step.py,
 * lock_release).  A slip estimate release_slip_margin above target releases with voltage_min_v; once the
 * tone-ring reading, falling while no edge arrives, stops falling (an edge: the wheel turns again) the
 * pressure is held (the voltage whose eq. 12 steady state is the measured pressure) until the slip estimate
 * is back under the threshold or the reading falls again.  Below lowspeed_max_speed_mps the release ends in
 * the pressure mode of lowspeed_reapply (re-apply at lowspeed_reapply_ratio x the pressure measured when the
 * release began, rising by derived.lowspeed_ramp_k x it per period); outside it a slip estimate under target
 * holds at least the measured pressure.  In a stop active only below that speed and not released yet, the first
 * period the slip estimate reaches its target enters the same pressure mode (lock pressure = the measured
 * pressure, command lowspeed_entry_ratio x it; s->lowspeed_entered). */
static real_t lock_release(const abs_core_params_t *p, abs_core_state_t *s, uint32_t i, real_t slip,
                           real_t target_slip, real_t w_radps, real_t pressure_pa, real_t master_pa,
                           real_t delta_pa, real_t smc_v, real_t speed_mps)
{
    const uint8_t falling = (w_radps < s->wss_prev_radps[i]) ? 1u : 0u;
    const uint8_t over = (slip > (target_slip + p->release_slip_margin)) ? 1u : 0u;
    const uint8_t low = (speed_mps < p->lowspeed_max_speed_mps) ? 1u : 0u;
    real_t target = smc_v;
    if (low == 0u) {
        s->lowspeed_entered[i] = 1u; /* active above the low-speed range: no entry in this stop */
    }
    if ((s->apply_pressure_pa[i] > ABS_R(0.0)) && ((over != 0u) || (low == 0u))) {
        s->apply_pressure_pa[i] = ABS_R(0.0); /* a new incipient lock (or above the low-speed range) */
    }
    if (over != 0u) {
        if (s->releasing[i] == 0u) {
            s->lock_pressure_pa[i] = pressure_pa; /* the release begins: the pressure that locked the wheel */
        }
        s->releasing[i] = 1u;
        s->lowspeed_entered[i] = 1u;
        if (falling != 0u) {
            s->release_hold[i] = 0u;
        } else if (s->wss_falling[i] != 0u) {
            s->release_hold[i] = 1u;
        } else {
            /* no new information: keep the hold decision */
        }
        target = p->voltage_min_v;
        if (s->release_hold[i] != 0u) {
            target = pressure_voltage(p, pressure_pa, master_pa, delta_pa);
        }
    } else {
        if (low != 0u) {
            if (s->releasing[i] != 0u) { /* the release is over: re-apply by pressure */
                s->apply_pressure_pa[i] = p->lowspeed_reapply_ratio * s->lock_pressure_pa[i];
            } else if ((s->lowspeed_entered[i] == 0u) && (slip >= target_slip)) {
                /* the first apply reaches the target: enter the pressure mode at about the lock pressure */
                s->lowspeed_entered[i] = 1u;
                s->lock_pressure_pa[i] = pressure_pa;
                s->apply_pressure_pa[i] = p->lowspeed_entry_ratio * pressure_pa;
            } else if (s->apply_pressure_pa[i] > ABS_R(0.0)) {
                const real_t rise = p->derived.lowspeed_ramp_k * s->lock_pressure_pa[i];
                s->apply_pressure_pa[i] = s->apply_pressure_pa[i] + rise;
            } else {
                /* not re-applying */
            }
            if (s->apply_pressure_pa[i] > ABS_R(0.0)) {
                target = lowspeed_reapply(p, s, i, slip, target_slip, pressure_pa, master_pa, delta_pa, smc_v);
            } else if (slip < target_slip) {
                /* under target at walking speed: the slip-rate term alone does not release the brake */
                const real_t hold = pressure_voltage(p, pressure_pa, master_pa, delta_pa);
                if (target < hold) {
                    target = hold;
                }
            } else {
                /* at or above target: the sliding-mode voltage */
            }
        }
        s->release_hold[i] = 0u;
        s->releasing[i] = 0u;
    }
    s->wss_falling[i] = falling;
    return target;
}

void abs_core_init(abs_core_state_t *s)
{
    uint32_t i;
    s->speed_ref_mps = ABS_R(0.0);
    s->fastest_filt_mps = ABS_R(0.0);
    s->master_prev_pa = ABS_R(0.0);
    s->initialised = 0u;
    s->braking = 0u;
    s->armed = 0u;
    for (i = 0u; i < WHEELS; i++) {
        s->omega_hat_radps[i] = ABS_R(0.0);
        s->torque_hat_nm[i] = ABS_R(0.0);
        s->voltage_v[i] = ABS_R(0.0);
        s->valve_error_pa[i] = ABS_R(0.0);
        s->pressure_prev_pa[i] = ABS_R(0.0);
        s->force_omega_hat_radps[i] = ABS_R(0.0);
        s->force_torque_hat_nm[i] = ABS_R(0.0);
        s->target_slip[i] = ABS_R(0.0);
        s->search_dir[i] = ABS_R(0.0);
        s->mu_filt[i] = ABS_R(0.0);
        s->mu_max[i] = ABS_R(0.0);
        s->mu_ref[i] = ABS_R(0.0);
        s->peak_slip[i] = ABS_R(0.0);
        s->nominal_slip_scale[i] = ABS_R(0.0);
        s->nominal_mu_scale[i] = ABS_R(0.0);
        s->search_hold_ticks[i] = 0u;
        s->underbrake_ticks[i] = 0u;
        s->handed_back[i] = 0u;
        s->abs_active[i] = 0u;
        s->modulated_prev[i] = 0u;
        s->wss_prev_radps[i] = ABS_R(0.0);
        s->wss_falling[i] = 0u;
        s->release_hold[i] = 0u;
        s->lock_pressure_pa[i] = ABS_R(0.0);
        s->apply_pressure_pa[i] = ABS_R(0.0);
        s->releasing[i] = 0u;
        s->lowspeed_entered[i] = 0u;
        s->wss_now_radps[i] = ABS_R(0.0);
        s->wss_angle_rad[i] = ABS_R(0.0);
        s->wss_edge_offset_s[i] = ABS_R(0.0);
        s->wss_torque_nm[i] = ABS_R(0.0);
        s->wss_edge_ticks[i] = 0u;
        s->wss_edge_state[i] = WSS_EDGE_UNKNOWN;
    }
}

void abs_core_step(const abs_core_params_t *p, abs_core_state_t *s, const abs_core_inputs_t *in,
                   abs_core_outputs_t *out)
{
    const abs_core_plant_t *n = &p->plant;
    const abs_core_derived_t *d = &p->derived;
    real_t ax = (in->accel_valid != 0u) ? in->accel_mps2 : ABS_R(0.0);
    real_t speed;
    real_t fn_front;
    real_t fn_rear;
    real_t v_model;
    real_t g;
    real_t phi;
    real_t p_mc;
    real_t driver_share;
    uint8_t estimate_valve;
    real_t target_rl = ABS_R(0.0); /* rear-left's command, held until rear-right's is known (select-low) */
    road_exp_t road_exps[WHEELS];
    uint32_t i;
    for (i = 0u; i < WHEELS; i++) {
        road_exps[i].arg = (real_t)NAN;
        road_exps[i].value = ABS_R(0.0);
    }
    if (!((-p->max_accel_mps2 <= ax) && (ax <= p->max_accel_mps2))) { /* also catches NaN */
        ax = ABS_R(0.0);
    }
    /* nominal normal loads from the measured deceleration (eqs. 16-17), once per period: the slip
     * observer and the control law both use them */
    fn_front = d->load_k * ((n->g_mps2 * n->l_rear_m) - (ax * n->h_cg_m));
    fn_rear = d->load_k * ((n->g_mps2 * n->l_front_m) + (ax * n->h_cg_m));
    speed = reference_speed(p, s, in, ax);
    slip_and_rate(p, s, in, out, speed, ax, fn_front, fn_rear, road_exps);
    s->initialised = 1u;
    out->speed_estimate_mps = speed;

    activation(p, s, in, speed);
    v_model = (speed > p->min_model_speed_mps) ? speed : p->min_model_speed_mps;
    g = control_gain(p, v_model);
    phi = boundary_layer(p, v_model);
    p_mc = (in->master_valid != 0u) ? in->master_pressure_pa : ABS_R(0.0);
    if (!((ABS_R(0.0) <= p_mc) && (p_mc <= p->max_pressure_pa))) {
        p_mc = ABS_R(0.0);
    }
    estimate_valve = (d->valve_k > ABS_R(0.0)) ? 1u : 0u;
    driver_share = n->eta_b * p_mc;

    for (i = 0u; i < WHEELS; i++) {
        const real_t w = in->wheel_speed_radps[i];
        const real_t pb = in->brake_pressure_pa[i];
        /* non-finite or out-of-range readings make the channel unusable (NaN fails both tests) */
        const uint8_t usable = ((in->wheel_speed_valid[i] != 0u) && (in->pressure_valid[i] != 0u) &&
                                (ABS_R(0.0) <= w) && (w <= d->w_max_radps) && (ABS_R(0.0) <= pb) &&
                                (pb <= p->max_pressure_pa))
                                   ? 1u
                                   : 0u;
        const real_t lam = out->slip[i];
        const real_t lam_dot = out->slip_rate_per_s[i];
        real_t sv;
        real_t delta;
        real_t target;
        real_t tgt = p->road.target_slip;
        uint8_t active;
        /* the slip target: the road's (paper mode) or the peak search's, from last period's activity */
        if (d->adaptive != 0u) {
            tgt = peak_search(p, s, i, lam, out->mu_estimate[i], speed,
                              (i < FRONT_WHEELS) ? fn_front : fn_rear);
        }
        out->target_slip[i] = tgt;
        out->peak_slip_estimate[i] = s->peak_slip[i];
        hand_back(s, i, lam, tgt);
        active = ((usable != 0u) && (s->armed != 0u) && (s->handed_back[i] == 0u)) ? 1u : 0u;
        if (active != 0u) {
            active = underbrake_watchdog(p, s, i, lam, tgt, pb, driver_share);
        }
        s->abs_active[i] = active;
        out->abs_active[i] = active;
        sv = surface(p, lam, lam_dot, tgt);
        out->sliding_surface[i] = sv;
        delta = (estimate_valve != 0u) ? valve_model_error(p, s, i, pb) : ABS_R(0.0);
        s->modulated_prev[i] = active;
        out->modulate[i] = active;
        if (active != 0u) {
            const real_t slope = nominal_dmu_dslip(p, s, i, lam, &road_exps[i]);
            const real_t f = drift_term(p, v_model, ax, lam_dot, (i < FRONT_WHEELS) ? fn_front : fn_rear, pb,
                                        p_mc, delta, slope);
            target = smc_voltage(p, sv, lam_dot, f, g, phi);
            if (d->adaptive != 0u) {
                target = lock_release(p, s, i, lam, tgt, w, pb, p_mc, delta, target, speed);
            }
        } else {
            target = ABS_R(0.0);
            s->release_hold[i] = 0u;
            s->releasing[i] = 0u;
            s->apply_pressure_pa[i] = ABS_R(0.0);
            s->lowspeed_entered[i] = 0u;
        }
        s->wss_prev_radps[i] = w;
        if (p->rear_select_low != 0u) {
            if (i == 2u) {
                target_rl = target;
                continue;
            }
            if (i == 3u) {
                if ((active != 0u) && (s->abs_active[2] != 0u)) {
                    if (target_rl < target) {
                        target = target_rl;
                    } else {
                        target_rl = target;
                    }
                }
                out->voltage_v[2] = output_invariant(p, s, 2u, target_rl);
            }
        }
        out->voltage_v[i] = output_invariant(p, s, i, target);
    }
    s->master_prev_pa = p_mc;
}
