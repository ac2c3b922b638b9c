/* QEMU mps2-an386, the boot stage: reset starts here (code memory at 0). It verifies the
   package in the slot, checks its sequence number against the security record and its window
   against GNSS time, writes the record, and starts the flight image at 0x0002_0000. */
MEMORY
{
  FLASH      : ORIGIN = 0x00000000, LENGTH = 96K
  KEY_UPDATE : ORIGIN = 0x00018000, LENGTH = 4K
  FLIGHT     : ORIGIN = 0x00020000, LENGTH = 0x002E0000
  PACKAGE    : ORIGIN = 0x00300000, LENGTH = 1M
  RAM        : ORIGIN = 0x20000100, LENGTH = 0x003FFF00
}
