/*
 * abs_core_params.h - calibration of the core (abs_core_params_t). GENERATED, do not edit:
 * python -m controller.core.gen_params --road dry_asphalt --sensing realistic --period-s 0.001
 *
 * From controller.core.params.ControllerParams (the one source of truth) through
 * controller.core.backend.param_values: hexadecimal literals, exact for real_t = double,
 * rounded to nearest for real_t = float (ABS_CORE_REAL_FLOAT): the values the host builds hold.
 * Road dry_asphalt, target slip 0.2, realistic sensing, period 1 ms.
 * Include in the one C file that calls abs_core_step().
 */
#ifndef ABS_CORE_PARAMS_H
#define ABS_CORE_PARAMS_H

#include "abs_core.h"

#if ABS_CORE_REAL_IS_FLOAT
static const abs_core_params_t ABS_CORE_PARAMS = {
    .period_s = 0x1.0624dep-10f,
    .c_lambda_per_s = 0x1.f4p+12f,
    .k_lambda_per_s2 = 0x1.388p+14f,
    .boundary_layer_per_s = 0x1.9p+7f,
    .boundary_layer_knee_mps = 0x1.cp+3f,
    .boundary_layer_max_factor = 0x1.0p+2f,
    .voltage_min_v = -0x1.5ep+8f,
    .voltage_max_v = 0x1.5ep+8f,
    .brake_on_pressure_pa = 0x1.e848p+18f,
    .abs_on_speed_mps = 0x1.8p+1f,
    .abs_off_speed_mps = 0x1.0p+0f,
    .underbrake_slip_ratio = 0x1.0p-2f,
    .max_pressure_pa = 0x1.312dp+25f,
    .max_accel_mps2 = 0x1.ep+4f,
    .max_speed_mps = 0x1.68p+6f,
    .min_model_speed_mps = 0x1.0p-1f,
    .valve_error_max_pa = 0x1.6e36p+21f,
    .ideal_sensing = 0u,
    .road = {
        .target_slip = 0x1.99999ap-3f,
        .c1 = 0x1.0f0d4ap+0f,
        .c2 = 0x1.69d2aap+4f,
        .c3 = 0x1.0a3c84p-2f,
    },
    .plant = {
        .wheel_radius_m = 0x1.333334p-2f,
        .g_mps2 = 0x1.39eb86p+3f,
        .l_front_m = 0x1.333334p+0f,
        .l_rear_m = 0x1.666666p+0f,
        .h_cg_m = 0x1.19999ap-1f,
        .brake_gain_nm_per_pa = 0x1.f36a7p-14f,
        .valve_gain_pa_per_v = 0x1.5f9p+14f,
        .valve_offset_pa = 0x0.0p+0f,
        .eta_b = 0x1.0p-1f,
    },
    .derived = {
        .load_k = 0x1.207628p+8f,
        .gain_num = 0x1.6d5412p+5f,
        .f_pressure = 0x1.0a0626p-9f,
        .f_load = 0x1.ccccccp-4f,
        .reach_scale = 0x1.e1e1e2p-5f,
        .max_step_v = 0x1.9p+7f,
        .w_max_radps = 0x1.2cp+8f,
        .decay = 0x1.e93f8ep-1f,
        .inv_one_minus_decay = 0x1.680f84p+4f,
        .valve_k = 0x1.111112p-5f,
        .ref_k = 0x1.99999ap-5f,
        .obs_l1 = 0x1.44p+6f,
        .obs_l2_i = 0x1.95p+10f,
        .inv_inertia = 0x1.4p+0f,
        .age_angle_rad = 0x1.0c1524p-3f,
        .underbrake_timeout_ticks = 250u,
    },
};
#else
static const abs_core_params_t ABS_CORE_PARAMS = {
    .period_s = 0x1.0624dd2f1a9fcp-10,
    .c_lambda_per_s = 0x1.f4p+12,
    .k_lambda_per_s2 = 0x1.388p+14,
    .boundary_layer_per_s = 0x1.9p+7,
    .boundary_layer_knee_mps = 0x1.cp+3,
    .boundary_layer_max_factor = 0x1.0p+2,
    .voltage_min_v = -0x1.5ep+8,
    .voltage_max_v = 0x1.5ep+8,
    .brake_on_pressure_pa = 0x1.e848p+18,
    .abs_on_speed_mps = 0x1.8p+1,
    .abs_off_speed_mps = 0x1.0p+0,
    .underbrake_slip_ratio = 0x1.0p-2,
    .max_pressure_pa = 0x1.312dp+25,
    .max_accel_mps2 = 0x1.ep+4,
    .max_speed_mps = 0x1.68p+6,
    .min_model_speed_mps = 0x1.0p-1,
    .valve_error_max_pa = 0x1.6e36p+21,
    .ideal_sensing = 0u,
    .road = {
        .target_slip = 0x1.999999999999ap-3,
        .c1 = 0x1.0f0d49332162cp+0,
        .c2 = 0x1.69d2a945caf4cp+4,
        .c3 = 0x1.0a3c843998a67p-2,
    },
    .plant = {
        .wheel_radius_m = 0x1.3333333333333p-2,
        .g_mps2 = 0x1.39eb851eb851fp+3,
        .l_front_m = 0x1.3333333333333p+0,
        .l_rear_m = 0x1.6666666666666p+0,
        .h_cg_m = 0x1.199999999999ap-1,
        .brake_gain_nm_per_pa = 0x1.f36a70613c051p-14,
        .valve_gain_pa_per_v = 0x1.5f9p+14,
        .valve_offset_pa = 0x0.0p+0,
        .eta_b = 0x1.0p-1,
    },
    .derived = {
        .load_k = 0x1.2076276276277p+8,
        .gain_num = 0x1.6d54129e4129ep+5,
        .f_pressure = 0x1.0a0626c53f9b7p-9,
        .f_load = 0x1.cccccccccccccp-4,
        .reach_scale = 0x1.e1e1e1e1e1e1ep-5,
        .max_step_v = 0x1.9p+7,
        .w_max_radps = 0x1.2cp+8,
        .decay = 0x1.e93f8eec13d61p-1,
        .inv_one_minus_decay = 0x1.680f83bdf5259p+4,
        .valve_k = 0x1.1111111111111p-5,
        .ref_k = 0x1.999999999999ap-5,
        .obs_l1 = 0x1.44p+6,
        .obs_l2_i = 0x1.95p+10,
        .inv_inertia = 0x1.4p+0,
        .age_angle_rad = 0x1.0c152382d7365p-3,
        .underbrake_timeout_ticks = 250u,
    },
};
#endif

#endif /* ABS_CORE_PARAMS_H */
