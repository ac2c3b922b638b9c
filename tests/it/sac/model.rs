use burn::tensor::TensorData;
use burn::tensor::{Device, Tensor};
use ckmfly_sac::model::*;
use ckmfly_shared::observation::OBS_LEN;

fn values(t: Tensor<2>) -> Vec<f32> {
    t.into_data().try_into_vec().unwrap()
}

#[test]
fn tanh_log_prob_matches_a_numerical_density() {
    // Density of a = tanh(u), u ~ N(μ, σ²), per axis: p(a) = N(u; μ, σ) / (1 − a²). Check
    // log π against the change of variables computed independently, and the density's
    // integral over a fine grid of a against 1.
    let device = Device::flex();
    let actor = ckmfly_nn::seeded::init_seeded(&device, 3, || SacModelConfig::new().actor(&device));
    let obs = Tensor::<2>::from_data(
        TensorData::new(vec![0.3f32; OBS_LEN], [1, OBS_LEN]),
        &device,
    );
    let (mean, log_std) = actor.forward(obs.clone());
    let (mu, ls) = (values(mean), values(log_std));
    for &eps in &[[0.0f32, 0.0], [1.3, -0.7], [-2.5, 2.9]] {
        let noise = Tensor::<2>::from_data(TensorData::new(eps.to_vec(), [1, 2]), &device);
        let (a, lp) = actor.sample(obs.clone(), noise);
        let (a, lp) = (values(a), values(lp)[0] as f64);
        let mut expected = 0.0f64;
        for k in 0..2 {
            let sigma = (ls[k] as f64).exp();
            let u = mu[k] as f64 + sigma * eps[k] as f64;
            assert!((a[k] as f64 - u.tanh()).abs() < 1e-5);
            let normal = (-0.5 * ((u - mu[k] as f64) / sigma).powi(2)).exp()
                / (sigma * (2.0 * std::f64::consts::PI).sqrt());
            expected += (normal / (1.0 - u.tanh().powi(2))).ln();
        }
        assert!((lp - expected).abs() < 1e-3, "log π {lp} vs {expected}");
    }
    // The squashed density integrates to one (per axis, numerically over a ∈ (−1, 1)).
    let (m, s) = (mu[0] as f64, (ls[0] as f64).exp());
    let n = 200_000;
    let integral: f64 = (0..n)
        .map(|i| {
            let a = -1.0 + (i as f64 + 0.5) * 2.0 / n as f64;
            let u = a.atanh();
            let normal =
                (-0.5 * ((u - m) / s).powi(2)).exp() / (s * (2.0 * std::f64::consts::PI).sqrt());
            normal / (1.0 - a * a) * 2.0 / n as f64
        })
        .sum();
    assert!((integral - 1.0).abs() < 1e-3, "∫ p = {integral}");
}

#[test]
fn stable_log_one_minus_tanh_sq_at_large_u() {
    let device = Device::flex();
    let u = Tensor::<2>::from_data(
        TensorData::new(vec![0.0f32, 0.5, 20.0, -30.0], [1, 4]),
        &device,
    );
    let v = values(log_one_minus_tanh_sq(u));
    assert!(v[0].abs() < 1e-6);
    assert!((v[1] as f64 - (1.0 - 0.5f64.tanh().powi(2)).ln()).abs() < 1e-5);
    // 1 − tanh²(20) underflows in f32; the identity gives 2(ln 2 − 20) + O(e^-40).
    assert!((v[2] as f64 - 2.0 * (std::f64::consts::LN_2 - 20.0)).abs() < 1e-4);
    assert!((v[3] as f64 - 2.0 * (std::f64::consts::LN_2 - 30.0)).abs() < 1e-4);
}

#[test]
fn soft_update_moves_tau_of_the_way() {
    let device = Device::flex();
    let config = SacModelConfig::new().with_critic_hidden(8);
    let (online, target) = ckmfly_nn::seeded::init_seeded(&device, 1, || {
        (config.critic(&device), config.critic(&device))
    });
    let before = values(target.q1.hidden1.weight.val());
    let theta = values(online.q1.hidden1.weight.val());
    let updated = target.soft_update(&online, 0.25);
    let after = values(updated.q1.hidden1.weight.val());
    for ((b, t), a) in before.iter().zip(&theta).zip(&after) {
        assert!((a - (0.25 * t + 0.75 * b)).abs() < 1e-6);
    }
    // τ = 1 copies.
    let copied = updated.soft_update(&online, 1.0);
    assert_eq!(
        values(copied.q2.out.weight.val()),
        values(online.q2.out.weight.val())
    );
}

#[test]
fn float_export_matches_the_mean_path() {
    let device = Device::flex();
    let actor = ckmfly_nn::seeded::init_seeded(&device, 5, || SacModelConfig::new().actor(&device));
    let mlp = actor.to_float_mlp().unwrap();
    assert_eq!(
        mlp.layers.iter().map(|l| l.outputs).collect::<Vec<_>>(),
        vec![64, 64, 2]
    );
    let x: Vec<f32> = (0..OBS_LEN).map(|i| (i as f32 * 0.37).sin()).collect();
    let t = Tensor::<2>::from_data(TensorData::new(x.clone(), [1, OBS_LEN]), &device);
    let burn_action = values(actor.act_deterministic(t));
    let float_action = mlp.forward(&x);
    for (a, b) in burn_action.iter().zip(&float_action) {
        assert!((a - b).abs() < 1e-5);
    }
}
