//! Sensor input and its validation at the float → integer boundary.

/// What the estimator hands the controller each tick (local frame, x east, y north).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sensors {
    /// Controller clock at this tick (µs, monotonic).
    pub now_us: u64,
    /// Time of the position/velocity fix (µs, same clock).
    pub fix_time_us: u64,
    /// Estimator's own validity flag for the fix.
    pub fix_valid: bool,
    /// Position (m).
    pub position_m: [f32; 2],
    /// Velocity (m/s).
    pub velocity_m_s: [f32; 2],
    /// Energy left in the battery (mWh), from the power module; `None` without a gauge.
    pub battery_mwh: Option<u32>,
}

/// A fix that passed validation, in integer units.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Fix {
    /// Position (mm).
    pub position_mm: [i32; 2],
    /// Velocity (mm/s).
    pub velocity_mm_s: [i32; 2],
}

/// Largest accepted |coordinate| (m): ±1,000 km, far inside i32 millimetres.
pub const MAX_ABS_POSITION_M: f32 = 1.0e6;
/// Largest accepted |velocity component| (m/s).
pub const MAX_ABS_VELOCITY_M_S: f32 = 200.0;

/// Rounds to the nearest integer of `value · scale`, or `None` when not finite or beyond `limit`.
fn to_fixed(value: f32, scale: f32, limit: f32) -> Option<i32> {
    if !value.is_finite() || value.abs() > limit {
        return None;
    }
    let scaled = value * scale;
    // IEEE f32 multiply and `as` are the same on every target; round half away from zero.
    Some(if scaled >= 0.0 {
        (scaled + 0.5) as i32
    } else {
        (scaled - 0.5) as i32
    })
}

impl Sensors {
    /// The fix in integer units, or `None` when flagged invalid, non-finite, out of range,
    /// from the future, or older than `timeout_us`.
    pub fn validated(&self, timeout_us: u32) -> Option<Fix> {
        if !self.fix_valid || self.fix_time_us > self.now_us {
            return None;
        }
        if self.now_us - self.fix_time_us > timeout_us as u64 {
            return None;
        }
        let p = |v| to_fixed(v, 1000.0, MAX_ABS_POSITION_M);
        let v = |v| to_fixed(v, 1000.0, MAX_ABS_VELOCITY_M_S);
        Some(Fix {
            position_mm: [p(self.position_m[0])?, p(self.position_m[1])?],
            velocity_mm_s: [v(self.velocity_m_s[0])?, v(self.velocity_m_s[1])?],
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn good() -> Sensors {
        Sensors {
            now_us: 1_000_000,
            fix_time_us: 990_000,
            fix_valid: true,
            position_m: [12.3456, -7.0004],
            velocity_m_s: [1.0, -0.0005],
            battery_mwh: None,
        }
    }

    #[test]
    fn converts_with_rounding() {
        let fix = good().validated(100_000).unwrap();
        assert_eq!(fix.position_mm, [12_346, -7_000]);
        assert_eq!(fix.velocity_mm_s, [1_000, -1]);
    }

    #[test]
    fn rejects_each_kind_of_bad_input() {
        let cases: [fn(&mut Sensors); 7] = [
            |s| s.fix_valid = false,
            |s| s.position_m[0] = f32::NAN,
            |s| s.velocity_m_s[1] = f32::INFINITY,
            |s| s.position_m[1] = 2.0e6,
            |s| s.velocity_m_s[0] = -500.0,
            |s| s.fix_time_us = 800_000,   // stale
            |s| s.fix_time_us = 1_000_001, // from the future
        ];
        for (i, corrupt) in cases.iter().enumerate() {
            let mut s = good();
            corrupt(&mut s);
            assert_eq!(s.validated(100_000), None, "case {i}");
        }
    }
}
