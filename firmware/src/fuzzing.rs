//! The fuzzing property, shared by the cargo-fuzz target (`fuzz/`) and the seeded pass in the
//! test suite: mutate a valid package, recompute its CRCs and re-sign it with the fuzz key (an
//! insider who knows the format and holds a trusted key), verify and parse it as the aircraft
//! does, and fly every accepted package with arbitrary sensor input. A quarter of the mutants
//! stay unsigned and a quarter get a corrupted signature: accepting either is a finding.
//! Feature `fuzzing`.

extern crate std;

use std::vec::Vec;

use ckmfly_shared::fixed::norm2;
use ckmfly_shared::header::{HEADER_LEN, Header};

use ckmfly_shared::signature::{Stamp, TRAILER_LEN, Trailer, Validity};
use ed25519_dalek::{Signer, SigningKey};

use crate::signature::{PublicKey, Trust, parse_signed};
use crate::{Controller, ControllerConfig, Sensors};

/// Control ticks flown per accepted package and UAV.
pub const TICKS: usize = 200;
/// Bytes of fuzz input per sensor record: 4 × f32, then validity, age and battery bytes.
const SENSOR_BYTES: usize = 19;

/// Why an input broke the property (a finding, not a rejected package).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Finding {
    /// A command above the package's a_max.
    AccelAboveLimit,
    /// A package without a signature was accepted.
    UnsignedAccepted,
    /// A package whose signature was corrupted was accepted.
    ForgedAccepted,
}

/// The fuzzer's operator key (fixed: its signatures must be reproducible across runs).
pub fn fuzz_key() -> SigningKey {
    SigningKey::from_bytes(&[0x42; 32])
}

/// The fuzz key's public half: the one key the fuzzed "image" trusts.
pub fn fuzz_public_key() -> PublicKey {
    fuzz_key().verifying_key().to_bytes()
}

/// `package` followed by its trailer, signed by `key` (the host's `sign_package`, without
/// the file checks: the fuzzer signs whatever bytes it made).
pub fn signed(package: &[u8], key: &SigningKey) -> Vec<u8> {
    let public_key = key.verifying_key().to_bytes();
    let mut bytes = package.to_vec();
    // Sequence and window do not matter to the signature check the fuzzer drives.
    let stamp = Stamp {
        sequence: 1,
        validity: Validity {
            not_before_s: 0,
            not_after_s: u64::MAX,
        },
    };
    bytes.extend_from_slice(&Trailer::signed_prefix(&public_key, &stamp));
    let signature = key.sign(&bytes).to_bytes();
    bytes.extend_from_slice(&signature);
    debug_assert_eq!(bytes.len(), package.len() + TRAILER_LEN);
    bytes
}

/// How a mutant is signed (bits 4–5 of the first input byte).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Signing {
    /// Re-signed with the fuzz key: must be judged on its content.
    Signed,
    /// No trailer: must be refused.
    Unsigned,
    /// Re-signed, then one signature bit flipped: must be refused.
    Forged,
}

fn sensors_from(chunk: &[u8], now_us: u64, origin_m: [f32; 2]) -> Sensors {
    let f = |k: usize| {
        chunk
            .get(4 * k..4 * k + 4)
            .and_then(|b| b.try_into().ok())
            .map_or(0.0, f32::from_le_bytes)
    };
    let byte = |k: usize| chunk.get(k).copied().unwrap_or(0);
    // Half of the positions land near the area so the flight logic runs, not only the sensor
    // check; the other half keep whatever the bytes say (NaN, infinities, huge values).
    let near = byte(16) & 1 == 0;
    let position_m = if near {
        [
            origin_m[0] + f(0).rem_euclid(600.0),
            origin_m[1] + f(1).rem_euclid(600.0),
        ]
    } else {
        [f(0), f(1)]
    };
    Sensors {
        now_us,
        fix_time_us: now_us.saturating_sub(byte(17) as u64 * 10_000),
        fix_valid: byte(16) & 2 == 0,
        position_m,
        velocity_m_s: [f(2), f(3)],
        battery_mwh: match byte(18) {
            0 => None,
            b => Some(b as u32 * 1_000),
        },
    }
}

