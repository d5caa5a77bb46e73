/*
 * abs_modes.h - the ECU's mode manager: the active DTCs' reactions -> mode, warning lamp, discharge
 * request, and how the decision reaches the core (its *_valid flags) (C99).
 *
 * C port of controller/safety/modes.py (ModeManager, SafetyOutputs, apply_decision). Modes
 * (controller.core.types.Mode): INIT (lamp on, self-check until every supervised message is VALID and
 * fresh) -> ACTIVE; DEGRADED = one wheel channel in pass-through (or the accelerometer dropped); PASSIVE
 * = ABS off, conventional braking, recoverable; FAILSAFE latched until restart. The safe output itself
 * (PASS_THROUGH, 0 V, discharge) is written by the I/O shell.
 *
 * Who calls it: the supervisor, abs_modes_decide() once per period (1 ms) after the DTC debounce; the
 * node, abs_modes_apply_decision() before the core step. State only in the structs passed in.
 */
#ifndef ABS_MODES_H
#define ABS_MODES_H

#include <stdint.h>

#include "abs_core.h"
#include "abs_dtc.h"

#ifdef __cplusplus
extern "C" {
#endif

/* controller.core.types.Mode = the DBC's EcuMode */
#define ABS_MODE_INIT (0)
#define ABS_MODE_ACTIVE (1)
#define ABS_MODE_DEGRADED (2)
#define ABS_MODE_PASSIVE (3)
#define ABS_MODE_FAILSAFE (4)
/* dbc.codes.WarnLamp */
#define ABS_LAMP_OFF (0)
#define ABS_LAMP_ON (1)

/* What the supervisor decided this period (controller.safety.modes.SafetyOutputs). */
typedef struct {
    int32_t mode;            /* ABS_MODE_* */
    int32_t lamp;            /* ABS_Status WarnLamp */
    int32_t discharge;       /* ABS_Status PzDischReq */
    int8_t wheel_failed[4];  /* 1 = that wheel in pass-through (a WHEEL reaction) */
    int32_t accel_failed;    /* the accelerometer is dropped (a SENSOR reaction) */
    int32_t active_dtcs;     /* ABS_StatusDtc NumDtcActive */
    uint32_t last_dtc;       /* ABS_StatusDtc LastDtc */
    int32_t last_dtc_status; /* its ISO 14229-1 status byte */
} abs_safety_outputs_t;

/* The mode and its latch (controller.safety.modes.ModeManager). */
typedef struct {
    int32_t mode;
    int32_t failsafe_latched;
} abs_mode_manager_t;

/* Start-up values (SafetyOutputs(): INIT, lamp on, discharge). */
void abs_safety_outputs_init(abs_safety_outputs_t *out);

/* Start-up: INIT, not latched. */
void abs_modes_init(abs_mode_manager_t *modes);

/* Worst reaction of the active entries -> mode; writes out, returns the mode. ready: every input the core
 * needs is valid (the INIT self-check). */
int32_t abs_modes_decide(abs_mode_manager_t *modes, uint8_t ready, const abs_dtc_memory_t *dtcs,
                         abs_safety_outputs_t *out);

/* Express the decision in the core's inputs: faulty wheels and safe modes -> not valid. */
void abs_modes_apply_decision(const abs_safety_outputs_t *out, abs_core_inputs_t *inp);

#ifdef __cplusplus
}
#endif

#endif /* ABS_MODES_H */
