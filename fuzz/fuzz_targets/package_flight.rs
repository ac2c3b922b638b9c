//! Mutated, re-signed flight packages: every package the parser accepts is flown for
//! `fuzzing::TICKS` control ticks per UAV with arbitrary sensor input. A panic (overflow
//! checks are on), or a command above a_max, is a finding.
#![no_main]

use libfuzzer_sys::fuzz_target;

/// The shipped stress package (12-64-64-2 actor, row-pair weights, 64 × 64 CKM).
const BASE: &[u8] = include_bytes!("../../hil-sim/assets/bench_actor.ckmf");

fuzz_target!(|data: &[u8]| {
    if let Err(finding) = ckmfly_firmware::fuzzing::fly_mutated(BASE, data) {
        panic!("{finding:?}");
    }
});
