//! What the boot stage and the flight images on the QEMU target share: the memory layout they
//! meet at (mailboxes, the boot hand-off, the security record's flash), the console writer, and
//! the SysTick instruction meter.
//!
//! Code memory (mps2-an386: 4 MiB at 0, `memory.x` and `boot-memory.x`):
//!
//! | address | size | what |
//! | --- | --- | --- |
//! | `0x0000_0000` | 96 KiB | boot stage (`src/bin/boot.rs`): the Ed25519 verifier lives only here |
//! | `0x0001_8000` | 4 KiB | key-update slot (a signed record, flashed like a package) |
//! | `0x0002_0000` | 2,944 KiB | flight image (replay or size probe): no verifier |
//! | `0x0030_0000` | 1 MiB | flight-package slot |
//!
//! RAM (`0x2000_0000`, 4 MiB): the first 256 bytes are mailboxes neither image's linker
//! places anything in; the rest is each image's own while it runs.
//!
//! The security record's two slots (`ckmfly_firmware::boot`) sit in the 16 MiB PSRAM at
//! `0x2100_0000`, which QEMU can back with a shared file
//! (`-object memory-backend-file,share=on`): it stands in for the two flash sectors a flight
//! controller keeps it in, and survives a restart of QEMU as flash survives a power cycle.
#![no_std]

use cortex_m::peripheral::SYST;
use cortex_m_semihosting::{debug, hio};

/// Where the flight image starts (its vector table).
pub const FLIGHT_IMAGE_ADDRESS: u32 = 0x0002_0000;
/// Where the key-update slot starts.
pub const KEY_UPDATE_SLOT_ADDRESS: u32 = 0x0001_8000;
/// Bytes of the key-update slot.
pub const KEY_UPDATE_SLOT_LEN: usize = 4096;
/// GNSS time mailbox: Unix seconds as a little-endian u64, 0 until the receiver has a fix (QEMU:
/// written by the harness's generic loader).
pub const GNSS_TIME_ADDRESS: u32 = 0x2000_0000;
/// Power-cut trial mailbox (boot stage built with `power-cut-trials` only): the number of flash
/// byte operations after which power is lost (the last one done), 0 for none.
pub const POWER_CUT_ADDRESS: u32 = 0x2000_0008;
/// The boot stage's hand-off to the flight image.
pub const HANDOFF_ADDRESS: u32 = 0x2000_0010;
/// The security record's slot A; slot B follows one 4 KiB sector later.
pub const RECORD_SLOT_A_ADDRESS: u32 = 0x2100_0000;
/// Distance between the two record slots (one flash sector).
pub const RECORD_SECTOR_LEN: u32 = 0x1000;

/// "CKBT": the boot stage verified the package in the slot.
pub const HANDOFF_MAGIC: u32 = 0x5442_4B43;

/// What the boot stage tells the flight image: the package in the slot passed the signature,
/// the counter and the window, and how long it is. Not a security boundary (RAM can be
/// written by anything that runs first); it keeps the flight image from flying a slot it was
/// not started for, such as one started without the boot stage.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(C)]
pub struct Handoff {
    /// [`HANDOFF_MAGIC`].
    pub magic: u32,
    /// Header plus payload bytes of the verified package.
    pub package_len: u32,
    /// Its sequence number (0 when unsigned, development boot stage).
    pub sequence: u64,
}

impl Handoff {
    /// Writes the hand-off.
    pub fn write(&self) {
        // Safety: the mailbox area is reserved RAM (both linker scripts start RAM above it).
        unsafe { core::ptr::write_volatile(HANDOFF_ADDRESS as *mut Handoff, *self) }
    }

    /// The hand-off the boot stage left, if any; cleared once read so a reset without the boot
    /// stage finds none.
    pub fn take() -> Option<Handoff> {
        let at = HANDOFF_ADDRESS as *mut Handoff;
        // Safety: as in `write`.
        let handoff = unsafe { core::ptr::read_volatile(at) };
        unsafe {
            core::ptr::write_volatile(
                at,
                Handoff {
                    magic: 0,
                    package_len: 0,
                    sequence: 0,
                },
            )
        };
        (handoff.magic == HANDOFF_MAGIC).then_some(handoff)
    }
}

/// Reads a little-endian u64 mailbox.
pub fn read_mailbox_u64(address: u32) -> u64 {
    // Safety: mailbox addresses are reserved RAM.
    unsafe { core::ptr::read_volatile(address as *const u64) }
}

/// The flight-package slot in code memory.
pub fn package_slot() -> &'static [u8] {
    // Safety: the region is code memory no image writes, alive for the whole run.
    unsafe { core::slice::from_raw_parts(0x0030_0000 as *const u8, 0x0010_0000) }
}

/// The key-update slot in code memory.
pub fn key_update_slot() -> &'static [u8] {
    // Safety: as for the package slot.
    unsafe {
        core::slice::from_raw_parts(KEY_UPDATE_SLOT_ADDRESS as *const u8, KEY_UPDATE_SLOT_LEN)
    }
}

