/* QEMU mps2-an386 (Cortex-M4): 4 MiB code memory at 0, 4 MiB SRAM at 0x2000_0000.
   The top MiB of code memory is the flight-package slot: the image does not contain the
   package, it is flashed there on its own (`ckmfly export`, then a flashing tool; in CI, QEMU's
   generic loader with the exported Intel HEX). hil-sim/src/qemu.rs holds the same address. */
MEMORY
{
  FLASH   : ORIGIN = 0x00000000, LENGTH = 3M
  PACKAGE : ORIGIN = 0x00300000, LENGTH = 1M
  RAM     : ORIGIN = 0x20000000, LENGTH = 4M
}

__package_slot_start = ORIGIN(PACKAGE);
__package_slot_end = ORIGIN(PACKAGE) + LENGTH(PACKAGE);
