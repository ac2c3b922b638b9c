//! The fuzzing property, shared by the cargo-fuzz target (`fuzz/`) and the seeded pass in the
//! test suite: mutate a valid package, recompute its CRCs (an attacker who knows the format),
//! parse it, and fly every accepted package with arbitrary sensor input. Feature `fuzzing`.

extern crate std;

use std::vec::Vec;

use ckmfly_shared::fixed::norm2;
use ckmfly_shared::header::{HEADER_LEN, Header};

use crate::{Controller, ControllerConfig, Sensors, parse};

/// Control ticks flown per accepted package and UAV.
pub const TICKS: usize = 200;
/// Bytes of fuzz input per sensor record: 4 × f32, then validity, age and battery bytes.
const SENSOR_BYTES: usize = 19;

/// Why an input broke the property (a finding, not a rejected package).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Finding {
    /// A command above the package's a_max.
    AccelAboveLimit,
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

/// Applies the edits at the start of `data` to `base`'s payload and re-signs it. Input layout:
/// edit count (low 4 bits), then per edit a u16 LE offset (modulo the payload length) and a
/// value. Returns the mutated package and the rest of `data` (the sensor records).
pub fn mutated_package<'d>(base: &[u8], data: &'d [u8]) -> (Vec<u8>, &'d [u8]) {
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
    (bytes, rest)
}

/// Mutates `base` by [`mutated_package`], parses it, and flies every accepted package with the
/// rest of `data` as sensor records.
pub fn fly_mutated(base: &[u8], data: &[u8]) -> Result<(), Finding> {
    let (bytes, rest) = mutated_package(base, data);
    let Ok(package) = parse(&bytes) else {
        return Ok(());
    };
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
