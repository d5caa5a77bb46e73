/*
 * board_hal.h - the emulated integrated board's side of controller/c/abs_hal.h (board_hal.c): its
 * "registers" (what a real board has as peripherals) and its own output timer.
 */
#ifndef BOARD_HAL_H
#define BOARD_HAL_H

#include <stdbool.h>
#include <stdint.h>

#include "abs_hal.h"
#include "amp_safety.h"

#define BOARD_HAL_MAILBOXES (3u)

extern volatile uint32_t board_hal_time_us;                     /* 32-bit timer at 1 MHz */
extern abs_hal_can_status_t board_hal_can;                      /* CAN controller error state */
extern abs_can_frame_t board_hal_mailbox[BOARD_HAL_MAILBOXES];  /* transmit mailboxes */
extern uint32_t board_hal_mailbox_used;                         /* mailboxes holding a frame */
extern uint32_t board_hal_recover_requests;
extern uint32_t board_hal_watchdog_kicks;
/* RCC_CSR's reset flags, as the emulator sets them before the reset run (read and cleared by
 * abs_hal_reset_cause). In board.ld's .noinit section, so the start-up's .bss clear leaves them as the reset
 * did, like the register; a fresh emulated board holds BOARD_HAL_RESET_POWER_ON (a real MCU's power-on
 * reset sets PORRSTF/BORRSTF), tools/board/emulator.py reads the two values below from this header. */
#define BOARD_HAL_RESET_WATCHDOG (0x60000000u) /* IWDGRSTF | WWDGRSTF (bits 29, 30) */
#define BOARD_HAL_RESET_POWER_ON (0x0A000000u) /* PORRSTF | BORRSTF (bits 27, 25) */
extern uint32_t board_hal_reset_flags;
extern float board_hal_dac_v[ABS_HAL_N_WHEELS];                 /* output stage set points */
extern bool board_hal_modulate[ABS_HAL_N_WHEELS];               /* valve drivers */
extern bool board_hal_enable;                                   /* output stages enabled */
extern amp_safety_state_t board_hal_amp_state;
extern amp_safety_inputs_t board_hal_amp_inputs;
extern amp_safety_outputs_t board_hal_amp_outputs;

/* Power-up: outputs safe, the amplifier's command clock starts now. */
void board_hal_init(void);
/* The output stages' own 1 kHz timer (higher priority than the node's tick, independent of it). */
void board_hal_amp_tick(void);

#endif /* BOARD_HAL_H */
