//! Signed flight packages (issue 24): the aircraft's loader (`parse_signed` / `parse_signed_slot`)
//! flies what a trusted operator key signed and refuses everything else with a named error.

use ckmfly_firmware::signature::verify_slot;
use ckmfly_firmware::{PackageError, Trust};
use ckmfly_firmware::{parse_signed, parse_signed_slot};
use ckmfly_package::signing::sign_package;
use ed25519_dalek::SigningKey;

const DEMO: &[u8] = include_bytes!("../../hil-sim/assets/demo.ckmf");
const BENCH: &[u8] = include_bytes!("../../hil-sim/assets/bench_actor.ckmf");

fn operator() -> SigningKey {
    SigningKey::from_bytes(&[7; 32])
}

fn trusted() -> [[u8; 32]; 1] {
    [operator().verifying_key().to_bytes()]
}

#[test]
fn a_signed_package_flies_from_a_slot_of_erased_flash() {
    let signed = sign_package(DEMO, &operator()).unwrap();
    assert_eq!(signed.len(), DEMO.len() + 108);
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
    assert_eq!(sign_package(&signed, &operator()).unwrap(), signed);
}

#[test]
fn every_single_bit_flip_of_a_signed_package_is_refused() {
    let signed = sign_package(DEMO, &operator()).unwrap();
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
    let foreign = sign_package(DEMO, &other_key).unwrap();
    assert_eq!(
        parse_signed(&foreign, trust).unwrap_err(),
        PackageError::UnknownSigner
    );

    let signed = sign_package(DEMO, &operator()).unwrap();
    for cut in [1, 32, 64, 107] {
        let truncated = &signed[..signed.len() - cut];
        assert_eq!(
            parse_signed(truncated, trust).unwrap_err(),
            PackageError::SignatureTruncated,
            "{cut} bytes cut"
        );
    }

    // The signature of a different package, with the same trusted key, on this package.
    let bench_signed = sign_package(BENCH, &operator()).unwrap();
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
