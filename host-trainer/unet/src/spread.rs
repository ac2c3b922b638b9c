//! The geometry model's spread head: how its raw output becomes a spread in dB, the same in
//! training (on tensors) and in inference (on one value).

/// The spread head's spread at a zero output (dB): an untrained head says 4 dB everywhere.
pub const SPREAD_BASE_DB: f32 = 4.0;

/// The log-spread is bounded to ±this (a spread between 0.2 and 80 dB at the base of 4 dB), so
/// a few cells the correction cannot fit do not drive it to infinity.
pub const SPREAD_LOG_RANGE: f32 = 3.0;

/// Weight of the spread's likelihood beside the correction's squared error (normalised units;
/// the likelihood is of order 1, the squared error of order 0.03).
pub const SPREAD_LOSS_WEIGHT: f32 = 0.05;

/// The log-spread from the head's raw output: ±[`SPREAD_LOG_RANGE`], the identity near zero.
pub fn log_spread(raw: burn::tensor::Tensor<4>) -> burn::tensor::Tensor<4> {
    (raw / SPREAD_LOG_RANGE).tanh() * SPREAD_LOG_RANGE
}

/// The spread (dB) of the head's raw output `raw`, as [`log_spread`] computes it in training.
pub fn spread_db(raw: f32) -> f32 {
    SPREAD_BASE_DB * ((raw / SPREAD_LOG_RANGE).tanh() * SPREAD_LOG_RANGE).exp()
}
