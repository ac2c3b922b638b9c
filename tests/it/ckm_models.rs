//! The shipped CKM weights load and complete a held-out map, keeping every measurement.

use std::path::Path;

use ckmfly_ckm::complete::{Completion, OrdinaryKriging};
use ckmfly_ckm::data::{EVAL_SEED_BASE, MaskKind};
use ckmfly_ckm::evaluate::Observation;
use ckmfly_radio::procedural::procedural_map;
use ckmfly_unet::calibration::fit_spread_scale;
use ckmfly_unet::inference::{
    CALIBRATION_FILE, CkmNet, ResidualKriging, Sampler, SpreadCalibration,
};
use ckmfly_unet::training::Objective;
use rand::SeedableRng;

use crate::repo::{model, raytraced_fixtures};

#[test]
fn shipped_models_complete_a_held_out_map() {
    let map = procedural_map(EVAL_SEED_BASE + 42);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
    let obs = Observation::draw(&map, 0.05, MaskKind::Random, &mut rng);
    let (mask, observed, free, sparse) = (&obs.mask, &obs.observed_dbm, &obs.free, obs.sparse());
    for (name, objective) in [
        ("ckm-regression", Objective::Regression),
        ("ckm-diffusion", Objective::VDiffusion),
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
        if objective != Objective::Regression {
            assert!(
                done.std_db.iter().any(|&s| s > 0.0),
                "two samples should differ somewhere"
            );
            let bound = done.lower_bound_dbm(1.645);
            for i in (0..64 * 64).filter(|&i| free[i]) {
                let expected = done.mean_dbm[i] - 1.645 * done.std_db[i];
                assert!(bound[i] == expected && bound[i] <= done.mean_dbm[i]);
            }
        }
    }
}

#[test]
fn regression_kriging_keeps_measurements_and_fills_free_cells() {
    let map = procedural_map(EVAL_SEED_BASE + 7);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(2);
    let obs = Observation::draw(&map, 0.05, MaskKind::Random, &mut rng);
    let (mask, observed, free, sparse) = (&obs.mask, &obs.observed_dbm, &obs.free, obs.sparse());
    let method = ResidualKriging {
        net: CkmNet::load(&model("ckm-regression")).unwrap(),
        kriging: OrdinaryKriging { max_points: 300 },
    };
    let out = method.complete(&sparse);
    for i in 0..64 * 64 {
        match (free[i], mask[i]) {
            (false, _) => assert!(out[i].is_nan()),
            (true, true) => assert_eq!(out[i], observed[i]),
            (true, false) => assert!((-200.0..0.0).contains(&out[i]), "{}", out[i]),
        }
    }
    // The residual correction is bounded by the residuals themselves (kriging weights sum to 1).
    let raw = method.net.regression_output_dbm(&sparse).unwrap();
    let worst_residual = (0..64 * 64)
        .filter(|&i| mask[i])
        .map(|i| (observed[i] - raw[i]).abs())
        .fold(0.0f32, f32::max);
    assert!(
        (0..64 * 64)
            .filter(|&i| free[i] && !mask[i])
            .all(|i| (out[i] - raw[i]).abs() <= 3.0 * worst_residual + 1e-3)
    );
}

#[test]
fn spread_scale_fit_matches_its_definition_and_is_applied() {
    let net = CkmNet::load(&model("ckm-diffusion")).unwrap();
    let fit = fit_spread_scale(&net, 1, 2, &[0.05]).unwrap();
    assert!(fit.cells > 1000 && fit.spread_scale.is_finite() && fit.spread_scale > 0.0);
    let ratio = (fit.rmse_db / fit.rms_spread_db) as f32;
    assert!((fit.spread_scale - ratio).abs() < 1e-4 * ratio, "{fit:?}");
    // The shipped calibration file is what the loader applied.
    let shipped: SpreadCalibration = serde_json::from_slice(
        &std::fs::read(model("ckm-diffusion").join(CALIBRATION_FILE)).unwrap(),
    )
    .unwrap();
    assert_eq!(net.spread_scale, shipped.spread_scale);
}

#[test]
fn missing_weights_name_the_command_to_run() {
    use ckmfly_nn::ModelError;
    use ckmfly_unet::UnetError;
    let err = CkmNet::load(Path::new("/nonexistent/model")).err().unwrap();
    assert!(
        matches!(&err, UnetError::Model(ModelError::Config { hint: Some(h), .. }) if h.contains("train-ckm")),
        "{err}"
    );
}

