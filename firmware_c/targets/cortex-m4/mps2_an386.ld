/* Memory map of the MPS2 AN386 (Cortex-M4) as qemu models it: 4 MiB of code SRAM at 0,
   4 MiB of data SRAM at 0x20000000. The vector table must sit at address 0. */
MEMORY
{
  CODE (rx)  : ORIGIN = 0x00000000, LENGTH = 4M
  RAM  (rwx) : ORIGIN = 0x20000000, LENGTH = 4M
}
ENTRY(_start)

SECTIONS
{
  .text : {
    KEEP(*(.vectors))
    *(.text .text.*)
    KEEP(*(.init)) KEEP(*(.fini))
    *(.rodata .rodata.*)
    . = ALIGN(4);
    __preinit_array_start = .; KEEP(*(.preinit_array)) __preinit_array_end = .;
    __init_array_start = .; KEEP(*(SORT(.init_array.*))) KEEP(*(.init_array)) __init_array_end = .;
    __fini_array_start = .; KEEP(*(SORT(.fini_array.*))) KEEP(*(.fini_array)) __fini_array_end = .;
  } > CODE
  /* The controller's calibration blocks (const, pzc_controller.c): a section of their own, so a
     calibration tool and the A2L file find them at one address range. */
  .pzc_calibration : ALIGN(4) {
    __pzc_calibration_start = .; KEEP(*(.pzc_calibration)) __pzc_calibration_end = .;
  } > CODE
  .ARM.exidx : { *(.ARM.exidx* .gnu.linkonce.armexidx.*) } > CODE
  .data : { *(.data .data.*) . = ALIGN(4); } > RAM
  .bss (NOLOAD) : {
    __bss_start__ = .; *(.bss .bss.*) *(COMMON) . = ALIGN(4); __bss_end__ = .;
  } > RAM
  end = .;
  __end__ = .;
  __stack_top = ORIGIN(RAM) + LENGTH(RAM);
}
