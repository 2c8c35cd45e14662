/* flatrate firmware replay — the sections, shared by the memory maps (mps2_an386.ld, stm32f405.ld).
 * Each map defines the regions CODE (read-only, executed in place), DATA (.data, .bss, heap) and
 * STACKMEM (the main stack), and the sizes STACK_SIZE and HEAP_SIZE. */
ENTRY(fw_reset_handler)

SECTIONS
{
  .text :
  {
    KEEP(*(.vectors))
    *(.text .text.*)
    KEEP(*(.init))
    KEEP(*(.fini))
    . = ALIGN(4);
  } > CODE

  /* constants and the recorded flights (not code: .text is the program's code alone) */
  .rodata : ALIGN(4)
  {
    *(.rodata .rodata.*)
    . = ALIGN(4);
  } > CODE

  .ARM.extab : { *(.ARM.extab* .gnu.linkonce.armextab.*) } > CODE
  .ARM.exidx : { __exidx_start = .; *(.ARM.exidx* .gnu.linkonce.armexidx.*) __exidx_end = .; } > CODE

  .init_array :
  {
    . = ALIGN(4);
    __init_array_start = .;
    KEEP(*(SORT(.init_array.*)))
    KEEP(*(.init_array))
    __init_array_end = .;
  } > CODE

  .data : ALIGN(4)
  {
    __data_start = .;
    *(.data .data.*)
    . = ALIGN(4);
    __data_end = .;
  } > DATA AT > CODE
  __data_load = LOADADDR(.data);

  .bss (NOLOAD) : ALIGN(8)
  {
    __bss_start = .;
    *(.bss .bss.*)
    *(COMMON)
    . = ALIGN(8);
    __bss_end = .;
  } > DATA

  .heap (NOLOAD) : ALIGN(8)
  {
    __heap_start = .;
    end = .;
    . = . + HEAP_SIZE;
    __heap_end = .;
  } > DATA

  .stack (NOLOAD) : ALIGN(8)
  {
    __stack_bottom = .;
    . = . + STACK_SIZE;
    . = ALIGN(8);
    __stack_top = .;
  } > STACKMEM

  /DISCARD/ : { *(.comment) *(.ARM.attributes.discard) }
}
