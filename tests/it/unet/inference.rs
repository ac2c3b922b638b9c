use burn::tensor::{Device, Tensor, TensorData};
use ckmfly_unet::inference::*;
use ckmfly_unet::schedule::Schedule;
use ckmfly_unet::training::Objective;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

/// The oracle: data x₀ ~ N(μ, s²) per cell, whose exact ε-predictor is known,
/// E[ε | x_t] = √(1−ᾱ)·(x_t − √ᾱ·μ) / (ᾱ·s² + 1 − ᾱ). Both samplers driven by it must
/// return draws from N(μ, s²), and with half the cells measured the measured cells must come
/// back exact while the others keep the prior (the cells are independent).
fn sample_with_exact_predictor(sampler: Sampler, objective: Objective) -> (Vec<f32>, Vec<bool>) {
    let (mu, s) = (0.5f64, 0.3f64);
    let schedule = Schedule::default();
    let device = Device::flex();
    let n = 64 * 64;
    let tensor = |v: Vec<f32>| Tensor::<4>::from_data(TensorData::new(v, [1, 1, 64, 64]), &device);
    let observed: Vec<bool> = (0..n).map(|i| i % 2 == 0).collect();
    let known = tensor(vec![-1.0; n]);
    let mask = tensor(observed.iter().map(|&o| f32::from(u8::from(o))).collect());
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let ab = schedule.alpha_bar.clone();
    let x = reverse_process(
        &schedule,
        objective,
        sampler,
        known,
        mask,
        |x, t| {
            let a = ab[t];
            let eps = (x.clone() - (a.sqrt() * mu) as f32)
                * ((1.0 - a).sqrt() / (a * s * s + 1.0 - a)) as f32;
            match objective {
                // v = √ᾱ·ε − √(1−ᾱ)·x₀ with x₀ = (x − √(1−ᾱ)·ε)/√ᾱ.
                Objective::VDiffusion => {
                    let x0 = (x - eps.clone() * (1.0 - a).sqrt() as f32) / a.sqrt() as f32;
                    eps * a.sqrt() as f32 - x0 * (1.0 - a).sqrt() as f32
                }
                _ => eps,
            }
        },
        || {
            let v: Vec<f32> = (0..n).map(|_| StandardNormal.sample(&mut rng)).collect();
            tensor(v)
        },
    );
    (x.into_data().try_into_vec::<f32>().unwrap(), observed)
}

fn moments(values: &[f32]) -> (f64, f64) {
    let n = values.len() as f64;
    let mean = values.iter().map(|&v| v as f64).sum::<f64>() / n;
    let var = values
        .iter()
        .map(|&v| (v as f64 - mean).powi(2))
        .sum::<f64>()
        / (n - 1.0);
    (mean, var.sqrt())
}

/// DDIM (η = 0) with the exact predictor, in closed form: each step maps x_t − √ᾱ·μ
/// linearly, by k = (√(ᾱ'ᾱ)·s² + √((1−ᾱ')(1−ᾱ))) / (ᾱ·s² + 1 − ᾱ), from x_T ~ N(0, 1).
/// By Cauchy–Schwarz k² ≤ (ᾱ'·s² + 1 − ᾱ') / (ᾱ·s² + 1 − ᾱ): coarse steps shrink the spread.
fn ddim_closed_form(steps: usize, mu: f64, s: f64) -> (f64, f64) {
    let schedule = Schedule::default();
    let ab = &schedule.alpha_bar;
    let t_steps = schedule.ddim_timesteps(steps);
    let (mut mean, mut var) = (0.0, 1.0);
    for (i, &t) in t_steps.iter().enumerate() {
        let a = ab[t];
        let a_prev = t_steps.get(i + 1).map_or(1.0, |&p| ab[p]);
        let k = ((a_prev * a).sqrt() * s * s + ((1.0 - a_prev) * (1.0 - a)).sqrt())
            / (a * s * s + 1.0 - a);
        mean = a_prev.sqrt() * mu + (mean - a.sqrt() * mu) * k;
        var *= k * k;
    }
    (mean, var.sqrt())
}

#[test]
fn both_samplers_match_their_closed_form_on_a_known_gaussian_posterior() {
    // DDPM over all 1,000 steps draws from the posterior itself.
    let (x, observed) = sample_with_exact_predictor(Sampler::Ddpm, Objective::Diffusion);
    let free = |x: &[f32]| -> Vec<f32> {
        x.iter()
            .zip(&observed)
            .filter(|(_, o)| !**o)
            .map(|(v, _)| *v)
            .collect()
    };
    assert!(
        x.iter().zip(&observed).all(|(&v, &o)| !o || v == -1.0),
        "measured cells exact"
    );
    // 2,048 independent draws: the mean's standard error is 0.3/√2048 = 0.0066, the
    // std's about 1.6 %.
    let (mean, std) = moments(&free(&x));
    assert!(
        (mean - 0.5).abs() < 0.02 && (std - 0.3).abs() < 0.015,
        "DDPM: {mean} ± {std}"
    );
    // DDIM-20 (ε and v): the sampler equals its closed form, which is 20 % narrower than the
    // posterior: DDIM's coarse steps under-disperse, the spread calibration compensates.
    let (want_mean, want_std) = ddim_closed_form(20, 0.5, 0.3);
    assert!(
        (want_std / 0.3 - 0.795).abs() < 0.005,
        "closed form {want_std}"
    );
    for objective in [Objective::Diffusion, Objective::VDiffusion] {
        let (x, _) = sample_with_exact_predictor(Sampler::Ddim(20), objective);
        assert!(x.iter().zip(&observed).all(|(&v, &o)| !o || v == -1.0));
        let (mean, std) = moments(&free(&x));
        assert!(
            (mean - want_mean).abs() < 0.02 && (std / want_std - 1.0).abs() < 0.05,
            "DDIM-20 {objective:?}: {mean} ± {std}, closed form {want_mean} ± {want_std}"
        );
    }
}
