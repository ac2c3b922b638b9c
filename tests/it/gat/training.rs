use burn::tensor::Device;
use ckmfly_gat::features::node_side_m;
use ckmfly_gat::model::GatConfig;
use ckmfly_gat::training::*;
use ckmfly_route::graph::MissionGraph;
use ckmfly_route::instances::uniform_instance;
use ckmfly_route::objective::{Objective, TourCost};
use rand::SeedableRng;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;

#[test]
fn paired_test_by_hand() {
    let a = [1.0, 2.0, 3.0, 4.0];
    let b = [1.5, 2.4, 3.6, 4.5];
    // Differences −0.5, −0.4, −0.6, −0.5: mean −0.5, sd 0.0816, t = −12.2.
    let (t, better) = paired_better(&a, &b);
    assert!((t + 12.247).abs() < 0.01 && better, "{t}");
    assert!(!paired_better(&b, &a).1);
}

#[test]
fn tiny_training_beats_random_order() {
    let dir = std::env::temp_dir().join(format!("ckmfly-gat-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let config = GatTrainingConfig::new(
        GatConfig::new()
            .with_embed(16)
            .with_heads(2)
            .with_layers(1)
            .with_feed_forward(32),
    )
    .with_steps(60)
    .with_batch(16)
    .with_nodes(8)
    .with_train_maps(2)
    .with_graphs_per_map(2)
    .with_epoch_steps(30)
    .with_validation_instances(32)
    .with_validation_maps(1)
    .with_learning_rate(2e-3);
    let log = train(&config, &dir, false, |_, _| {}).unwrap();
    assert_eq!((log.step, log.curve.len()), (60, 2));
    let device = Device::flex();
    let net = load_weights(&config.model, &dir.join("model.safetensors"), &device).unwrap();
    // Held-out uniform instances, distance objective: greedy decoding against random order.
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let set: Vec<(MissionGraph, Objective)> = (0..64)
        .map(|_| (uniform_instance(8, &mut rng), Objective::Distance))
        .collect();
    let learned = greedy_costs(&net, &set, &device).iter().sum::<f64>();
    let random: f64 = set
        .iter()
        .map(|(g, o)| {
            let mut t: Vec<usize> = (0..8).collect();
            t[1..].shuffle(&mut rng);
            TourCost::new(g, *o).value(&t) / node_side_m(g)
        })
        .sum();
    assert!(
        learned < 0.85 * random,
        "GAT {learned:.2} vs random {random:.2}"
    );
    // Resume continues to the new step count from the checkpoint.
    let log = train(&config.clone().with_steps(70), &dir, true, |_, _| {}).unwrap();
    assert_eq!((log.step, log.curve.len()), (70, 3));
    let _ = std::fs::remove_dir_all(&dir);
}

/// Settings that leave training nothing to do are refused by name before any file is written.
#[test]
fn a_setting_out_of_range_is_refused_by_name() {
    let dir = std::env::temp_dir().join(format!("ckmfly-gat-refused-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let base = GatTrainingConfig::new(GatConfig::new());
    for (config, field) in [
        (base.clone().with_validation_maps(0), "validation_maps"),
        (base.clone().with_nodes(2), "nodes"),
        (base.clone().with_batch(0), "batch"),
    ] {
        match train(&config, &dir, false, |_, _| {}) {
            Err(ckmfly_gat::error::GatError::Model(ckmfly_nn::error::ModelError::Setting {
                name,
                ..
            })) => assert_eq!(name, field),
            other => panic!("{field}: expected a Setting error, got {other:?}"),
        }
    }
    assert!(!dir.exists(), "a refused run wrote {}", dir.display());
}
