/*
 * amp_safety.h - the PIEZO_AMP node's own safety logic (C99): E2E-checked command acceptance, the command
 * timeout to PASS_THROUGH + discharge, status and fault reporting, command limiting.
 *
 * C port of piezo_amp/safety.py (the readable reference; docs/porting.md): the same functions, the same
 * state, and one set of tests for both backends (tests/test_amp_safety.py). Contract per channel FL, FR,
 * RL, RR:
 *   - amp_safety_on_command(): per received ABS_PiezoCmd, after abs_e2e_p11_check(): accepted iff the
 *     status is OK, OK_SOME_LOST or INITIAL (abs_e2e_accepted()); then the frame's voltages and modes are
 *     held and the command clock restarts. A refused frame is counted; the previous command stays.
 *   - amp_safety_step(): once per 1 ms tick, after the frames of the tick: more than command_timeout_us
 *     since the last accepted command (or since amp_safety_init(), the power-up) latches the fallback:
 *     every valve PASS_THROUGH, output stages disabled (stacks bleed to 0 V), PzAmpState OFF.
 *     While the held command carries a discharge (below): stages on, 0 V set point, the discharge path
 *     on (outputs.discharge), valves as held, PzAmpState DISCHARGING.
 *     PzFault_* = the stage's own detection, SATURATION only while the held command exceeds the limit.
 *   - amp_safety_on_status(): per received ABS_Status, after abs_e2e_p11_check(): accepted iff the status
 *     is accepted; then PzDischReq is held until the next one and the heartbeat count restarts. Every
 *     accepted command counts one; more than status_timeout_cmds of them without an accepted ABS_Status
 *     (none counted before the first) is a lost heartbeat: discharge as if requested until one is
 *     accepted. An accepted command holds (request || lost heartbeat) as its discharge: the request takes
 *     effect with the next command, as in the plant's emulation (plant_sim/io.py). Not latched.
 *   - amp_safety_limit_command(): on every update of an output stage: NaN holds the present output, then
 *     the command is clamped to the rails and to a saturating stage's limit (same comparisons, in the same
 *     order, as the reference's min(max(...)), so the results are the same bits).
 *
 * Who calls it: on a PIEZO_AMP board (the split deployment), its CAN receive path and its 1 kHz tick; on
 * the integrated board (controller and amplifier on one MCU), the board side of abs_hal_piezo_write()
 * (controller/c/abs_hal.h), with the node's command in place of a received frame (status
 * ABS_E2E_OK), so a stalled node is caught by the same timeout.
 *
 * Time: the board's free-running uint32_t microsecond clock, wrap-safe (common/c/abs_time.h).
 * amp_real_t: double unless AMP_SAFETY_REAL_FLOAT is defined (the board). The logic copies and compares
 * voltages and never computes with them, so both builds make the same decisions for the same inputs; the
 * double build is bit-identical to the Python reference (tested every tick).
 * No dynamic memory, no recursion, no globals: everything is in the structs passed in.
 */
#ifndef AMP_SAFETY_H
#define AMP_SAFETY_H

#include <stdbool.h>
#include <stdint.h>

#include "abs_e2e.h"

