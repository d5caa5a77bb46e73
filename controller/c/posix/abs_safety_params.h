/*
 * abs_safety_params.h - calibration of the monitors, receive timeouts. GENERATED, do not edit:
 * python -m tools.board.node (abs-ecu's calibrations, EcuConfig at 1 kHz)
 *
 * From controller.core.params.ControllerParams through controller.safety.backend.param_values, and
 * the DBC cycle times (controller.safety.rx.timeout_for_cycle_s): hexadecimal literals, exact for
 * real_t = double, rounded to nearest for real_t = float (ABS_CORE_REAL_FLOAT).
 * Include in the one C file that sets up the node (abs_node_board.c).
 */
#ifndef ABS_SAFETY_PARAMS_H
#define ABS_SAFETY_PARAMS_H

#include "abs_monitors.h"
#include "abs_rx.h"

#if ABS_CORE_REAL_IS_FLOAT
static const abs_safety_params_t ABS_SAFETY_PARAMS = {
    0x1.0624dep-10f, /* period_s */
    0x1.312dp+25f, /* max_pressure_pa */
    0x1.68p+6f, /* max_speed_mps */
    0x1.ep+4f, /* max_accel_mps2 */
    0x1.77p+10f, /* plant.mass_kg */
    0x1.333334p+0f, /* plant.l_front_m */
    0x1.666666p+0f, /* plant.l_rear_m */
    0x1.19999ap-1f, /* plant.h_cg_m */
    0x1.39eb86p+3f, /* plant.g_mps2 */
    0x1.333334p-2f, /* plant.wheel_radius_m */
    0x1.99999ap-1f, /* plant.wheel_inertia_kgm2 */
    0x1.f36a7p-14f, /* plant.brake_gain_nm_per_pa */
    0x1.5f9p+14f, /* plant.valve_gain_pa_per_v */
    0x0.0p+0f, /* plant.valve_offset_pa */
    0x1.0p-1f, /* plant.eta_b */
    0x1.6872bp-6f, /* plant.valve_tau_s */
    0x1.8p+5f, /* wss_teeth */
};
#else
static const abs_safety_params_t ABS_SAFETY_PARAMS = {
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
};
#endif

static const int64_t ABS_SAFETY_RX_TIMEOUT_NS[ABS_RX_MAX_SLOTS] = {10000000, 10000000, 10000000, 20000000, 40000000, 40000000, 400000000, 10000000, 10000000};

#endif /* ABS_SAFETY_PARAMS_H */
