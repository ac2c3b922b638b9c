//! Replays a recorded HIL scenario through the firmware on a Cortex-M4 and reports, over
//! semihosting, whether every command equals the host's, plus instruction counts from SysTick.
//! Both images read the flight package from its flash slot (`memory.x`), not from the image.
//!
//! A release image flies only packages signed by a key compiled into it (`build.rs`,
//! `CKMFLY_TRUSTED_KEYS`); the `accept-unsigned` development image links no verifier.
//!
//! Output lines: `CKMFLY key=value ...`. No `core::fmt`: numbers are printed by hand so the
//! image's `.text` is the runtime's, not a formatter's.
#![no_std]
#![no_main]
#![cfg_attr(feature = "size-probe", allow(unused_imports, dead_code))]

use core::panic::PanicInfo;

use ckmfly_firmware::control::COMMAND_RECORD_LEN;
use ckmfly_firmware::control::SENSOR_RECORD_LEN;
use ckmfly_firmware::{Controller, ControllerConfig, Mode, PackageError, Sensors, parse};
use core::sync::atomic::{AtomicU32, Ordering};
use cortex_m::peripheral::SYST;
use cortex_m::peripheral::syst::SystClkSource;
use cortex_m_rt::{entry, exception};
use cortex_m_semihosting::{debug, hio};

/// Flash placement with the alignment a real package slot has (the DSP kernel's LDM needs it).
#[repr(C, align(8))]
struct Aligned<T: ?Sized>(T);

static BENCH_SLOT: &Aligned<[u8]> = &Aligned(*include_bytes!("../scenario/bench_actor.ckmf"));
static INPUTS: &[u8] = include_bytes!("../scenario/inputs.bin");
static COMMANDS: &[u8] = include_bytes!("../scenario/commands.bin");
static UAV: &[u8] = include_bytes!("../scenario/uav.bin");
static BENCH_PACKAGE: &[u8] = &BENCH_SLOT.0;

include!(concat!(env!("OUT_DIR"), "/trusted_keys.rs"));

/// The package in the slot, as this image accepts it: signed by a trusted key (release), or
/// whatever the parser accepts (the `accept-unsigned` development image; no verifier linked).
#[cfg(feature = "size-probe")]
fn load(slot: &'static [u8]) -> Result<ckmfly_firmware::FlightPackage<'static>, PackageError> {
    #[cfg(feature = "accept-unsigned")]
    {
        ckmfly_firmware::parse_slot(slot)
    }
    #[cfg(not(feature = "accept-unsigned"))]
    {
        let trust = ckmfly_firmware::Trust::signed_by(&TRUSTED_KEYS);
        ckmfly_firmware::parse_signed_slot(slot, trust)
    }
}

/// The signature refusals by name, for the replay's error line.
fn refusal(error: &PackageError) -> &'static [u8] {
    match error {
        PackageError::Unsigned => b"unsigned",
        PackageError::SignatureTruncated => b"signature-truncated",
        PackageError::SignatureUnsupported => b"signature-unsupported",
        PackageError::UnknownSigner => b"unknown-signer",
        PackageError::BadSignature => b"bad-signature",
        _ => b"package",
    }
}

/// The flight-package slot the linker script reserves (`memory.x`, region PACKAGE): the package
/// is flashed there apart from the image, and parsed in place.
fn flashed_slot() -> &'static [u8] {
    unsafe extern "C" {
        static __package_slot_start: u8;
        static __package_slot_end: u8;
    }
    let start = &raw const __package_slot_start;
    let end = &raw const __package_slot_end as usize;
    // Safety: the linker script defines both symbols around a region of code memory that the
    // program never writes and that lives for the whole run; flash reads as bytes.
    unsafe { core::slice::from_raw_parts(start, end.saturating_sub(start as usize)) }
}

const SYST_MASK: u32 = 0x00FF_FFFF;

struct Out(Option<hio::HostStream>);

