/*
 * abs_batch_plant.c - C port of plant_sim/batch.py for one vehicle (contract in abs_batch_plant.h).
 *
 * Each statement names the reference line it ports; the operation order is the reference's (numpy's
 * in-place ops included: `a *= b; a += c` is (a*b)+c), which is what makes the results bit-identical.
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

void abs_batch_burckhardt(const abs_batch_plant_params_t *p, const abs_batch_vehicle_t *v, double slip, double *mu,
                          double *slope)
{
    double a = fabs(slip);
    const double e = exp(a * -p->c2);
    double m = 1.0 - e;
    m = m * v->c1;
    a = a * v->c3;
    m = m - a;
    *mu = copysign(m, slip);
    *slope = e * v->c1c2 - v->c3;
}

double abs_batch_plant_step(const abs_batch_plant_params_t *p, abs_batch_vehicle_t *v, double t_s,
                            const double voltage_v[ABS_BATCH_N_WHEELS], const uint8_t modulate[ABS_BATCH_N_WHEELS],
                            uint8_t *newly)
{
    const double r = p->wheel_radius_m;
    const double inertia = p->wheel_inertia_kgm2;
    const double h = p->h_s;
    const double jac_k = -r * r;
    double cmd[ABS_BATCH_N_WHEELS];
    double decay[ABS_BATCH_N_WHEELS];
    double t = t_s;
    *newly = 0u;
    for (int i = 0; i < ABS_BATCH_N_WHEELS; i++) {
        /* np.clip(voltage_v, min, max) = minimum(maximum(x, min), max) */
        cmd[i] = abs_batch_min(abs_batch_max(voltage_v[i], p->voltage_min_v), p->voltage_max_v);
        decay[i] = (modulate[i] != 0u) ? v->decay_modulate : p->decay_pass_through;
    }
    for (uint32_t k = 0u; k < p->substeps; k++) {
        /* amplifier: lag towards the clamped command, slew-limited */
        for (int i = 0; i < ABS_BATCH_N_WHEELS; i++) {
            const double volts = v->stack_voltage_v[i];
            double dv = cmd[i] - volts;
            dv = dv * p->lag_alpha;
            dv = dv + volts;
            dv = dv - volts;
            dv = abs_batch_min(dv, p->max_dv_v);
            dv = abs_batch_max(dv, -p->max_dv_v);
            v->stack_voltage_v[i] = volts + dv;
        }
        const double p_mc = abs_batch_master_pressure(p, t + h);
        const double mc_part = p->eta_b * p_mc;
        /* pressures, eq. 12 */
        double pres0[ABS_BATCH_N_WHEELS];
        for (int i = 0; i < ABS_BATCH_N_WHEELS; i++) {
            pres0[i] = v->brake_pressure_pa[i];
            double target = v->valve_gain_pa_per_v[i] * v->stack_voltage_v[i];
            target = target + (mc_part + v->offset_pa[i]);
            target = abs_batch_max(target, 0.0);
            target = (modulate[i] != 0u) ? target : p_mc;
            double pres = pres0[i] - target;
            pres = pres * decay[i];
            v->brake_pressure_pa[i] = pres + target;
        }
        /* tyre forces and the load-transfer loop (eqs. 13-17) */
        const double sp = v->speed_mps;
        const double v_den = abs_batch_max(sp, p->slip_speed_eps_mps);
        double mu[ABS_BATCH_N_WHEELS];
        double slope[ABS_BATCH_N_WHEELS];
        for (int i = 0; i < ABS_BATCH_N_WHEELS; i++) {
            const double sl = (sp - r * v->wheel_speed_radps[i]) / v_den;
            abs_batch_burckhardt(p, v, sl, &mu[i], &slope[i]);
        }
        /* dynamics.longitudinal_accel */
        const double mu_f = mu[0] + mu[1];
        const double mu_r = mu[2] + mu[3];
        const double two_l = 2.0 * v->wheelbase_m;
        const double drag = p->drag_n_per_mps2 * sp * sp / v->mass_kg;
        const double num = -p->g_mps2 * (mu_f * v->l_rear_m + mu_r * v->l_front_m) / two_l - drag;
        const double den = 1.0 - v->h_cg_m * (mu_f - mu_r) / two_l;
        const double ax = num / den;
        /* dynamics.normal_loads */
        const double load_k = v->mass_kg / (2.0 * v->wheelbase_m);
        const double fn_f = load_k * (p->g_mps2 * v->l_rear_m - ax * v->h_cg_m);
        const double fn_r = load_k * (p->g_mps2 * v->l_front_m + ax * v->h_cg_m);
        /* wheels (eq. 19), linearly implicit Euler; static lock of a wheel at rest */
        const double brake_k = p->brake_gain_nm_per_pa * 0.5;
        const double jac_den = inertia * v_den;
        for (int i = 0; i < ABS_BATCH_N_WHEELS; i++) {
            const double fn = (i < 2) ? fn_f : fn_r;
            const double omega = v->wheel_speed_radps[i];
            double tyre = r * mu[i];
            tyre = tyre * fn;
            double brake = pres0[i] + v->brake_pressure_pa[i];
            brake = brake * brake_k;
            double wdot = tyre - brake;
            wdot = wdot / inertia;
            double jac = jac_k * fn;
            jac = jac * slope[i];
            jac = jac / jac_den;
            jac = abs_batch_min(jac, 0.0);
            jac = jac * -h;
            jac = jac + 1.0;
            double w_new = h * wdot;
            w_new = w_new / jac;
            w_new = w_new + omega;
            w_new = abs_batch_max(w_new, 0.0);
            if (omega <= 0.0 && brake >= tyre) {
                w_new = 0.0;
            }
            double acc = w_new - omega;
            v->wheel_accel_radps2[i] = acc / h;
            v->wheel_speed_radps[i] = w_new;
        }
        /* vehicle (eq. 13); the stop is extrapolated at the current deceleration */
        v->ax_mps2 = ax;
        const double v_new = sp + h * ax;
        if (v_new <= p->stop_speed_mps && v->stopped == 0u) {
            const double decel = (ax < -1e-6) ? -ax : 1e-6;
            v->stop_time_s = t + sp / decel;
            v->stop_distance_m = v->distance_m + sp * sp / (2.0 * decel);
            v->stopped = 1u;
            *newly = 1u;
        }
        if (v->stopped == 0u) {
            v->distance_m = v->distance_m + 0.5 * h * (sp + v_new);
            v->speed_mps = v_new;
        }
        t = t + h;
    }
    return t;
}
