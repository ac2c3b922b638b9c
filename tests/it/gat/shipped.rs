//! The shipped routing GAT loads and orders unseen instances far better than fresh weights: a
//! gate that random or stale weights fail.

use ckmfly_gat::inference::GatSolver;
use ckmfly_gat::model::GatConfig;
use ckmfly_gat::training::GatTrainingConfig;
use ckmfly_route::exact;
use ckmfly_route::instances::uniform_instance;
use ckmfly_route::objective::{Objective, TourCost};
use ckmfly_route::plan::LearnedOrdering;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

fn mean_greedy_gap(solver: &GatSolver) -> f64 {
    // 30 uniform 10-node instances from a seed no evaluation table uses.
    let mut rng = ChaCha8Rng::seed_from_u64(0x5417);
    let gaps: Vec<f64> = (0..30)
        .map(|_| {
            let g = uniform_instance(10, &mut rng);
            let cost = TourCost::new(&g, Objective::Distance);
            let (optimum, _) = exact::solve(&cost).unwrap();
            cost.value(&solver.greedy(&g, Objective::Distance)) / optimum - 1.0
        })
        .collect();
    gaps.iter().sum::<f64>() / gaps.len() as f64
}

#[test]
fn shipped_gat_is_within_a_few_percent_of_the_optimum() {
    let dir = crate::repo::model("route-gat");
    let shipped = GatSolver::load(&dir).unwrap();
    let trained = mean_greedy_gap(&shipped);
    let device = burn::tensor::Device::flex();
    let fresh = GatSolver::from_network(
        ckmfly_nn::seeded::init_seeded(&device, 7, || shipped.config.model.init(&device)),
        GatTrainingConfig::new(GatConfig::new()),
    );
    let untrained = mean_greedy_gap(&fresh);
    eprintln!("greedy gap to Held-Karp at N = 10: shipped {trained:.4}, fresh {untrained:.4}");
    // eval-route measured 1.5 % on its own 100 instances; fresh weights measured 13–119 %
    // depending on the draw.
    assert!(trained < 0.04, "shipped GAT gap {trained}");
    assert!(
        untrained > 2.0 * trained,
        "fresh GAT gap {untrained} vs shipped {trained}"
    );
}
