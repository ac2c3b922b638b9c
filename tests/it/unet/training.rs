use burn::config::Config;
use burn::tensor::{Device, Tensor};
use ckmfly_ckm::CkmError;
use ckmfly_ckm::data::{Batch, RSS_SCALE_DB, draw_batch};
use ckmfly_nn::ModelError;
use ckmfly_unet::error::UnetError;
use ckmfly_unet::model::{Unet, UnetConfig};
use ckmfly_unet::schedule::Schedule;
use ckmfly_unet::training::*;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::path::Path;

/// `net`'s output on one 64 × 64 geometry example (time 0), all its channels flattened.
fn forward_one(net: &Unet, batch: &Batch, device: &Device) -> Vec<f32> {
    net.forward(
        tensor4(batch.condition.clone(), [1, 9, 64, 64], device),
        Tensor::zeros([1], device),
    )
    .into_data()
    .try_to_vec::<f32>()
    .unwrap()
}

/// An empty scratch folder unique to this process and `name`.
fn scratch_dir(name: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("ckmfly-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

/// 40 steps of batch 2 on 4 cities, width 8, lr 3e-3, one checkpoint at the end.
fn tiny_config(objective: Objective) -> TrainingConfig {
    TrainingConfig::new(objective, UnetConfig::new().with_base_channels(8))
        .with_steps(40)
        .with_batch(2)
        .with_train_maps(4)
        .with_checkpoint_every(40)
        .with_learning_rate(3e-3)
}

#[test]
fn tiny_training_lowers_the_loss_and_resumes() {
    let dir = scratch_dir("train");
    let config = tiny_config(Objective::Regression)
        .with_steps(30)
        .with_checkpoint_every(15);
    let mut losses = Vec::new();
    let log = train(&config, &dir, false, |_, l| losses.push(l)).unwrap();
    assert_eq!(log.step, 30);
    let first: f64 = losses[..5].iter().sum::<f64>() / 5.0;
    let last: f64 = losses[25..].iter().sum::<f64>() / 5.0;
    assert!(last < 0.7 * first, "loss {first} → {last}");
    // Resume to 36 steps: continues from the checkpoint.
    let more = TrainingConfig {
        steps: 36,
        ..config
    };
    let log = train(&more, &dir, true, |_, _| {}).unwrap();
    assert_eq!((log.step, log.loss_curve.len()), (36, 3));
    let _ = std::fs::remove_dir_all(&dir);
}

/// Interrupted at a checkpoint and resumed, a run ends with the same weights, bit for bit,
/// as one that ran straight through; without the saved optimiser state it does not (Adam's
/// moments restart), so the comparison can fail.
#[test]
fn a_resumed_run_continues_exactly() {
    let config = TrainingConfig::new(
        Objective::Regression,
        UnetConfig::new().with_base_channels(4),
    )
    .with_steps(6)
    .with_batch(1)
    .with_train_maps(2)
    .with_checkpoint_every(3)
    .with_learning_rate(3e-3);
    let straight = scratch_dir("resume-straight");
    train(&config, &straight, false, |_, _| {}).unwrap();
    let first_half = TrainingConfig {
        steps: 3,
        ..config.clone()
    };
    let resumed = scratch_dir("resume-split");
    train(&first_half, &resumed, false, |_, _| {}).unwrap();
    let fresh_moments = scratch_dir("resume-fresh-moments");
    std::fs::create_dir_all(&fresh_moments).unwrap();
    for f in ["config.json", "model.safetensors", "training.json"] {
        std::fs::copy(resumed.join(f), fresh_moments.join(f)).unwrap();
    }
    train(&config, &resumed, true, |_, _| {}).unwrap();
    train(&config, &fresh_moments, true, |_, _| {}).unwrap();
    // The files' headers list tensors in hash order; compare what the networks compute on a
    // fixed input instead, bit for bit.
    let device = Device::flex();
    let input = ckmfly_nn::seeded::draw_seeded(&device, 17, || {
        Tensor::<4>::random(
            [1, 4, 16, 16],
            burn::tensor::Distribution::Normal(0.0, 1.0),
            &device,
        )
    });
    let output = |d: &Path| -> Vec<f32> {
        load_weights(&config.model, &d.join("model.safetensors"), &device)
            .unwrap()
            .forward(input.clone(), Tensor::zeros([1], &device))
            .into_data()
            .try_to_vec::<f32>()
            .unwrap()
    };
    assert!(
        output(&straight) == output(&resumed),
        "resumed weights differ"
    );
    assert!(
        output(&straight) != output(&fresh_moments),
        "restarting Adam's moments should change the weights"
    );
    let saved = TrainingConfig::load(resumed.join("config.json")).unwrap();
    assert_eq!(saved.rss_scale_db, 25.0);
    for d in [straight, resumed, fresh_moments] {
        let _ = std::fs::remove_dir_all(d);
    }
}

/// The geometry model's output starts at zero (it is trend+kriging until trained), and
/// training lowers its loss on fixed batches.
#[test]
fn a_geometry_model_starts_at_zero_and_learns() {
    let dir = scratch_dir("geo");
    let config = TrainingConfig::new(
        Objective::GeoResidual,
        UnetConfig::new()
            .with_base_channels(8)
            .with_in_channels(Objective::GeoResidual.input_channels()),
    )
    .with_steps(40)
    .with_batch(2)
    .with_train_maps(3)
    .with_pool_samples(24)
    .with_checkpoint_every(40)
    .with_learning_rate(3e-3)
    .with_noise_db([1.0, 3.0])
    .with_gnss_sigma_m(1.5);
    train(&config, &dir, false, |_, _| {}).unwrap();
    let device = Device::flex();
    let trained = load_weights(&config.model, &dir.join("model.safetensors"), &device).unwrap();
    let fresh = initial_network(&config, &device).unwrap();
    let Ok(Data::Pool(pool)) = Data::for_config(&config) else {
        panic!("the geometry model trains from a pool");
    };
    let schedule = Schedule::default();
    let held_loss = |net: &Unet| -> f64 {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        (0..6)
            .map(|_| {
                let batch = pool.draw_batch(4, &mut rng);
                batch_loss(net, &batch, config.objective, &schedule, &mut rng, &device)
                    .into_scalar::<f32>() as f64
            })
            .sum::<f64>()
            / 6.0
    };
    let mut rng = ChaCha8Rng::seed_from_u64(6);
    let batch = pool.draw_batch(1, &mut rng);
    let out = forward_one(&fresh, &batch, &device);
    assert!(
        out.iter().all(|v| *v == 0.0),
        "a fresh geometry model corrects nothing"
    );
    let (before, after) = (held_loss(&fresh), held_loss(&trained));
    eprintln!("fixed-batch geometry loss {before:.5} → {after:.5}");
    // The zero-initialised last layer makes the first steps slow: 40 steps took 0.0459 to
    // 0.0425 when this was written.
    assert!(after < 0.97 * before, "loss {before} → {after}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// A spread model grown from a geometry model starts as that model with a constant 4 dB
/// spread; trained, its spread explains the correction's errors better than any constant
/// would (held-out Gaussian likelihood), and it is refused a start from a sparse-only model.
#[test]
fn a_spread_head_grows_from_a_geometry_model_and_learns_its_errors() {
    let source_dir = scratch_dir("spread-source");
    let geo_model = |objective: Objective| {
        UnetConfig::new()
            .with_base_channels(8)
            .with_in_channels(objective.input_channels())
            .with_out_channels(Some(objective.output_channels()))
    };
    let source = TrainingConfig::new(Objective::GeoResidual, geo_model(Objective::GeoResidual))
        .with_steps(10)
        .with_batch(2)
        .with_train_maps(3)
        .with_pool_samples(24)
        .with_checkpoint_every(10)
        .with_learning_rate(3e-3)
        .with_noise_db([1.0, 3.0]);
    train(&source, &source_dir, false, |_, _| {}).unwrap();
    let config = TrainingConfig {
        objective: Objective::GeoSpread,
        model: geo_model(Objective::GeoSpread),
        steps: 60,
        checkpoint_every: 60,
        init_from: Some(source_dir.display().to_string()),
        ..source.clone()
    };
    let device = Device::flex();
    let grown = initial_network(&config, &device).unwrap();
    let parent = load_weights(
        &source.model,
        &source_dir.join("model.safetensors"),
        &device,
    )
    .unwrap();
    let Ok(Data::Pool(pool)) = Data::for_config(&config) else {
        panic!("the geometry model trains from a pool");
    };
    let mut rng = ChaCha8Rng::seed_from_u64(8);
    let batch = pool.draw_batch(1, &mut rng);
    let run = |net: &Unet| forward_one(net, &batch, &device);
    let (grown_out, parent_out) = (run(&grown), run(&parent));
    assert_eq!(
        grown_out[..64 * 64],
        parent_out[..],
        "the correction is the parent's"
    );
    assert!(
        grown_out[64 * 64..].iter().all(|v| *v == 0.0),
        "the spread starts flat"
    );

    let dir = scratch_dir("spread");
    train(&config, &dir, false, |_, _| {}).unwrap();
    let trained = load_weights(&config.model, &dir.join("model.safetensors"), &device).unwrap();
    // Gaussian negative log-likelihood (dB units, constants dropped) of the correction's
    // errors on held batches, under the learned spread and under the best constant one.
    let (mut errors_db, mut spreads_db) = (Vec::new(), Vec::new());
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    for _ in 0..6 {
        let batch = pool.draw_batch(1, &mut rng);
        let out = forward_one(&trained, &batch, &device);
        for i in (0..64 * 64).filter(|&i| batch.free[i] > 0.0) {
            errors_db.push(f64::from((batch.x0[i] - out[i]) * RSS_SCALE_DB));
            spreads_db.push(f64::from(ckmfly_unet::spread::spread_db(out[64 * 64 + i])));
        }
    }
    let nll = |e: f64, s: f64| 0.5 * (e / s).powi(2) + s.ln();
    let learned: f64 = errors_db
        .iter()
        .zip(&spreads_db)
        .map(|(e, s)| nll(*e, *s))
        .sum();
    let rms = (errors_db.iter().map(|e| e * e).sum::<f64>() / errors_db.len() as f64).sqrt();
    let constant: f64 = errors_db.iter().map(|e| nll(*e, rms)).sum();
    let cells = errors_db.len() as f64;
    eprintln!(
        "held-out NLL per cell: learned spread {:.4}, best constant {:.4}",
        learned / cells,
        constant / cells
    );
    assert!(learned < constant, "the spread learned nothing");

    let refused = TrainingConfig {
        init_from: Some(source_dir.display().to_string()),
        ..tiny_config(Objective::Regression)
    };
    let error = initial_network(&refused, &device).err().unwrap();
    assert!(
        matches!(&error, UnetError::InitFrom { why, .. } if why.contains("cannot start")),
        "{error}"
    );
    for d in [source_dir, dir] {
        let _ = std::fs::remove_dir_all(d);
    }
}

#[test]
fn ray_traced_training_maps_come_with_their_geometry() {
    let fixtures = crate::repo::raytraced_fixtures();
    let dir = fixtures.to_str().unwrap();
    let maps = fixture_maps(Some(dir)).unwrap();
    assert_eq!(maps.len(), 12);
    assert!(maps.iter().all(|(m, g)| g.links.len() == m.rss_dbm.len()));
    assert!(fixture_maps(None).unwrap().is_empty());
    let err = fixture_maps(Some("/nonexistent")).err().unwrap();
    assert!(
        matches!(&err, UnetError::Ckm(CkmError::File(e)) if e.is_not_found()),
        "{err}"
    );
    // The sparse-only models refuse them.
    let config = TrainingConfig::new(Objective::Regression, UnetConfig::new())
        .with_train_fixtures(Some(dir.into()));
    let err = train(&config, &scratch_dir("fixtures"), false, |_, _| {})
        .err()
        .unwrap();
    assert!(
        matches!(
            &err,
            UnetError::Model(ModelError::Setting {
                name: "--train-fixtures",
                ..
            })
        ),
        "{err}"
    );
}

#[test]
fn cosine_learning_rate_by_hand() {
    let config = TrainingConfig::new(Objective::Regression, UnetConfig::new())
        .with_steps(100)
        .with_learning_rate(1e-3)
        .with_final_lr_fraction(0.1);
    let close = |a: f64, b: f64| assert!((a - b).abs() < 1e-15, "{a} vs {b}");
    close(learning_rate_at(&config, 0), 1e-3);
    close(learning_rate_at(&config, 50), 1e-3 * (0.1 + 0.9 * 0.5));
    close(learning_rate_at(&config, 100), 1e-4);
    close(learning_rate_at(&config, 500), 1e-4);
    let constant = config.with_final_lr_fraction(1.0);
    close(learning_rate_at(&constant, 37), 1e-3);
}

#[test]
fn a_v_model_started_from_a_regressor_predicts_minus_its_map() {
    let dir = scratch_dir("init");
    let model = UnetConfig::new().with_base_channels(4);
    let source = TrainingConfig::new(Objective::Regression, model.clone())
        .with_steps(2)
        .with_batch(1)
        .with_train_maps(1);
    train(&source, &dir, false, |_, _| {}).unwrap();
    let device = Device::flex();
    let regressor = load_weights(&model, &dir.join("model.safetensors"), &device).unwrap();
    let v_config = TrainingConfig::new(Objective::VDiffusion, model.clone())
        .with_init_from(Some(dir.display().to_string()));
    let v_model = initial_network(&v_config, &device).unwrap();
    let input = ckmfly_nn::seeded::draw_seeded(&device, 17, || {
        Tensor::<4>::random(
            [1, 4, 16, 16],
            burn::tensor::Distribution::Normal(0.0, 1.0),
            &device,
        )
    });
    let t = Tensor::<1>::from_floats([500.0], &device);
    let a: Vec<f32> = regressor
        .forward(input.clone(), t.clone())
        .into_data()
        .try_to_vec::<f32>()
        .unwrap();
    let b: Vec<f32> = v_model
        .forward(input, t)
        .into_data()
        .try_to_vec::<f32>()
        .unwrap();
    assert!(a.iter().any(|v| v.abs() > 1e-3));
    assert!(a.iter().zip(&b).all(|(x, y)| (x + y).abs() < 1e-5));
    // A different width is refused with both widths named.
    let wider = TrainingConfig::new(
        Objective::VDiffusion,
        UnetConfig::new().with_base_channels(8),
    )
    .with_init_from(Some(dir.display().to_string()));
    let err = initial_network(&wider, &device).err().unwrap();
    assert!(
        matches!(&err, UnetError::InitFrom { why, .. } if why.contains("width 4") && why.contains("wants 8")),
        "{err}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn tiny_v_diffusion_training_lowers_the_loss() {
    let dir = scratch_dir("vddpm");
    let config = tiny_config(Objective::VDiffusion);
    train(&config, &dir, false, |_, _| {}).unwrap();
    // Per-step losses swing with the random t; score both networks on the same fixed
    // batches, timesteps and noise instead.
    let device = Device::flex();
    let trained = load_weights(&config.model, &dir.join("model.safetensors"), &device).unwrap();
    let fresh = config.model.init(&device);
    let maps = training_maps(4);
    let schedule = Schedule::default();
    let held_loss = |net: &Unet| -> f64 {
        let mut rng = ChaCha8Rng::seed_from_u64(99);
        (0..8)
            .map(|_| {
                let batch = draw_batch(&maps, 4, &mut rng);
                let loss = batch_loss(
                    net,
                    &batch,
                    Objective::VDiffusion,
                    &schedule,
                    &mut rng,
                    &device,
                );
                loss.into_scalar::<f32>() as f64
            })
            .sum::<f64>()
            / 8.0
    };
    let (before, after) = (held_loss(&fresh), held_loss(&trained));
    eprintln!("fixed-batch v loss {before:.4} → {after:.4}");
    assert!(after < 0.8 * before, "loss {before} → {after}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn tiny_diffusion_training_lowers_the_loss() {
    let dir = scratch_dir("ddpm");
    let config = tiny_config(Objective::Diffusion);
    let mut losses = Vec::new();
    train(&config, &dir, false, |_, l| losses.push(l)).unwrap();
    // ε-prediction starts near 1 (predicting 0 gives E[ε²] = 1) and must fall below it.
    let last: f64 = losses[30..].iter().sum::<f64>() / 10.0;
    assert!(last < 0.8, "last losses {:?}", &losses[30..]);
    let _ = std::fs::remove_dir_all(&dir);
}
