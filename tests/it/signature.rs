//! Signed flight packages (issues 24 and 35): the aircraft's loader (`parse_signed` /
//! `parse_signed_slot`) flies what a trusted operator key signed and refuses everything else
//! with a named error; the boot stage's decision (`ckmfly_firmware::boot`) adds the sequence
//! number against the security record, the validity window, and key updates.

use ckmfly_firmware::boot::{self, KeyUpdateError, SecurityState};
use ckmfly_firmware::signature::verify_slot;
use ckmfly_firmware::{PackageError, Trust};
use ckmfly_firmware::{parse_signed, parse_signed_slot};
use ckmfly_package::signing::{sign_key_update, sign_package};
use ckmfly_shared::keyupdate::KeyAction;
use ckmfly_shared::signature::{Stamp, Validity};
use ed25519_dalek::SigningKey;

const DEMO: &[u8] = include_bytes!("../../hil-sim/assets/demo.ckmf");
const BENCH: &[u8] = include_bytes!("../../hil-sim/assets/bench_actor.ckmf");

fn operator() -> SigningKey {
    SigningKey::from_bytes(&[7; 32])
}

/// Sequence 10, valid for six hours from 2027-01-15T08:00:00Z.
const FROM_S: u64 = 1_800_000_000;
const UNTIL_S: u64 = FROM_S + 6 * 3600;

fn stamp(sequence: u64) -> Stamp {
    Stamp {
        sequence,
        validity: Validity::new(FROM_S, UNTIL_S).unwrap(),
    }
}

fn sign(bytes: &[u8], key: &SigningKey) -> Vec<u8> {
    sign_package(bytes, key, &stamp(10)).unwrap()
}

fn trusted() -> [[u8; 32]; 1] {
    [operator().verifying_key().to_bytes()]
}

#[test]
fn a_signed_package_flies_from_a_slot_of_erased_flash() {
    let signed = sign(DEMO, &operator());
    assert_eq!(signed.len(), DEMO.len() + 132);
    let keys = trusted();
    let package = parse_signed(&signed, Trust::signed_by(&keys)).unwrap();
    let mut slot = signed.clone();
    slot.resize(signed.len() + 4096, 0xFF);
    assert_eq!(
        parse_signed_slot(&slot, Trust::signed_by(&keys)).unwrap(),
        package
    );
    let verified = verify_slot(&slot, Trust::signed_by(&keys)).unwrap();
    assert_eq!(
        (verified.package_len, verified.signer),
        (DEMO.len(), Some(keys[0]))
    );
    // It flies: the HIL flies the signed file, whole mission, as the unsigned one.
    let truth = ckmfly_hil::demo::demo_truth().unwrap();
    let config = ckmfly_hil::score::RunConfig::default();
    let flown = ckmfly_hil::runner::run(&signed, &truth, &config)
        .unwrap()
        .score;
    assert!(flown.completed, "{flown:?}");
    assert_eq!(
        flown,
        ckmfly_hil::runner::run(DEMO, &truth, &config)
            .unwrap()
            .score
    );
    // Re-signing a signed package replaces its trailer rather than stacking a second one.
    assert_eq!(sign(&signed, &operator()), signed);
}

#[test]
fn every_single_bit_flip_of_a_signed_package_is_refused() {
    let signed = sign(DEMO, &operator());
    let keys = trusted();
    let mut flipped = signed.clone();
    let mut refusals = std::collections::BTreeMap::<String, usize>::new();
    for bit in 0..signed.len() * 8 {
        flipped[bit / 8] ^= 1 << (bit % 8);
        let error = parse_signed(&flipped, Trust::signed_by(&keys))
            .err()
            .unwrap_or_else(|| panic!("bit {bit} flipped and still accepted"));
        flipped[bit / 8] ^= 1 << (bit % 8);
        let name = format!("{error:?}");
        *refusals
            .entry(name.split(['(', ' ', '{']).next().unwrap().to_owned())
            .or_default() += 1;
    }
    // Payload and signature flips fail the signature, header flips its CRC, trailer-field flips
    // the trailer checks or the key lookup.
    assert!(
        refusals["BadSignature"] > (DEMO.len() - 28) * 8,
        "{refusals:?}"
    );
    assert!(
        refusals.contains_key("Header") && refusals.contains_key("UnknownSigner"),
        "{refusals:?}"
    );
}