impl Out {
    fn bytes(&mut self, b: &[u8]) {
        if let Some(s) = self.0.as_mut() {
            let _ = s.write_all(b);
        }
    }
    fn dec(&mut self, mut v: u64) {
        let mut buf = [0u8; 20];
        let mut i = buf.len();
        loop {
            i -= 1;
            buf[i] = b'0' + (v % 10) as u8;
            v /= 10;
            if v == 0 {
                break;
            }
        }
        self.bytes(&buf[i..]);
    }
    fn hex32(&mut self, v: u32) {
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
    fn kv(&mut self, key: &[u8], v: u64) {
        self.bytes(b" ");
        self.bytes(key);
        self.bytes(b"=");
        self.dec(v);
    }
}

/// SysTick wraps while its interrupt is on (the signature check outlasts one 24-bit period).
#[cfg(not(feature = "size-probe"))]
static SYSTICK_WRAPS: AtomicU32 = AtomicU32::new(0);

#[cfg(not(feature = "size-probe"))]
#[exception]
fn SysTick() {
    SYSTICK_WRAPS.fetch_add(1, Ordering::Relaxed);
}

/// SysTick ticks elapsed between two reads of the down-counter (24 bit).
fn elapsed(start: u32, end: u32) -> u32 {
    start.wrapping_sub(end) & SYST_MASK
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
#[cfg(not(feature = "size-probe"))]
const STACK_PAINT_BYTES: usize = 32 * 1024;
#[cfg(not(feature = "size-probe"))]
const STACK_PAINT: u32 = 0x5AFE_C0DE;

/// Paints the stack below this frame; returns the painted range (addresses).
#[cfg(not(feature = "size-probe"))]
#[inline(never)]
fn paint_stack() -> (usize, usize) {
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
#[cfg(not(feature = "size-probe"))]
fn stack_high_water((low, high): (usize, usize)) -> u64 {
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

fn fail(out: &mut Out, what: &[u8]) -> ! {
    out.bytes(b"CKMFLY error=");
    out.bytes(what);
    out.bytes(b"\n");
    debug::exit(debug::EXIT_FAILURE);
    loop {
        cortex_m::asm::nop();
    }
}

/// Sensor record the estimator writes each tick (size probe).
#[cfg(feature = "size-probe")]
static mut SENSOR_MAILBOX: [u8; SENSOR_RECORD_LEN] = [0; SENSOR_RECORD_LEN];
/// Command record the controller writes each tick (size probe).
#[cfg(feature = "size-probe")]
static mut COMMAND_MAILBOX: [u8; COMMAND_RECORD_LEN] = [0; COMMAND_RECORD_LEN];

#[cfg(feature = "size-probe")]
#[entry]
fn main() -> ! {
    let Ok(package) = load(flashed_slot()) else {
        loop {
            cortex_m::asm::wfi()
        }
    };
    let Ok(mut controller) = Controller::new(&package, 0, ControllerConfig::default()) else {
        loop {
            cortex_m::asm::wfi()
        }
    };
    loop {
        // Safety: single-threaded image, no interrupts touch the mailboxes; volatile so the
        // loop is kept as a real flight loop would be.
        let record = unsafe { core::ptr::read_volatile(&raw const SENSOR_MAILBOX) };
        let command = controller.step(&Sensors::from_record(&record));
        unsafe { core::ptr::write_volatile(&raw mut COMMAND_MAILBOX, command.to_record()) };
        cortex_m::asm::wfi();
    }
}

#[cfg(not(feature = "size-probe"))]
#[entry]
fn main() -> ! {
    let mut out = Out(hio::hstdout().ok());
    let Some(mut peripherals) = cortex_m::Peripherals::take() else {
        fail(&mut out, b"peripherals")
    };
    let syst = &mut peripherals.SYST;
    syst.set_clock_source(SystClkSource::Core);
    syst.set_reload(SYST_MASK);
    syst.clear_current();
    syst.enable_counter();
    let milli_instr_per_tick = calibrate();
    let to_instr = |ticks: u64| ticks * milli_instr_per_tick / 1000;

    #[cfg(feature = "profile-inference")]
    {
        let Ok(bench) = parse(BENCH_PACKAGE) else {
            fail(&mut out, b"bench")
        };
        let Some(actor) = bench.actor() else {
            fail(&mut out, b"actor")
        };
        core::hint::black_box(actor.infer(core::hint::black_box(&[100i16; 12])));
        debug::exit(debug::EXIT_SUCCESS);
    }
    // The signature check on its own, for its instruction count and stack depth at load.
    #[cfg(not(feature = "accept-unsigned"))]
    let (verify_ticks, verify_stack_bytes, package_len) = {
        let painted = paint_stack();
        syst.enable_interrupt();
        let (wraps, start) = (SYSTICK_WRAPS.load(Ordering::Relaxed), SYST::get_current());
        let trust = ckmfly_firmware::Trust::signed_by(&TRUSTED_KEYS);
        let verified = ckmfly_firmware::signature::verify_slot(flashed_slot(), trust);
        let (end, wraps_end) = (SYST::get_current(), SYSTICK_WRAPS.load(Ordering::Relaxed));
        syst.disable_interrupt();
        let verified = match verified {
            Ok(verified) => verified,
            Err(error) => fail(&mut out, refusal(&error)),
        };
        let ticks = wraps_end.wrapping_sub(wraps) as u64 * (SYST_MASK as u64 + 1) + start as u64
            - end as u64;
        (ticks, stack_high_water(painted), verified.package_len)
    };
    #[cfg(feature = "accept-unsigned")]
    let package_len = flashed_slot().len();
    // The flight loop's stack is measured on its own, below; the package parsed as `load`
    // does, its signature checked once above (`parse_signed_slot` = `verify_slot` + this).
    let painted = paint_stack();
    let slot = flashed_slot().get(..package_len).unwrap_or(&[]);
    let package = match ckmfly_firmware::parse_slot(slot) {
        Ok(package) => package,
        Err(error) => fail(&mut out, refusal(&error)),
    };
    let uav = ckmfly_shared::le::u32_at(UAV, 0).unwrap_or(0) as usize;
    let Ok(mut controller) = Controller::new(&package, uav, ControllerConfig::default()) else {
        fail(&mut out, b"uav")
    };
    // The package format's own CRC-32, as the host's trace uses (`ckmfly_hil::trace`).
    let mut digest = ckmfly_shared::header::CRC32.digest();
    let (mut ticks, mut mismatches, mut first_mismatch) = (0u64, 0u64, u64::MAX);
    let (mut step_max, mut step_sum, mut actor_max, mut actor_sum, mut actor_steps) =
        (0u32, 0u64, 0u32, 0u64, 0u64);
    for (input, expected) in INPUTS
        .chunks_exact(SENSOR_RECORD_LEN)
        .zip(COMMANDS.chunks_exact(COMMAND_RECORD_LEN))
    {
        let sensors = Sensors::from_record(input);
        let start = SYST::get_current();
        let command = controller.step(&sensors);
        let spent = elapsed(start, SYST::get_current());
        let record = command.to_record();
        digest.update(&record);
        if record[..] != expected[..] {
            mismatches += 1;
            first_mismatch = first_mismatch.min(ticks);
        }
        step_max = step_max.max(spent);
        step_sum += spent as u64;
        if command.mode == Mode::Actor {
            actor_max = actor_max.max(spent);
            actor_sum += spent as u64;
            actor_steps += 1;
        }
        ticks += 1;
    }
    // One 12-64-64-2 inference, on the bench actor, repeated to average out the tick quantum.
    let Ok(bench) = parse(BENCH_PACKAGE) else {
        fail(&mut out, b"bench package")
    };
    let Some(actor) = bench.actor() else {
        fail(&mut out, b"bench actor")
    };
    let mut obs = [0i16; 12];
    for (k, f) in obs.iter_mut().enumerate() {
        *f = (k as i16 * 997) % 4096 - 1024;
    }
    const REPEATS: u32 = 64;
    let mut check = 0i32;
    let start = SYST::get_current();
    for _ in 0..REPEATS {
        let a = actor.infer(core::hint::black_box(&obs));
        check = check.wrapping_add(a[0] as i32 ^ a[1] as i32);
    }
    let inference_ticks = elapsed(start, SYST::get_current()) as u64;

    out.bytes(b"CKMFLY");
    out.kv(b"ticks", ticks);
    out.kv(b"mismatches", mismatches);
    if first_mismatch != u64::MAX {
        out.kv(b"first_mismatch", first_mismatch);
    }
    out.bytes(b" crc32=");
    out.hex32(digest.finalize());
    out.bytes(b"\nCKMFLY");
    out.kv(b"milli_instr_per_systick", milli_instr_per_tick);
    out.kv(b"step_instr_max", to_instr(step_max as u64));
    out.kv(b"step_instr_mean", to_instr(step_sum / ticks.max(1)));
    out.kv(b"actor_steps", actor_steps);
    out.kv(b"actor_step_instr_max", to_instr(actor_max as u64));
    out.kv(
        b"actor_step_instr_mean",
        to_instr(actor_sum / actor_steps.max(1)),
    );
    out.kv(
        b"inference_instr",
        to_instr(inference_ticks) / REPEATS as u64,
    );
    out.kv(b"inference_check", check as u32 as u64);
    out.kv(b"stack_high_water_bytes", stack_high_water(painted));
    #[cfg(not(feature = "accept-unsigned"))]
    {
        out.bytes(b"\nCKMFLY signed=1");
        out.kv(b"trusted_keys", TRUSTED_KEYS.len() as u64);
        out.kv(b"verify_instr", to_instr(verify_ticks));
        out.kv(b"verify_stack_bytes", verify_stack_bytes);
    }
    out.bytes(b"\nCKMFLY done=1\n");
    debug::exit(debug::EXIT_SUCCESS);
    loop {
        cortex_m::asm::nop();
    }
}

/// Replay image: the firmware is written not to panic; if it ever does, the check fails loudly.
/// (`panic-locate` links the flight image with this handler, to find a panic path's callers.)
#[cfg(any(not(feature = "size-probe"), feature = "panic-locate"))]
#[panic_handler]
fn panic(_: &PanicInfo) -> ! {
    debug::exit(debug::EXIT_FAILURE);
    loop {
        cortex_m::asm::nop();
    }
}

/// Development flight image (no verifier): a link-time proof that no panic is reachable. The
/// handler calls a symbol that no object defines, so if any panic path survives optimisation
/// the link fails with `undefined symbol: ckmfly_flight_image_has_a_panic_path`.
#[cfg(all(
    feature = "size-probe",
    feature = "accept-unsigned",
    not(feature = "panic-locate")
))]
#[panic_handler]
fn panic(_: &PanicInfo) -> ! {
    unsafe extern "C" {
        fn ckmfly_flight_image_has_a_panic_path() -> !;
    }
    // Safety: never called in a correct image; in an image with a panic path it does not link.
    unsafe { ckmfly_flight_image_has_a_panic_path() }
}

/// Release flight image: the Ed25519 library keeps one bounds check the compiler cannot remove
/// (curve25519-dalek's NAF table lookup, unreachable for width-5 NAF digits), so the link-time
/// trick above cannot be used. `ckmfly-hil panic-sites` proves instead that every call into
/// the panic machinery sits inside the signature check, which returns before a controller
/// exists; a panic there leaves the aircraft on the ground, commanding nothing.
#[cfg(all(
    feature = "size-probe",
    not(feature = "accept-unsigned"),
    not(feature = "panic-locate")
))]
#[panic_handler]
fn panic(_: &PanicInfo) -> ! {
    loop {
        cortex_m::asm::wfi()
    }
}
