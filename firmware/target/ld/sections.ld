/* Section layout shared by every board; the board's script defines the regions CODE (flash, or
 * what stands in for it), RAM and TABLES (large constant weight tables), and __stack_size.
 *
 * RAM holds the stack first, at the bottom of the region: an overflow runs off the start of RAM and
 * faults, instead of silently overwriting .data and .bss. */
ENTRY(Reset_Handler)

SECTIONS
{
  .vectors : ALIGN(512)
  {
    KEEP(*(.vectors))
  } > CODE

  .text :
  {
    *(.text .text.*)
    *(.glue_7 .glue_7t .vfp11_veneer .v4_bx)
    KEEP(*(.init))
    KEEP(*(.fini))
  } > CODE

  .rodata : ALIGN(8)
  {
    *(.rodata .rodata.*)
  } > CODE

  /* Unwind tables: none with -fno-exceptions, but libgcc objects may bring a few entries. */
  .ARM.extab : { *(.ARM.extab* .gnu.linkonce.armextab.*) } > CODE
  .ARM.exidx :
  {
    __exidx_start = .;
    *(.ARM.exidx* .gnu.linkonce.armexidx.*)
    __exidx_end = .;
  } > CODE

  .preinit_array : ALIGN(4)
  {
    __preinit_array_start = .;
    KEEP(*(.preinit_array))
    __preinit_array_end = .;
  } > CODE

  .init_array : ALIGN(4)
  {
    __init_array_start = .;
    KEEP(*(SORT(.init_array.*)))
    KEEP(*(.init_array))
    __init_array_end = .;
  } > CODE

  /* Static destructors never run: main's return ends the program through semihosting. */
  /DISCARD/ : { *(.fini_array*) }

  .stack (NOLOAD) : ALIGN(8)
  {
    __stack_bottom = .;
    . += __stack_size;
    . = ALIGN(8);
    __stack_top = .;
  } > RAM

  .data : ALIGN(8)
  {
    __data_start = .;
    *(.data .data.*)
    . = ALIGN(4);
    __data_end = .;
  } > RAM AT > CODE
  __data_load = LOADADDR(.data);

  .bss (NOLOAD) : ALIGN(8)
  {
    __bss_start = .;
    *(.bss .bss.*)
    *(COMMON)
    . = ALIGN(4);
    __bss_end = .;
  } > RAM

  /* Large constant tables (the policy's weights): a section of their own, so a board can put them
   * in external memory. Place an object here with __attribute__((section(".tables"))). */
  .tables : ALIGN(8)
  {
    *(.tables .tables.*)
  } > TABLES
  __tables_region_start = ORIGIN(TABLES);
  __tables_region_end = ORIGIN(TABLES) + LENGTH(TABLES);
}
