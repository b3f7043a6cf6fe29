/* Memory of QEMU's mps2-an385 (Cortex-M3) and mps2-an386 (Cortex-M4): 4 MiB SSRAM at 0 (code), 4 MiB at 0x20000000. */
MEMORY
{
    CODE (rx) : ORIGIN = 0x00000000, LENGTH = 4M
    RAM (rwx) : ORIGIN = 0x20000000, LENGTH = 4M
}
ENTRY(reset_handler)
SECTIONS
{
    .text : {
        KEEP(*(.vectors))
        *(.text*)
        *(.rodata*)
        . = ALIGN(4);
    } > CODE
    .ARM.exidx : { *(.ARM.exidx*) } > CODE
    _data_load = LOADADDR(.data);
    .data : {
        _data_start = .;
        *(.data*)
        . = ALIGN(4);
        _data_end = .;
    } > RAM AT > CODE
    .bss (NOLOAD) : {
        _bss_start = .;
        *(.bss*)
        *(COMMON)
        . = ALIGN(4);
        _bss_end = .;
    } > RAM
    _stack_bottom = ORIGIN(RAM) + LENGTH(RAM) - 0x10000;  /* 64 KiB of stack at the top */
    _stack_top = ORIGIN(RAM) + LENGTH(RAM);
}
