/*
 * abs_core.h - the ABS wheel-slip controller core for the piezo driver board (C99).
 *
 * C port of the Python package controller.core (the readable reference, kept in step function for function; see
 * docs/porting.md). One call of abs_core_step() is one control period T = params->period_s (1 ms by
 * default): reference speed and slip / slip-rate estimates, activation and hand-back, the under-braking
 * watchdog, the valve-model error estimate, the sliding-mode law (paper eqs. 23-33) and the output
 * invariant (the command is finite, within [voltage_min_v, voltage_max_v] and moves at most
 * slew_rate_vps*T per period, whatever the inputs -- NaN and +-inf included).
 *
 * Who calls it: the board's 1 kHz control task (timer ISR or RTOS task), after the CAN shell has decoded
 * the sensor frames into an abs_core_inputs_t and the supervisor has expressed its decisions in the
 * *_valid flags; the shell then encodes abs_core_outputs_t into ABS_PiezoCmd. The core does no I/O,
 * reads no clock, allocates nothing, has no recursion and no mutable globals: everything it remembers is
 * in the abs_core_state_t passed in.
 *
 * real_t: double unless ABS_CORE_REAL_FLOAT is defined (the board: Cortex-M4F single-precision FPU).
 *   - double build: bit-identical to the Python reference when compiled with -ffp-contract=off (no FMA
 *     contraction, no -ffast-math: the NaN guards depend on IEEE comparisons) and linked against the
 *     libm exp() CPython's math.exp uses (glibc on the host). tests/test_core_backends.py checks every
 *     output and state word for equality, every period.
 *   - float build: uses the project's own abs_core_expf() (abs_expf.c) instead of libm expf(), so a host
 *     float build and the board compute the same bits (glibc and newlib expf differ in the last bit).
 *     Results differ from the double build by rounding; the closed loop absorbs it (stopping distance
 *     within 0.1 %, slip RMS within 5e-4 on the 18 paper runs), open-loop replay does not.
 *
 * Units: SI with the unit in the name (_mps, _radps, _pa, _v, _s, _nm). Wheel order FL, FR, RL, RR.
 * Flags (uint8_t) are 0 or 1; the core treats any nonzero input flag as 1.
 *
 * Build: C99, -O2 -ffp-contract=off (never -ffast-math), warning-clean with -Wall -Wextra -Wconversion
 * -Wdouble-promotion -Wpedantic -Werror in both builds. Sources: abs_core.c (+ abs_expf.c with
 * -DABS_CORE_REAL_FLOAT). The double build needs libm exp() only; the float build no libm at all.
 * Board: -DABS_CORE_REAL_FLOAT -mcpu=cortex-m4 -mthumb -mfpu=fpv4-sp-d16 -mfloat-abi=hard.
 *
 * Each tick on the board (parameters from python -m controller.core.gen_params, a const in flash):
 *
 *     #include "abs_core_params.h"            -- static const abs_core_params_t ABS_CORE_PARAMS
 *     static abs_core_state_t state;          -- abs_core_init(&state) once at start-up
 *     static abs_core_inputs_t in;
 *     static abs_core_outputs_t out;
 *
 *     void control_tick(void)                 -- 1 kHz timer ISR or RTOS task
 *     {
 *         shell_fill_inputs(&in);             -- decoded, E2E-checked, *_valid set by the supervisor
 *         abs_core_step(&ABS_CORE_PARAMS, &state, &in, &out);
 *         shell_send_piezo_cmd(&out);         -- ABS_PiezoCmd: out.voltage_v[i], out.modulate[i]
 *     }
 *
 * In INIT, PASSIVE and FAILSAFE the shell sends the safe command (PASS_THROUGH, voltage slewed to 0 V)
 * instead of out, as controller/io/shell.py does; the core keeps running on the valid flags.
 */
#ifndef ABS_CORE_H
#define ABS_CORE_H

#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

/* deliberate duplicate: each board module selects its own precision (dbc/c/abs_codec.h the same way) */
#ifdef ABS_CORE_REAL_FLOAT
typedef float real_t;
#define ABS_CORE_REAL_IS_FLOAT (1)
#else
typedef double real_t;
#define ABS_CORE_REAL_IS_FLOAT (0)
#endif

