//! The cargo-fuzz property (`ckmfly_firmware::fuzzing::fly_mutated`) on seeded random inputs:
//! a short pass every test run, on stable, beside the long libFuzzer runs (`fuzz/`, nightly).

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use ckmfly_firmware::fuzzing::Signing;
use ckmfly_firmware::{PackageError, Trust};

const BASE: &[u8] = include_bytes!("../../hil-sim/assets/bench_actor.ckmf");

#[test]
fn seeded_mutations_parse_and_fly_within_the_envelope() {
    let mut rng = ChaCha8Rng::seed_from_u64(0xF022);
    let (mut accepted, mut runs) = (0, 0);
    let (mut unsigned_refused, mut forged_refused) = (Vec::new(), Vec::new());
    for _ in 0..400 {
        let len = rng.random_range(1..400);
        let mut data: Vec<u8> = (0..len).map(|_| rng.random()).collect();
        // One to three edits, so that many mutants still decode and get flown; signed, unsigned
        // or forged (bits 4-5).
        data[0] = rng.random_range(1..4) | rng.random_range(0..4u8) << 4;
        runs += 1;
        assert_eq!(
            ckmfly_firmware::fuzzing::fly_mutated(BASE, &data),
            Ok(()),
            "{data:?}"
        );
        let (bytes, signing, _) = ckmfly_firmware::fuzzing::mutated_package(BASE, &data);
        let trusted = [ckmfly_firmware::fuzzing::fuzz_public_key()];
        let verdict = ckmfly_firmware::parse_signed(&bytes, Trust::signed_by(&trusted));
        match signing {
            Signing::Signed => accepted += usize::from(verdict.is_ok()),
            Signing::Unsigned => unsigned_refused.push(verdict.unwrap_err()),
            Signing::Forged => forged_refused.push(verdict.unwrap_err()),
        }
    }
    // The pass must fly packages, not only refuse them, and must have tried both attacks.
    assert!(accepted > runs / 8, "{accepted} of {runs} mutants accepted");
    assert!(
        unsigned_refused
            .iter()
            .all(|e| *e == PackageError::Unsigned)
    );
    assert!(
        forged_refused
            .iter()
            .all(|e| *e == PackageError::BadSignature)
    );
    assert!(unsigned_refused.len() > 50 && forged_refused.len() > 50);
}