/// The physical trend (distance and line of sight from the surface heights and the station)
/// plus kriged residuals beats plain kriging on the ray-traced fixtures along survey flights,
/// by a margin: `eval-ckm` measured 6.02 against 7.16 dB at 5 % (the same masks as here).
#[test]
fn the_geometry_trend_beats_kriging_on_real_geometry_along_flights() {
    use ckmfly_ckm::cases::cases;
    use ckmfly_ckm::evaluate::evaluate;
    use ckmfly_ckm::measure::MeasurementNoise;
    use ckmfly_ckm::trend::TrendKriging;
    let fixtures = raytraced_fixtures();
    let cases = cases(0, Some(&fixtures)).unwrap();
    assert_eq!(cases.len(), 12);
    assert!(
        cases.iter().all(|c| c.geometry.is_some()),
        "fixtures carry heights and stations"
    );
    let kriging = OrdinaryKriging { max_points: 600 };
    let trend = TrendKriging {
        kriging: OrdinaryKriging { max_points: 600 },
    };
    let rows = evaluate(
        &cases,
        &[&kriging],
        &[&trend],
        &[0.05],
        &[MaskKind::Path],
        &MeasurementNoise::EXACT,
        2026,
    );
    let rmse = |name: &str| rows.iter().find(|r| r.method == name).unwrap().rmse_db;
    let (plain, with_trend) = (rmse("kriging"), rmse("trend+kriging"));
    assert!(
        with_trend < plain - 0.7,
        "trend+kriging {with_trend:.2} dB, kriging {plain:.2} dB"
    );
}