#define ABS_CORE_N_WHEELS (4u)

/* Target slip lambda_d (eq. 23) and the nominal Burckhardt curve mu(l) = c1*(1 - exp(-c2*l)) - c3*l. */
typedef struct {
    real_t target_slip;
    real_t c1;
    real_t c2;
    real_t c3;
} abs_core_road_t;

/* Nominal vehicle, brake and valve values the law uses (controller.core.params.NominalPlant). */
typedef struct {
    real_t wheel_radius_m;
    real_t g_mps2;
    real_t l_front_m;
    real_t l_rear_m;
    real_t h_cg_m;
    real_t brake_gain_nm_per_pa; /* K_B */
    real_t valve_gain_pa_per_v;  /* K_v */
    real_t valve_offset_pa;
    real_t eta_b; /* master-cylinder share of the modulator output */
} abs_core_plant_t;

/* Constants folded once from the calibration (controller.core.params.Derived). */
typedef struct {
    real_t load_k;     /* m/(2L), eqs. 16-17 */
    real_t gain_num;   /* R*K_B*K_v/(I*tau): g = gain_num/V (eq. 25) */
    real_t f_pressure; /* R*K_B/(I*tau) */
    real_t f_load;     /* R^2/I */
    real_t reach_scale; /* 1/(1 + alpha*C*T), 1 for the continuous law */
    real_t max_step_v; /* slew limit per period */
    real_t w_max_radps;
    real_t decay; /* exp(-T/tau) */
    real_t inv_one_minus_decay;
    real_t valve_k; /* T/valve_error_filter_s, 0: estimate off */
    real_t ref_k;   /* T/reference_filter_s */
    real_t obs_l1;
    real_t obs_l2_i;
    real_t inv_inertia;
    real_t age_angle_rad;
    uint32_t underbrake_timeout_ticks; /* under-braked periods before a wheel is handed back */
    uint8_t adaptive;          /* 1: target_mode "adaptive" (peak search), 0: "paper" (road.target_slip) */
    real_t mu_k;               /* T/mu_filter_s */
    real_t search_k;           /* T*search_rate_per_s */
    uint32_t search_hold_ticks; /* periods after a start or reversal without maximum or reversal */
    real_t inv_road_mu_peak;   /* 1/mu(road.target_slip) of the calibrated curve */
    real_t lowspeed_ramp_k;    /* T*lowspeed_ramp_per_s: low-speed re-apply rise per period (share of lock) */
    real_t pitch_rad;          /* tone-ring tooth pitch 2*pi/teeth (tone_ring_now) */
    real_t now_max_radps;      /* the model of now runs below this reading: pitch/(2T) */
    uint32_t now_max_ticks;    /* time since the last edge counted up to this many periods (1 s) */
    real_t now_bound_tol_s;    /* a fall is the bound pitch/(t - t_edge) within this of the known edge time */
    real_t now_res_radps;      /* wss_resolution_radps: the bound test's allowance for two rounded readings */
    real_t now_torque_k;       /* now_bound_gain*I/T: torque correction per rad/s of excess over the bound */
    uint8_t now_on;            /* 1: slip from the tone-ring model of now below lowspeed_max_speed_mps */
} abs_core_derived_t;

/*
 * Calibration (controller.core.params.ControllerParams): const, built once. Fill it from Python (the one
 * source of truth) -- on the host through the extension, for the board with the generated header
 * (python -m controller.core.gen_params). Only what the step reads is here.
 */
