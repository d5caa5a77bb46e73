/*
 * amp_safety.c - the PIEZO_AMP node's safety logic; the contract is in amp_safety.h, the reference is
 * piezo_amp/safety.py (function for function).
 */
#include "amp_safety.h"

#include "abs_time.h"

/* |x| without libm: a sign test, exact for every value (NaN compares false and stays NaN). */
static amp_real_t magnitude(amp_real_t x)
{
    return (x < (amp_real_t)0) ? -x : x;
}

/* PzFault_* of one channel (safety.fault_code): SATURATION only while |held_v| > limit_v. */
static uint8_t fault_code(uint8_t stage_fault, amp_real_t held_v, amp_real_t limit_v)
{
    uint8_t code = stage_fault;
    if ((stage_fault == (uint8_t)AMP_FAULT_SATURATION) && (magnitude(held_v) <= limit_v)) {
        code = (uint8_t)AMP_FAULT_OK; /* the limit is set, but this command is within it */
    }
    return code;
}

void amp_safety_init(amp_safety_state_t *state, uint32_t now_us)
{
    uint32_t i;
    state->last_command_us = now_us;
    state->timed_out = false;
    for (i = 0u; i < AMP_SAFETY_N_CHANNELS; i++) {
        state->voltage_v[i] = (amp_real_t)0;
        state->modulate[i] = false;
    }
    state->accepted = 0u;
    state->rejected = 0u;
    state->discharge_requested = false;
    state->cmds_since_status = AMP_SAFETY_NO_STATUS;
    state->status_lost = false;
    state->discharge = false;
}

bool amp_safety_on_command(const amp_safety_params_t *params, amp_safety_state_t *state,
                           abs_e2e_status_t status, const amp_real_t voltage_v[AMP_SAFETY_N_CHANNELS],
                           const bool modulate[AMP_SAFETY_N_CHANNELS], uint32_t now_us)
{
    bool accepted = false;
    if (abs_e2e_accepted(status) == 0) {
        state->rejected = state->rejected + 1u;
    } else {
        uint32_t i;
        for (i = 0u; i < AMP_SAFETY_N_CHANNELS; i++) {
            state->voltage_v[i] = voltage_v[i];
            state->modulate[i] = modulate[i];
        }
        state->last_command_us = now_us;
        state->accepted = state->accepted + 1u;
        if (state->cmds_since_status != AMP_SAFETY_NO_STATUS) { /* one more command without an ABS_Status */
            const int32_t limit = (int32_t)params->status_timeout_cmds;
            if (state->cmds_since_status <= limit) {
                state->cmds_since_status = state->cmds_since_status + 1;
            }
            if (state->cmds_since_status > limit) {
                state->status_lost = true;
            }
        }
        state->discharge = state->discharge_requested || state->status_lost;
        accepted = true;
    }
    return accepted;
}

bool amp_safety_on_status(amp_safety_state_t *state, abs_e2e_status_t status, bool discharge_request)
{
    bool accepted = false;
    if (abs_e2e_accepted(status) != 0) {
        state->discharge_requested = discharge_request;
        state->cmds_since_status = 0;
        state->status_lost = false;
        accepted = true;
    }
    return accepted;
}

void amp_safety_step(const amp_safety_params_t *params, amp_safety_state_t *state,
                     const amp_safety_inputs_t *inputs, amp_safety_outputs_t *outputs)
{
    uint32_t i;
    bool enable;
    bool discharge;
    bool drive;
    if ((!state->timed_out) &&
        abs_time_expired(inputs->now_us, state->last_command_us, params->command_timeout_us)) {
        state->timed_out = true;
    }
    enable = !state->timed_out;
    discharge = enable && state->discharge;
    drive = enable && (!discharge);
    outputs->enable = enable;
    outputs->discharge = discharge;
    outputs->timed_out = state->timed_out;
    if (!enable) {
        outputs->amp_state = (uint8_t)AMP_STATE_OFF;
    } else if (discharge) {
        outputs->amp_state = (uint8_t)AMP_STATE_DISCHARGING;
    } else {
        outputs->amp_state = (uint8_t)AMP_STATE_READY;
    }
    for (i = 0u; i < AMP_SAFETY_N_CHANNELS; i++) {
        const amp_real_t v = state->voltage_v[i];
        outputs->voltage_v[i] = drive ? v : (amp_real_t)0;
        outputs->modulate[i] = state->modulate[i] && enable;
        outputs->fault[i] = fault_code(inputs->stage_fault[i], v, inputs->stage_limit_v[i]);
    }
}

amp_real_t amp_safety_limit_command(amp_real_t cmd_v, amp_real_t held_v, amp_real_t voltage_min_v,
                                    amp_real_t voltage_max_v, amp_real_t limit_v)
{
    /* Python's max(a, b, c) keeps the first of equal values and replaces only on ">" (min: "<"); the
     * same comparisons in the same order give the same bits, -0.0 and infinities included. */
    amp_real_t hi = (cmd_v != cmd_v) ? held_v : cmd_v;
    amp_real_t r;
    if (voltage_min_v > hi) {
        hi = voltage_min_v;
    }
    if (-limit_v > hi) {
        hi = -limit_v;
    }
    r = hi;
    if (voltage_max_v < r) {
        r = voltage_max_v;
    }
    if (limit_v < r) {
        r = limit_v;
    }
    return r;
}
