/* QEMU mps2-an500 (Arm MPS2 with the AN500 FPGA image, Cortex-M7), as QEMU 7.2 maps it. The code
 * region is RAM on this board (QEMU loads the ELF into it); on a real part it is flash. */
MEMORY
{
  CODE   (rx)  : ORIGIN = 0x00000000, LENGTH = 4M   /* ZBT SSRAM1 */
  RAM    (rwx) : ORIGIN = 0x20000000, LENGTH = 4M   /* ZBT SSRAM2 and 3 */
  TABLES (r)   : ORIGIN = 0x60000000, LENGTH = 16M  /* PSRAM */
}
__stack_size = DEFINED(__stack_size) ? __stack_size : 64K;
INCLUDE sections.ld
