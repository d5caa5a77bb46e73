/*
 * abs_supervisor.h - the ECU's supervisor: receive status and monitors -> DTCs -> mode, once per period
 * (C99).
 *
 * C port of controller/safety/supervisor.py (Supervisor, SafetyInputs), shaped like the core's
 * abs_core_step(params, state, inputs, outputs): abs_supervisor_t holds the calibration and the state
 * (monitors, DTC memory, mode manager), abs_safety_inputs_t the node's per-period facts, the shell's
 * abs_rx_checker_t / abs_rx_status_t and the core's abs_core_inputs_t what it decoded,
 * abs_safety_outputs_t the decision. The steps, in order:
 *   1. communication monitors (timeout, E2E_SM, counter bucket of every supervised message);
 *   2. signal monitors of the usable messages (range / SNA, jumps, dropout, spread, the pressure model,
 *      stack-voltage tracking, amplifier fault codes);
 *   3. the ECU's own timing (deadline misses in a row, a stall) and internal errors;
 *   4. DTC debounce; 5. the mode decision.
 *
 * Who calls it: the node's 1 kHz control task, abs_supervisor_step() once per period after the shell's
 * refresh and before abs_modes_apply_decision() and abs_core_step(). The per-frame monitors
 * (abs_monitors_wheel_sample / amp_sample / command_sent on &sup->monitors) are called by the shell.
 * Times: int64_t ns on the node's clock. No dynamic memory, no recursion, no clock reads.
 */
#ifndef ABS_SUPERVISOR_H
#define ABS_SUPERVISOR_H

#include <stdint.h>

#include "abs_core.h"
#include "abs_dtc.h"
#include "abs_modes.h"
#include "abs_monitors.h"
#include "abs_rx.h"

#ifdef __cplusplus
extern "C" {
#endif

/* Watchdog for one long stall (STALL_MAX_S = TIMEOUT_MIN_S = 10 ms): counted by the runtime in stalls. */

/* The node's per-period facts (controller.safety.supervisor.SafetyInputs). */
typedef struct {
    int64_t now_ns;          /* time of this period, ns on the node's clock */
    uint8_t ready;           /* every input the core needs is valid (the shell's refresh) */
    int64_t deadline_misses; /* running count of late cycles (the runtime) */
    int64_t stalls;          /* running count of cycles that ended STALL_MAX_S or more after their deadline */
    uint8_t can_state;       /* the own CAN controller this period (abs_hal_can_state_t: 0 active .. 4 recovering) */
    uint8_t reset_cause;     /* why the node last started (abs_hal_reset_cause_t: 0 power-on, 1 watchdog, 2 other) */
} abs_safety_inputs_t;

typedef struct {
    abs_dtc_memory_t dtcs;
    abs_monitors_t monitors;
    abs_mode_manager_t modes;
    uint8_t internal_error; /* set to 1 by the node on a failure in the cycle (latched) */
    uint8_t stall_armed;    /* the stall watchdog: set by the first decision other than INIT */
} abs_supervisor_t;

/* Start-up on calibration p with n_slots receive slots (one COM_* DTC each); 0, or -1 for too many. */
int32_t abs_supervisor_init(abs_supervisor_t *sup, const abs_safety_params_t *p, uint32_t n_slots);

/* The node switched its calibration (before the start): monitors use the new one. */
void abs_supervisor_set_params(abs_supervisor_t *sup, const abs_safety_params_t *p);

/* Start-up values of the per-period facts (all zero). */
void abs_safety_inputs_init(abs_safety_inputs_t *inp);

/* One period: monitors, debounce, mode decision into out; returns the mode. signals: the core's inputs
 * as the shell decoded them (before abs_modes_apply_decision). */
int32_t abs_supervisor_step(abs_supervisor_t *sup, const abs_safety_inputs_t *inp, const abs_rx_checker_t *checker,
                            const abs_rx_status_t *rx, const abs_core_inputs_t *signals,
                            abs_safety_outputs_t *out);

#ifdef __cplusplus
}
#endif

#endif /* ABS_SUPERVISOR_H */
