/*
 * board_node.c - the integrated ECU board application (docs/porting.md "Node roles"): the whole node
 * (controller/c: abs_node_board.c around abs_node / abs_shell, the safety logic, the core, the board
 * codec and E2E) on the board side of abs_hal.h in board_hal.c (its "registers", and the amplifier side's
 * own safety behind abs_hal_piezo_write()).
 *
 *   CAN RX ISR  board_can_rx_isr(): the frame the controller received (board_node_rx_frame), stamped with
 *               the board's 1 MHz timer, into the node (abs_node_can_rx: the receive ring's producer)
 *   1 kHz tick  board_tick_isr(): the node's tick (abs_node_tick: drain, supervision, step, encode,
 *               transmit into the mailboxes, piezo outputs, watchdog), then the output stages' own timer
 *               (board_hal_amp_tick), which a real board runs from a timer of its own
 *
 * The emulator (tools/board/node.py) writes board_hal_time_us and board_node_rx_frame, calls the two
 * ISRs, and reads the mailboxes (board_hal_mailbox) and the output stages back.
 */
#include <stdbool.h>
#include <stdint.h>

#include "abs_hal.h"
#include "board.h"
#include "board_hal.h"

abs_can_frame_t board_node_rx_frame; /* the CAN controller's receive FIFO head */

void board_can_rx_isr(void);

/* The CAN receive interrupt's entry (FDCAN1_IT0 on an STM32G4); kept through .board_meta for the emulator. */
typedef void (*board_node_isr_t)(void);
__attribute__((section(".board_meta"), used)) const board_node_isr_t board_node_can_rx_vector = board_can_rx_isr;

void board_main(void)
{
    board_hal_init();
    abs_node_init();
    board_idle();
}

void board_can_rx_isr(void)
{
    board_node_rx_frame.timestamp_us = abs_hal_time_us();
    (void)abs_node_can_rx(&board_node_rx_frame); /* a full ring counts the drop itself */
}

void board_tick_isr(void)
{
    abs_node_tick();
    board_hal_amp_tick();
}

void board_safe_state(void)
{
    abs_hal_piezo_safe_state();
}
