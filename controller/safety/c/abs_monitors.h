/*
 * abs_monitors.h - the ECU's plausibility monitors: signal range / SNA, wheel-speed jumps, dropout and
 * spread, the pressure model, stack-voltage tracking, amplifier fault codes and the ECU's own timing
 * (C99).
 *
 * C port of controller/safety/monitors.py (Monitors), function for function. Two kinds of entry points,
 * as in the reference:
 *   - per accepted frame, called by the I/O shell: abs_monitors_wheel_sample() (jump check against the
 *     previous sample), abs_monitors_amp_sample() (measured stack voltage against the recent commands),
 *     and per sent command abs_monitors_command_sent() (the history both compare with);
 *   - per period (1 ms), called by the supervisor (abs_supervisor.h): the abs_monitors_check_*() steps,
 *     which write one raw result per DTC entry into dtcs->raw (1 failing, -1 passing; untouched = not
 *     tested this period).
 *
 * Units: SI with the unit in the name; times int64_t ns on the node's clock. The hold times are integer
 * nanoseconds (the reference compares an integer ns difference with a float constant: 0.3 * 1e9 etc. are
 * exact integers in double, so the integer comparison is the same comparison).
 * State: only the structs passed in; no dynamic memory, no recursion, no clock reads.
 */
#ifndef ABS_MONITORS_H
#define ABS_MONITORS_H

#include <stdint.h>

#include "abs_core.h"
#include "abs_dtc.h"
#include "abs_rx.h"

