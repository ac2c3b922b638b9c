//! The statistics tables report: means with 95 % intervals, Student t for small samples and the
//! normal quantile where the tables have always used it.

use serde::{Deserialize, Serialize};

/// Two-sided 95 % Student t quantile for `dof` degrees of freedom.
pub fn t95(dof: usize) -> f64 {
    const TABLE: [f64; 30] = [
        12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228, 2.201, 2.179, 2.160,
        2.145, 2.131, 2.120, 2.110, 2.101, 2.093, 2.086, 2.080, 2.074, 2.069, 2.064, 2.060, 2.056,
        2.052, 2.048, 2.045, 2.042,
    ];
    match dof {
        0 => f64::NAN,
        d if d <= 30 => TABLE[d - 1],
        d if d <= 60 => 2.000 + (2.042 - 2.000) * (60 - d) as f64 / 30.0,
        _ => 1.96,
    }
}

/// Mean and standard error s / √n (s with n − 1) of `values`; NaN where undefined (no values;
/// the error of one value).
pub fn mean_and_standard_error(values: &[f64]) -> (f64, f64) {
    let n = values.len();
    let mean = values.iter().sum::<f64>() / n as f64;
    if n < 2 {
        return (mean, f64::NAN);
    }
    let var = values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1) as f64;
    (mean, (var / n as f64).sqrt())
}

/// Mean and 95 % half-width of `values` (t quantile).
pub fn mean_ci95(values: &[f64]) -> (f64, f64) {
    let (mean, standard_error) = mean_and_standard_error(values);
    (mean, t95(values.len().saturating_sub(1)) * standard_error)
}

/// Mean with a 95 % interval half-width: normal ([`interval`], 1.96 · s / √n) or Student-t
/// ([`t_interval`], for the few-mission tables).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Interval {
    /// Mean.
    pub mean: f64,
    /// The 95 % half-width.
    pub ci95: f64,
}

/// Mean and Student-t 95 % half-width of `values` ([`mean_ci95`] as an [`Interval`]).
pub fn t_interval(values: &[f64]) -> Interval {
    let (mean, ci95) = mean_ci95(values);
    Interval { mean, ci95 }
}

/// Mean and normal 95 % half-width of the finite values.
pub fn interval(values: &[f64]) -> Interval {
    let v: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).collect();
    let (mean, standard_error) = mean_and_standard_error(&v);
    Interval {
        mean,
        // One value: no spread seen, so no width (NaN with none).
        ci95: match v.len() {
            0 => f64::NAN,
            1 => 0.0,
            _ => 1.96 * standard_error,
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn intervals_by_hand() {
        // 1, 2, 3: mean 2, s = 1, t(2) = 4.303 → 4.303/√3.
        let (m, h) = mean_ci95(&[1.0, 2.0, 3.0]);
        assert!((m - 2.0).abs() < 1e-12 && (h - 4.303 / 3f64.sqrt()).abs() < 1e-9);
        assert!(mean_ci95(&[5.0]).1.is_nan());
        assert_eq!(t95(1000), 1.96);
    }

    #[test]
    fn normal_interval_of_one_value_has_no_width() {
        let one = interval(&[4.0, f64::NAN]);
        assert_eq!((one.mean, one.ci95), (4.0, 0.0));
        assert!(interval(&[]).ci95.is_nan());
    }
}
