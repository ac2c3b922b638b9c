//! Spatially correlated log-normal shadowing (Gudmundson): a unit-variance Gaussian field made
//! separable AR(1) along rows and then columns, ρ = exp(−cell / d_corr) per cell step.

use rand::Rng;
use rand_distr::{Distribution, StandardNormal};

/// A `rows × cols` unit-variance field, row-major, correlation ρ^|Δ| along each axis.
pub fn correlated_field<R: Rng>(
    rows: usize,
    cols: usize,
    cell_m: f64,
    decorrelation_m: f64,
    rng: &mut R,
) -> Vec<f64> {
    let rho = (-cell_m / decorrelation_m.max(1e-9)).exp();
    let drive = (1.0 - rho * rho).sqrt();
    let mut field: Vec<f64> = (0..rows * cols)
        .map(|_| StandardNormal.sample(rng))
        .collect();
    // Along x: stationary start (first sample already unit variance).
    for r in 0..rows {
        for c in 1..cols {
            field[r * cols + c] = rho * field[r * cols + c - 1] + drive * field[r * cols + c];
        }
    }
    for c in 0..cols {
        for r in 1..rows {
            field[r * cols + c] = rho * field[(r - 1) * cols + c] + drive * field[r * cols + c];
        }
    }
    field
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn unit_variance_and_neighbour_correlation() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let (rows, cols) = (256, 256);
        let field = correlated_field(rows, cols, 8.0, 37.0, &mut rng);
        let n = field.len() as f64;
        let mean = field.iter().sum::<f64>() / n;
        let var = field.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n;
        assert!(
            mean.abs() < 0.15 && (var - 1.0).abs() < 0.15,
            "mean {mean} var {var}"
        );
        let mut num = 0.0;
        for r in 0..rows {
            for c in 1..cols {
                num += (field[r * cols + c] - mean) * (field[r * cols + c - 1] - mean);
            }
        }
        let corr = num / (rows * (cols - 1)) as f64 / var;
        let expected = (-8.0f64 / 37.0).exp();
        assert!(
            (corr - expected).abs() < 0.05,
            "ρ {corr} expected {expected}"
        );
    }
}