#[test]
fn unsigned_foreign_truncated_and_transplanted_signatures_are_refused_by_name() {
    let keys = trusted();
    let trust = Trust::signed_by(&keys);
    assert_eq!(
        parse_signed(DEMO, trust).unwrap_err(),
        PackageError::Unsigned
    );
    // Erased flash after an unsigned package is still unsigned.
    let mut erased = DEMO.to_vec();
    erased.resize(DEMO.len() + 512, 0xFF);
    assert_eq!(
        parse_signed_slot(&erased, trust).unwrap_err(),
        PackageError::Unsigned
    );

    let other_key = SigningKey::from_bytes(&[9; 32]);
    let foreign = sign(DEMO, &other_key);
    assert_eq!(
        parse_signed(&foreign, trust).unwrap_err(),
        PackageError::UnknownSigner
    );

    let signed = sign(DEMO, &operator());
    for cut in [1, 32, 64, 131] {
        let truncated = &signed[..signed.len() - cut];
        assert_eq!(
            parse_signed(truncated, trust).unwrap_err(),
            PackageError::SignatureTruncated,
            "{cut} bytes cut"
        );
    }

    // The signature of a different package, with the same trusted key, on this package.
    let bench_signed = sign(BENCH, &operator());
    let mut transplanted = DEMO.to_vec();
    transplanted.extend_from_slice(&bench_signed[BENCH.len()..]);
    assert_eq!(
        parse_signed(&transplanted, trust).unwrap_err(),
        PackageError::BadSignature
    );

    let mut padded = signed.clone();
    padded.push(0);
    assert_eq!(
        parse_signed(&padded, trust).unwrap_err(),
        PackageError::TrailingAfterSignature
    );
    // A development image flies unsigned packages, but still checks a signature that is there.
    let development = Trust {
        keys: &keys,
        retired: &[],
        accept_unsigned: true,
    };
    assert!(parse_signed(DEMO, development).is_ok());
    assert_eq!(
        parse_signed(&foreign, development).unwrap_err(),
        PackageError::UnknownSigner
    );
    assert_eq!(
        parse_signed(&transplanted, development).unwrap_err(),
        PackageError::BadSignature
    );
}

#[test]
fn the_boot_stage_refuses_older_expired_early_and_retired_packages_by_name() {
    let keys = trusted();
    let state = SecurityState::factory(&keys).accepting(10);
    let signed = sign(DEMO, &operator());
    // The same number again is the same mission booted again; it writes nothing new.
    let admitted = boot::admit(&signed, &state, false).unwrap();
    assert_eq!(admitted.state_after(&state), state);
    assert_eq!(admitted.check_time(FROM_S), Ok(()));
    assert_eq!(admitted.check_time(UNTIL_S - 1), Ok(()));
    assert_eq!(admitted.check_time(UNTIL_S), Err(PackageError::Expired));
    assert_eq!(
        admitted.check_time(FROM_S - 1),
        Err(PackageError::NotYetValid)
    );
    // A newer one raises the highest number; the older one is then refused.
    let newer = sign_package(DEMO, &operator(), &stamp(11)).unwrap();
    let after = boot::admit(&newer, &state, false)
        .unwrap()
        .state_after(&state);
    assert_eq!(after.highest_sequence(), 11);
    assert_eq!(
        boot::admit(&signed, &after, false).unwrap_err(),
        PackageError::RolledBack {
            sequence: 10,
            highest: 11
        }
    );
    // Changing the number or the window after signing breaks the signature.
    for offset in [44, 52, 60] {
        let mut changed = newer.clone();
        changed[DEMO.len() + offset] ^= 1;
        assert_eq!(
            boot::admit(&changed, &state, false).unwrap_err(),
            PackageError::BadSignature,
            "trailer byte {offset}"
        );
    }
    // A window that ends before it starts is refused before the signature is checked.
    let mut backwards = newer.clone();
    backwards[DEMO.len() + 60..DEMO.len() + 68].copy_from_slice(&(FROM_S - 1).to_le_bytes());
    assert_eq!(
        boot::admit(&backwards, &state, false).unwrap_err(),
        PackageError::BadWindow
    );
    // A version 1 trailer (before sequence numbers) is named.
    let mut v1 = DEMO.to_vec();
    v1.extend_from_slice(&[0x43, 0x4B, 0x53, 0x47, 108, 0, 1, 0, 1, 0, 0, 0]);
    v1.resize(DEMO.len() + 108, 0);
    assert_eq!(
        boot::admit(&v1, &state, false).unwrap_err(),
        PackageError::SignatureVersion1
    );
    // A retired key's package is refused as such, not as a stranger's.
    let second = SigningKey::from_bytes(&[8; 32]);
    let both = [keys[0], second.verifying_key().to_bytes()];
    let retire = sign_key_update(&second, KeyAction::Retire, 12, &keys[0]);
    let state = SecurityState::with_keys(&both, &[], 11).unwrap();
    let retired = boot::apply_key_update(&state, &retire.to_bytes()).unwrap();
    assert_eq!(retired.trusted(), &both[1..]);
    assert_eq!(retired.retired(), &keys[..]);
    let late = sign_package(DEMO, &operator(), &stamp(20)).unwrap();
    assert_eq!(
        boot::admit(&late, &retired, false).unwrap_err(),
        PackageError::RetiredSigner
    );
    assert_eq!(PackageError::RetiredSigner.code(), "retired-signer");
}

