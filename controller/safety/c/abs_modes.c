/*
 * abs_modes.c - mode manager (see abs_modes.h); port of controller/safety/modes.py, line by line.
 */
#include "abs_modes.h"

void abs_safety_outputs_init(abs_safety_outputs_t *out)
{
    uint32_t i;
    out->mode = ABS_MODE_INIT;
    out->lamp = ABS_LAMP_ON;
    out->discharge = 1;
    for (i = 0u; i < 4u; i++) {
        out->wheel_failed[i] = 0;
    }
    out->accel_failed = 0;
    out->active_dtcs = 0;
    out->last_dtc = 0u;
    out->last_dtc_status = 0;
}

void abs_modes_init(abs_mode_manager_t *modes)
{
    modes->mode = ABS_MODE_INIT;
    modes->failsafe_latched = 0;
}

int32_t abs_modes_decide(abs_mode_manager_t *modes, uint8_t ready, const abs_dtc_memory_t *dtcs,
                         abs_safety_outputs_t *out)
{
    int32_t worst = 0;
    int32_t accel = 0;
    int32_t n_wheels;
    int32_t next;
    uint32_t i;
    /* the debounce counted the failed or latched entries: with none (the normal case) skip the scan */
    const uint32_t n = (dtcs->active_dtcs != 0) ? (uint32_t)dtcs->n_entries : 0u;
    for (i = 0u; i < 4u; i++) {
        out->wheel_failed[i] = 0;
    }
    for (i = 0u; i < n; i++) {
        if ((((uint32_t)dtcs->status[i] & ABS_DTC_ST_TEST_FAILED) != 0u) || (dtcs->latched[i] != 0)) {
            const int32_t rc = (int32_t)dtcs->reaction[i];
            if (rc == ABS_REACTION_WHEEL) {
                out->wheel_failed[(uint8_t)dtcs->wheel_of[i]] = 1;
            } else if (rc == ABS_REACTION_SENSOR) { /* the accelerometer */
                accel = 1;
            } else {
                /* PASSIVE / FAILSAFE: the mode below */
            }
            if (rc > worst) {
                worst = rc;
            }
        }
    }
    n_wheels = (int32_t)out->wheel_failed[0] + (int32_t)out->wheel_failed[1] + (int32_t)out->wheel_failed[2] +
               (int32_t)out->wheel_failed[3];
    out->accel_failed = accel;
    if ((worst == ABS_REACTION_FAILSAFE) || (modes->failsafe_latched != 0)) {
        modes->failsafe_latched = 1;
        next = ABS_MODE_FAILSAFE;
    } else if ((modes->mode == ABS_MODE_INIT) && (ready == 0u)) {
        next = ABS_MODE_INIT; /* self-check: every supervised input valid once */
    } else if ((worst == ABS_REACTION_PASSIVE) || (n_wheels >= 2)) {
        next = ABS_MODE_PASSIVE;
    } else if ((n_wheels == 1) || (accel != 0)) {
        next = ABS_MODE_DEGRADED;
    } else {
        next = ABS_MODE_ACTIVE;
    }
    modes->mode = next;
    out->mode = next;
    if ((next == ABS_MODE_ACTIVE) && (dtcs->active_dtcs == 0)) {
        out->lamp = (int32_t)ABS_LAMP_OFF;
    } else {
        out->lamp = (int32_t)ABS_LAMP_ON;
    }
    if ((next == ABS_MODE_PASSIVE) || (next == ABS_MODE_FAILSAFE) || (next == ABS_MODE_INIT)) {
        out->discharge = 1;
    } else {
        out->discharge = 0;
    }
    return next;
}

void abs_modes_apply_decision(const abs_safety_outputs_t *out, abs_core_inputs_t *inp)
{
    const uint8_t operational = ((out->mode == ABS_MODE_ACTIVE) || (out->mode == ABS_MODE_DEGRADED)) ? 1u : 0u;
    uint32_t i;
    for (i = 0u; i < 4u; i++) {
        if ((operational == 0u) || (out->wheel_failed[i] != 0)) {
            inp->wheel_speed_valid[i] = 0u;
            inp->pressure_valid[i] = 0u;
        }
    }
    if (operational == 0u) {
        inp->master_valid = 0u;
        inp->accel_valid = 0u;
    } else if (out->accel_failed != 0) {
        inp->accel_valid = 0u;
    } else {
        /* operational, accelerometer good: flags as the shell set them */
    }
}
