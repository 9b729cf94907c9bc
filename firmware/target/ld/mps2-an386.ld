/* QEMU mps2-an386 (Arm MPS2 with the AN386 FPGA image, Cortex-M4), as QEMU 7.2 maps it (checked with
 * `info mtree`): no PSRAM at 0x60000000 on this image, but 16 MiB of SSRAM at 0x21000000. */
MEMORY
{
  CODE   (rx)  : ORIGIN = 0x00000000, LENGTH = 4M   /* ZBT SSRAM1 */
  RAM    (rwx) : ORIGIN = 0x20000000, LENGTH = 4M   /* ZBT SSRAM2 and 3 */
  TABLES (r)   : ORIGIN = 0x21000000, LENGTH = 16M  /* SSRAM */
}
__stack_size = DEFINED(__stack_size) ? __stack_size : 64K;
INCLUDE sections.ld
