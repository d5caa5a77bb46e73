/*
 * board.ld - memory map of the emulated Cortex-M4F board (STM32F4/G4-like: 512 KiB flash at
 * 0x08000000, 128 KiB SRAM at 0x20000000). tools/board/emulator.py maps the same two regions.
 */
ENTRY(Reset_Handler)

MEMORY
{
    FLASH (rx)  : ORIGIN = 0x08000000, LENGTH = 512K
    RAM   (rwx) : ORIGIN = 0x20000000, LENGTH = 128K
}

_estack = ORIGIN(RAM) + LENGTH(RAM);

SECTIONS
{
    .isr_vector : { KEEP(*(.isr_vector)) } > FLASH
    .text :
    {
        *(.text .text.*)
        *(.rodata .rodata.*)
        KEEP(*(.board_meta))   /* tools/board/emulator.py reads struct layouts from here */
        . = ALIGN(4);
    } > FLASH
    .ARM.exidx : { *(.ARM.exidx* .gnu.linkonce.armexidx.*) } > FLASH
    _sidata = LOADADDR(.data);
    .data : AT(_sidata)
    {
        . = ALIGN(4);
        _sdata = .;
        *(.data .data.*)
        . = ALIGN(4);
        _edata = .;
    } > RAM
    .bss (NOLOAD) :
    {
        . = ALIGN(4);
        _sbss = .;
        *(.bss .bss.* COMMON)
        . = ALIGN(4);
        _ebss = .;
    } > RAM
    /* Not touched by the start-up (neither loaded nor cleared): what a real board keeps in peripheral
     * registers across a reset (RCC_CSR's reset flags, board_hal.c), which the emulator sets before the reset
     * run (tools/board/emulator.py: a fresh board has the flags of a power-on). */
    .noinit (NOLOAD) :
    {
        . = ALIGN(4);
        *(.noinit .noinit.*)
        . = ALIGN(4);
    } > RAM
    /* No heap: the board code allocates nothing. newlib's sbrk still needs "end" so that an image with
     * a stray malloc links and tools/board/build.py can name the offending symbol. */
    PROVIDE(end = _ebss);
}