/// The shipped calibration names the weights it was fitted for; other weights are refused.
#[test]
fn a_calibration_of_other_weights_is_refused() {
    let dir = std::env::temp_dir().join(format!("ckmfly-calib-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    for file in ["config.json", "model.safetensors", CALIBRATION_FILE] {
        std::fs::copy(model("ckm-diffusion").join(file), dir.join(file)).unwrap();
    }
    let shipped: SpreadCalibration =
        serde_json::from_slice(&std::fs::read(dir.join(CALIBRATION_FILE)).unwrap()).unwrap();
    assert!(
        shipped.weights_crc64.is_some(),
        "the shipped calibration names its weights"
    );
    if let Err(e) = CkmNet::load(&dir) {
        panic!("{e:#}");
    }
    let other = SpreadCalibration {
        weights_crc64: shipped.weights_crc64.map(|c| c ^ 1),
        ..shipped
    };
    std::fs::write(
        dir.join(CALIBRATION_FILE),
        serde_json::to_vec(&other).unwrap(),
    )
    .unwrap();
    let err = CkmNet::load(&dir).err().unwrap();
    assert!(
        matches!(&err, ckmfly_unet::UnetError::Calibration { what, .. }
            if what.contains("calibrate-ckm") && what.contains("CRC-64")),
        "{err}"
    );
    // What calibrate-ckm loads to fit a new one.
    let net = CkmNet::load_uncalibrated(&dir).unwrap();
    assert_eq!(net.spread_scale, 1.0);
    // The network knows the grid it was trained on and refuses another.
    assert_eq!(net.trained_grid, (64, 64, 8.0));
    let (observed, fill) = (vec![f32::NAN; 32 * 32], vec![true; 32 * 32]);
    let small = ckmfly_ckm::complete::Sparse {
        rows: 32,
        cols: 32,
        observed_dbm: &observed,
        fill: &fill,
    };
    let err = net.complete(&small, Sampler::Ddim(2), 1, 0).err().unwrap();
    assert!(
        matches!(
            err,
            ckmfly_unet::UnetError::Grid {
                rows: 32,
                cols: 32,
                trained_rows: 64,
                trained_cols: 64
            }
        ),
        "{err}"
    );
    assert!(matches!(
        net.check_cell_m(25.0),
        Err(ckmfly_unet::UnetError::CellSize { trained_m: 8.0, .. })
    ));
    assert!(net.check_cell_m(8.0).is_ok());
    let _ = std::fs::remove_dir_all(&dir);
}

/// Paired RMSE margins (dB) of the gate below. Measured by it when written (6 held-out cities,
/// the 6 florence maps; negative = better than kriging): regression UNet −2.77 (random weights
/// +8.27); geometry model −5.15 on the cities, 0.48 below trend+kriging there (random weights
/// 1.81 above it), −0.77 on florence (random weights −0.32). On florence trend+kriging alone
/// measured −1.48: along flights on the held-out scene the network does not add to it.
/// Since the ray-traced truth is de-speckled (2026-12-20), florence measures −0.36 for the
/// geometry model (random weights +0.11) and −1.25 for trend+kriging: 1.5–2 dB of every
/// method's error there was speckle, and what is left separates the network from kriging by
/// less, so its margin is 0.2 dB (random weights still fail it by 0.3 dB).
const REGRESSION_MARGIN_DB: f64 = 1.0;
const GEO_MARGIN_PROCEDURAL_DB: f64 = 3.0;
const GEO_MARGIN_FLORENCE_DB: f64 = 0.2;
const GEO_OVER_TREND_DB: f64 = 0.3;

/// A copy of a shipped model folder with its weights replaced by a fresh random draw of the
/// same network: what the gates below must reject.
fn with_random_weights(name: &str, tag: &str) -> std::path::PathBuf {
    use burn::config::Config;
    use ckmfly_unet::training::{TrainingConfig, save_weights};
    let dir = std::env::temp_dir().join(format!("ckmfly-random-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::copy(model(name).join("config.json"), dir.join("config.json")).unwrap();
    let config = TrainingConfig::load(dir.join("config.json")).unwrap();
    let device = burn::tensor::Device::flex();
    // A fixed draw, so the gate's numbers repeat; under the generator's lock, since the other
    // tests of this binary draw from the same global generator.
    let random = ckmfly_nn::seeded::init_seeded(&device, 7, || config.model.init(&device));
    save_weights(&random, &dir.join("model.safetensors")).unwrap();
    dir
}

/// The shipped learned models earn their place on maps training and selection never saw, with
/// measurements as a UAV takes them (σ 1–3 dB, 1.5 m GNSS), along survey flights at 5 %:
/// - the regression UNet beats kriging on held-out procedural cities;
/// - the geometry model beats kriging and trend+kriging on held-out procedural cities and
///   beats kriging on the held-out ray-traced scene (florence; etoile chose).
///
/// Margins are paired mean differences over the maps, set below what this test measured (see
/// the constants). The same networks with random weights fail them.
#[test]
fn the_shipped_learned_models_beat_kriging_where_random_weights_do_not() {
    use ckmfly_ckm::cases::cases;
    use ckmfly_ckm::complete::GeoCompletion;
    use ckmfly_ckm::evaluate::{Row, evaluate};
    use ckmfly_ckm::geo_pool::inner_trend_kriging;
    use ckmfly_ckm::measure::MeasurementNoise;
    use ckmfly_unet::inference::{GeoUnet, LearnedCompletion};
    let fixtures = raytraced_fixtures();
    let mut maps = cases(6, Some(&fixtures)).unwrap();
    maps.retain(|c| c.source.is_procedural() || c.source.is_scene("florence"));
    assert_eq!(maps.len(), 12);
    let regression = |dir: &Path, label| LearnedCompletion {
        net: CkmNet::load(dir).unwrap(),
        sampler: Sampler::Ddim(1),
        samples: 1,
        label,
    };
    let (random_regression, random_geo) = (
        with_random_weights("ckm-regression", "regression"),
        with_random_weights("ckm-geo", "geo"),
    );
    let kriging = OrdinaryKriging { max_points: 600 };
    let shipped_regression = regression(&model("ckm-regression"), "unet-regression");
    let untrained_regression = regression(&random_regression, "random-regression");
    let trend = inner_trend_kriging();
    let shipped_geo = GeoUnet::shipped(CkmNet::load(&model("ckm-geo2")).unwrap());
    struct Renamed(GeoUnet);
    impl GeoCompletion for Renamed {
        fn name(&self) -> &'static str {
            "random-geo"
        }
        fn complete(
            &self,
            sparse: &ckmfly_ckm::complete::Sparse<'_>,
            inputs: &ckmfly_ckm::geometry::GeoInputs,
        ) -> Vec<f32> {
            self.0.complete(sparse, inputs)
        }
    }
    let untrained_geo = Renamed(GeoUnet::shipped(CkmNet::load(&random_geo).unwrap()));
    let rows = evaluate(
        &maps,
        &[&kriging, &shipped_regression, &untrained_regression],
        &[&trend, &shipped_geo, &untrained_geo],
        &[0.05],
        &[MaskKind::Path],
        &MeasurementNoise::UAV,
        2026,
    );
    let row = |source: &str, method: &str| -> &Row {
        rows.iter()
            .find(|r| r.source == source && r.method == method)
            .unwrap_or_else(|| panic!("no {method} row on {source}"))
    };
    let gain = |source: &str, method: &str| row(source, method).vs_kriging_db.unwrap();
    let report: Vec<String> = rows
        .iter()
        .map(|r| format!("{} {}: {:.2} dB", r.source, r.method, r.rmse_db))
        .collect();
    let report = report.join("; ");
    eprintln!("{report}");
    for r in &rows {
        eprintln!(
            "{} {}: vs kriging {:+.2} ± {:.2} dB",
            r.source,
            r.method,
            r.vs_kriging_db.unwrap_or(f64::NAN),
            r.vs_kriging_ci95_db.unwrap_or(f64::NAN)
        );
    }
    // Regression UNet against kriging on held-out cities.
    assert!(
        gain("procedural", "unet-regression") < -REGRESSION_MARGIN_DB,
        "{report}"
    );
    assert!(
        gain("procedural", "random-regression") > -REGRESSION_MARGIN_DB,
        "{report}"
    );
    // Geometry model against kriging on both held-out sets, and against its own starting
    // point, trend+kriging, on the cities.
    assert!(
        gain("procedural", "geo-unet") < -GEO_MARGIN_PROCEDURAL_DB,
        "{report}"
    );
    assert!(
        gain("florence", "geo-unet") < -GEO_MARGIN_FLORENCE_DB,
        "{report}"
    );
    let over_trend =
        row("procedural", "geo-unet").rmse_db - row("procedural", "trend+kriging").rmse_db;
    assert!(over_trend < -GEO_OVER_TREND_DB, "{report}");
    let random_over_trend =
        row("procedural", "random-geo").rmse_db - row("procedural", "trend+kriging").rmse_db;
    assert!(
        gain("florence", "random-geo") > -GEO_MARGIN_FLORENCE_DB
            && random_over_trend > -GEO_OVER_TREND_DB,
        "random weights passed a check: {report}"
    );
    for dir in [random_regression, random_geo] {
        let _ = std::fs::remove_dir_all(dir);
    }
}

/// Averaged over the 8 symmetries of the square, the geometry model turns with the city: the
/// completion of a turned city (measurements, free cells, geometry) is the turned completion,
/// whatever the weights. One view of random weights is not, so the check can fail.
#[test]
fn the_eight_view_geometry_model_turns_with_the_city() {
    use ckmfly_ckm::complete::Sparse;
    use ckmfly_ckm::data::dihedral;
    use ckmfly_ckm::geometry::GeoInputs;
    use ckmfly_radio::procedural::Cities;
    use ckmfly_unet::inference::GeoViews;
    use ckmfly_unet::training::training_maps_with_geometry;
    let random = with_random_weights("ckm-geo", "equivariance");
    let net = CkmNet::load(&random).unwrap();
    let (map, inputs) = training_maps_with_geometry(1, Cities::Varied).remove(0);
    let n = map.rows();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
    let obs = Observation::draw(&map, 0.05, MaskKind::Random, &mut rng);
    // Symmetry 5: transpose, then reverse the rows (a quarter turn).
    let k = 5;
    let (turned_observed, turned_free) =
        (dihedral(&obs.observed_dbm, n, k), dihedral(&obs.free, n, k));
    let turned_sparse = Sparse {
        rows: n,
        cols: n,
        observed_dbm: &turned_observed,
        fill: &turned_free,
    };
    let turned_inputs = GeoInputs {
        links: dihedral(&inputs.links, n, k),
        height_above_altitude_m: dihedral(&inputs.height_above_altitude_m, n, k),
    };
    let worst_mismatch_db = |views| {
        let turned_after = dihedral(
            &net.complete_geo_views(&obs.sparse(), &inputs, views)
                .unwrap(),
            n,
            k,
        );
        let turned_before = net
            .complete_geo_views(&turned_sparse, &turned_inputs, views)
            .unwrap();
        turned_after
            .iter()
            .zip(&turned_before)
            .filter(|(a, _)| a.is_finite())
            .map(|(a, b)| (a - b).abs())
            .fold(0.0f32, f32::max)
    };
    let (one, eight) = (
        worst_mismatch_db(GeoViews::One),
        worst_mismatch_db(GeoViews::Dihedral),
    );
    eprintln!("worst mismatch: one view {one:.3} dB, 8 views {eight:.5} dB");
    assert!(eight < 0.05, "8 views: {eight} dB");
    assert!(
        one > 0.5,
        "one view of random weights turned exactly ({one} dB)"
    );
    let _ = std::fs::remove_dir_all(random);
}

/// Every completion method ships its conformal calibration, fitted for the weights it ships with
/// (a retrained model without a new `calibrate-bound` fails here, not in a user's `plan`), with
/// scores in every distance band for a finite 95 % bound.
#[test]
fn every_method_ships_a_calibration_for_its_weights() {
    use ckmfly_ckm::build::CompletionMethod;
    use ckmfly_ckm::calibrate::conformal_dir;
    use ckmfly_ckm::conformal::BoundRule;
    use strum::VariantArray;
    let root = crate::repo::root();
    for &method in CompletionMethod::VARIANTS {
        if method == CompletionMethod::Auto {
            continue;
        }
        let dir = root.join(conformal_dir(method, None));
        let rule = BoundRule::calibrated(
            method,
            &dir,
            (64, 64, 8.0),
            ckmfly_types::Confidence::new(0.95).unwrap(),
        )
        .unwrap_or_else(|e| panic!("{method}: {e:#}"));
        let BoundRule::Calibrated { conformal, .. } = &rule else {
            unreachable!()
        };
        for (b, bin) in conformal.bins.iter().enumerate() {
            let q = bin.quantile(0.95);
            assert!(
                q.is_finite() && q > 0.0 && bin.count >= 1000,
                "{method} band {b}: q {q} over {} scores",
                bin.count
            );
        }
        // A cell two cells from the data, mean −80 dBm, spread 2 dB: the bound sits below.
        let (mean, spread) = (vec![-80.0f32; 9], vec![2.0f32; 9]);
        let mut observed = vec![false; 9];
        observed[0] = true;
        let lower = rule.lower(&mean, &spread, &observed, (3, 3)).unwrap();
        assert_eq!(lower[0], -80.0, "{method}: a measured cell keeps its value");
        assert!(lower[8] < -80.0, "{method}: {lower:?}");
    }
}

/// The spread-head model (`models/ckm-geo-spread`) loads with the calibration fitted for its
/// weights; on a held-out city its spread is its own (not trend+kriging's deviation), varies
/// across the map, grows away from the data, and its bound lies below its mean.
#[test]
fn the_spread_head_model_gives_a_spread_that_grows_away_from_the_data() {
    use ckmfly_ckm::build::CompletionMethod;
    use ckmfly_ckm::conformal::BoundRule;
    use ckmfly_ckm::geo_pool::{GeoObservation, distance_to_nearest, procedural_map_with_geometry};
    use ckmfly_radio::procedural::Cities;
    use ckmfly_unet::inference::GeoViews;
    let dir = model("ckm-geo-spread");
    let net = CkmNet::load(&dir).unwrap();
    assert_eq!(net.objective, Objective::GeoSpread);
    let rule = BoundRule::calibrated(
        CompletionMethod::GeoUnet,
        &dir,
        (64, 64, 8.0),
        ckmfly_types::Confidence::new(0.95).unwrap(),
    )
    .unwrap();
    let (map, inputs) = procedural_map_with_geometry(Cities::Varied, EVAL_SEED_BASE + 7);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(2);
    let obs = Observation::draw(&map, 0.03, MaskKind::Path, &mut rng);
    let (mean, spread) = net
        .complete_geo_with_std(&obs.sparse(), &inputs, GeoViews::Dihedral)
        .unwrap();
    let kriging = GeoObservation::new(&obs.sparse(), &inputs).std_db;
    let observed: Vec<bool> = obs.observed_dbm.iter().map(|v| v.is_finite()).collect();
    let distance = distance_to_nearest(&observed, 64, 64);
    let unobserved: Vec<usize> = (0..64 * 64)
        .filter(|&i| obs.free[i] && !observed[i] && mean[i].is_finite())
        .collect();
    assert!(
        unobserved
            .iter()
            .any(|&i| (spread[i] - kriging[i]).abs() > 0.5)
    );
    let band = |lo: f32, hi: f32| -> f32 {
        let cells: Vec<f32> = unobserved
            .iter()
            .filter(|&&i| distance[i] >= lo && distance[i] < hi)
            .map(|&i| spread[i])
            .collect();
        cells.iter().sum::<f32>() / cells.len().max(1) as f32
    };
    let (near, far) = (band(1.0, 3.0), band(12.0, f32::INFINITY));
    eprintln!("mean spread 1–3 cells from the data {near:.2} dB, ≥ 12 cells {far:.2} dB");
    assert!(far > near, "spread near {near} dB, far {far} dB");
    let lower = rule.lower(&mean, &spread, &observed, (64, 64)).unwrap();
    assert!(unobserved.iter().all(|&i| lower[i] < mean[i]));
}
