/*
 * abs_batch_loop.c - C port of sim.batch's period for one vehicle (contract in abs_batch_loop.h).
 *
 * The order of the operations is sim/batch.py's (sample, noise, core, figures, plant, locks); numpy's
 * in-place sequences are written out one operation per statement. Per period, each vehicle of the group is
 * sampled, sensed and controlled in turn, then the plant steps the group in lockstep.
 */
#include "sim/c/abs_batch_loop.h"

#include <math.h>

/* Sample, sense, control and the figures at t_k for one vehicle (sim.batch._period up to bp.step);
 * volts / mod get the commands the plant holds over the period. */
static void before_plant(const abs_batch_loop_params_t *lp, const abs_batch_plant_params_t *pp,
                         const abs_core_params_t *cp, const abs_batch_vehicle_t *v, abs_batch_figures_t *fig,
                         abs_core_state_t *state, abs_core_inputs_t *in, abs_core_outputs_t *out,
                         const abs_batch_noise_tables_t *noise, uint32_t period, double t, double p_mc,
                         double volts[ABS_BATCH_N_WHEELS], uint8_t mod[ABS_BATCH_N_WHEELS])
{
    const double r = pp->wheel_radius_m;
    /* sample: ground truth as Plant.sample, slip (eq. 18) and slip rate from the last sub-step */
    const double sp = v->speed_mps;
    const double ax = v->ax_mps2;
    const double v_den = abs_batch_max(sp, pp->slip_speed_eps_mps);
    double slip[ABS_BATCH_N_WHEELS];
    double rate[ABS_BATCH_N_WHEELS];
    for (int i = 0; i < ABS_BATCH_N_WHEELS; i++) {
        slip[i] = (sp - r * v->wheel_speed_radps[i]) / v_den;
        rate[i] = ((1.0 - slip[i]) * ax - r * v->wheel_accel_radps2[i]) / v_den;
    }
    /* sensors: ideal plus white noise */
    if (noise != NULL) {
        const double w_sd = lp->wheel_noise_radps * fig->noise_scale;
        const double p_sd = lp->pressure_noise_pa * fig->noise_scale;
        const double a_sd = lp->accel_noise_mps2 * fig->noise_scale;
        const uint64_t key = (uint64_t)fig->noise_key[0] | ((uint64_t)fig->noise_key[1] << 32);
        double n[ABS_BATCH_NOISE_ROWS];
        abs_batch_noise_period(noise, key, period, n);
        for (int i = 0; i < ABS_BATCH_N_WHEELS; i++) {
            in->wheel_speed_radps[i] = v->wheel_speed_radps[i] + w_sd * n[i];
            in->brake_pressure_pa[i] = v->brake_pressure_pa[i] + p_sd * n[4 + i];
        }
        in->accel_mps2 = ax + a_sd * n[8];
        in->master_pressure_pa = p_mc + p_sd * n[9];
    } else {
        for (int i = 0; i < ABS_BATCH_N_WHEELS; i++) {
            in->wheel_speed_radps[i] = v->wheel_speed_radps[i];
            in->brake_pressure_pa[i] = v->brake_pressure_pa[i];
        }
        in->accel_mps2 = ax;
        in->master_pressure_pa = p_mc;
    }
    for (int i = 0; i < ABS_BATCH_N_WHEELS; i++) {
        in->true_slip_rate_per_s[i] = rate[i];
    }
    in->pedal_pressed = (p_mc > lp->pedal_on_pa) ? 1u : 0u;
    in->true_speed_mps = sp;
    /* the control law: the board's C */
    abs_core_step(cp, state, in, out);
    for (int i = 0; i < ABS_BATCH_N_WHEELS; i++) {
        mod[i] = (out->modulate[i] != 0u) ? 1u : 0u;
        volts[i] = out->voltage_v[i];
    }
    /* figures at t_k: plant_sim.metrics.slip_rms_window / accumulate_slip_error, and the eq. 33 margin */
    if (t >= lp->window_start_s && sp >= lp->window_min_speed_mps) {
        for (int i = 0; i < ABS_BATCH_N_WHEELS; i++) {
            double e = slip[i] - lp->target_slip;
            e = e * e;
            fig->sq_err[i] = fig->sq_err[i] + e;
            if (mod[i] != 0u) {
                double b = fabs(lp->c_lambda_per_s * rate[i]);
                b = b * fig->dg[i];
                b = b + fig->df_v[i] / v_den;
                b = b + lp->eta_per_s2;
                b = b * fig->inv_1_dg[i];
                b = lp->k_eff_per_s2 - b;
                fig->margin_per_s2 = abs_batch_min(fig->margin_per_s2, b);
                fig->modulated = 1u;
            }
        }
        fig->count = fig->count + 1.0;
    }
    /* every command up to and including the period in which the vehicle stops */
    double cmd = fabs(volts[0]);
    for (int i = 1; i < ABS_BATCH_N_WHEELS; i++) {
        cmd = abs_batch_max(cmd, fabs(volts[i]));
    }
    fig->peak_voltage_v = abs_batch_max(fig->peak_voltage_v, cmd);
}

