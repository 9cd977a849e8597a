/* Memory map of QEMU's mps2-an386 (ARM MPS2 FPGA image AN386, Cortex-M4F):
 * ZBT SSRAM1 at 0 plays the part of flash (code, constants, .data's initial
 * values), ZBT SSRAM2/3 the part of on-chip RAM (.data, .bss, the stack),
 * and the 16 MB PSRAM holds what the host hands over through semihosting:
 * the table (on a real MCU it would sit in flash) and the batch of inputs
 * and outputs. Only FLASH and RAM count in the size figures. */
MEMORY
{
    FLASH (rx) : ORIGIN = 0x00000000, LENGTH = 4M
    RAM (rwx)  : ORIGIN = 0x20000000, LENGTH = 4M
    PSRAM (rw) : ORIGIN = 0x21000000, LENGTH = 16M
}

ENTRY(reset_handler)

/* The stack: 32 KiB, painted and measured by the harness. */
STACK_SIZE = 0x8000;

SECTIONS
{
    .vectors : { KEEP(*(.vectors)) } > FLASH
    .text : { *(.text .text.*) } > FLASH
    .rodata : { *(.rodata .rodata.*) } > FLASH
    .ARM.exidx : { *(.ARM.exidx .ARM.exidx.*) } > FLASH
    .data : {
        __data_start = .;
        *(.data .data.*)
        . = ALIGN(4);
        __data_end = .;
    } > RAM AT > FLASH
    __data_load = LOADADDR(.data);
    .bss (NOLOAD) : {
        __bss_start = .;
        *(.bss .bss.* COMMON)
        . = ALIGN(4);
        __bss_end = .;
    } > RAM
    .stack (NOLOAD) : {
        . = ALIGN(8);
        __stack_bottom = .;
        . += STACK_SIZE;
        __stack_top = .;
    } > RAM
    .host (NOLOAD) : { *(.host .host.*) } > PSRAM
    /DISCARD/ : { *(.ARM.attributes) *(.comment) }
}
