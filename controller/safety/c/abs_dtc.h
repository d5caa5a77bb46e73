/*
 * abs_dtc.h - DTC memory of the ECU: the fault kinds, their DTCs and reactions (a const table), and the
 * AUTOSAR-Dem-style counter-based debouncing (C99).
 *
 * C port of controller/safety/dtc.py (FAULT_TABLE, DtcMemory), function for function. One entry per
 * (fault kind, wheel or message); a UDS 3-byte code, the ISO 14229-1 status byte and a fault detection
 * counter (FDC, -128..127): failed at +127, passed at -128. A failing sample jumps up to 0 first;
 * time-qualified monitors step +127 (fail at once), single-sample conditions +43 (3 periods); healing
 * steps -2 per passing period. docs/reliability.md has the fault -> detection -> reaction -> DTC table.
 *
 * Who calls it: the supervisor (abs_supervisor.h), once per ECU period: abs_dtc_clear_raw() at the start,
 * the monitors write one raw result per entry (1 failing, -1 passing, 0 not tested), then
 * abs_dtc_debounce(). Times: int64_t ns on the node's clock (only for first_failed_ns, a diagnostic).
 * State: only the struct passed in; no dynamic memory, no recursion.
 */
#ifndef ABS_DTC_H
#define ABS_DTC_H

#include <stdint.h>

#include "abs_core.h"
#include "abs_rx.h"