#ifdef __cplusplus
extern "C" {
#endif

#ifdef AMP_SAFETY_REAL_FLOAT
typedef float amp_real_t;
#else
typedef double amp_real_t;
#endif

#define AMP_SAFETY_N_CHANNELS (4u)

/* PIEZO_AmpStatus.PzAmpState and PIEZO_AmpFault.PzFault_* codes (dbc/abs_piezo.dbc value tables) */
#define AMP_STATE_OFF (0u)
#define AMP_STATE_READY (2u)
#define AMP_STATE_DISCHARGING (3u)
#define AMP_FAULT_OK (0u)
#define AMP_FAULT_SATURATION (5u)

#define AMP_SAFETY_NO_STATUS (-1) /* cmds_since_status before the first accepted ABS_Status */

typedef struct {
    uint32_t command_timeout_us; /* longest silence of accepted commands, 1 .. 2^31 - 1 (50,000 = 50 ms) */
    uint32_t status_timeout_cmds; /* accepted commands without an accepted ABS_Status beyond which the
                                   * heartbeat is lost, 1 .. 65535 (30 = 3 ABS_Status cycles of 10 ms at
                                   * one command per 1 ms) */
} amp_safety_params_t;

typedef struct {
    uint32_t last_command_us;                       /* clock of the last accepted command */
    bool timed_out;                                 /* latched fallback */
    amp_real_t voltage_v[AMP_SAFETY_N_CHANNELS];    /* held command, V */
    bool modulate[AMP_SAFETY_N_CHANNELS];           /* held valve modes (true: MODULATE) */
    uint32_t accepted;                              /* commands accepted (wraps) */
    uint32_t rejected;                              /* commands refused by the E2E check (wraps) */
    bool discharge_requested;                       /* the latest accepted ABS_Status.PzDischReq */
    int32_t cmds_since_status;                      /* accepted commands since it (saturates at
                                                     * status_timeout_cmds + 1; AMP_SAFETY_NO_STATUS) */
    bool status_lost;                               /* heartbeat lost: discharge as if requested */
    bool discharge;                                 /* the discharge held with the command */
} amp_safety_state_t;

typedef struct {
    uint32_t now_us;                                /* this tick's clock */
    uint8_t stage_fault[AMP_SAFETY_N_CHANNELS];     /* the stage's own detection, PzFault codes */
    amp_real_t stage_limit_v[AMP_SAFETY_N_CHANNELS]; /* |V| limit of a saturating stage (inf: none) */
} amp_safety_inputs_t;

typedef struct {
    bool enable;                                    /* output stages enabled (false: discharging) */
    bool discharge;                                 /* stages on, command ignored, discharge path on */
    amp_real_t voltage_v[AMP_SAFETY_N_CHANNELS];    /* stage commands, V (0 when disabled) */
    bool modulate[AMP_SAFETY_N_CHANNELS];           /* valve modes (all PASS_THROUGH when disabled) */
    uint8_t amp_state;                              /* PzAmpState */
    uint8_t fault[AMP_SAFETY_N_CHANNELS];           /* PzFault_* */
    bool timed_out;
} amp_safety_outputs_t;

/* Power-up: nothing held (0 V, PASS_THROUGH), counters cleared, the command clock starts at now_us. */
void amp_safety_init(amp_safety_state_t *state, uint32_t now_us);

/* One received ABS_PiezoCmd: status from abs_e2e_p11_check(), the decoded voltages (V) and valve modes.
 * Returns true when accepted. Context: the task that drains the CAN receive ring (never the ISR itself:
 * the state is the tick's). */
bool amp_safety_on_command(const amp_safety_params_t *params, amp_safety_state_t *state,
                           abs_e2e_status_t status, const amp_real_t voltage_v[AMP_SAFETY_N_CHANNELS],
                           const bool modulate[AMP_SAFETY_N_CHANNELS], uint32_t now_us);

/* One received ABS_Status: status from abs_e2e_p11_check(), its PzDischReq. Returns true when accepted.
 * Context: as amp_safety_on_command(). */
bool amp_safety_on_status(amp_safety_state_t *state, abs_e2e_status_t status, bool discharge_request);

/* One 1 ms tick, after this tick's commands: timeout, stage outputs, status and fault codes. */
void amp_safety_step(const amp_safety_params_t *params, amp_safety_state_t *state,
                     const amp_safety_inputs_t *inputs, amp_safety_outputs_t *outputs);

/* Command for one output stage: cmd_v (held_v if cmd_v is NaN) clamped to [voltage_min_v,
 * voltage_max_v] and to +-limit_v. Any context; pure. */
amp_real_t amp_safety_limit_command(amp_real_t cmd_v, amp_real_t held_v, amp_real_t voltage_min_v,
                                    amp_real_t voltage_max_v, amp_real_t limit_v);

#ifdef __cplusplus
}
#endif

#endif /* AMP_SAFETY_H */