typedef struct {
    real_t period_s;
    real_t c_lambda_per_s;
    real_t k_lambda_per_s2;
    real_t boundary_layer_per_s;
    real_t boundary_layer_knee_mps;
    real_t boundary_layer_max_factor;
    real_t voltage_min_v;
    real_t voltage_max_v;
    real_t brake_on_pressure_pa;
    real_t abs_on_speed_mps;
    real_t abs_off_speed_mps;
    real_t underbrake_slip_ratio;
    real_t max_pressure_pa;
    real_t max_accel_mps2;
    real_t max_speed_mps;
    real_t min_model_speed_mps;
    real_t valve_error_max_pa;
    real_t search_initial_slip; /* friction-peak search (controller.core.estimator.peak_search) */
    real_t search_min_slip;
    real_t search_max_slip;
    real_t search_drop_ratio;
    real_t search_drop_min;
    real_t search_track_ratio;
    real_t search_mu_min;
    real_t search_min_speed_mps;
    real_t release_slip_margin; /* adaptive mode: slip this far above target -> full release (voltage_min_v) */
    real_t search_jump_ratio; /* peak search: a rise of mu this far above mu_ref going down -> search up */
    real_t search_jump_min;
    real_t adaptive_on_speed_mps;  /* adaptive mode: ABS arms above this speed (abs_on_speed_mps in paper mode) */
    real_t lowspeed_max_speed_mps; /* adaptive mode: low-speed pressure mode below it (lock_release) */
    real_t lowspeed_reapply_ratio; /* re-apply at this share of the lock pressure after a release */
    real_t lowspeed_floor_ratio;   /* the sliding-mode voltage never below this share of the lock pressure */
    real_t lowspeed_pressure_gain; /* pressure loop: eq. 12 steady state at P + gain*(P_cmd - P) */
    real_t lowspeed_entry_ratio;   /* first apply at target slip: pressure mode at this share of the pressure */
    uint8_t ideal_sensing;
    uint8_t rear_select_low; /* both rear wheels get the lower of their two commands (controller/core/step.py) */
    abs_core_road_t road;
    abs_core_plant_t plant;
    abs_core_derived_t derived;
} abs_core_params_t;

/* What the core gets each period (controller.core.types.Inputs), decoded and checked by the shell. */
typedef struct {
    real_t wheel_speed_radps[ABS_CORE_N_WHEELS];
    real_t brake_pressure_pa[ABS_CORE_N_WHEELS];
    real_t stack_voltage_v[ABS_CORE_N_WHEELS]; /* not read by the core: the supervisor's */
    real_t true_slip_rate_per_s[ABS_CORE_N_WHEELS]; /* simulation harness only (ideal sensing) */
    real_t accel_mps2;
    real_t master_pressure_pa;
    real_t true_speed_mps; /* simulation harness only */
    uint8_t wheel_speed_valid[ABS_CORE_N_WHEELS];
    uint8_t pressure_valid[ABS_CORE_N_WHEELS];
    uint8_t accel_valid;
    uint8_t master_valid;
    uint8_t pedal_pressed;
    uint8_t truth_valid;
} abs_core_inputs_t;

