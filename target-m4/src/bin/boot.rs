//! The boot stage: runs from reset, decides whether the flashed package may fly, and only then
//! starts the flight image (the MCUboot layout: the verifier, and its one unprovable panic
//! site, live here, so the flight image that flies links none and keeps its no-panic proof).
//!
//! 1. Reads the security record (`ckmfly_firmware::boot`): trusted and retired keys, the highest
//!    sequence number accepted; a blank aircraft trusts the keys built in (`build.rs`).
//! 2. Applies a key update flashed into its slot, if there is a new one (one record write).
//! 3. Checks the package: signature by a trusted key, not a retired one; sequence number not
//!    below the highest accepted.
//! 4. Waits for GNSS time, then checks the package's validity window.
//! 5. Writes the record with the package's number (only now, after every check passed), then
//!    hands the package's length to the flight image and starts it.
//!
//! Any refusal prints `CKMFLY error=NAME` and stays on the ground: the flight image never runs.
#![no_std]
#![no_main]

use core::panic::PanicInfo;
use core::sync::atomic::{AtomicU32, Ordering};

use ckmfly_firmware::boot::{self, RECORD_LEN, RecordFlash, Slot};
use ckmfly_firmware::shared::keyupdate::KeyUpdateFormatError;
use ckmfly_target_m4::{
    FLIGHT_IMAGE_ADDRESS, GNSS_TIME_ADDRESS, HANDOFF_MAGIC, Handoff, Out, RECORD_SECTOR_LEN,
    RECORD_SLOT_A_ADDRESS, SYST_MASK, fail, key_update_slot, package_slot, paint_stack,
    read_mailbox_u64, stack_high_water, start_instruction_meter,
};
use cortex_m::peripheral::SYST;
use cortex_m_rt::{entry, exception};
use cortex_m_semihosting::debug;

include!(concat!(env!("OUT_DIR"), "/trusted_keys.rs"));

/// Development boot stage: unsigned packages start the flight image too.
const ACCEPT_UNSIGNED: bool = cfg!(feature = "accept-unsigned");

/// Polls of the GNSS time mailbox before giving up (the aircraft stays on the ground).
const GNSS_POLLS: u32 = 1_000_000;

/// The record's two sectors, memory-mapped (QEMU: the file-backed PSRAM, src/lib.rs). Erase
/// writes 0xFF, program clears bits, one byte at a time, as NOR flash does.
struct MappedFlash {
    /// Byte operations left before the power is cut (`power-cut-trials` only).
    #[cfg(feature = "power-cut-trials")]
    budget: u32,
}

impl MappedFlash {
    fn address(slot: Slot) -> u32 {
        match slot {
            Slot::A => RECORD_SLOT_A_ADDRESS,
            Slot::B => RECORD_SLOT_A_ADDRESS + RECORD_SECTOR_LEN,
        }
    }

    /// One byte operation; in a power-cut trial, the power goes right after the last one the
    /// budget allows.
    fn write(&mut self, at: u32, byte: u8) {
        // Safety: `at` lies in one of the record's two sectors, RAM reserved for them.
        unsafe { core::ptr::write_volatile(at as *mut u8, byte) }
        #[cfg(feature = "power-cut-trials")]
        if self.budget > 0 {
            self.budget -= 1;
            if self.budget == 0 {
                let mut out = Out::open();
                out.bytes(b"CKMFLY power_cut=1\n");
                debug::exit(debug::EXIT_SUCCESS);
            }
        }
    }
}

impl RecordFlash for MappedFlash {
    fn read(&self, slot: Slot) -> [u8; RECORD_LEN] {
        // Safety: the sector is mapped and at least RECORD_LEN long.
        unsafe { core::ptr::read_volatile(Self::address(slot) as *const [u8; RECORD_LEN]) }
    }

    fn erase(&mut self, slot: Slot) {
        let base = Self::address(slot);
        for at in 0..RECORD_LEN as u32 {
            self.write(base + at, 0xFF);
        }
    }

    fn program(&mut self, slot: Slot, bytes: &[u8; RECORD_LEN]) {
        let base = Self::address(slot);
        for (at, byte) in (0u32..).zip(bytes) {
            // Safety: as in `read`.
            let erased = unsafe { core::ptr::read_volatile((base + at) as *const u8) };
            self.write(base + at, erased & byte);
        }
    }
}

static SYSTICK_WRAPS: AtomicU32 = AtomicU32::new(0);

#[exception]
fn SysTick() {
    SYSTICK_WRAPS.fetch_add(1, Ordering::Relaxed);
}

/// SysTick ticks since boot (the interrupt counts wraps of the 24-bit counter).
fn now_ticks() -> u64 {
    loop {
        let wraps = SYSTICK_WRAPS.load(Ordering::Relaxed);
        let current = SYST::get_current();
        if SYSTICK_WRAPS.load(Ordering::Relaxed) == wraps {
            return wraps as u64 * (SYST_MASK as u64 + 1) + (SYST_MASK - current) as u64;
        }
    }
}

fn slot_name(slot: Option<Slot>) -> u64 {
    match slot {
        None => 0,
        Some(Slot::A) => 1,
        Some(Slot::B) => 2,
    }
}

