/*
 * board_e2e.c - board application around dbc/c/abs_e2e.c: check one received ABS_PiezoCmd-sized
 * frame per tick (the receive path of docs/porting.md section 2).
 *
 * The emulator (tools/board/emulator.py) writes a frame into board_e2e_frame and calls
 * abs_e2e_p11_check(&board_e2e_rx, board_e2e_frame, 8) itself, so the instruction count is that of
 * the library call alone; board_tick_isr() is the same call as a board would make it.
 */
#include <stdint.h>

#include "abs_e2e.h"
#include "board.h"

#define BOARD_E2E_DATA_ID (0x010u)
#define BOARD_E2E_LENGTH (8u)

abs_e2e_rx_t board_e2e_rx;
uint8_t board_e2e_frame[BOARD_E2E_LENGTH];
volatile abs_e2e_status_t board_e2e_status;

void board_main(void)
{
    abs_e2e_rx_init(&board_e2e_rx, BOARD_E2E_DATA_ID, BOARD_E2E_LENGTH, ABS_E2E_DEFAULT_MAX_DELTA_COUNTER);
    board_idle();
}

void board_tick_isr(void)
{
    board_e2e_status = abs_e2e_p11_check(&board_e2e_rx, board_e2e_frame, BOARD_E2E_LENGTH);
}

void board_safe_state(void)
{
    abs_e2e_rx_reset(&board_e2e_rx);
}
