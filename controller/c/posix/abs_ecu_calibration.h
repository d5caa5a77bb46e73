/*
 * abs_ecu_calibration.h - abs-ecu-c's calibration table. GENERATED, do not edit:
 * python -m tools.board.node (abs-ecu's calibrations, EcuConfig at 1 kHz)
 *
 * ABS_ECU_CALIBRATION[target][road][ideal]: target 0 adaptive / 1 paper (abs-ecu --target), road
 * Road.DRY_ASPHALT .. WET_JENNITE, ideal 0 realistic / 1 ideal sensing; each entry
 * controller.node.EcuConfig(target_mode=...).calibration(road, ideal) (the core's fields through
 * controller.core.backend.param_values, the monitors' through
 * controller.safety.backend.param_values): hexadecimal literals, exact for real_t = double.
 * Include in abs_ecu_node.c only.
 */
#ifndef ABS_ECU_CALIBRATION_H
#define ABS_ECU_CALIBRATION_H

#include "abs_node.h"

#if ABS_CORE_REAL_IS_FLOAT
#error "abs_ecu_calibration.h: the host build of abs-ecu-c is real_t = double"
#endif

static const abs_node_calibration_t ABS_ECU_CALIBRATION[2][3][2] = {
    { /* target adaptive */
        { /* dry_asphalt */
            { /* realistic sensing */
                .core = {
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
                    .search_initial_slip = 0x1.eb851eb851eb8p-4,
                    .search_min_slip = 0x1.47ae147ae147bp-7,
                    .search_max_slip = 0x1.6666666666666p-2,
                    .search_drop_ratio = 0x1.47ae147ae147bp-7,
                    .search_drop_min = 0x1.89374bc6a7efap-9,
                    .search_track_ratio = 0x1.0p-2,
                    .search_mu_min = 0x1.47ae147ae147bp-6,
                    .search_min_speed_mps = 0x1.8p+2,
                    .release_slip_margin = 0x1.999999999999ap-3,
                    .search_jump_ratio = 0x1.999999999999ap-3,
                    .search_jump_min = 0x1.999999999999ap-5,
                    .ideal_sensing = 0u,
                    .rear_select_low = 0u,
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
                        .adaptive = 1u,
                        .mu_k = 0x1.999999999999ap-3,
                        .search_k = 0x1.0624dd2f1a9fcp-8,
                        .search_hold_ticks = 80u,
                        .inv_road_mu_peak = 0x1.01357946240f9p+0,
                    },
                },
                .safety = {
                    0x1.0624dd2f1a9fcp-10, /* period_s */
                    0x1.312dp+25, /* max_pressure_pa */
                    0x1.68p+6, /* max_speed_mps */
                    0x1.ep+4, /* max_accel_mps2 */
                    0x1.77p+10, /* plant.mass_kg */
                    0x1.3333333333333p+0, /* plant.l_front_m */
                    0x1.6666666666666p+0, /* plant.l_rear_m */
                    0x1.199999999999ap-1, /* plant.h_cg_m */
                    0x1.39eb851eb851fp+3, /* plant.g_mps2 */
                    0x1.3333333333333p-2, /* plant.wheel_radius_m */
                    0x1.999999999999ap-1, /* plant.wheel_inertia_kgm2 */
                    0x1.f36a70613c051p-14, /* plant.brake_gain_nm_per_pa */
                    0x1.5f9p+14, /* plant.valve_gain_pa_per_v */
                    0x0.0p+0, /* plant.valve_offset_pa */
                    0x1.0p-1, /* plant.eta_b */
                    0x1.6872b020c49bap-6, /* plant.valve_tau_s */
                    0x1.8p+5, /* wss_teeth */
                },
            },
            { /* ideal sensing */
                .core = {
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
                    .search_initial_slip = 0x1.eb851eb851eb8p-4,
                    .search_min_slip = 0x1.47ae147ae147bp-7,
                    .search_max_slip = 0x1.6666666666666p-2,
                    .search_drop_ratio = 0x1.47ae147ae147bp-7,
                    .search_drop_min = 0x1.89374bc6a7efap-9,
                    .search_track_ratio = 0x1.0p-2,
                    .search_mu_min = 0x1.47ae147ae147bp-6,
                    .search_min_speed_mps = 0x1.8p+2,
                    .release_slip_margin = 0x1.999999999999ap-3,
                    .search_jump_ratio = 0x1.999999999999ap-3,
                    .search_jump_min = 0x1.999999999999ap-5,
                    .ideal_sensing = 1u,
                    .rear_select_low = 0u,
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
                        .age_angle_rad = 0x0.0p+0,
                        .underbrake_timeout_ticks = 250u,
                        .adaptive = 1u,
                        .mu_k = 0x1.999999999999ap-3,
                        .search_k = 0x1.0624dd2f1a9fcp-8,
                        .search_hold_ticks = 80u,
                        .inv_road_mu_peak = 0x1.01357946240f9p+0,
                    },
                },
                .safety = {
                    0x1.0624dd2f1a9fcp-10, /* period_s */
                    0x1.312dp+25, /* max_pressure_pa */
                    0x1.68p+6, /* max_speed_mps */
                    0x1.ep+4, /* max_accel_mps2 */
                    0x1.77p+10, /* plant.mass_kg */
                    0x1.3333333333333p+0, /* plant.l_front_m */
                    0x1.6666666666666p+0, /* plant.l_rear_m */
                    0x1.199999999999ap-1, /* plant.h_cg_m */
                    0x1.39eb851eb851fp+3, /* plant.g_mps2 */
                    0x1.3333333333333p-2, /* plant.wheel_radius_m */
                    0x1.999999999999ap-1, /* plant.wheel_inertia_kgm2 */
                    0x1.f36a70613c051p-14, /* plant.brake_gain_nm_per_pa */
                    0x1.5f9p+14, /* plant.valve_gain_pa_per_v */
                    0x0.0p+0, /* plant.valve_offset_pa */
                    0x1.0p-1, /* plant.eta_b */
                    0x1.6872b020c49bap-6, /* plant.valve_tau_s */
                    0x1.8p+5, /* wss_teeth */
                },
            },
        },
        { /* wet_asphalt */
            { /* realistic sensing */
                .core = {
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
                    .search_initial_slip = 0x1.eb851eb851eb8p-4,
                    .search_min_slip = 0x1.47ae147ae147bp-7,
                    .search_max_slip = 0x1.6666666666666p-2,
                    .search_drop_ratio = 0x1.47ae147ae147bp-7,
                    .search_drop_min = 0x1.89374bc6a7efap-9,
                    .search_track_ratio = 0x1.0p-2,
                    .search_mu_min = 0x1.47ae147ae147bp-6,
                    .search_min_speed_mps = 0x1.8p+2,
                    .release_slip_margin = 0x1.999999999999ap-3,
                    .search_jump_ratio = 0x1.999999999999ap-3,
                    .search_jump_min = 0x1.999999999999ap-5,
                    .ideal_sensing = 0u,
                    .rear_select_low = 0u,
                    .road = {
                        .target_slip = 0x1.999999999999ap-4,
                        .c1 = 0x1.a903aed1ac042p-1,
                        .c2 = 0x1.bacddf3eab9e2p+5,
                        .c3 = 0x1.7350ad5987838p-3,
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
                        .adaptive = 1u,
                        .mu_k = 0x1.999999999999ap-3,
                        .search_k = 0x1.0624dd2f1a9fcp-8,
                        .search_hold_ticks = 80u,
                        .inv_road_mu_peak = 0x1.3c8eb43f7028p+0,
                    },
                },
                .safety = {
                    0x1.0624dd2f1a9fcp-10, /* period_s */
                    0x1.312dp+25, /* max_pressure_pa */
                    0x1.68p+6, /* max_speed_mps */
                    0x1.ep+4, /* max_accel_mps2 */
                    0x1.77p+10, /* plant.mass_kg */
                    0x1.3333333333333p+0, /* plant.l_front_m */
                    0x1.6666666666666p+0, /* plant.l_rear_m */
                    0x1.199999999999ap-1, /* plant.h_cg_m */
                    0x1.39eb851eb851fp+3, /* plant.g_mps2 */
                    0x1.3333333333333p-2, /* plant.wheel_radius_m */
                    0x1.999999999999ap-1, /* plant.wheel_inertia_kgm2 */
                    0x1.f36a70613c051p-14, /* plant.brake_gain_nm_per_pa */
                    0x1.5f9p+14, /* plant.valve_gain_pa_per_v */
                    0x0.0p+0, /* plant.valve_offset_pa */
                    0x1.0p-1, /* plant.eta_b */
                    0x1.6872b020c49bap-6, /* plant.valve_tau_s */
                    0x1.8p+5, /* wss_teeth */
                },
            },
            { /* ideal sensing */
                .core = {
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
                    .search_initial_slip = 0x1.eb851eb851eb8p-4,
                    .search_min_slip = 0x1.47ae147ae147bp-7,
                    .search_max_slip = 0x1.6666666666666p-2,
                    .search_drop_ratio = 0x1.47ae147ae147bp-7,
                    .search_drop_min = 0x1.89374bc6a7efap-9,
                    .search_track_ratio = 0x1.0p-2,
                    .search_mu_min = 0x1.47ae147ae147bp-6,
                    .search_min_speed_mps = 0x1.8p+2,
                    .release_slip_margin = 0x1.999999999999ap-3,
                    .search_jump_ratio = 0x1.999999999999ap-3,
                    .search_jump_min = 0x1.999999999999ap-5,
                    .ideal_sensing = 1u,
                    .rear_select_low = 0u,
                    .road = {
                        .target_slip = 0x1.999999999999ap-4,
                        .c1 = 0x1.a903aed1ac042p-1,
                        .c2 = 0x1.bacddf3eab9e2p+5,
                        .c3 = 0x1.7350ad5987838p-3,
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
                        .age_angle_rad = 0x0.0p+0,
                        .underbrake_timeout_ticks = 250u,
                        .adaptive = 1u,
                        .mu_k = 0x1.999999999999ap-3,
                        .search_k = 0x1.0624dd2f1a9fcp-8,
                        .search_hold_ticks = 80u,
                        .inv_road_mu_peak = 0x1.3c8eb43f7028p+0,
                    },
                },
                .safety = {
                    0x1.0624dd2f1a9fcp-10, /* period_s */
                    0x1.312dp+25, /* max_pressure_pa */
                    0x1.68p+6, /* max_speed_mps */
                    0x1.ep+4, /* max_accel_mps2 */
                    0x1.77p+10, /* plant.mass_kg */
                    0x1.3333333333333p+0, /* plant.l_front_m */
                    0x1.6666666666666p+0, /* plant.l_rear_m */
                    0x1.199999999999ap-1, /* plant.h_cg_m */
                    0x1.39eb851eb851fp+3, /* plant.g_mps2 */
                    0x1.3333333333333p-2, /* plant.wheel_radius_m */
                    0x1.999999999999ap-1, /* plant.wheel_inertia_kgm2 */
                    0x1.f36a70613c051p-14, /* plant.brake_gain_nm_per_pa */
                    0x1.5f9p+14, /* plant.valve_gain_pa_per_v */
                    0x0.0p+0, /* plant.valve_offset_pa */
                    0x1.0p-1, /* plant.eta_b */
                    0x1.6872b020c49bap-6, /* plant.valve_tau_s */
                    0x1.8p+5, /* wss_teeth */
                },
            },
        },
        { /* wet_jennite */
            { /* realistic sensing */
                .core = {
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
                    .search_initial_slip = 0x1.eb851eb851eb8p-4,
                    .search_min_slip = 0x1.47ae147ae147bp-7,
                    .search_max_slip = 0x1.6666666666666p-2,
                    .search_drop_ratio = 0x1.47ae147ae147bp-7,
                    .search_drop_min = 0x1.89374bc6a7efap-9,
                    .search_track_ratio = 0x1.0p-2,
                    .search_mu_min = 0x1.47ae147ae147bp-6,
                    .search_min_speed_mps = 0x1.8p+2,
                    .release_slip_margin = 0x1.999999999999ap-3,
                    .search_jump_ratio = 0x1.999999999999ap-3,
                    .search_jump_min = 0x1.999999999999ap-5,
                    .ideal_sensing = 0u,
                    .rear_select_low = 0u,
                    .road = {
                        .target_slip = 0x1.999999999999ap-5,
                        .c1 = 0x1.744c0d9a9039ap-2,
                        .c2 = 0x1.d6a91357567d4p+6,
                        .c3 = 0x1.e8203cf7f9a17p-4,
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
                        .adaptive = 1u,
                        .mu_k = 0x1.999999999999ap-3,
                        .search_k = 0x1.0624dd2f1a9fcp-8,
                        .search_hold_ticks = 80u,
                        .inv_road_mu_peak = 0x1.66f212aa48a6ap+1,
                    },
                },
                .safety = {
                    0x1.0624dd2f1a9fcp-10, /* period_s */
                    0x1.312dp+25, /* max_pressure_pa */
                    0x1.68p+6, /* max_speed_mps */
                    0x1.ep+4, /* max_accel_mps2 */
                    0x1.77p+10, /* plant.mass_kg */
                    0x1.3333333333333p+0, /* plant.l_front_m */
                    0x1.6666666666666p+0, /* plant.l_rear_m */
                    0x1.199999999999ap-1, /* plant.h_cg_m */
                    0x1.39eb851eb851fp+3, /* plant.g_mps2 */
                    0x1.3333333333333p-2, /* plant.wheel_radius_m */
                    0x1.999999999999ap-1, /* plant.wheel_inertia_kgm2 */
                    0x1.f36a70613c051p-14, /* plant.brake_gain_nm_per_pa */
                    0x1.5f9p+14, /* plant.valve_gain_pa_per_v */
                    0x0.0p+0, /* plant.valve_offset_pa */
                    0x1.0p-1, /* plant.eta_b */
                    0x1.6872b020c49bap-6, /* plant.valve_tau_s */
                    0x1.8p+5, /* wss_teeth */
                },
            },
            { /* ideal sensing */
                .core = {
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
                    .search_initial_slip = 0x1.eb851eb851eb8p-4,
                    .search_min_slip = 0x1.47ae147ae147bp-7,
                    .search_max_slip = 0x1.6666666666666p-2,
                    .search_drop_ratio = 0x1.47ae147ae147bp-7,
                    .search_drop_min = 0x1.89374bc6a7efap-9,
                    .search_track_ratio = 0x1.0p-2,
                    .search_mu_min = 0x1.47ae147ae147bp-6,
                    .search_min_speed_mps = 0x1.8p+2,
                    .release_slip_margin = 0x1.999999999999ap-3,
                    .search_jump_ratio = 0x1.999999999999ap-3,
                    .search_jump_min = 0x1.999999999999ap-5,
                    .ideal_sensing = 1u,
                    .rear_select_low = 0u,
                    .road = {
                        .target_slip = 0x1.999999999999ap-5,
                        .c1 = 0x1.744c0d9a9039ap-2,
                        .c2 = 0x1.d6a91357567d4p+6,
                        .c3 = 0x1.e8203cf7f9a17p-4,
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
                        .age_angle_rad = 0x0.0p+0,
                        .underbrake_timeout_ticks = 250u,
                        .adaptive = 1u,
                        .mu_k = 0x1.999999999999ap-3,
                        .search_k = 0x1.0624dd2f1a9fcp-8,
                        .search_hold_ticks = 80u,
                        .inv_road_mu_peak = 0x1.66f212aa48a6ap+1,
                    },
                },
                .safety = {
                    0x1.0624dd2f1a9fcp-10, /* period_s */
                    0x1.312dp+25, /* max_pressure_pa */
                    0x1.68p+6, /* max_speed_mps */
                    0x1.ep+4, /* max_accel_mps2 */
                    0x1.77p+10, /* plant.mass_kg */
                    0x1.3333333333333p+0, /* plant.l_front_m */
                    0x1.6666666666666p+0, /* plant.l_rear_m */
                    0x1.199999999999ap-1, /* plant.h_cg_m */
                    0x1.39eb851eb851fp+3, /* plant.g_mps2 */
                    0x1.3333333333333p-2, /* plant.wheel_radius_m */
                    0x1.999999999999ap-1, /* plant.wheel_inertia_kgm2 */
                    0x1.f36a70613c051p-14, /* plant.brake_gain_nm_per_pa */
                    0x1.5f9p+14, /* plant.valve_gain_pa_per_v */
                    0x0.0p+0, /* plant.valve_offset_pa */
                    0x1.0p-1, /* plant.eta_b */
                    0x1.6872b020c49bap-6, /* plant.valve_tau_s */
                    0x1.8p+5, /* wss_teeth */
                },
            },
        },
    },
    { /* target paper */
        { /* dry_asphalt */
            { /* realistic sensing */
                .core = {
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
                    .search_initial_slip = 0x1.eb851eb851eb8p-4,
                    .search_min_slip = 0x1.47ae147ae147bp-7,
                    .search_max_slip = 0x1.6666666666666p-2,
                    .search_drop_ratio = 0x1.47ae147ae147bp-7,
                    .search_drop_min = 0x1.89374bc6a7efap-9,
                    .search_track_ratio = 0x1.0p-2,
                    .search_mu_min = 0x1.47ae147ae147bp-6,
                    .search_min_speed_mps = 0x1.8p+2,
                    .release_slip_margin = 0x1.999999999999ap-3,
                    .search_jump_ratio = 0x1.999999999999ap-3,
                    .search_jump_min = 0x1.999999999999ap-5,
                    .ideal_sensing = 0u,
                    .rear_select_low = 0u,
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
                        .adaptive = 0u,
                        .mu_k = 0x1.999999999999ap-3,
                        .search_k = 0x1.0624dd2f1a9fcp-8,
                        .search_hold_ticks = 80u,
                        .inv_road_mu_peak = 0x1.01357946240f9p+0,
                    },
                },
                .safety = {
                    0x1.0624dd2f1a9fcp-10, /* period_s */
                    0x1.312dp+25, /* max_pressure_pa */
                    0x1.68p+6, /* max_speed_mps */
                    0x1.ep+4, /* max_accel_mps2 */
                    0x1.77p+10, /* plant.mass_kg */
                    0x1.3333333333333p+0, /* plant.l_front_m */
                    0x1.6666666666666p+0, /* plant.l_rear_m */
                    0x1.199999999999ap-1, /* plant.h_cg_m */
                    0x1.39eb851eb851fp+3, /* plant.g_mps2 */
                    0x1.3333333333333p-2, /* plant.wheel_radius_m */
                    0x1.999999999999ap-1, /* plant.wheel_inertia_kgm2 */
                    0x1.f36a70613c051p-14, /* plant.brake_gain_nm_per_pa */
                    0x1.5f9p+14, /* plant.valve_gain_pa_per_v */
                    0x0.0p+0, /* plant.valve_offset_pa */
                    0x1.0p-1, /* plant.eta_b */
                    0x1.6872b020c49bap-6, /* plant.valve_tau_s */
                    0x1.8p+5, /* wss_teeth */
                },
            },
            { /* ideal sensing */
                .core = {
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
                    .search_initial_slip = 0x1.eb851eb851eb8p-4,
                    .search_min_slip = 0x1.47ae147ae147bp-7,
                    .search_max_slip = 0x1.6666666666666p-2,
                    .search_drop_ratio = 0x1.47ae147ae147bp-7,
                    .search_drop_min = 0x1.89374bc6a7efap-9,
                    .search_track_ratio = 0x1.0p-2,
                    .search_mu_min = 0x1.47ae147ae147bp-6,
                    .search_min_speed_mps = 0x1.8p+2,
                    .release_slip_margin = 0x1.999999999999ap-3,
                    .search_jump_ratio = 0x1.999999999999ap-3,
                    .search_jump_min = 0x1.999999999999ap-5,
                    .ideal_sensing = 1u,
                    .rear_select_low = 0u,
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
                        .age_angle_rad = 0x0.0p+0,
                        .underbrake_timeout_ticks = 250u,
                        .adaptive = 0u,
                        .mu_k = 0x1.999999999999ap-3,
                        .search_k = 0x1.0624dd2f1a9fcp-8,
                        .search_hold_ticks = 80u,
                        .inv_road_mu_peak = 0x1.01357946240f9p+0,
                    },
                },
                .safety = {
                    0x1.0624dd2f1a9fcp-10, /* period_s */
                    0x1.312dp+25, /* max_pressure_pa */
                    0x1.68p+6, /* max_speed_mps */
                    0x1.ep+4, /* max_accel_mps2 */
                    0x1.77p+10, /* plant.mass_kg */
                    0x1.3333333333333p+0, /* plant.l_front_m */
                    0x1.6666666666666p+0, /* plant.l_rear_m */
                    0x1.199999999999ap-1, /* plant.h_cg_m */
                    0x1.39eb851eb851fp+3, /* plant.g_mps2 */
                    0x1.3333333333333p-2, /* plant.wheel_radius_m */
                    0x1.999999999999ap-1, /* plant.wheel_inertia_kgm2 */
                    0x1.f36a70613c051p-14, /* plant.brake_gain_nm_per_pa */
                    0x1.5f9p+14, /* plant.valve_gain_pa_per_v */
                    0x0.0p+0, /* plant.valve_offset_pa */
                    0x1.0p-1, /* plant.eta_b */
                    0x1.6872b020c49bap-6, /* plant.valve_tau_s */
                    0x1.8p+5, /* wss_teeth */
                },
            },
        },
        { /* wet_asphalt */
            { /* realistic sensing */
                .core = {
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
                    .search_initial_slip = 0x1.eb851eb851eb8p-4,
                    .search_min_slip = 0x1.47ae147ae147bp-7,
                    .search_max_slip = 0x1.6666666666666p-2,
                    .search_drop_ratio = 0x1.47ae147ae147bp-7,
                    .search_drop_min = 0x1.89374bc6a7efap-9,
                    .search_track_ratio = 0x1.0p-2,
                    .search_mu_min = 0x1.47ae147ae147bp-6,
                    .search_min_speed_mps = 0x1.8p+2,
                    .release_slip_margin = 0x1.999999999999ap-3,
                    .search_jump_ratio = 0x1.999999999999ap-3,
                    .search_jump_min = 0x1.999999999999ap-5,
                    .ideal_sensing = 0u,
                    .rear_select_low = 0u,
                    .road = {
                        .target_slip = 0x1.999999999999ap-4,
                        .c1 = 0x1.a903aed1ac042p-1,
                        .c2 = 0x1.bacddf3eab9e2p+5,
                        .c3 = 0x1.7350ad5987838p-3,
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
                        .adaptive = 0u,
                        .mu_k = 0x1.999999999999ap-3,
                        .search_k = 0x1.0624dd2f1a9fcp-8,
                        .search_hold_ticks = 80u,
                        .inv_road_mu_peak = 0x1.3c8eb43f7028p+0,
                    },
                },
                .safety = {
                    0x1.0624dd2f1a9fcp-10, /* period_s */
                    0x1.312dp+25, /* max_pressure_pa */
                    0x1.68p+6, /* max_speed_mps */
                    0x1.ep+4, /* max_accel_mps2 */
                    0x1.77p+10, /* plant.mass_kg */
                    0x1.3333333333333p+0, /* plant.l_front_m */
                    0x1.6666666666666p+0, /* plant.l_rear_m */
                    0x1.199999999999ap-1, /* plant.h_cg_m */
                    0x1.39eb851eb851fp+3, /* plant.g_mps2 */
                    0x1.3333333333333p-2, /* plant.wheel_radius_m */
                    0x1.999999999999ap-1, /* plant.wheel_inertia_kgm2 */
                    0x1.f36a70613c051p-14, /* plant.brake_gain_nm_per_pa */
                    0x1.5f9p+14, /* plant.valve_gain_pa_per_v */
                    0x0.0p+0, /* plant.valve_offset_pa */
                    0x1.0p-1, /* plant.eta_b */
                    0x1.6872b020c49bap-6, /* plant.valve_tau_s */
                    0x1.8p+5, /* wss_teeth */
                },
            },
            { /* ideal sensing */
                .core = {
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
                    .search_initial_slip = 0x1.eb851eb851eb8p-4,
                    .search_min_slip = 0x1.47ae147ae147bp-7,
                    .search_max_slip = 0x1.6666666666666p-2,
                    .search_drop_ratio = 0x1.47ae147ae147bp-7,
                    .search_drop_min = 0x1.89374bc6a7efap-9,
                    .search_track_ratio = 0x1.0p-2,
                    .search_mu_min = 0x1.47ae147ae147bp-6,
                    .search_min_speed_mps = 0x1.8p+2,
                    .release_slip_margin = 0x1.999999999999ap-3,
                    .search_jump_ratio = 0x1.999999999999ap-3,
                    .search_jump_min = 0x1.999999999999ap-5,
                    .ideal_sensing = 1u,
                    .rear_select_low = 0u,
                    .road = {
                        .target_slip = 0x1.999999999999ap-4,
                        .c1 = 0x1.a903aed1ac042p-1,
                        .c2 = 0x1.bacddf3eab9e2p+5,
                        .c3 = 0x1.7350ad5987838p-3,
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
                        .age_angle_rad = 0x0.0p+0,
                        .underbrake_timeout_ticks = 250u,
                        .adaptive = 0u,
                        .mu_k = 0x1.999999999999ap-3,
                        .search_k = 0x1.0624dd2f1a9fcp-8,
                        .search_hold_ticks = 80u,
                        .inv_road_mu_peak = 0x1.3c8eb43f7028p+0,
                    },
                },
                .safety = {
                    0x1.0624dd2f1a9fcp-10, /* period_s */
                    0x1.312dp+25, /* max_pressure_pa */
                    0x1.68p+6, /* max_speed_mps */
                    0x1.ep+4, /* max_accel_mps2 */
                    0x1.77p+10, /* plant.mass_kg */
                    0x1.3333333333333p+0, /* plant.l_front_m */
                    0x1.6666666666666p+0, /* plant.l_rear_m */
                    0x1.199999999999ap-1, /* plant.h_cg_m */
                    0x1.39eb851eb851fp+3, /* plant.g_mps2 */
                    0x1.3333333333333p-2, /* plant.wheel_radius_m */
                    0x1.999999999999ap-1, /* plant.wheel_inertia_kgm2 */
                    0x1.f36a70613c051p-14, /* plant.brake_gain_nm_per_pa */
                    0x1.5f9p+14, /* plant.valve_gain_pa_per_v */
                    0x0.0p+0, /* plant.valve_offset_pa */
                    0x1.0p-1, /* plant.eta_b */
                    0x1.6872b020c49bap-6, /* plant.valve_tau_s */
                    0x1.8p+5, /* wss_teeth */
                },
            },
        },
        { /* wet_jennite */
            { /* realistic sensing */
                .core = {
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
                    .search_initial_slip = 0x1.eb851eb851eb8p-4,
                    .search_min_slip = 0x1.47ae147ae147bp-7,
                    .search_max_slip = 0x1.6666666666666p-2,
                    .search_drop_ratio = 0x1.47ae147ae147bp-7,
                    .search_drop_min = 0x1.89374bc6a7efap-9,
                    .search_track_ratio = 0x1.0p-2,
                    .search_mu_min = 0x1.47ae147ae147bp-6,
                    .search_min_speed_mps = 0x1.8p+2,
                    .release_slip_margin = 0x1.999999999999ap-3,
                    .search_jump_ratio = 0x1.999999999999ap-3,
                    .search_jump_min = 0x1.999999999999ap-5,
                    .ideal_sensing = 0u,
                    .rear_select_low = 0u,
                    .road = {
                        .target_slip = 0x1.999999999999ap-5,
                        .c1 = 0x1.744c0d9a9039ap-2,
                        .c2 = 0x1.d6a91357567d4p+6,
                        .c3 = 0x1.e8203cf7f9a17p-4,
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
                        .adaptive = 0u,
                        .mu_k = 0x1.999999999999ap-3,
                        .search_k = 0x1.0624dd2f1a9fcp-8,
                        .search_hold_ticks = 80u,
                        .inv_road_mu_peak = 0x1.66f212aa48a6ap+1,
                    },
                },
                .safety = {
                    0x1.0624dd2f1a9fcp-10, /* period_s */
                    0x1.312dp+25, /* max_pressure_pa */
                    0x1.68p+6, /* max_speed_mps */
                    0x1.ep+4, /* max_accel_mps2 */
                    0x1.77p+10, /* plant.mass_kg */
                    0x1.3333333333333p+0, /* plant.l_front_m */
                    0x1.6666666666666p+0, /* plant.l_rear_m */
                    0x1.199999999999ap-1, /* plant.h_cg_m */
                    0x1.39eb851eb851fp+3, /* plant.g_mps2 */
                    0x1.3333333333333p-2, /* plant.wheel_radius_m */
                    0x1.999999999999ap-1, /* plant.wheel_inertia_kgm2 */
                    0x1.f36a70613c051p-14, /* plant.brake_gain_nm_per_pa */
                    0x1.5f9p+14, /* plant.valve_gain_pa_per_v */
                    0x0.0p+0, /* plant.valve_offset_pa */
                    0x1.0p-1, /* plant.eta_b */
                    0x1.6872b020c49bap-6, /* plant.valve_tau_s */
                    0x1.8p+5, /* wss_teeth */
                },
            },
            { /* ideal sensing */
                .core = {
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
                    .search_initial_slip = 0x1.eb851eb851eb8p-4,
                    .search_min_slip = 0x1.47ae147ae147bp-7,
                    .search_max_slip = 0x1.6666666666666p-2,
                    .search_drop_ratio = 0x1.47ae147ae147bp-7,
                    .search_drop_min = 0x1.89374bc6a7efap-9,
                    .search_track_ratio = 0x1.0p-2,
                    .search_mu_min = 0x1.47ae147ae147bp-6,
                    .search_min_speed_mps = 0x1.8p+2,
                    .release_slip_margin = 0x1.999999999999ap-3,
                    .search_jump_ratio = 0x1.999999999999ap-3,
                    .search_jump_min = 0x1.999999999999ap-5,
                    .ideal_sensing = 1u,
                    .rear_select_low = 0u,
                    .road = {
                        .target_slip = 0x1.999999999999ap-5,
                        .c1 = 0x1.744c0d9a9039ap-2,
                        .c2 = 0x1.d6a91357567d4p+6,
                        .c3 = 0x1.e8203cf7f9a17p-4,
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
                        .age_angle_rad = 0x0.0p+0,
                        .underbrake_timeout_ticks = 250u,
                        .adaptive = 0u,
                        .mu_k = 0x1.999999999999ap-3,
                        .search_k = 0x1.0624dd2f1a9fcp-8,
                        .search_hold_ticks = 80u,
                        .inv_road_mu_peak = 0x1.66f212aa48a6ap+1,
                    },
                },
                .safety = {
                    0x1.0624dd2f1a9fcp-10, /* period_s */
                    0x1.312dp+25, /* max_pressure_pa */
                    0x1.68p+6, /* max_speed_mps */
                    0x1.ep+4, /* max_accel_mps2 */
                    0x1.77p+10, /* plant.mass_kg */
                    0x1.3333333333333p+0, /* plant.l_front_m */
                    0x1.6666666666666p+0, /* plant.l_rear_m */
                    0x1.199999999999ap-1, /* plant.h_cg_m */
                    0x1.39eb851eb851fp+3, /* plant.g_mps2 */
                    0x1.3333333333333p-2, /* plant.wheel_radius_m */
                    0x1.999999999999ap-1, /* plant.wheel_inertia_kgm2 */
                    0x1.f36a70613c051p-14, /* plant.brake_gain_nm_per_pa */
                    0x1.5f9p+14, /* plant.valve_gain_pa_per_v */
                    0x0.0p+0, /* plant.valve_offset_pa */
                    0x1.0p-1, /* plant.eta_b */
                    0x1.6872b020c49bap-6, /* plant.valve_tau_s */
                    0x1.8p+5, /* wss_teeth */
                },
            },
        },
    },
};

#endif /* ABS_ECU_CALIBRATION_H */