/// Console lines `CKMFLY key=value ...` over semihosting. No `core::fmt`: numbers are printed
/// by hand so an image's `.text` is its own, not a formatter's.
pub struct Out(pub Option<hio::HostStream>);

impl Out {
    /// The semihosting console.
    pub fn open() -> Out {
        Out(hio::hstdout().ok())
    }
    /// Raw bytes.
    pub fn bytes(&mut self, b: &[u8]) {
        if let Some(s) = self.0.as_mut() {
            let _ = s.write_all(b);
        }
    }
    /// A decimal number.
    pub fn dec(&mut self, mut v: u64) {
        // u64::MAX has 20 digits. `get` rather than indexing: the boot stage's panic-site
        // check admits no bounds check outside the verifier.
        let mut buf = [0u8; 20];
        let mut i = buf.len();
        while let Some(slot) = i.checked_sub(1).and_then(|k| buf.get_mut(k)) {
            *slot = b'0' + (v % 10) as u8;
            i -= 1;
            v /= 10;
            if v == 0 {
                break;
            }
        }
        self.bytes(buf.get(i..).unwrap_or(&[]));
    }
    /// Eight hex digits.
    pub fn hex32(&mut self, v: u32) {
        let mut buf = [0u8; 8];
        for (k, b) in buf.iter_mut().enumerate() {
            let nibble = (v >> (28 - 4 * k)) & 0xF;
            *b = if nibble < 10 {
                b'0' + nibble as u8
            } else {
                b'a' + nibble as u8 - 10
            };
        }
        self.bytes(&buf);
    }
    /// ` key=value`.
    pub fn kv(&mut self, key: &[u8], v: u64) {
        self.bytes(b" ");
        self.bytes(key);
        self.bytes(b"=");
        self.dec(v);
    }
}

/// Prints `CKMFLY error=WHAT` and ends the run with a failure: the aircraft stays on the ground.
pub fn fail(out: &mut Out, what: &[u8]) -> ! {
    out.bytes(b"CKMFLY error=");
    out.bytes(what);
    out.bytes(b"\n");
    debug::exit(debug::EXIT_FAILURE);
    loop {
        cortex_m::asm::nop();
    }
}

/// SysTick's 24-bit mask.
pub const SYST_MASK: u32 = 0x00FF_FFFF;

/// SysTick ticks elapsed between two reads of the down-counter (24 bit).
pub fn elapsed(start: u32, end: u32) -> u32 {
    start.wrapping_sub(end) & SYST_MASK
}

/// Starts SysTick free-running on the core clock over its 24-bit range and returns its
/// instructions per tick (× 1000), as both images measure with it.
pub fn start_instruction_meter(syst: &mut cortex_m::peripheral::SYST) -> u64 {
    use cortex_m::peripheral::syst::SystClkSource;
    syst.set_clock_source(SystClkSource::Core);
    syst.set_reload(SYST_MASK);
    syst.clear_current();
    syst.enable_counter();
    calibrate()
}

/// Instructions per SysTick tick (× 1000), from a loop of known length: `subs` + `bne` per pass.
fn calibrate() -> u64 {
    let passes: u32 = 20_000;
    let start = SYST::get_current();
    // Safety: a register-only countdown loop; touches no memory.
    unsafe {
        core::arch::asm!("2:", "subs {n}, #1", "bne 2b", n = inout(reg) passes => _, options(nomem, nostack));
    }
    let ticks = elapsed(start, SYST::get_current()).max(1) as u64;
    2 * passes as u64 * 1000 / ticks
}

/// Bytes below the current stack pointer painted for the high-water mark.
pub const STACK_PAINT_BYTES: usize = 32 * 1024;
const STACK_PAINT: u32 = 0x5AFE_C0DE;

/// Paints the stack below this frame; returns the painted range (addresses).
#[inline(never)]
pub fn paint_stack() -> (usize, usize) {
    let sp = cortex_m::register::msp::read() as usize;
    let (low, high) = ((sp - STACK_PAINT_BYTES) & !3, sp - 64);
    let mut at = low;
    while at < high {
        // Safety: RAM below the live stack (4 MiB of SRAM on mps2-an386), not yet used.
        unsafe { core::ptr::write_volatile(at as *mut u32, STACK_PAINT) };
        at += 4;
    }
    (low, high)
}

/// Deepest stack use since reset (bytes): from the top of the stack to the lowest word whose
/// paint was overwritten.
pub fn stack_high_water((low, high): (usize, usize)) -> u64 {
    unsafe extern "C" {
        static _stack_start: u8;
    }
    let top = &raw const _stack_start as usize;
    let mut at = low;
    // Safety: reads the painted range only.
    while at < high && unsafe { core::ptr::read_volatile(at as *const u32) } == STACK_PAINT {
        at += 4;
    }
    (top - at) as u64
}