/// Applies the edits at the start of `data` to `base`'s payload, recomputes the CRCs and signs
/// it as [`Signing`] says. Input layout: edit count (low 4 bits) and signing (bits 4–5: 0 and 1
/// signed, 2 unsigned, 3 forged), then per edit a u16 LE offset (modulo the payload length)
/// and a value. Returns the mutated slot bytes, how they were signed and the rest of `data`
/// (the sensor records).
pub fn mutated_package<'d>(base: &[u8], data: &'d [u8]) -> (Vec<u8>, Signing, &'d [u8]) {
    let mut payload: Vec<u8> = base.get(HEADER_LEN..).unwrap_or(&[]).to_vec();
    let edits = data.first().map_or(0, |b| (b & 0x0F) as usize);
    let mut rest = data.get(1..).unwrap_or(&[]);
    for _ in 0..edits {
        let (Some(&[lo, hi, value]), tail) = (rest.get(..3), rest.get(3..).unwrap_or(&[])) else {
            break;
        };
        if !payload.is_empty() {
            let at = u16::from_le_bytes([lo, hi]) as usize % payload.len();
            if let Some(slot) = payload.get_mut(at) {
                *slot = value;
            }
        }
        rest = tail;
    }
    let mut bytes = Header::for_payload(&payload).to_bytes().to_vec();
    bytes.extend_from_slice(&payload);
    let signing = match data.first().map_or(0, |b| (b >> 4) & 3) {
        2 => Signing::Unsigned,
        3 => Signing::Forged,
        _ => Signing::Signed,
    };
    let bytes = match signing {
        Signing::Unsigned => bytes,
        Signing::Signed => signed(&bytes, &fuzz_key()),
        Signing::Forged => {
            let mut forged = signed(&bytes, &fuzz_key());
            let bit = rest.first().copied().unwrap_or(0) as usize;
            let at = forged.len() - 64 + (bit / 8) % 64;
            if let Some(byte) = forged.get_mut(at) {
                *byte ^= 1 << (bit % 8);
            }
            forged
        }
    };
    (bytes, signing, rest)
}

/// Mutates `base` by [`mutated_package`], verifies and parses it as an image trusting only the
/// fuzz key, and flies every accepted package with the rest of `data` as sensor records.
pub fn fly_mutated(base: &[u8], data: &[u8]) -> Result<(), Finding> {
    let (bytes, signing, rest) = mutated_package(base, data);
    let trusted = [fuzz_public_key()];
    let Ok(package) = parse_signed(&bytes, Trust::signed_by(&trusted)) else {
        return Ok(());
    };
    match signing {
        Signing::Signed => {}
        Signing::Unsigned => return Err(Finding::UnsignedAccepted),
        Signing::Forged => return Err(Finding::ForgedAccepted),
    }
    let grid = package.grid();
    let origin_m = [grid.x_min_mm as f32 / 1000.0, grid.y_min_mm as f32 / 1000.0];
    let records: Vec<&[u8]> = rest.chunks(SENSOR_BYTES).collect();
    for uav in 0..package.uav_count() {
        let Some(plan) = package.plan(uav) else {
            continue;
        };
        let a_max = plan.accel_max_mm_s2 as i64;
        let period_us = plan.control_period_us as u64;
        let Ok(mut controller) = Controller::new(&package, uav, ControllerConfig::default()) else {
            continue;
        };
        for tick in 0..TICKS {
            let chunk = records
                .get(tick % records.len().max(1))
                .copied()
                .unwrap_or(&[]);
            let now_us = 1_000_000 + tick as u64 * period_us;
            let command = controller.step(&sensors_from(chunk, now_us, origin_m));
            if norm2(command.accel_mm_s2) > a_max {
                return Err(Finding::AccelAboveLimit);
            }
        }
    }
    Ok(())
}

/// The property on seeded random inputs: a short pass every test run, on stable, beside the
/// long libFuzzer runs (`fuzz/`, nightly).
#[cfg(test)]
mod tests {
    use super::*;
    use crate::PackageError;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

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
            assert_eq!(fly_mutated(BASE, &data), Ok(()), "{data:?}");
            let (bytes, signing, _) = mutated_package(BASE, &data);
            let trusted = [fuzz_public_key()];
            let verdict = parse_signed(&bytes, Trust::signed_by(&trusted));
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
}
