/* QEMU mps2-an386 (ARM AN386: Cortex-M4 with FPU on the MPS2 board).
 * QEMU's memory map of this machine (hw/arm/mps2.c):
 *   0x0000_0000  ZBT SSRAM1, 4 MiB   -- code memory; QEMU loads -kernel ELF here. We call it FLASH.
 *   0x2000_0000  ZBT SSRAM2/3, 4 MiB -- data memory. We call it RAM.
 * A real STM32F407 has 1 MiB of flash at 0x0800_0000 and 128 KiB (+64 KiB CCM) of RAM; the sizes
 * the firmware reports (llvm-size, run.sh) are what matter for such a part, not these limits. */
MEMORY
{
  FLASH : ORIGIN = 0x00000000, LENGTH = 4M
  RAM   : ORIGIN = 0x20000000, LENGTH = 4M
}
