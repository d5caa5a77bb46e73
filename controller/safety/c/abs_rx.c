/*
 * abs_rx.c - receive supervision (see abs_rx.h); port of controller/safety/rx.py, line by line.
 */
#include "abs_rx.h"

int32_t abs_rx_check_init(abs_rx_checker_t *chk, const int64_t timeout_ns[], uint32_t n_slots)
{
    int32_t rc = -1;
    if (n_slots <= ABS_RX_MAX_SLOTS) {
        uint32_t i;
        chk->n_slots = (uint8_t)n_slots;
        for (i = 0u; i < ABS_RX_MAX_SLOTS; i++) {
            chk->timeout_ns[i] = (i < n_slots) ? timeout_ns[i] : 0;
            chk->last_ok_ns[i] = 0;
            chk->seen[i] = 0;
            chk->sm[i] = (int8_t)ABS_RX_SM_NODATA;
            chk->ok_bits[i] = 0;
            chk->err_bits[i] = 0;
            chk->bucket[i] = 0;
            chk->accepted[i] = 0;
            chk->rejected[i] = 0;
            chk->crc_errors[i] = 0;
            chk->dlc_errors[i] = 0;
            chk->counter_errors[i] = 0;
            chk->lost[i] = 0;
        }
        rc = 0;
    }
    return rc;
}

uint8_t abs_rx_check_on_status(abs_rx_checker_t *chk, uint32_t slot, int32_t status, int64_t now_ns)
{
    /* Number of set bits of a 4-bit window. */
    static const int32_t POPCOUNT4[16] = {0, 1, 1, 2, 1, 2, 2, 3, 1, 2, 2, 3, 2, 3, 3, 4};
    const uint8_t ok = ((status == ABS_RX_E2E_OK) || (status == ABS_RX_E2E_OK_SOME_LOST) ||
                        (status == ABS_RX_E2E_INITIAL)) ? 1u : 0u;
    const uint8_t err = ((status == ABS_RX_E2E_WRONG_CRC) || (status == ABS_RX_E2E_WRONG_DLC) ||
                         (status == ABS_RX_E2E_INVALID_COUNTER)) ? 1u : 0u;
    uint32_t okb;
    uint32_t erb;
    int32_t okc;
    int32_t erc;
    int8_t st;
    if (ok != 0u) {
        chk->accepted[slot] += 1;
        chk->last_ok_ns[slot] = now_ns;
        chk->seen[slot] = 1;
        if (status == ABS_RX_E2E_OK_SOME_LOST) {
            chk->lost[slot] += 1;
        }
        if (chk->bucket[slot] > 0) {
            chk->bucket[slot] = (int8_t)(chk->bucket[slot] - 1);
        }
    } else {
        chk->rejected[slot] += 1;
        if ((status == ABS_RX_E2E_WRONG_CRC) || (status == ABS_RX_E2E_INVALID_COUNTER)) {
            chk->crc_errors[slot] += 1;
        } else if (status == ABS_RX_E2E_WRONG_DLC) {
            chk->dlc_errors[slot] += 1;
        } else {
            /* REPEATED, WRONG_SEQUENCE, NO_NEW_DATA: neither CRC nor DLC */
        }
        if ((err == 0u) || (status == ABS_RX_E2E_INVALID_COUNTER)) {
            chk->counter_errors[slot] += 1;
            if (chk->bucket[slot] < ABS_RX_MAX_WRONG_COUNTERS) {
                chk->bucket[slot] = (int8_t)(chk->bucket[slot] + 1);
            }
        }
    }
    /* E2E_SM: shift the result into the window, take the state transition */
    okb = ((((uint32_t)(uint8_t)chk->ok_bits[slot]) << 1u) | (uint32_t)ok) & 0xFu;
    erb = ((((uint32_t)(uint8_t)chk->err_bits[slot]) << 1u) | (uint32_t)err) & 0xFu;
    chk->ok_bits[slot] = (int8_t)okb;
    chk->err_bits[slot] = (int8_t)erb;
    okc = POPCOUNT4[okb];
    erc = POPCOUNT4[erb];
    st = chk->sm[slot];
    if ((st == ABS_RX_SM_NODATA) && (err == 0u)) {
        st = (int8_t)ABS_RX_SM_INIT;
    }
    if (st == ABS_RX_SM_INIT) {
        if (erc > ABS_RX_MAX_ERR_INIT) {
            st = (int8_t)ABS_RX_SM_INVALID;
        } else if (okc >= ABS_RX_MIN_OK_INIT) {
            st = (int8_t)ABS_RX_SM_VALID;
        } else {
            /* stays INIT */
        }
    } else if (st == ABS_RX_SM_VALID) {
        if ((erc > ABS_RX_MAX_ERR_VALID) || (okc < ABS_RX_MIN_OK_VALID)) {
            st = (int8_t)ABS_RX_SM_INVALID;
        }
    } else if ((st == ABS_RX_SM_INVALID) && (erc <= ABS_RX_MAX_ERR_INVALID) && (okc >= ABS_RX_MIN_OK_INVALID)) {
        st = (int8_t)ABS_RX_SM_VALID;
    } else {
        /* NODATA after an error, or INVALID without a clean window */
    }
    chk->sm[slot] = st;
    return ok;
}

uint8_t abs_rx_check_fresh(const abs_rx_checker_t *chk, uint32_t slot, int64_t now_ns)
{
    return ((chk->seen[slot] != 0) && ((now_ns - chk->last_ok_ns[slot]) <= chk->timeout_ns[slot])) ? 1u : 0u;
}

uint8_t abs_rx_check_usable(const abs_rx_checker_t *chk, uint32_t slot, int64_t now_ns)
{
    return ((chk->seen[slot] != 0) && ((now_ns - chk->last_ok_ns[slot]) <= chk->timeout_ns[slot]) &&
            (chk->sm[slot] == ABS_RX_SM_VALID) && (chk->bucket[slot] < ABS_RX_MAX_WRONG_COUNTERS)) ? 1u : 0u;
}

void abs_rx_status_init(abs_rx_status_t *rx)
{
    uint32_t i;
    for (i = 0u; i < 4u; i++) {
        rx->wss_sna[i] = 0;
        rx->prs_sna[i] = 0;
        rx->amp_fault_code[i] = 0;
    }
    rx->acc_sna = 0;
    rx->mc_sna = 0;
}
