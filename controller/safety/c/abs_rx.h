/*
 * abs_rx.h - receive supervision of the ECU: the per-message AUTOSAR E2E_SM window state machine, the
 * opendbc-style counter bucket and deadline monitoring (C99).
 *
 * C port of controller/safety/rx.py (RxChecker, RxStatus), function for function; the Python module is
 * the readable reference and tests/test_safety_backends.py runs both forms on the same frames and
 * compares every counter and state word.
 *
 * Who calls it:
 *   - abs_rx_check_on_status(): the I/O shell, once per received frame of a receive slot, with the codec's
 *     E2E P11 check result (abs_e2e_status_t of dbc/c/abs_e2e.h: DLC, CRC / Data-ID nibble and counter
 *     already checked). Returns 1 when the frame's data may be stored. Frame context (the CAN receive
 *     task that drains the ISR ring), never the ISR itself.
 *   - abs_rx_check_fresh() / abs_rx_check_usable(): the shell's refresh and the supervisor, once per ECU
 *     period (1 ms), so a silent message is detected at most one period after its timeout.
 *
 * Times: int64_t nanoseconds on the node's monotonic clock, as in the Python reference (a bit-identical
 * port). The board's wrap-safe uint32_t microsecond clock (common/c, issue 12) replaces them in both
 * forms together, in one change.
 *
 * Slots: the shell's receive order (controller.io.shell.RX_MESSAGES); at most ABS_RX_MAX_SLOTS.
 * State: only the struct passed in; no dynamic memory, no recursion, no clock reads.
 */
#ifndef ABS_RX_H
#define ABS_RX_H

#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

#define ABS_RX_MAX_SLOTS (9u)

/* Receive slots of the ECU (controller.safety.rx.SLOT_*). */
#define ABS_RX_SLOT_PRESSURE (0u)
#define ABS_RX_SLOT_WSS_FRONT (1u)
#define ABS_RX_SLOT_WSS_REAR (2u)
#define ABS_RX_SLOT_VEH (3u)
#define ABS_RX_SLOT_AMP_STATUS (4u)
#define ABS_RX_SLOT_AMP_FAULT (5u)
#define ABS_RX_SLOT_SIM_CONTROL (6u)
#define ABS_RX_SLOT_TRUTH_SPEED (7u)
#define ABS_RX_SLOT_TRUTH_SLIP (8u)
/* Slots 0..ABS_RX_N_COM_SLOTS-1 are the supervised vehicle messages (COM_SLOTS). */
#define ABS_RX_N_COM_SLOTS (6u)

/* AUTOSAR E2E_SM configuration (E2E_SM.h names), window of 4 results. */
#define ABS_RX_E2E_WINDOW (4u)
#define ABS_RX_MIN_OK_INIT (1)
#define ABS_RX_MAX_ERR_INIT (1)
#define ABS_RX_MIN_OK_VALID (1)
#define ABS_RX_MAX_ERR_VALID (1)
#define ABS_RX_MIN_OK_INVALID (3)
#define ABS_RX_MAX_ERR_INVALID (0)
#define ABS_RX_MAX_WRONG_COUNTERS (5) /* opendbc safety.h: leaky bucket limit of bad counters */

/* E2E_SM states */
#define ABS_RX_SM_NODATA (0)
#define ABS_RX_SM_INIT (1)
#define ABS_RX_SM_VALID (2)
#define ABS_RX_SM_INVALID (3)

/* E2E check results (dbc.codes.E2EStatus, = abs_e2e_status_t values). */
#define ABS_RX_E2E_OK (0x00)
#define ABS_RX_E2E_WRONG_CRC (0x02)
#define ABS_RX_E2E_WRONG_DLC (0x03)
#define ABS_RX_E2E_INITIAL (0x04)
#define ABS_RX_E2E_INVALID_COUNTER (0x05)
#define ABS_RX_E2E_OK_SOME_LOST (0x20)

/* Per-slot reception state (controller.safety.rx.RxChecker); counters for diagnostics and tests. */
typedef struct {
    uint8_t n_slots;
    int64_t timeout_ns[ABS_RX_MAX_SLOTS];
    int64_t last_ok_ns[ABS_RX_MAX_SLOTS];
    int8_t seen[ABS_RX_MAX_SLOTS]; /* 1 once an accepted frame arrived */
    int8_t sm[ABS_RX_MAX_SLOTS];
    int8_t ok_bits[ABS_RX_MAX_SLOTS]; /* window of the last ABS_RX_E2E_WINDOW results, newest in bit 0 */
    int8_t err_bits[ABS_RX_MAX_SLOTS];
    int8_t bucket[ABS_RX_MAX_SLOTS];
    int64_t accepted[ABS_RX_MAX_SLOTS];
    int64_t rejected[ABS_RX_MAX_SLOTS];
    int64_t crc_errors[ABS_RX_MAX_SLOTS];
    int64_t dlc_errors[ABS_RX_MAX_SLOTS];
    int64_t counter_errors[ABS_RX_MAX_SLOTS]; /* repeated, wrong sequence, 0xF */
    int64_t lost[ABS_RX_MAX_SLOTS];           /* frames missing inside the tolerance (OK_SOME_LOST) */
} abs_rx_checker_t;

/*
 * Status of the latest accepted signals (controller.safety.rx.RxStatus), filled by the shell per frame,
 * read by the monitors: the codec's SNA flags are per message and describe only the last frame.
 */
typedef struct {
    int8_t wss_sna[4];        /* 1 = WhlSpd_<wheel> was SNA in its last accepted frame */
    int8_t prs_sna[4];        /* 1 = BrkPrs_<wheel> was SNA */
    int8_t acc_sna;           /* VehAccLong SNA */
    int8_t mc_sna;            /* MstCylPrs SNA */
    int8_t amp_fault_code[4]; /* PIEZO_AmpFault code per channel (dbc.codes.AmpFault; SNA if not decodable) */
} abs_rx_status_t;

/*
 * Start-up: n_slots slots (<= ABS_RX_MAX_SLOTS), timeout_ns[slot] = round(1e9 * timeout of the slot)
 * (controller.safety.rx.timeout_for_cycle_s of its DBC cycle time). Returns 0, or -1 for n_slots beyond
 * ABS_RX_MAX_SLOTS (nothing written).
 */
int32_t abs_rx_check_init(abs_rx_checker_t *chk, const int64_t timeout_ns[], uint32_t n_slots);

/* One E2E check result of slot (< n_slots) at now_ns; 1 when the frame's data may be stored. */
uint8_t abs_rx_check_on_status(abs_rx_checker_t *chk, uint32_t slot, int32_t status, int64_t now_ns);

/* 1 if slot had an accepted frame within its timeout before now_ns. */
uint8_t abs_rx_check_fresh(const abs_rx_checker_t *chk, uint32_t slot, int64_t now_ns);

/* Fresh, E2E_SM VALID and counters within tolerance: the slot's data may be used. */
uint8_t abs_rx_check_usable(const abs_rx_checker_t *chk, uint32_t slot, int64_t now_ns);

/* Start-up state of the signal status record (all zero, as RxStatus()). */
void abs_rx_status_init(abs_rx_status_t *rx);

#ifdef __cplusplus
}
#endif

#endif /* ABS_RX_H */
