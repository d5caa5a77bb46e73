/* Standard CRC check values and P11C full-frame vectors for dbc/c/abs_e2e.c (notes-reliability 1.2/1.3).
 * Exit code 0 = all passed; prints one line per failure. */
#include <stdio.h>
#include <string.h>

#include "abs_e2e.h"

static int failures = 0;

static void expect(int cond, const char *what)
{
    if (!cond) {
        printf("FAIL: %s\n", what);
        failures++;
    }
}

int main(void)
{
    static const uint8_t check[9] = {'1', '2', '3', '4', '5', '6', '7', '8', '9'};
    static const uint8_t v1[4] = {0x0Fu, 0xAAu, 0x00u, 0x55u};
    static const uint8_t v2[9] = {0x33u, 0x22u, 0x55u, 0xAAu, 0xBBu, 0xCCu, 0xDDu, 0xEEu, 0xFFu};
    static const uint8_t f0[8] = {0x2Au, 0x10u, 0, 0, 0, 0, 0, 0};
    static const uint8_t f1[8] = {0x77u, 0x11u, 0, 0, 0, 0, 0, 0};
    uint8_t frame[8];
    abs_e2e_rx_t rx;
    uint8_t c = 0u;
    int i;

    expect(abs_e2e_crc8_p11(check, 9u) == 0x37u, "P11 check 0x37");
    expect(abs_e2e_crc8_sae_j1850(check, 9u) == 0x4Bu, "J1850 check 0x4B");
    expect(abs_e2e_crc8_h2f(check, 9u) == 0xDFu, "H2F check 0xDF");
    expect(abs_e2e_crc8_sae_j1850(v1, 4u) == 0x79u && abs_e2e_crc8_h2f(v1, 4u) == 0xC6u, "0F AA 00 55");
    expect(abs_e2e_crc8_p11(v1, 4u) == 0x20u, "P11 core 0F AA 00 55");
    expect(abs_e2e_crc8_sae_j1850(v2, 9u) == 0xCBu && abs_e2e_crc8_h2f(v2, 9u) == 0x11u, "33 22 .. FF");

    memset(frame, 0, sizeof(frame));
    abs_e2e_p11_protect(frame, 8u, 0x0123u, 0u);
    expect(memcmp(frame, f0, 8u) == 0, "NIBBLE vector counter 0 = 2A 10 00..");
    abs_e2e_p11_protect(frame, 8u, 0x0123u, 1u);
    expect(memcmp(frame, f1, 8u) == 0, "NIBBLE vector counter 1 = 77 11 00..");

    /* Receiver: INITIAL, OK through the 14 -> 0 wrap, REPEATED, OK_SOME_LOST, WRONG_SEQUENCE. */
    abs_e2e_rx_init(&rx, 0x0123u, 8u, 2u);
    for (i = 0; i < 17; i++) {
        memset(frame, 0, sizeof(frame));
        abs_e2e_p11_protect(frame, 8u, 0x0123u, c);
        expect(abs_e2e_p11_check(&rx, frame, 8u) == (i == 0 ? ABS_E2E_INITIAL : ABS_E2E_OK), "sequence");
        c = abs_e2e_next_counter(c);
    }
    expect(abs_e2e_p11_check(&rx, frame, 8u) == ABS_E2E_REPEATED, "repeated");
    expect(abs_e2e_p11_check(&rx, frame, 7u) == ABS_E2E_WRONG_DLC, "wrong dlc");
    abs_e2e_p11_protect(frame, 8u, 0x0123u, (uint8_t)(rx.counter + 2));
    expect(abs_e2e_p11_check(&rx, frame, 8u) == ABS_E2E_OK_SOME_LOST && rx.lost == 1u, "some lost");
    abs_e2e_p11_protect(frame, 8u, 0x0123u, (uint8_t)((rx.counter + 3) % 15));
    expect(abs_e2e_p11_check(&rx, frame, 8u) == ABS_E2E_WRONG_SEQUENCE, "wrong sequence");
    frame[4] ^= 0x01u;
    expect(abs_e2e_p11_check(&rx, frame, 8u) == ABS_E2E_WRONG_CRC, "bad crc");
    memset(frame, 0, sizeof(frame));
    frame[1] = 0x1Fu;
    frame[0] = abs_e2e_p11_crc(0x0123u, frame, 8u);
    expect(abs_e2e_p11_check(&rx, frame, 8u) == ABS_E2E_INVALID_COUNTER, "counter 0xF");
    expect(abs_e2e_accepted(ABS_E2E_OK) && !abs_e2e_accepted(ABS_E2E_REPEATED), "accepted()");

    if (failures == 0) {
        printf("all e2e vectors passed\n");
    }
    return failures == 0 ? 0 : 1;
}
