//! Flight-package parsing: round trip, exact bytes, and every rejection.

use crate::common;

use ckmfly_firmware::{GridProblem, PackageError, PlanProblem, PointProblem, parse, parse_slot};
use ckmfly_shared::header::{HEADER_LEN, HeaderError, SCHEMA_HASH};
use ckmfly_shared::schema::WeightFormat;

fn valid_bytes() -> Vec<u8> {
    common::package(Some(common::pd_actor(WeightFormat::I8)))
        .to_bytes()
        .unwrap()
}

#[test]
fn round_trip_borrows_from_the_input() {
    let owned = common::package(Some(common::pd_actor(WeightFormat::I16)));
    let bytes = owned.to_bytes().unwrap();
    let package = parse(&bytes).unwrap();
    let plan = &package.payload().mission.uavs[0];
    assert_eq!(plan.waypoint_count(), 3);
    assert_eq!(plan.waypoint_mm(1), Some([300_000, 400_000]));
    assert_eq!(plan.waypoint_mm(3), None);
    assert_eq!(
        package.payload().ckm.cells,
        owned.ckm.tile_major().as_slice()
    );
    let range = bytes.as_ptr_range();
    // Zero copy: cells and weights point into the input.
    assert!(range.contains(&package.payload().ckm.cells.as_ptr()));
    let actor = package.payload().actor.as_ref().unwrap();
    assert!(range.contains(&actor.layers[0].weights.as_ptr()));
    assert_eq!(actor.layers[0].weights.len(), 48 * 2);
    assert_eq!(package.payload().meta.producer, "firmware-tests");
    assert_eq!(package.payload().origin.lat_e7, 488_566_000);
}

#[test]
fn header_bytes_of_a_package_are_exact() {
    let bytes = valid_bytes();
    let payload_len = (bytes.len() - HEADER_LEN) as u32;
    assert_eq!(
        &bytes[..12],
        &[b'C', b'K', b'M', b'F', 28, 0, 3, 0, 0, 0, 0, 0]
    );
    assert_eq!(&bytes[12..16], &SCHEMA_HASH.to_le_bytes());
    assert_eq!(&bytes[16..20], &payload_len.to_le_bytes());
    // Payload starts with the UAV count (1), then depot x = 20 000 as a zigzag varint (40 000).
    assert_eq!(bytes[HEADER_LEN], 1);
    assert_eq!(&bytes[HEADER_LEN + 1..HEADER_LEN + 4], &[0xC0, 0xB8, 0x02]);
}

#[test]
fn every_single_bit_flip_is_rejected() {
    let bytes = valid_bytes();
    let mut flipped = bytes.clone();
    for byte in 0..bytes.len() {
        for bit in 0..8 {
            flipped[byte] ^= 1 << bit;
            assert!(
                parse(&flipped).is_err(),
                "flip of byte {byte} bit {bit} accepted"
            );
            flipped[byte] ^= 1 << bit;
        }
    }
}

#[test]
fn every_truncation_is_rejected() {
    let bytes = valid_bytes();
    for len in 0..bytes.len() {
        let err = parse(&bytes[..len]).unwrap_err();
        if len < HEADER_LEN {
            assert_eq!(err, PackageError::Header(HeaderError::Truncated));
        } else {
            assert_eq!(
                err,
                PackageError::Truncated {
                    needed: bytes.len(),
                    got: len
                }
            );
        }
    }
}

#[test]
fn trailing_bytes_are_rejected_but_a_slot_may_be_larger() {
    let mut bytes = valid_bytes();
    bytes.push(0xFF);
    assert_eq!(parse(&bytes).unwrap_err(), PackageError::TrailingBytes);
    bytes.extend([0xFF; 64]);
    assert!(parse_slot(&bytes).is_ok());
}

#[test]
fn bad_magic_and_unknown_major_and_schema() {
    let mut bytes = valid_bytes();
    bytes[0] = b'X';
    assert_eq!(
        parse(&bytes).unwrap_err(),
        PackageError::Header(HeaderError::BadMagic)
    );
    let reheader = |patch: &dyn Fn(&mut ckmfly_shared::header::Header)| {
        let bytes = valid_bytes();
        let mut header = ckmfly_shared::header::Header::decode(&bytes).unwrap();
        patch(&mut header);
        let mut out = header.to_bytes().to_vec();
        out.extend_from_slice(&bytes[HEADER_LEN..]);
        parse(&out).unwrap_err()
    };
    assert_eq!(
        reheader(&|h| h.major = 9),
        PackageError::Header(HeaderError::UnsupportedMajor(9))
    );
    assert_eq!(
        reheader(&|h| h.schema_hash = 1),
        PackageError::Header(HeaderError::SchemaMismatch(1))
    );
    assert_eq!(
        reheader(&|h| h.payload_crc ^= 4),
        PackageError::PayloadCrcMismatch
    );
    assert_eq!(
        reheader(&|h| h.payload_len = 10_000_000),
        PackageError::Header(HeaderError::PayloadTooLarge(10_000_000))
    );
}

