//! DDPM noise schedule (Ho et al. 2020): linear β from 1e-4 to 0.02 over T = 1000 steps.

/// Diffusion steps.
pub const T: usize = 1000;

/// β_t, α_t = 1 − β_t and ᾱ_t = Π α_s, for t = 0..T.
#[derive(Debug, Clone, PartialEq)]
pub struct Schedule {
    /// β_t.
    pub beta: Vec<f64>,
    /// ᾱ_t.
    pub alpha_bar: Vec<f64>,
}

impl Default for Schedule {
    fn default() -> Self {
        Self::linear(1e-4, 0.02, T)
    }
}

impl Schedule {
    /// Linear β schedule.
    pub fn linear(beta_start: f64, beta_end: f64, steps: usize) -> Self {
        let beta: Vec<f64> = (0..steps)
            .map(|t| beta_start + (beta_end - beta_start) * t as f64 / (steps.max(2) - 1) as f64)
            .collect();
        let mut acc = 1.0;
        let alpha_bar = beta
            .iter()
            .map(|b| {
                acc *= 1.0 - b;
                acc
            })
            .collect();
        Schedule { beta, alpha_bar }
    }

    /// `count` DDIM timesteps, descending, evenly spaced from T−1 to 0.
    pub fn ddim_timesteps(&self, count: usize) -> Vec<usize> {
        let steps = self.beta.len();
        let count = count.clamp(1, steps);
        (0..count)
            .rev()
            .map(|i| i * (steps - 1) / (count - 1).max(1))
            .collect()
    }
}
