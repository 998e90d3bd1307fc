/* QEMU's mps2-an386 (ARM MPS2 FPGA image AN386: Cortex-M4 with FPU), as QEMU's hw/arm/mps2.c
   maps it for AN385/AN386: 4 MiB ZBT SSRAM1 at 0x0000_0000 holds the code and the vector
   table (QEMU loads the ELF there and boots from its vector table), 4 MiB SSRAM2/3 at
   0x2000_0000 is the data RAM. On a real board, put its flash and RAM here instead. */
MEMORY
{
  FLASH : ORIGIN = 0x00000000, LENGTH = 4M
  RAM   : ORIGIN = 0x20000000, LENGTH = 4M
}
