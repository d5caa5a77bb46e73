/*
 * board.h - what the start-up code (startup.c) expects from a board application.
 *
 * The emulated board is a Cortex-M4F (tools/board/firmware/board.ld). An application file
 * (board_core.c: the controller core; board_e2e.c: the E2E receive check) provides these.
 */
#ifndef BOARD_H
#define BOARD_H

/* Called once by Reset_Handler after .data/.bss and the FPU are set up; initialises the
 * application and then calls board_idle(), which never returns. */
void board_main(void);
/* The 1 kHz control tick (SysTick or a timer interrupt triggered by the sensor set). */
void board_tick_isr(void);
/* Outputs to the safe state (0 V, PASS_THROUGH, discharge request); called from fault handlers. */
void board_safe_state(void);
/* Sleep until the next interrupt, forever. tools/board/emulator.py stops the reset run here. */
void board_idle(void);

#endif /* BOARD_H */
