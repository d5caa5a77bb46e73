/*
 * abs_e2e.h - AUTOSAR E2E Profile 11 variant 11C (== P01 1C wire format) for the ABS piezo CAN bus.
 *
 * Board-side counterpart of dbc/e2e.py; status values are identical so logs read the same.
 * Frame layout (docs/can.md "E2E"): byte 0 = CRC8 (poly 0x1D, init 0x00, xorout 0x00) over
 * DataID low byte, 0x00, bytes 1..len-1; byte 1 low nibble = alive counter 0..14, high nibble =
 * DataID bits 8..11. C99, no heap, no globals except const tables; pack the payload with the
 * cantools-generated abs_piezo_<msg>_pack() first, then call abs_e2e_p11_protect().
 */
#ifndef ABS_E2E_H
#define ABS_E2E_H

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

#define ABS_E2E_COUNTER_MAX (14u)             /* counter runs 0..14, wraps to 0 */
#define ABS_E2E_COUNTER_INVALID (15u)         /* never sent; rejected on reception */
#define ABS_E2E_DEFAULT_MAX_DELTA_COUNTER (2u) /* one lost frame tolerated */

/* Same values as dbc.e2e.E2EStatus. */
typedef enum {
    ABS_E2E_OK = 0x00,
    ABS_E2E_NO_NEW_DATA = 0x01,
    ABS_E2E_WRONG_CRC = 0x02,
    ABS_E2E_WRONG_DLC = 0x03,
    ABS_E2E_INITIAL = 0x04,
    ABS_E2E_INVALID_COUNTER = 0x05,
    ABS_E2E_REPEATED = 0x08,
    ABS_E2E_OK_SOME_LOST = 0x20,
    ABS_E2E_WRONG_SEQUENCE = 0x40
} abs_e2e_status_t;

/* Receiver state of one protected message; initialise with abs_e2e_rx_init(). */
typedef struct {
    uint16_t data_id;      /* 12-bit E2E Data ID (DBC attribute E2E_DataID) */
    uint8_t length;        /* expected DLC */
    uint8_t max_delta;     /* MaxDeltaCounter, 1..14 */
    int8_t counter;        /* last accepted counter, -1 before the first frame */
    uint8_t lost;          /* frames lost before the last OK_SOME_LOST frame */
    abs_e2e_status_t status;
} abs_e2e_rx_t;

/* Raw poly-0x1D CRC8 step over data[0..len-1] starting from crc (no init/xorout applied). */
uint8_t abs_e2e_crc8_1d_update(uint8_t crc, const uint8_t *data, size_t len);
/* E2E P01/P11 CRC8 (CRC-8/GSM-A, init 0, xorout 0): check("123456789") = 0x37. */
uint8_t abs_e2e_crc8_p11(const uint8_t *data, size_t len);
/* AUTOSAR Crc_CalculateCRC8 = CRC-8/SAE-J1850 (init 0xFF, xorout 0xFF): check = 0x4B. */
uint8_t abs_e2e_crc8_sae_j1850(const uint8_t *data, size_t len);
/* AUTOSAR Crc_CalculateCRC8H2F = CRC-8/AUTOSAR (poly 0x2F, init 0xFF, xorout 0xFF): check = 0xDF. */
uint8_t abs_e2e_crc8_h2f(const uint8_t *data, size_t len);

/* P11C CRC of frame[0..len-1] (byte 0 excluded). */
uint8_t abs_e2e_p11_crc(uint16_t data_id, const uint8_t *frame, size_t len);
/* Write counter + DataID nibble into byte 1 and the CRC into byte 0 of a packed frame. */
void abs_e2e_p11_protect(uint8_t *frame, size_t len, uint16_t data_id, uint8_t counter);
/* Sender counter step 0..14 -> 0. */
uint8_t abs_e2e_next_counter(uint8_t counter);

void abs_e2e_rx_init(abs_e2e_rx_t *rx, uint16_t data_id, uint8_t length, uint8_t max_delta);
/* Forget the counter (e.g. after a reset of the sender): the next good frame reports INITIAL. */
void abs_e2e_rx_reset(abs_e2e_rx_t *rx);
/* Counter check of a frame whose CRC already passed: 0xF -> INVALID_COUNTER, then the delta
 * (mod 15) to the last counter: 0 REPEATED, 1 OK, 2..max_delta OK_SOME_LOST, else WRONG_SEQUENCE
 * (resynchronises, so the next frame is OK). Updates and returns rx->status. */
abs_e2e_status_t abs_e2e_check_sequence(abs_e2e_rx_t *rx, uint8_t counter);
/* Full check: DLC, CRC + nibble, counter 0xF, sequence. Data usable iff abs_e2e_accepted(). */
abs_e2e_status_t abs_e2e_p11_check(abs_e2e_rx_t *rx, const uint8_t *frame, size_t len);
/* Call once per cycle without a new frame. */
abs_e2e_status_t abs_e2e_no_new_data(abs_e2e_rx_t *rx);
/* OK, OK_SOME_LOST and INITIAL carry usable data. */
int abs_e2e_accepted(abs_e2e_status_t status);

#ifdef __cplusplus
}
#endif

#endif /* ABS_E2E_H */
