/* STM32F405: 1 MB of flash at 0x08000000, 128 kB of SRAM at 0x20000000 (the 64 kB CCM is
 * not used). The firmware keeps to a budget of 64 kB of flash and 16 kB of RAM, stack
 * included (docs/firmware.md): `arm-none-eabi-size` shows both. The last 16 bytes of SRAM
 * are never initialised: the simulator's loader leaves a random seed there. */
MEMORY
{
    FLASH (rx) : ORIGIN = 0x08000000, LENGTH = 1024K
    RAM (rwx)  : ORIGIN = 0x20000000, LENGTH = 128K - 16
    SEED (rw)  : ORIGIN = 0x2001FFF0, LENGTH = 16
}

STACK_SIZE = 1536;
ENTRY(reset_handler)

SECTIONS
{
    .vectors : { KEEP(*(.vectors)) } > FLASH
    .text : { *(.text*) *(.rodata*) . = ALIGN(4); } > FLASH
    .ARM.exidx : { *(.ARM.exidx*) } > FLASH
    _data_load = LOADADDR(.data);
    .data : { _data_start = .; *(.data*) . = ALIGN(4); _data_end = .; } > RAM AT > FLASH
    .bss (NOLOAD) : { _bss_start = .; *(.bss*) *(COMMON) . = ALIGN(8); _bss_end = .; } > RAM
    .stack (NOLOAD) : { . = . + STACK_SIZE; . = ALIGN(8); _stack_top = .; } > RAM
    .seed (NOLOAD) : { KEEP(*(.seed)) } > SEED
}