#[test]
fn payload_with_trailing_bytes_inside_is_rejected() {
    let bytes = valid_bytes();
    let mut payload = bytes[HEADER_LEN..].to_vec();
    payload.push(0);
    let mut out = ckmfly_shared::header::Header::for_payload(&payload)
        .to_bytes()
        .to_vec();
    out.extend_from_slice(&payload);
    assert_eq!(parse(&out).unwrap_err(), PackageError::PayloadTrailingBytes);
}

#[test]
fn inconsistent_dimensions_get_typed_errors() {
    use ckmfly_shared::schema::Activation;
    type Patch = fn(&mut ckmfly_shared::owned::OwnedPackage);
    let plan = |problem| PackageError::BadUavPlan { uav: 0, problem };
    let cases: Vec<(Patch, PackageError)> = vec![
        (|p| p.uavs.clear(), PackageError::NoUavs),
        (
            |p| {
                p.uavs[0].waypoints_mm.push([-5, 0]);
                p.uavs[0]
                    .waypoint_kinds
                    .push(ckmfly_shared::schema::WaypointKind::Target);
            },
            plan(PlanProblem::Waypoint {
                index: 3,
                problem: PointProblem::OutsideArea,
            }),
        ),
        (
            |p| p.uavs[0].depot_mm = [0, 600_000],
            plan(PlanProblem::Depot(PointProblem::OutsideArea)),
        ),
        (
            |p| p.uavs[0].control_period_us = 10,
            plan(PlanProblem::ControlPeriod),
        ),
        (
            |p| p.uavs[0].speed_max_mm_s = 0,
            plan(PlanProblem::SpeedMax),
        ),
        (
            |p| p.ckm.grid.rows = 1,
            PackageError::BadGrid(GridProblem::TooFewCells),
        ),
        (|p| p.ckm.tile_rows = 7, PackageError::BadTiles),
        (
            |p| {
                p.ckm.codes_row_major.pop();
            },
            PackageError::CellCountMismatch,
        ),
        (|p| p.ckm.dbm_step_cdb = 0, PackageError::BadQuantisation),
        (
            |p| {
                p.actor.as_mut().unwrap().input_shifts.pop();
            },
            PackageError::ActorInputMismatch,
        ),
        (
            |p| {
                p.actor.as_mut().unwrap().layers[0].weights.pop();
            },
            PackageError::ActorLayerMismatch { layer: 0 },
        ),
        (
            |p| p.actor.as_mut().unwrap().layers[1].inputs = 5,
            PackageError::ActorLayerMismatch { layer: 1 },
        ),
        (
            |p| p.actor.as_mut().unwrap().layers[0].multipliers[2] = 5,
            PackageError::BadRequantisation { layer: 0 },
        ),
        (
            |p| p.actor.as_mut().unwrap().layers[1].biases[0] = i32::MAX,
            PackageError::BadRequantisation { layer: 1 },
        ),
        (
            |p| p.actor.as_mut().unwrap().layers[1].activation = Activation::Relu,
            PackageError::ActorOutputMismatch,
        ),
        (
            |p| {
                p.actor.as_mut().unwrap().tanh_lut_q15.pop();
            },
            PackageError::BadTanhTable,
        ),
    ];
    for (i, (patch, expected)) in cases.into_iter().enumerate() {
        let mut owned = common::package(Some(common::pd_actor(WeightFormat::I8)));
        patch(&mut owned);
        let bytes = owned.to_bytes().unwrap();
        assert_eq!(parse(&bytes).unwrap_err(), expected, "case {i}");
    }
}

#[test]
fn i16_weights_outside_i8_range_are_rejected() {
    // Patch the encoded bytes directly: OwnedLayer holds i8, so build the bad value by hand.
    let owned = common::package(Some(common::pd_actor(WeightFormat::I16)));
    let bytes = owned.to_bytes().unwrap();
    let package = parse(&bytes).unwrap();
    let w = package.payload().actor.as_ref().unwrap().layers[0].weights;
    let offset = w.as_ptr() as usize - bytes.as_ptr() as usize;
    let mut payload = bytes[HEADER_LEN..].to_vec();
    payload[offset - HEADER_LEN + 1] = 0x01; // first weight becomes 256 + low byte
    let mut out = ckmfly_shared::header::Header::for_payload(&payload)
        .to_bytes()
        .to_vec();
    out.extend_from_slice(&payload);
    assert_eq!(
        parse(&out).unwrap_err(),
        PackageError::BadRequantisation { layer: 0 }
    );
}

proptest::proptest! {
    #![proptest_config(proptest::prelude::ProptestConfig::with_cases(2000))]
    #[test]
    fn arbitrary_bytes_never_panic(bytes in proptest::collection::vec(proptest::num::u8::ANY, 0..600)) {
        let _ = parse(&bytes);
    }

    #[test]
    fn corrupted_payload_with_fixed_crc_never_panics(seed in proptest::collection::vec((0usize..4000, proptest::num::u8::ANY), 1..8)) {
        // Re-sign the corrupted payload so the decoder and validator see it.
        let bytes = valid_bytes();
        let mut payload = bytes[HEADER_LEN..].to_vec();
        for (at, value) in seed {
            let at = at % payload.len();
            payload[at] = value;
        }
        let mut out = ckmfly_shared::header::Header::for_payload(&payload).to_bytes().to_vec();
        out.extend_from_slice(&payload);
        let _ = parse(&out);
    }
}