#ifdef __cplusplus
extern "C" {
#endif

/* DTC maturation */
#define ABS_DTC_FDC_MAX (127)
#define ABS_DTC_FDC_MIN (-128)
#define ABS_DTC_FDC_STEP_SAMPLE (43) /* single-sample condition: failed after 3 periods */
#define ABS_DTC_FDC_STEP_DOWN (2)    /* healing: about 128 periods from failed to passed */

/* ISO 14229-1 DTC status bits */
#define ABS_DTC_ST_TEST_FAILED (0x01u)
#define ABS_DTC_ST_FAILED_THIS_CYCLE (0x02u)
#define ABS_DTC_ST_PENDING (0x04u)
#define ABS_DTC_ST_CONFIRMED (0x08u)
#define ABS_DTC_ST_NOT_COMPLETED_SINCE_CLEAR (0x10u)
#define ABS_DTC_ST_FAILED_SINCE_CLEAR (0x20u)
#define ABS_DTC_ST_NOT_COMPLETED_THIS_CYCLE (0x40u)
#define ABS_DTC_ST_WARNING_INDICATOR (0x80u)
#define ABS_DTC_ST_INITIAL (ABS_DTC_ST_NOT_COMPLETED_SINCE_CLEAR | ABS_DTC_ST_NOT_COMPLETED_THIS_CYCLE)

/* Fault kinds (controller.safety.dtc.FaultKind values). */
#define ABS_FK_COM_TIMEOUT (1u)
#define ABS_FK_COM_E2E (2u)
#define ABS_FK_COM_COUNTER (3u)
#define ABS_FK_WSS_SIGNAL (4u)
#define ABS_FK_WSS_ERRATIC (5u)
#define ABS_FK_WSS_DROPOUT (6u)
#define ABS_FK_PRS_SIGNAL (7u)
#define ABS_FK_PRS_PLAUSIBILITY (8u)
#define ABS_FK_MC_SIGNAL (9u)
#define ABS_FK_ACC_SIGNAL (10u)
#define ABS_FK_AMP_TRACKING (11u)
#define ABS_FK_AMP_OPEN_LOAD (12u)
#define ABS_FK_AMP_SHORT (13u)
#define ABS_FK_AMP_DEGRADED (14u)
#define ABS_FK_DEADLINE (15u)
#define ABS_FK_INTERNAL (16u)
#define ABS_FK_WSS_SPREAD (17u)
#define ABS_FK_PRS_STUCK (18u)
#define ABS_FK_CAN_ERROR_PASSIVE (19u) /* own CAN controller error passive or worse */
#define ABS_FK_CAN_BUS_OFF (20u)       /* own CAN controller bus-off or recovering */
#define ABS_FK_WATCHDOG_RESET (21u)    /* started after a reset by the hardware watchdog */
#define ABS_FK_MAX (21u)
#define ABS_FK_COUNT (21u) /* rows of ABS_FAULT_TABLE */

/* Reactions (controller.safety.dtc.Reaction values): the worst active one wins. WARNING: lamp only. */
#define ABS_REACTION_WARNING (0)
#define ABS_REACTION_WHEEL (1)
#define ABS_REACTION_SENSOR (2)
#define ABS_REACTION_PASSIVE (3)
#define ABS_REACTION_FAILSAFE (4)

/* How one fault kind is reported and what it does (controller.safety.dtc.FaultClass). */
typedef struct {
    uint8_t kind;          /* ABS_FK_* */
    int8_t reaction;       /* ABS_REACTION_* */
    uint8_t latched;       /* stays active until restart once failed */
    int16_t fdc_step_up;   /* FDC step per failing period */
    uint8_t letter;        /* DTC system letter as its index in "PCBU": 1 chassis, 3 network */
    uint8_t n_codes;       /* 4: one per wheel FL, FR, RL, RR; 1: one (COM_*: code + receive slot) */
    uint16_t codes[4];     /* DTC numbers */
    uint8_t failure_type;  /* ISO 14229-1 failure-type byte */
    uint8_t per_slot;      /* 1: one entry per receive slot (the COM_* kinds) */
} abs_fault_class_t;

/* The fault table, in controller.safety.dtc.FAULT_TABLE order (which is the order of the entries). */
extern const abs_fault_class_t ABS_FAULT_TABLE[ABS_FK_COUNT];

/* Entries: 3 COM kinds x slots + 11 wheel kinds x 4 + 7 single ones. */
#define ABS_DTC_MAX_ENTRIES ((3u * ABS_RX_MAX_SLOTS) + (11u * 4u) + 7u)

typedef struct {
    uint8_t n_entries;
    uint8_t base[ABS_FK_MAX + 1u]; /* first entry of each kind (entries of a kind: wheel / slot order) */
    int64_t confirm_periods;        /* testFailed this many periods -> confirmedDTC (CONFIRM_S / period) */
    /* configuration per entry, built from ABS_FAULT_TABLE at start-up */
    uint8_t kind[ABS_DTC_MAX_ENTRIES];
    int8_t index[ABS_DTC_MAX_ENTRIES]; /* wheel 0..3, message slot, or 0 */
    uint32_t number[ABS_DTC_MAX_ENTRIES]; /* 24-bit UDS DTC */
    int16_t step[ABS_DTC_MAX_ENTRIES];
    int8_t reaction[ABS_DTC_MAX_ENTRIES];
    int8_t latch_cfg[ABS_DTC_MAX_ENTRIES];
    int8_t wheel_of[ABS_DTC_MAX_ENTRIES]; /* wheel of a per-wheel kind, else -1 */
    /* state */
    int16_t fdc[ABS_DTC_MAX_ENTRIES];
    uint8_t status[ABS_DTC_MAX_ENTRIES];
    int8_t latched[ABS_DTC_MAX_ENTRIES];
    int64_t failed_periods[ABS_DTC_MAX_ENTRIES];
    int64_t first_failed_ns[ABS_DTC_MAX_ENTRIES]; /* -1 until failed (fault benchmark: detection time) */
    int8_t raw[ABS_DTC_MAX_ENTRIES]; /* this period's monitor results: 1 failing, -1 passing, 0 not tested */
    uint32_t last_dtc;        /* the DTC that failed most recently (ABS_StatusDtc) */
    int32_t last_dtc_status;  /* its status byte */
    int32_t last_e;           /* its entry, -1 before any */
    int32_t active_dtcs;      /* entries testFailed or latched after the last debounce */
} abs_dtc_memory_t;

/* 24-bit UDS DTC of a letter index ("PCBU"), a code and a failure type: C0035-18 = 0x403518. */
uint32_t abs_dtc_number(uint32_t letter, uint32_t code, uint32_t failure_type);

/*
 * Start-up: entries for n_slots receive slots (<= ABS_RX_MAX_SLOTS) and ECU period period_s (> 0) for
 * the confirmation time. Returns 0, or -1 for too many slots (nothing written).
 */
int32_t abs_dtc_init(abs_dtc_memory_t *dtcs, uint32_t n_slots, real_t period_s);

/* Start of a period: every entry "not tested". */
void abs_dtc_clear_raw(abs_dtc_memory_t *dtcs);

/* Mature this period's raw results into FDC, status byte and latch; counts the active entries. */
void abs_dtc_debounce(abs_dtc_memory_t *dtcs, int64_t now_ns);

#ifdef __cplusplus
}
#endif

#endif /* ABS_DTC_H */
