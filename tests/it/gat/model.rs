use burn::tensor::Device;
use ckmfly_gat::model::*;
use rand::Rng;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

fn batch(b: usize, n: usize, seed: u64) -> FeatureBatch {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let pts: Vec<[f32; 2]> = (0..b * n).map(|_| [rng.random(), rng.random()]).collect();
    let mut edges = Vec::new();
    for k in 0..b {
        for i in 0..n {
            for j in 0..n {
                let (p, q) = (pts[k * n + i], pts[k * n + j]);
                edges.push(((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2)).sqrt());
                edges.push(0.0);
            }
        }
    }
    FeatureBatch {
        batch: b,
        nodes: n,
        node_features: pts.iter().flat_map(|p| [p[0], p[1], 0.0]).collect(),
        edge_features: edges,
        lambda: vec![0.0; b],
    }
}

#[test]
fn rollouts_are_tours_from_the_depot_with_finite_log_probabilities() {
    let device = Device::flex();
    // Seeded and drawn under the generator's lock: an unseeded network draws its lazy
    // parameters from burn's global generator at first use, which can fall between another
    // test's seed and its draws (tiny_training_beats_random_order then starts from other
    // weights).
    let net = ckmfly_nn::seeded::init_seeded(&device, 4, || {
        GatConfig::new()
            .with_embed(16)
            .with_heads(2)
            .with_layers(1)
            .init(&device)
    });
    let features = batch(3, 6, 1);
    let (tours, logp) = net.rollout::<ChaCha8Rng>(&features, Decode::Greedy, &device);
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let (sampled, slogp) = net.rollout(&features, Decode::Sample(&mut rng), &device);
    for tour in tours.iter().chain(&sampled) {
        assert_eq!(tour[0], 0);
        assert!(ckmfly_route::objective::is_permutation(tour, 6), "{tour:?}");
    }
    for v in logp
        .into_data()
        .try_into_vec::<f32>()
        .unwrap()
        .into_iter()
        .chain(slogp.into_data().try_into_vec::<f32>().unwrap())
    {
        // 5 choices among 5, 4, ..., 1 nodes: log-probability in [−ln 120 − slack, 0].
        assert!(v.is_finite() && v <= 1e-5, "{v}");
    }
}