#[entry]
fn main() -> ! {
    let mut out = Out::open();
    let Some(mut peripherals) = cortex_m::Peripherals::take() else {
        fail(&mut out, b"peripherals")
    };
    let syst = &mut peripherals.SYST;
    let milli_instr_per_tick = start_instruction_meter(syst);
    let to_instr = |ticks: u64| ticks * milli_instr_per_tick / 1000;
    let painted = paint_stack();
    syst.enable_interrupt();
    let start = now_ticks();

    let mut flash = MappedFlash {
        #[cfg(feature = "power-cut-trials")]
        budget: read_mailbox_u64(ckmfly_target_m4::POWER_CUT_ADDRESS) as u32,
    };
    let mut stored = boot::load(&flash, &TRUSTED_KEYS);
    out.bytes(b"CKMFLY record_generation=");
    out.dec(stored.state.generation());
    out.kv(b"record_slot", slot_name(stored.slot));
    out.kv(b"highest_sequence", stored.state.highest_sequence());
    out.kv(b"trusted_keys", stored.state.trusted().len() as u64);
    out.kv(b"retired_keys", stored.state.retired().len() as u64);
    out.bytes(b"\n");

    // A key update in its slot: applied once (a second boot finds it stale and goes on).
    match boot::apply_key_update(&stored.state, key_update_slot()) {
        Ok(next) => {
            stored = boot::commit(&mut flash, &stored, &next);
            out.bytes(b"CKMFLY key_update=applied");
            out.kv(b"trusted_keys", stored.state.trusted().len() as u64);
            out.kv(b"retired_keys", stored.state.retired().len() as u64);
            out.kv(b"highest_sequence", stored.state.highest_sequence());
            out.bytes(b"\n");
        }
        Err(boot::KeyUpdateError::Format(KeyUpdateFormatError::Missing)) => {}
        Err(boot::KeyUpdateError::Stale) => out.bytes(b"CKMFLY key_update=stale\n"),
        Err(error) => fail(&mut out, error.code().as_bytes()),
    }

    let verify_start = now_ticks();
    let admitted = match boot::admit(package_slot(), &stored.state, ACCEPT_UNSIGNED) {
        Ok(admitted) => admitted,
        Err(error) => fail(&mut out, error.code().as_bytes()),
    };
    let verify_ticks = now_ticks() - verify_start;

    // Before take-off the receiver gets a fix; until then the window cannot be checked.
    let wait_start = now_ticks();
    let mut now_s = 0;
    for _ in 0..GNSS_POLLS {
        now_s = read_mailbox_u64(GNSS_TIME_ADDRESS);
        if now_s != 0 {
            break;
        }
    }
    if now_s == 0 {
        fail(&mut out, b"no-gnss-time");
    }
    let wait_ticks = now_ticks() - wait_start;
    if let Err(error) = admitted.check_time(now_s) {
        fail(&mut out, error.code().as_bytes());
    }

    let record_start = now_ticks();
    let before = stored;
    stored = boot::commit(&mut flash, &stored, &admitted.state_after(&stored.state));
    let record_ticks = now_ticks() - record_start;
    let boot_ticks = now_ticks() - start - wait_ticks;
    syst.disable_interrupt();
    syst.disable_counter();

    let sequence = admitted.verified.stamp.map_or(0, |s| s.sequence);
    Handoff {
        magic: HANDOFF_MAGIC,
        package_len: admitted.verified.package_len as u32,
        sequence,
    }
    .write();
    out.bytes(b"CKMFLY boot=ok");
    out.kv(b"signed", admitted.verified.signer.is_some() as u64);
    out.kv(b"sequence", sequence);
    out.kv(b"record_written", (stored != before) as u64);
    out.kv(b"record_generation", stored.state.generation());
    out.kv(b"record_slot", slot_name(stored.slot));
    out.kv(b"verify_instr", to_instr(verify_ticks));
    out.kv(b"record_write_instr", to_instr(record_ticks));
    out.kv(b"boot_instr", to_instr(boot_ticks));
    out.kv(b"boot_stack_bytes", stack_high_water(painted));
    out.bytes(b"\n");

    // A power-cut trial stops where the flight image would start (its console is the trial's).
    #[cfg(feature = "power-cut-trials")]
    debug::exit(debug::EXIT_SUCCESS);

    // Safety: the flight image is flashed at FLIGHT_IMAGE_ADDRESS with its vector table first
    // (flight-memory.x); SysTick is off, so no exception fires between the two vector tables.
    unsafe {
        peripherals.SCB.vtor.write(FLIGHT_IMAGE_ADDRESS);
        cortex_m::asm::bootload(FLIGHT_IMAGE_ADDRESS as *const u32)
    }
}

/// The Ed25519 library keeps one bounds check the compiler cannot remove (curve25519-dalek's
/// NAF table lookup, unreachable for width-5 NAF digits). `ckmfly-hil panic-sites` proves every
/// call into the panic machinery sits inside the signature check; were it ever reached, the
/// core parks here, before the flight image exists: the aircraft stays on the ground.
#[panic_handler]
fn panic(_: &PanicInfo) -> ! {
    debug::exit(debug::EXIT_FAILURE);
    loop {
        cortex_m::asm::wfi()
    }
}