#ifdef __cplusplus
extern "C" {
#endif

#define ABS_MON_CMD_HISTORY (8u)             /* commands kept for the comparison (transport delay) */
#define ABS_MON_AMP_TRACK_FRAMES (3)         /* consecutive AmpStatus frames (30 ms) */
#define ABS_MON_WSS_ERRATIC_COUNT (3)
#define ABS_MON_DEADLINE_MISSES_IN_A_ROW (5) /* watchdog: the loop is late 5 periods in a row */
#define ABS_MON_WSS_ERRATIC_WINDOW_NS (200000000)  /* WSS_ERRATIC_WINDOW_S = 0.2 s */
#define ABS_MON_WSS_SPREAD_NS (300000000)          /* WSS_SPREAD_S = 0.3 s */
#define ABS_MON_WSS_DROPOUT_NS (200000000)         /* WSS_DROPOUT_S = 0.2 s */
#define ABS_MON_PRS_RESIDUAL_NS (100000000)        /* PRS_RESIDUAL_S = 0.1 s */
#define ABS_MON_PRS_STUCK_NS (100000000)           /* PRS_STUCK_S = 0.1 s */

/* PIEZO_AmpFault codes (dbc.codes.AmpFault); codes above OVER_CURRENT are AMP_DEGRADED. */
#define ABS_AMP_CODE_OPEN (1)
#define ABS_AMP_CODE_SHORT (2)
#define ABS_AMP_CODE_OVER_CURRENT (3)
#define ABS_AMP_CODE_SNA (15)

/*
 * The calibration the monitors read (the fields of controller.core.params.ControllerParams and its
 * NominalPlant they use); on the host filled from Python, the one source of truth.
 */
typedef struct {
    real_t period_s;
    real_t max_pressure_pa;
    real_t max_speed_mps;
    real_t max_accel_mps2;
    real_t mass_kg;
    real_t l_front_m;
    real_t l_rear_m;
    real_t h_cg_m;
    real_t g_mps2;
    real_t wheel_radius_m;
    real_t wheel_inertia_kgm2;
    real_t brake_gain_nm_per_pa;
    real_t valve_gain_pa_per_v;
    real_t valve_offset_pa;
    real_t eta_b;
    real_t valve_tau_s;
    real_t wss_teeth; /* tone-ring teeth (0: none): the age of a low-speed reading (WSS_ERRATIC) */
} abs_safety_params_t;

typedef struct {
    abs_safety_params_t params;
    /* derived by abs_monitors_set_params() */
    real_t wheel_accel_max_radps2;
    real_t wheel_erratic_radps2;
    real_t w_max_radps;
    real_t pitch_rad; /* tone-ring tooth pitch, 2 pi / teeth (0: no tone ring known) */
    real_t a_mod; /* nominal modulator lag, one period (Euler) */
    real_t a_pt;  /* nominal pass-through lag */
    /* per-frame wheel-speed jump check */
    real_t ws_prev[4];
    int64_t ws_prev_ns[4];
    int8_t erratic_n[4];
    int64_t erratic_last_ns[4];
    int8_t erratic_hit[4]; /* latched until evaluated in check_wheel_and_pressure_signals */
    /* time-qualified conditions: when each began (-1: not present) */
    int64_t zero_since_ns[4];
    int64_t fast_since_ns[4];
    int64_t prs_bad_since_ns[4];
    /* nominal pressure model (driven by the measured stack voltage) */
    real_t p_hat[4];
    int8_t p_init;
    /* stuck reading: the nominal model driven by the command, the measurement the band is around, that
     * model's extremes since the band was taken, and since when they differ by more than the swing bound */
    real_t p_cmd[4];
    real_t stk_ref_pa[4];
    real_t stk_lo_pa[4];
    real_t stk_hi_pa[4];
    int64_t stk_since_ns[4];
    /* stack-voltage tracking and the command history it compares with */
    int8_t track_bad[4];
    int8_t track_fail[4];
    real_t cmd_hist[4u * ABS_MON_CMD_HISTORY];
    int8_t cmd_mod[4];
    int32_t cmd_idx;
    /* own timing */
    int64_t dl_prev;
    int64_t dl_run;
    int64_t stalls_prev;
} abs_monitors_t;

/* Start-up state on calibration p. */
void abs_monitors_init(abs_monitors_t *mon, const abs_safety_params_t *p);

/* Take the node's calibration and derive the bounds (start-up, or a calibration switch before it). */
void abs_monitors_set_params(abs_monitors_t *mon, const abs_safety_params_t *p);

/* Per frame (shell): a new accepted, non-SNA wheel-speed sample of wheel (0..3) at now_ns. */
void abs_monitors_wheel_sample(abs_monitors_t *mon, uint32_t wheel, real_t w_radps, int64_t now_ns);

/* Per frame (shell): a new measured stack voltage (PIEZO_AmpStatus; NaN = SNA) of wheel (0..3). */
void abs_monitors_amp_sample(abs_monitors_t *mon, uint32_t wheel, real_t meas_v);

/* Per period (shell): the command that went out (history for the voltage and pressure checks). */
void abs_monitors_command_sent(abs_monitors_t *mon, const real_t voltage_v[4], const int8_t modulate[4]);

/* COM_TIMEOUT once a message was seen; COM_E2E and COM_COUNTER once it had any E2E result. */
void abs_monitors_check_communication(const abs_monitors_t *mon, abs_dtc_memory_t *dtcs, int64_t now_ns,
                                      const abs_rx_checker_t *rx);

/* WSS_SIGNAL, WSS_ERRATIC and PRS_SIGNAL of the wheels whose message is usable; returns 1 when all four
 * wheel speeds are usable and in range (the dropout/spread premise). */
uint8_t abs_monitors_check_wheel_and_pressure_signals(abs_monitors_t *mon, abs_dtc_memory_t *dtcs,
                                                      const abs_rx_status_t *status,
                                                      const abs_core_inputs_t *signals, uint8_t ok_front,
                                                      uint8_t ok_rear, uint8_t ok_pressure);

/* WSS_SPREAD (faster than every other wheel) and WSS_DROPOUT (at zero while the others move). */
void abs_monitors_check_wheel_speeds(abs_monitors_t *mon, abs_dtc_memory_t *dtcs, int64_t now_ns,
                                     const real_t ws[4]);

/* MC_SIGNAL and ACC_SIGNAL (VEH_Sensors usable); returns 1 when the master-cylinder pressure is good. */
uint8_t abs_monitors_check_vehicle_signals(const abs_monitors_t *mon, abs_dtc_memory_t *dtcs,
                                           const abs_rx_status_t *status, const abs_core_inputs_t *signals);

/* PRS_PLAUSIBILITY: measured brake pressure against the nominal valve model (measured stack voltage);
 * PRS_STUCK: while modulating, the model driven by the command swings beyond 20 bar and the reading stays
 * inside a 0.5 bar band for 0.1 s after that (a frozen sensor inside the residual bound). */
void abs_monitors_check_pressure_model(abs_monitors_t *mon, abs_dtc_memory_t *dtcs, int64_t now_ns,
                                       const abs_core_inputs_t *signals);

/* An input of the pressure model is not usable: restart it from the measurement when they are again. */
void abs_monitors_reset_pressure_model(abs_monitors_t *mon);

/* AMP_TRACKING from the per-frame comparison (PIEZO_AmpStatus usable). */
void abs_monitors_check_amplifier_tracking(const abs_monitors_t *mon, abs_dtc_memory_t *dtcs);

/* AMP_OPEN_LOAD, AMP_SHORT, AMP_DEGRADED from the PIEZO_AmpFault codes (message usable). */
void abs_monitors_check_amplifier_faults(const abs_monitors_t *mon, abs_dtc_memory_t *dtcs,
                                         const abs_rx_status_t *status);

/* DEADLINE: 5 late cycles in a row, or (stall_armed) one stall; INTERNAL: an exception was reported. */
void abs_monitors_check_timing(abs_monitors_t *mon, abs_dtc_memory_t *dtcs, int64_t deadline_misses,
                               int64_t stalls, uint8_t stall_armed, uint8_t internal_error);

/* CAN_ERROR_PASSIVE while the own controller is error passive or worse (can_state >= 2: bus-off and
 * recovering have error counters >= 128 too); CAN_BUS_OFF while it is bus-off or recovering (>= 3). */
void abs_monitors_check_can(abs_dtc_memory_t *dtcs, uint8_t can_state);

/* WATCHDOG_RESET while the node runs after a reset by the hardware watchdog (reset_cause 1:
 * ABS_HAL_RESET_WATCHDOG of abs_hal.h, read at start-up); latched, so it holds for the operation cycle. */
void abs_monitors_check_reset(abs_dtc_memory_t *dtcs, uint8_t reset_cause);

#ifdef __cplusplus
}
#endif

#endif /* ABS_MONITORS_H */
