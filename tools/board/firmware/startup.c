/*
 * startup.c - minimal freestanding start-up for the emulated Cortex-M4F board (tools/board).
 *
 * Vector table (initial SP + reset handler), .data copy, .bss clear, FPU enable (CPACR CP10/CP11
 * full access), then board_main(). No C library start files, no heap. The loops are written out
 * and startup.c is compiled with -fno-tree-loop-distribute-patterns so GCC does not turn them into
 * calls to newlib's memcpy/memset.
 */
#include <stdint.h>

#include "board.h"

extern uint32_t _sidata;
extern uint32_t _sdata;
extern uint32_t _edata;
extern uint32_t _sbss;
extern uint32_t _ebss;
extern uint32_t _estack;

void Reset_Handler(void);
void Default_Handler(void);

#define SCB_CPACR (*(volatile uint32_t *)0xE000ED88u)
#define CPACR_CP10_CP11_FULL (0xFu << 20)

/* Cortex-M vector table: word 0 is the initial stack pointer, word 1 the reset handler. Only the
 * entries the harness uses are filled; a real board adds its IRQ handlers after word 15. */
typedef void (*board_vector_t)(void);
__attribute__((section(".isr_vector"), used)) const board_vector_t board_vectors[16] = {
    (board_vector_t)(uintptr_t)&_estack, /* initial MSP */
    Reset_Handler,
    Default_Handler, /* NMI */
    Default_Handler, /* HardFault: the core's output invariant has no C equivalent of an exception */
    Default_Handler, Default_Handler, Default_Handler, 0, 0, 0, 0,
    Default_Handler, /* SVCall */
    Default_Handler, 0,
    Default_Handler, /* PendSV */
    board_tick_isr,  /* SysTick: the 1 kHz control tick */
};

void Reset_Handler(void)
{
    const uint32_t *src = &_sidata;
    uint32_t *dst;
    for (dst = &_sdata; dst < &_edata; ++dst) {
        *dst = *src;
        ++src;
    }
    for (dst = &_sbss; dst < &_ebss; ++dst) {
        *dst = 0u;
    }
    SCB_CPACR |= CPACR_CP10_CP11_FULL;
    __asm volatile("dsb\n\tisb" ::: "memory");
    board_main();
}

void Default_Handler(void)
{
    board_safe_state();
    for (;;) {
        __asm volatile("bkpt #0");
    }
}

__attribute__((noinline)) void board_idle(void)
{
    for (;;) {
        __asm volatile("wfi");
    }
}
