/*
 * abs_batch_plant.c - C port of plant_sim/batch.py for one vehicle (contract in abs_batch_plant.h).
 *
 * Each statement names the reference line it ports; the operation order is the reference's (numpy's
 * in-place ops included: `a *= b; a += c` is (a*b)+c), which is what makes the results bit-identical.
 * The step runs ABS_BATCH_LANES vehicles in lockstep, statement by statement (BatchPlant.step's column-wise
 * order, for a few columns at once): same arithmetic per vehicle, more independent work per instruction
 * window.
 */
#include "abs_batch_plant.h"

#include <math.h>

double abs_batch_master_pressure(const abs_batch_plant_params_t *p, double t_s)
{
    if (t_s < p->onset_s) {
        return 0.0;
    }
    if (p->rise_time_s <= 0.0) {
        return p->master_pressure_pa;
    }
    const double x = (t_s - p->onset_s) / p->rise_time_s;
    return p->master_pressure_pa * ((x < 1.0) ? x : 1.0); /* min(1.0, x) */
}

/* burckhardt_mu_and_slope's operations for one slip (the curve's one place in C), in two halves: the
 * exponent's argument, then mu and slope from e = exp(argument) (the plant computes all the exps of a sub-step
 * in one tight loop between them: nothing else is live across those calls, nothing is spilled) */
static inline double burckhardt_arg(double c2, double slip)
{
    const double a = fabs(slip);
    return a * -c2;
}

static inline void burckhardt_from_exp(double c1, double c3, double c1c2, double slip, double e, double *mu,
                                       double *slope)
{
    double a = fabs(slip);
    double m = 1.0 - e;
    m = m * c1;
    a = a * c3;
    m = m - a;
    *mu = copysign(m, slip);
    *slope = e * c1c2 - c3;
}

void abs_batch_burckhardt(const abs_batch_plant_params_t *p, const abs_batch_vehicle_t *v, double slip, double *mu,
                          double *slope)
{
    burckhardt_from_exp(v->c1, v->c3, v->c1c2, slip, exp(burckhardt_arg(p->c2, slip)), mu, slope);
}

/* The plant's sub-steps for `lanes` vehicles in lockstep (they share the clock): each statement of
 * BatchPlant.step, in its order, for every lane before the next statement. A lane's arithmetic is exactly the
 * one-vehicle sequence (the reference's column j), so the results do not depend on the grouping; the
 * interleaving gives the processor ABS_BATCH_LANES independent dependency chains (divisions, exp) to overlap.
 * Lanes past `lanes` compute on a copy of lane 0 and are not stored. */
