//! The cargo-fuzz property (`ckmfly_firmware::fuzzing::fly_mutated`) on seeded random inputs:
//! a short pass every test run, on stable, beside the long libFuzzer runs (`fuzz/`, nightly).

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const BASE: &[u8] = include_bytes!("../../hil-sim/assets/bench_actor.ckmf");

#[test]
fn seeded_mutations_parse_and_fly_within_the_envelope() {
    let mut rng = ChaCha8Rng::seed_from_u64(0xF022);
    let (mut accepted, mut runs) = (0, 0);
    for _ in 0..400 {
        let len = rng.random_range(1..400);
        let mut data: Vec<u8> = (0..len).map(|_| rng.random()).collect();
        // One to three edits, so that many mutants still decode and get flown.
        data[0] = rng.random_range(1..4);
        runs += 1;
        assert_eq!(
            ckmfly_firmware::fuzzing::fly_mutated(BASE, &data),
            Ok(()),
            "{data:?}"
        );
        let (bytes, _) = ckmfly_firmware::fuzzing::mutated_package(BASE, &data);
        accepted += usize::from(ckmfly_firmware::parse(&bytes).is_ok());
    }
    // The pass must fly packages, not only refuse them.
    assert!(accepted > runs / 4, "{accepted} of {runs} mutants accepted");
}