/* Controller memory between periods (controller.core.types.State); abs_core_init() zeroes it. */
typedef struct {
    real_t speed_ref_mps;
    real_t fastest_filt_mps;
    real_t master_prev_pa;
    real_t omega_hat_radps[ABS_CORE_N_WHEELS];
    real_t torque_hat_nm[ABS_CORE_N_WHEELS];
    real_t voltage_v[ABS_CORE_N_WHEELS]; /* last command, for the slew limit */
    real_t valve_error_pa[ABS_CORE_N_WHEELS];
    real_t pressure_prev_pa[ABS_CORE_N_WHEELS];
    real_t force_omega_hat_radps[ABS_CORE_N_WHEELS]; /* tyre-force observer without a nominal curve */
    real_t force_torque_hat_nm[ABS_CORE_N_WHEELS];   /* its tyre torque R*F_t estimate */
    real_t target_slip[ABS_CORE_N_WHEELS];  /* peak search: the slip target (0: not started this stop) */
    real_t search_dir[ABS_CORE_N_WHEELS];   /* +1 up the mu-slip curve, -1 down */
    real_t mu_filt[ABS_CORE_N_WHEELS];      /* low-passed friction estimate */
    real_t mu_max[ABS_CORE_N_WHEELS];       /* best mu_filt since the last reversal */
    real_t mu_ref[ABS_CORE_N_WHEELS];       /* mu_filt at the last reversal (road-change reference) */
    real_t peak_slip[ABS_CORE_N_WHEELS];    /* target at mu_max: the peak-slip estimate */
    real_t nominal_slip_scale[ABS_CORE_N_WHEELS]; /* nominal curve moved to the estimate (0: calibrated) */
    real_t nominal_mu_scale[ABS_CORE_N_WHEELS];
    real_t wss_prev_radps[ABS_CORE_N_WHEELS]; /* last period's wheel-speed reading (lock_release) */
    real_t lock_pressure_pa[ABS_CORE_N_WHEELS];  /* measured pressure when the last release began (lock_release) */
    real_t apply_pressure_pa[ABS_CORE_N_WHEELS]; /* low-speed re-apply's pressure command, 0: not re-applying */
    real_t wss_now_radps[ABS_CORE_N_WHEELS];     /* tone_ring_now: the wheel speed of now */
    real_t wss_angle_rad[ABS_CORE_N_WHEELS];     /* its angle turned since the last inferred edge */
    real_t wss_edge_offset_s[ABS_CORE_N_WHEELS]; /* how long before its report the last edge fell, [0, T) */
    real_t wss_torque_nm[ABS_CORE_N_WHEELS];     /* the model's tyre-torque correction (cleared at an edge) */
    uint32_t wss_edge_ticks[ABS_CORE_N_WHEELS];  /* whole periods since the report of the last edge (bounded) */
    uint32_t search_hold_ticks[ABS_CORE_N_WHEELS]; /* periods since the last start or reversal (bounded) */
    uint32_t underbrake_ticks[ABS_CORE_N_WHEELS]; /* bounded by derived.underbrake_timeout_ticks */
    uint8_t initialised;
    uint8_t braking;
    uint8_t armed;
    uint8_t handed_back[ABS_CORE_N_WHEELS];
    uint8_t abs_active[ABS_CORE_N_WHEELS];
    uint8_t modulated_prev[ABS_CORE_N_WHEELS];
    uint8_t wss_falling[ABS_CORE_N_WHEELS];  /* that reading had fallen: no edge, the sensor's pitch/age bound */
    uint8_t release_hold[ABS_CORE_N_WHEELS]; /* an edge came after the fall: pressure held (lock_release) */
    uint8_t releasing[ABS_CORE_N_WHEELS];    /* a lock release was under way in the last period */
    uint8_t lowspeed_entered[ABS_CORE_N_WHEELS]; /* this stop's first apply is over (lock_release) */
    uint8_t wss_edge_state[ABS_CORE_N_WHEELS]; /* 0/1: edge time unknown (1: a fall pending), 2: known,
                                                * 3/4: no edge seen yet (4: a fall pending) */
} abs_core_state_t;

/* What the core produces each period (controller.core.types.Outputs). */
typedef struct {
    real_t voltage_v[ABS_CORE_N_WHEELS]; /* piezo stack command */
    real_t speed_estimate_mps;
    real_t slip[ABS_CORE_N_WHEELS];
    real_t slip_rate_per_s[ABS_CORE_N_WHEELS];
    real_t sliding_surface[ABS_CORE_N_WHEELS];
    real_t mu_estimate[ABS_CORE_N_WHEELS];        /* tyre force / normal load (eq. 15) */
    real_t peak_slip_estimate[ABS_CORE_N_WHEELS]; /* where the mu-slip peak lies (adaptive search) */
    real_t target_slip[ABS_CORE_N_WHEELS];        /* the slip target of this period */
    uint8_t modulate[ABS_CORE_N_WHEELS]; /* 1: valve mode MODULATE, 0: PASS_THROUGH */
    uint8_t abs_active[ABS_CORE_N_WHEELS];
} abs_core_outputs_t;

/* Power-on state (every field zero), equal to controller.core.types.State(). */
void abs_core_init(abs_core_state_t *s);

/*
 * One control period (controller.core.step.step). Reads p and in, updates s, writes every field of out.
 * No pointer may be NULL; in and out must not alias s. Execution time is bounded (no data-dependent
 * loops beyond the 4 wheels).
 */
void abs_core_step(const abs_core_params_t *p, abs_core_state_t *s, const abs_core_inputs_t *in,
                   abs_core_outputs_t *out);

#ifdef __cplusplus
}
#endif

#endif /* ABS_CORE_H */
