/* QEMU mps2-an386 (Cortex-M4), the flight image: 4 MiB code memory at 0, 4 MiB SRAM at
   0x2000_0000. The boot stage owns the first 128 KiB of code memory (boot-memory.x) and starts
   this image at 0x0002_0000 once the package has verified. The top MiB is the flight-package
   slot: the image does not contain the package, it is flashed there on its own (`ckmfly
   export`, then a flashing tool; in CI, QEMU's generic loader with the exported Intel HEX).
   RAM's first 256 bytes are the mailboxes and the boot hand-off (src/lib.rs).
   hil-sim/src/qemu.rs holds the same addresses. */
MEMORY
{
  FLASH   : ORIGIN = 0x00020000, LENGTH = 0x002E0000
  PACKAGE : ORIGIN = 0x00300000, LENGTH = 1M
  RAM     : ORIGIN = 0x20000100, LENGTH = 0x003FFF00
}

__package_slot_start = ORIGIN(PACKAGE);
__package_slot_end = ORIGIN(PACKAGE) + LENGTH(PACKAGE);
