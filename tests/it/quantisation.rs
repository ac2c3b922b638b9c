//! The quantised actor, run by the firmware, against its float reference.
//!
//! Error budget, per output (action in [−1, 1]): the output layer's int8 step covers ±4 over
//! 255 codes (0.031 in pre-tanh units, ≤ 0.016 after rounding and tanh' ≤ 1); each hidden layer
//! adds half an LSB of its own scale per activation, which the next layer sums over its fan-in
//! with random signs, plus per-channel weight rounding (≤ 1/254 of each row's largest weight).
//! Measured on the He-initialised 12-64-64-2 bench actor over 4,096 held-out observations, the
//! errors are mean 0.007–0.008 and max 0.04–0.08 (`cargo test --release -p ckmfly-tests --test
//! quantisation -- --nocapture` prints them); asserted: mean < 0.02, max < 0.1.

use ckmfly_mission::assets::{build, calibration_observations};
use ckmfly_package::quantise::{FloatMlp, quantise_actor};
use ckmfly_shared::observation::OBS_LEN;
use ckmfly_shared::schema::WeightFormat;

#[test]
fn quantised_actor_tracks_the_float_reference() {
    let demo = build().unwrap();
    let bytes = demo.package.to_bytes().unwrap();
    let calibration = calibration_observations(&bytes, 4096, 1).unwrap();
    // Held out: other seed than calibration.
    let held_out = calibration_observations(&bytes, 4096, 99).unwrap();
    for (seed, format) in [(1, WeightFormat::I16RowPairs), (2, WeightFormat::I8)] {
        let mlp = FloatMlp::random(&[OBS_LEN, 64, 64, 2], seed);
        let mut package = demo.package.clone();
        package.actor = Some(quantise_actor(&mlp, &calibration, format).unwrap());
        let bytes = package.to_bytes().unwrap();
        let parsed = ckmfly_firmware::parse(&bytes).unwrap();
        let actor = parsed.actor().unwrap();
        let (mut sum, mut max) = (0.0f64, 0.0f64);
        for obs in &held_out {
            let real: Vec<f32> = obs.iter().map(|&q| q as f32 / 4096.0).collect();
            let reference = mlp.forward(&real);
            let quantised = actor.infer(obs);
            for (r, q) in reference.iter().zip(quantised) {
                let err = (*r as f64 - q as f64 / 32768.0).abs();
                sum += err;
                max = max.max(err);
            }
        }
        let mean = sum / (2 * held_out.len()) as f64;
        println!("seed {seed} {format:?}: mean |Δa| = {mean:.4}, max |Δa| = {max:.4}");
        assert!(mean < 0.02, "mean error {mean}");
        assert!(max < 0.1, "max error {max}");
    }
}

#[test]
fn quantiser_rejects_a_wrong_input_width() {
    let mlp = FloatMlp::random(&[10, 8, 2], 0);
    let err = quantise_actor(&mlp, &[[0; OBS_LEN]], WeightFormat::I8).unwrap_err();
    assert_eq!(
        err,
        ckmfly_package::quantise::QuantiseError::InputWidth { inputs: 10 }
    );
}