#[test]
fn key_updates_apply_once_and_only_from_a_trusted_key() {
    let first = operator();
    let second = SigningKey::from_bytes(&[8; 32]);
    let stranger = SigningKey::from_bytes(&[9; 32]);
    let public = |k: &SigningKey| k.verifying_key().to_bytes();
    let state = SecurityState::factory(&[public(&first)]).accepting(10);
    let trust = sign_key_update(&first, KeyAction::Trust, 11, &public(&second)).to_bytes();
    let both = boot::apply_key_update(&state, &trust).unwrap();
    assert_eq!(both.trusted(), &[public(&first), public(&second)]);
    assert_eq!(both.highest_sequence(), 11);
    // Left in its slot, the same record is stale on the next boot: applied once.
    assert_eq!(
        boot::apply_key_update(&both, &trust),
        Err(KeyUpdateError::Stale)
    );
    let refusals = [
        (
            sign_key_update(&stranger, KeyAction::Trust, 12, &public(&stranger)),
            KeyUpdateError::UnknownSigner,
        ),
        (
            sign_key_update(&first, KeyAction::Trust, 12, &public(&second)),
            KeyUpdateError::AlreadyKnown,
        ),
        (
            sign_key_update(&first, KeyAction::Retire, 12, &public(&stranger)),
            KeyUpdateError::NotTrusted,
        ),
    ];
    for (update, error) in refusals {
        assert_eq!(
            boot::apply_key_update(&both, &update.to_bytes()),
            Err(error)
        );
    }
    let mut forged = sign_key_update(&first, KeyAction::Trust, 12, &public(&stranger)).to_bytes();
    forged[20] ^= 1;
    assert_eq!(
        boot::apply_key_update(&both, &forged),
        Err(KeyUpdateError::BadSignature)
    );
    // Retire the first key with the second; then the first can sign no update, and the last
    // key cannot be retired.
    let retire = sign_key_update(&second, KeyAction::Retire, 13, &public(&first)).to_bytes();
    let only_second = boot::apply_key_update(&both, &retire).unwrap();
    let from_retired = sign_key_update(&first, KeyAction::Trust, 14, &public(&stranger)).to_bytes();
    assert_eq!(
        boot::apply_key_update(&only_second, &from_retired),
        Err(KeyUpdateError::RetiredSigner)
    );
    let back = sign_key_update(&second, KeyAction::Trust, 14, &public(&first)).to_bytes();
    assert_eq!(
        boot::apply_key_update(&only_second, &back),
        Err(KeyUpdateError::AlreadyKnown),
        "a retired key stays retired"
    );
    let last = sign_key_update(&second, KeyAction::Retire, 14, &public(&second)).to_bytes();
    assert_eq!(
        boot::apply_key_update(&only_second, &last),
        Err(KeyUpdateError::LastKey)
    );
    // At most four keys trusted.
    let mut state = only_second;
    for (k, sequence) in (20u8..23).zip(15..) {
        let key = SigningKey::from_bytes(&[k; 32]);
        let add = sign_key_update(&second, KeyAction::Trust, sequence, &public(&key));
        state = boot::apply_key_update(&state, &add.to_bytes()).unwrap();
    }
    assert_eq!(state.trusted().len(), 4);
    let fifth = sign_key_update(&second, KeyAction::Trust, 30, &public(&stranger)).to_bytes();
    assert_eq!(
        boot::apply_key_update(&state, &fifth),
        Err(KeyUpdateError::KeySetFull)
    );
    // The state survives its record.
    assert_eq!(SecurityState::decode(&state.encode()), Some(state));
}