/* longest lock: a wheel standing still while the vehicle is above the hand-back speed */
static void track_locks(const abs_batch_loop_params_t *lp, const abs_batch_vehicle_t *v, abs_batch_figures_t *fig)
{
    const int fast = v->speed_mps > lp->window_min_speed_mps;
    for (int i = 0; i < ABS_BATCH_N_WHEELS; i++) {
        const double locked = (v->wheel_speed_radps[i] <= 0.0 && fast) ? 1.0 : 0.0;
        fig->lock_run[i] = (fig->lock_run[i] + 1.0) * locked;
        fig->lock_max[i] = abs_batch_max(fig->lock_max[i], fig->lock_run[i]);
    }
}

/* deliberate duplicate: the definition of the prototype in abs_batch_loop.h (a C header's nature) */
uint32_t abs_batch_loop_run(const abs_batch_loop_params_t *lp, const abs_batch_plant_params_t *pp,
                            const abs_core_params_t *cp, abs_batch_vehicle_t *const v[ABS_BATCH_LANES],
                            abs_batch_figures_t *const fig[ABS_BATCH_LANES],
                            abs_core_state_t *const state[ABS_BATCH_LANES],
                            abs_core_inputs_t *const in[ABS_BATCH_LANES],
                            abs_core_outputs_t *const out[ABS_BATCH_LANES],
                            uint32_t lanes, const abs_batch_noise_tables_t *noise, uint32_t k0, uint32_t periods,
                            double t0_s)
{
    uint8_t running[ABS_BATCH_LANES];
    uint32_t left = (lanes < (uint32_t)ABS_BATCH_LANES) ? lanes : (uint32_t)ABS_BATCH_LANES;
    for (uint32_t l = 0u; l < (uint32_t)ABS_BATCH_LANES; l++) {
        running[l] = (l < left) ? 1u : 0u;
    }
    const uint32_t n_lanes = left;
    double t = t0_s;
    uint32_t k = 0u;
    while (k < periods && left > 0u) {
        const double p_mc = abs_batch_master_pressure(pp, t);
        double volts[ABS_BATCH_LANES][ABS_BATCH_N_WHEELS];
        uint8_t mod[ABS_BATCH_LANES][ABS_BATCH_N_WHEELS];
        abs_batch_vehicle_t *group[ABS_BATCH_LANES];
        const double *group_volts[ABS_BATCH_LANES];
        const uint8_t *group_mod[ABS_BATCH_LANES];
        uint32_t lane_of[ABS_BATCH_LANES];
        uint32_t m = 0u;
        for (uint32_t l = 0u; l < n_lanes; l++) {
            if (running[l] != 0u) {
                before_plant(lp, pp, cp, v[l], fig[l], state[l], in[l], out[l], noise, k0 + k, t, p_mc, volts[m],
                             mod[m]);
                group[m] = v[l];
                group_volts[m] = volts[m];
                group_mod[m] = mod[m];
                lane_of[m] = l;
                m++;
            }
        }
        for (uint32_t j = m; j < (uint32_t)ABS_BATCH_LANES; j++) { /* unused lanes: never read past `m` */
            group[j] = group[0];
            group_volts[j] = group_volts[0];
            group_mod[j] = group_mod[0];
        }
        uint8_t newly[ABS_BATCH_LANES];
        t = abs_batch_plant_step_lanes(pp, group, m, t, group_volts, group_mod, newly);
        k++;
        for (uint32_t j = 0u; j < m; j++) {
            const uint32_t l = lane_of[j];
            track_locks(lp, v[l], fig[l]);
            if (newly[j] != 0u) {
                running[l] = 0u;
                left--;
            }
        }
    }
    return k;
}
