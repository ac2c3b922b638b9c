//! The shipped CKM weights load and complete a held-out map, keeping every measurement.

use std::path::Path;

use ckmfly_trainer::ckm::complete::Sparse;
use ckmfly_trainer::ckm::diffusion::data::{EVAL_SEED_BASE, MaskKind, draw_mask, procedural_map};
use ckmfly_trainer::ckm::diffusion::inference::{CkmNet, Sampler};
use ckmfly_trainer::ckm::diffusion::training::Objective;
use rand::SeedableRng;

fn model(name: &str) -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../models")
        .join(name)
}

#[test]
fn shipped_models_complete_a_held_out_map() {
    let map = procedural_map(EVAL_SEED_BASE + 42);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
    let mask = draw_mask(&map, 0.05, MaskKind::Random, &mut rng);
    let observed: Vec<f32> = map
        .rss_dbm
        .iter()
        .zip(&mask)
        .map(|(&v, &o)| if o { v } else { f32::NAN })
        .collect();
    let free = map.free_mask();
    let sparse = Sparse {
        rows: 64,
        cols: 64,
        observed_dbm: &observed,
        fill: &free,
    };
    for (name, objective) in [
        ("ckm-regression", Objective::Regression),
        ("ckm-diffusion", Objective::Diffusion),
    ] {
        let net = CkmNet::load(&model(name)).unwrap();
        assert_eq!(net.objective, objective);
        let done = net.complete(&sparse, Sampler::Ddim(5), 2, 3).unwrap();
        for i in 0..64 * 64 {
            match (free[i], mask[i]) {
                (false, _) => assert!(done.mean_dbm[i].is_nan()),
                (true, true) => assert_eq!(done.mean_dbm[i], observed[i]),
                (true, false) => assert!(
                    (-200.0..0.0).contains(&done.mean_dbm[i]),
                    "{name}: {}",
                    done.mean_dbm[i]
                ),
            }
        }
        if objective == Objective::Diffusion {
            assert!(
                done.std_db.iter().any(|&s| s > 0.0),
                "two samples should differ somewhere"
            );
        }
    }
}

#[test]
fn missing_weights_name_the_command_to_run() {
    let err = CkmNet::load(Path::new("/nonexistent/model")).err().unwrap();
    assert!(format!("{err:#}").contains("train-ckm"), "{err:#}");
}
