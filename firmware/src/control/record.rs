//! Fixed little-endian records of controller input and output, for replay on the target and
//! bit-for-bit comparison with the host.
//!
//! Sensor record (45 bytes): now_us u64, fix_time_us u64, fix_valid u8, position_m 2×f32,
//! velocity_m_s 2×f32, battery_mwh u32 (u32::MAX: no gauge). Command record (16 bytes):
//! accel_mm_s2 2×i32, mode u8, phase u8, target u16, limits u8, failsafe u8, skipped u16.

use super::controller::{Command, Mode, Phase};
use super::sensors::Sensors;

/// Bytes of one sensor record.
pub const SENSOR_RECORD_LEN: usize = 45;
/// Bytes of one command record.
pub const COMMAND_RECORD_LEN: usize = 16;

fn put(out: &mut [u8], at: usize, bytes: &[u8]) {
    if let Some(dst) = out.get_mut(at..at + bytes.len()) {
        dst.copy_from_slice(bytes);
    }
}

fn take<const N: usize>(record: &[u8], at: usize) -> [u8; N] {
    ckmfly_shared::le::array_at(record, at).unwrap_or([0; N])
}

impl Sensors {
    /// Record bytes.
    pub fn to_record(&self) -> [u8; SENSOR_RECORD_LEN] {
        let mut out = [0u8; SENSOR_RECORD_LEN];
        put(&mut out, 0, &self.now_us.to_le_bytes());
        put(&mut out, 8, &self.fix_time_us.to_le_bytes());
        put(&mut out, 16, &[u8::from(self.fix_valid)]);
        let values = [
            self.position_m[0],
            self.position_m[1],
            self.velocity_m_s[0],
            self.velocity_m_s[1],
        ];
        for (i, v) in values.iter().enumerate() {
            put(&mut out, 17 + 4 * i, &v.to_le_bytes());
        }
        put(
            &mut out,
            33,
            &self.battery_mwh.unwrap_or(u32::MAX).to_le_bytes(),
        );
        out
    }

    /// Sensors from record bytes (missing bytes read as zero).
    pub fn from_record(record: &[u8]) -> Self {
        let f = |at| f32::from_le_bytes(take::<4>(record, at));
        Sensors {
            now_us: u64::from_le_bytes(take::<8>(record, 0)),
            fix_time_us: u64::from_le_bytes(take::<8>(record, 8)),
            fix_valid: take::<1>(record, 16) != [0],
            position_m: [f(17), f(21)],
            velocity_m_s: [f(25), f(29)],
            battery_mwh: match u32::from_le_bytes(take::<4>(record, 33)) {
                u32::MAX => None,
                mwh => Some(mwh),
            },
        }
    }
}

impl Command {
    /// Record bytes.
    pub fn to_record(&self) -> [u8; COMMAND_RECORD_LEN] {
        let mut out = [0u8; COMMAND_RECORD_LEN];
        put(&mut out, 0, &self.accel_mm_s2[0].to_le_bytes());
        put(&mut out, 4, &self.accel_mm_s2[1].to_le_bytes());
        let mode = match self.mode {
            Mode::Actor => 0,
            Mode::Fallback => 1,
            Mode::Hold => 2,
            Mode::Brake => 3,
        };
        let phase = match self.phase {
            Phase::Transit => 0,
            Phase::Return => 1,
            Phase::Braking => 2,
            Phase::Done => 3,
            Phase::Land => 4,
        };
        put(&mut out, 8, &[mode, phase]);
        put(&mut out, 10, &self.target.to_le_bytes());
        put(&mut out, 12, &[self.limits.0, self.failsafe.0]);
        put(&mut out, 14, &self.skipped.to_le_bytes());
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sensor_record_round_trips_bits() {
        let s = Sensors {
            now_us: 0x0102_0304_0506_0708,
            fix_time_us: 42,
            fix_valid: true,
            position_m: [1.5, f32::NAN],
            velocity_m_s: [-0.0, 3.25],
            battery_mwh: Some(81_234),
        };
        let r = s.to_record();
        assert_eq!(&r[0..8], &[8, 7, 6, 5, 4, 3, 2, 1]);
        assert_eq!(r[16], 1);
        assert_eq!(&r[17..21], &1.5f32.to_le_bytes());
        assert_eq!(&r[33..37], &81_234u32.to_le_bytes());
        let back = Sensors::from_record(&r);
        assert_eq!(back.to_record(), r);
        assert_eq!(back.battery_mwh, Some(81_234));
        let no_gauge = Sensors::from_record(
            &Sensors {
                battery_mwh: None,
                ..s
            }
            .to_record(),
        );
        assert_eq!(no_gauge.battery_mwh, None);
    }
}