double abs_batch_plant_step_lanes(const abs_batch_plant_params_t *p, abs_batch_vehicle_t *const v[ABS_BATCH_LANES],
                                  uint32_t lanes, double t_s, const double *const voltage_v[ABS_BATCH_LANES],
                                  const uint8_t *const modulate[ABS_BATCH_LANES], uint8_t newly[ABS_BATCH_LANES])
{
    enum { L = ABS_BATCH_LANES, W = ABS_BATCH_N_WHEELS };
    const double r = p->wheel_radius_m;
    const double inertia = p->wheel_inertia_kgm2;
    const double h = p->h_s;
    const double jac_k = -r * r;
    const double brake_k = p->brake_gain_nm_per_pa * 0.5;
    double cmd[L][W], decay[L][W], volts[L][W], pres[L][W], omega[L][W], acc[L][W];
    double gain[L][W], off[L][W];
    double mass[L], h_cg[L], l_front[L], l_rear[L], wb[L], c1[L], c3[L], c1c2[L];
    double sp[L], dist[L], ax_out[L], stop_t[L], stop_d[L];
    uint8_t mod[L][W], stopped[L];
    for (int l = 0; l < L; l++) {
        const uint32_t from = ((uint32_t)l < lanes) ? (uint32_t)l : 0u;
        const abs_batch_vehicle_t *vl = v[from];
        mass[l] = vl->mass_kg;
        h_cg[l] = vl->h_cg_m;
        l_front[l] = vl->l_front_m;
        l_rear[l] = vl->l_rear_m;
        wb[l] = vl->wheelbase_m;
        c1[l] = vl->c1;
        c3[l] = vl->c3;
        c1c2[l] = vl->c1c2;
        sp[l] = vl->speed_mps;
        dist[l] = vl->distance_m;
        ax_out[l] = vl->ax_mps2;
        stop_t[l] = vl->stop_time_s;
        stop_d[l] = vl->stop_distance_m;
        stopped[l] = vl->stopped;
        newly[l] = 0u;
        for (int i = 0; i < W; i++) {
            /* np.clip(voltage_v, min, max) = minimum(maximum(x, min), max) */
            cmd[l][i] = abs_batch_min(abs_batch_max(voltage_v[from][i], p->voltage_min_v), p->voltage_max_v);
            mod[l][i] = (modulate[from][i] != 0u) ? 1u : 0u;
            decay[l][i] = (mod[l][i] != 0u) ? vl->decay_modulate : p->decay_pass_through;
            volts[l][i] = vl->stack_voltage_v[i];
            pres[l][i] = vl->brake_pressure_pa[i];
            omega[l][i] = vl->wheel_speed_radps[i];
            acc[l][i] = vl->wheel_accel_radps2[i];
            gain[l][i] = vl->valve_gain_pa_per_v[i];
            off[l][i] = vl->offset_pa[i];
        }
    }
    /* each wheel's speed before the last sub-step: the acceleration is the last sub-step's, divided once */
    double om_last[L][W];
    double t = t_s;
    for (uint32_t k = 0u; k < p->substeps; k++) {
        /* amplifier: lag towards the clamped command, slew-limited */
        for (int l = 0; l < L; l++) {
            for (int i = 0; i < W; i++) {
                const double vo = volts[l][i];
                double dv = cmd[l][i] - vo;
                dv = dv * p->lag_alpha;
                dv = dv + vo;
                dv = dv - vo;
                dv = abs_batch_min(dv, p->max_dv_v);
                dv = abs_batch_max(dv, -p->max_dv_v);
                volts[l][i] = vo + dv;
            }
        }
        const double p_mc = abs_batch_master_pressure(p, t + h);
        const double mc_part = p->eta_b * p_mc;
        /* pressures, eq. 12 */
        double pres0[L][W];
        for (int l = 0; l < L; l++) {
            for (int i = 0; i < W; i++) {
                pres0[l][i] = pres[l][i];
                double target = gain[l][i] * volts[l][i];
                target = target + (mc_part + off[l][i]);
                target = abs_batch_max(target, 0.0);
                target = (mod[l][i] != 0u) ? target : p_mc;
                double pr = pres0[l][i] - target;
                pr = pr * decay[l][i];
                pres[l][i] = pr + target;
            }
        }
        /* tyre forces (burckhardt_mu_and_slope) */
        double v_den[L];
        double sl[L][W];
        double e[L][W];
        for (int l = 0; l < L; l++) {
            v_den[l] = abs_batch_max(sp[l], p->slip_speed_eps_mps);
            for (int i = 0; i < W; i++) {
                sl[l][i] = (sp[l] - r * omega[l][i]) / v_den[l];
                e[l][i] = burckhardt_arg(p->c2, sl[l][i]);
            }
        }
        for (int l = 0; l < L; l++) {
            for (int i = 0; i < W; i++) {
                e[l][i] = exp(e[l][i]);
            }
        }
        double mu[L][W];
        double slope[L][W];
        for (int l = 0; l < L; l++) {
            for (int i = 0; i < W; i++) {
                burckhardt_from_exp(c1[l], c3[l], c1c2[l], sl[l][i], e[l][i], &mu[l][i], &slope[l][i]);
            }
        }
        /* the load-transfer loop (eqs. 13-17): dynamics.longitudinal_accel, dynamics.normal_loads */
        double ax[L], fn_f[L], fn_r[L];
        for (int l = 0; l < L; l++) {
            const double mu_f = mu[l][0] + mu[l][1];
            const double mu_r = mu[l][2] + mu[l][3];
            const double two_l = 2.0 * wb[l];
            const double drag = p->drag_n_per_mps2 * sp[l] * sp[l] / mass[l];
            const double num = -p->g_mps2 * (mu_f * l_rear[l] + mu_r * l_front[l]) / two_l - drag;
            const double den = 1.0 - h_cg[l] * (mu_f - mu_r) / two_l;
            ax[l] = num / den;
            const double load_k = mass[l] / (2.0 * wb[l]);
            fn_f[l] = load_k * (p->g_mps2 * l_rear[l] - ax[l] * h_cg[l]);
            fn_r[l] = load_k * (p->g_mps2 * l_front[l] + ax[l] * h_cg[l]);
        }
        /* wheels (eq. 19), linearly implicit Euler; static lock of a wheel at rest */
        for (int l = 0; l < L; l++) {
            const double jac_den = inertia * v_den[l];
            for (int i = 0; i < W; i++) {
                const double fn = (i < 2) ? fn_f[l] : fn_r[l];
                const double om = omega[l][i];
                double tyre = r * mu[l][i];
                tyre = tyre * fn;
                double brake = pres0[l][i] + pres[l][i];
                brake = brake * brake_k;
                double wdot = tyre - brake;
                wdot = wdot / inertia;
                double jac = jac_k * fn;
                jac = jac * slope[l][i];
                jac = jac / jac_den;
                jac = abs_batch_min(jac, 0.0);
                jac = jac * -h;
                jac = jac + 1.0;
                double w_new = h * wdot;
                w_new = w_new / jac;
                w_new = w_new + om;
                w_new = abs_batch_max(w_new, 0.0);
                if (om <= 0.0 && brake >= tyre) {
                    w_new = 0.0;
                }
                om_last[l][i] = om;
                omega[l][i] = w_new;
            }
        }
        /* vehicle (eq. 13); the stop is extrapolated at the current deceleration */
        for (int l = 0; l < L; l++) {
            ax_out[l] = ax[l];
            const double v_new = sp[l] + h * ax[l];
            if (v_new <= p->stop_speed_mps && stopped[l] == 0u) {
                const double decel = (ax[l] < -1e-6) ? -ax[l] : 1e-6;
                stop_t[l] = t + sp[l] / decel;
                stop_d[l] = dist[l] + sp[l] * sp[l] / (2.0 * decel);
                stopped[l] = 1u;
                newly[l] = 1u;
            }
            if (stopped[l] == 0u) {
                dist[l] = dist[l] + 0.5 * h * (sp[l] + v_new);
                sp[l] = v_new;
            }
        }
        t = t + h;
    }
    if (p->substeps > 0u) {
        for (int l = 0; l < L; l++) {
            for (int i = 0; i < W; i++) {
                const double dw = omega[l][i] - om_last[l][i];
                acc[l][i] = dw / h;
            }
        }
    }
    for (uint32_t l = 0u; l < lanes; l++) {
        abs_batch_vehicle_t *vl = v[l];
        vl->speed_mps = sp[l];
        vl->distance_m = dist[l];
        vl->ax_mps2 = ax_out[l];
        vl->stop_time_s = stop_t[l];
        vl->stop_distance_m = stop_d[l];
        vl->stopped = stopped[l];
        for (int i = 0; i < W; i++) {
            vl->stack_voltage_v[i] = volts[l][i];
            vl->brake_pressure_pa[i] = pres[l][i];
            vl->wheel_speed_radps[i] = omega[l][i];
            vl->wheel_accel_radps2[i] = acc[l][i];
        }
    }
    return t;
}

double abs_batch_plant_step(const abs_batch_plant_params_t *p, abs_batch_vehicle_t *v, double t_s,
                            const double voltage_v[ABS_BATCH_N_WHEELS], const uint8_t modulate[ABS_BATCH_N_WHEELS],
                            uint8_t *newly)
{
    abs_batch_vehicle_t *lane[ABS_BATCH_LANES];
    const double *volts[ABS_BATCH_LANES];
    const uint8_t *mod[ABS_BATCH_LANES];
    uint8_t got[ABS_BATCH_LANES];
    for (int l = 0; l < ABS_BATCH_LANES; l++) {
        lane[l] = v;
        volts[l] = voltage_v;
        mod[l] = modulate;
    }
    const double t = abs_batch_plant_step_lanes(p, lane, 1u, t_s, volts, mod, got);
    *newly = got[0];
    return t;
}
