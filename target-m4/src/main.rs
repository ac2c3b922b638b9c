//! The flight image: replays a recorded HIL scenario through the firmware on a Cortex-M4 and
//! reports, over semihosting, whether every command equals the host's, plus instruction counts
//! from SysTick (`size-probe`: the minimal flight loop, for its size and its no-panic proof).
//!
//! It holds no signature verifier. The boot stage (`src/bin/boot.rs`) runs first, from reset:
//! it checks the package's signature, sequence number and window, then starts this image with a
//! hand-off naming the package's length ([`ckmfly_target_m4::Handoff`]). Without one this
//! image flies nothing.
//!
//! Output lines: `CKMFLY key=value ...`. No `core::fmt`: numbers are printed by hand so the
//! image's `.text` is the runtime's, not a formatter's.
#![no_std]
#![no_main]
#![cfg_attr(feature = "size-probe", allow(unused_imports, dead_code))]

use core::panic::PanicInfo;

use ckmfly_firmware::control::COMMAND_RECORD_LEN;
use ckmfly_firmware::control::SENSOR_RECORD_LEN;
use ckmfly_firmware::{Controller, ControllerConfig, Mode, Sensors, parse};
use ckmfly_target_m4::{
    Handoff, Out, elapsed, fail, package_slot, paint_stack, stack_high_water,
    start_instruction_meter,
};
use cortex_m::peripheral::SYST;
use cortex_m_rt::entry;
use cortex_m_semihosting::debug;

/// Flash placement with the alignment a real package slot has (the DSP kernel's LDM needs it).
#[repr(C, align(8))]
struct Aligned<T: ?Sized>(T);

static BENCH_SLOT: &Aligned<[u8]> = &Aligned(*include_bytes!("../scenario/bench_actor.ckmf"));
static INPUTS: &[u8] = include_bytes!("../scenario/inputs.bin");
static COMMANDS: &[u8] = include_bytes!("../scenario/commands.bin");
static UAV: &[u8] = include_bytes!("../scenario/uav.bin");
static BENCH_PACKAGE: &[u8] = &BENCH_SLOT.0;

/// The package the boot stage verified: the first `package_len` bytes of the slot.
fn verified_package() -> Option<&'static [u8]> {
    let handoff = Handoff::take()?;
    package_slot().get(..handoff.package_len as usize)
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
    let Some(Ok(package)) = verified_package().map(ckmfly_firmware::parse_slot) else {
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
    let mut out = Out::open();
    let Some(mut peripherals) = cortex_m::Peripherals::take() else {
        fail(&mut out, b"peripherals")
    };
    let syst = &mut peripherals.SYST;
    let milli_instr_per_tick = start_instruction_meter(syst);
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
    // The flight loop's stack is measured on its own; the package parsed as the size probe
    // does, in place, after the boot stage verified it.
    let painted = paint_stack();
    let Some(slot) = verified_package() else {
        fail(&mut out, b"no-boot-handoff")
    };
    let package = match ckmfly_firmware::parse_slot(slot) {
        Ok(package) => package,
        Err(error) => fail(&mut out, error.code().as_bytes()),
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

/// Flight image (no verifier, the boot stage holds it): a link-time proof that no panic is
/// reachable. The handler calls a symbol that no object defines, so if any panic path survives
/// optimisation the link fails with `undefined symbol: ckmfly_flight_image_has_a_panic_path`.
#[cfg(all(feature = "size-probe", not(feature = "panic-locate")))]
#[panic_handler]
fn panic(_: &PanicInfo) -> ! {
    unsafe extern "C" {
        fn ckmfly_flight_image_has_a_panic_path() -> !;
    }
    // Safety: never called in a correct image; in an image with a panic path it does not link.
    unsafe { ckmfly_flight_image_has_a_panic_path() }
}
