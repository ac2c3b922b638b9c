//! The `eval-ckm` report: every completion method on held-out procedural cities and the
//! ray-traced fixtures (ckm_eval.md / .json), DDIM-20 against DDPM-1000, the calibration of the
//! diffusion spread, and the CKM figure.

use std::path::{Path, PathBuf};

use rand::SeedableRng;

use crate::map_stats::{map_stats, mean_stats};
use ckmfly_ckm::cases::{Case, sources};
use ckmfly_ckm::complete::{
    Completion, GeoCompletion, InverseDistance, NearestNeighbour, OrdinaryKriging, rmse_unobserved,
};
use ckmfly_ckm::data::{EVAL_SEED_BASE, MaskKind, VALIDATION_SEED_BASE};
use ckmfly_ckm::evaluate::{Observation, calibration, evaluate, table};
use ckmfly_ckm::geo_pool::procedural_map_with_geometry;
use ckmfly_ckm::geometry::GeoInputs;
use ckmfly_ckm::measure::MeasurementNoise;
use ckmfly_radio::files::write_atomic;
use ckmfly_radio::procedural::Cities;
use ckmfly_report::figure::{Panel, draw, finite_range};
use ckmfly_unet::inference::{
    CkmNet, GEO_VIEWS, GeoUnet, GeoViews, LearnedCompletion, ResidualKriging, Sampler,
};

/// What `eval-ckm` evaluates and where it writes.
#[derive(Debug, Clone)]
pub struct CkmEvalSettings {
    /// Diffusion model folder (skipped when missing).
    pub diffusion: PathBuf,
    /// Regression UNet folder (skipped when missing).
    pub regression: PathBuf,
    /// Held-out procedural cities (seeds from 1,000,000).
    pub test_maps: usize,
    /// Folder of ray-traced `.npy` maps (8 m cells).
    pub fixtures: PathBuf,
    /// Observed fractions of the free cells.
    pub coverages: Vec<f64>,
    /// Diffusion samples averaged per map.
    pub samples: usize,
    /// Maps for the DDIM-20 vs DDPM-1000 comparison (5 % random cells).
    pub ddpm_maps: usize,
    /// Report folder (ckm_eval.json, ckm_eval.md, ckm_figure.png).
    pub out: PathBuf,
    /// Geometry model folder (skipped when missing).
    pub geo: PathBuf,
    /// Which maps: `test` (held-out seeds from 1,000,000 and every fixture scene) or
    /// `validation` (seeds from 500,000 and the selection scene only), where choices are made.
    pub split: Split,
    /// The fixture scene that design choices are made on; the others only report.
    pub selection_scene: String,
    /// Range of the per-map measurement noise σ, LOW,HIGH dB (`0,0` with `--gnss-sigma-m 0`
    /// for exact measurements, the earlier tables' setting).
    pub noise_db: Vec<f64>,
    /// GNSS error per axis (m, 1 σ).
    pub gnss_sigma_m: f64,
    /// How the ray-traced maps' truth is taken (de-speckled unless measuring the raw one).
    pub truth: ckmfly_radio::speckle::Truth,
}

impl Default for CkmEvalSettings {
    fn default() -> Self {
        CkmEvalSettings {
            diffusion: "models/ckm-diffusion".into(),
            regression: "models/ckm-regression".into(),
            test_maps: 6,
            fixtures: "host-trainer/tests/fixtures/raytraced".into(),
            coverages: vec![0.01, 0.05, 0.1],
            samples: 8,
            ddpm_maps: 4,
            out: "out".into(),
            geo: "models/ckm-geo2".into(),
            split: Split::Test,
            selection_scene: ckmfly_ckm::calibrate::SELECTION_SCENE.into(),
            noise_db: vec![1.0, 3.0],
            gnss_sigma_m: 1.5,
            truth: ckmfly_radio::speckle::Truth::Despeckled,
        }
    }
}

/// Which maps `eval-ckm` scores.
#[derive(
    Debug,
    Clone,
    Copy,
    PartialEq,
    Eq,
    strum::Display,
    strum::EnumString,
    strum::VariantArray,
    strum::EnumMessage,
    strum::AsRefStr,
)]
#[strum(serialize_all = "kebab-case")]
pub enum Split {
    /// Held-out: what the tables report.
    Test,
    /// Where choices are made.
    Validation,
}

/// The sparse-only methods: the classical ones, and the networks that load (a note for each
/// that does not).
fn sparse_methods(
    regression: &std::path::Path,
    diffusion: &std::path::Path,
    samples: usize,
    notes: &mut Vec<String>,
) -> Vec<Box<dyn Completion>> {
    let mut methods: Vec<Box<dyn Completion>> = vec![
        Box::new(NearestNeighbour),
        Box::new(InverseDistance { power: 2.0 }),
        Box::new(OrdinaryKriging { max_points: 600 }),
    ];
    // Loaded once: the regression UNet alone and as the residual-kriging trend.
    match CkmNet::load(regression) {
        Ok(net) => {
            methods.push(Box::new(LearnedCompletion {
                net: net.clone(),
                sampler: Sampler::Ddim(1),
                samples: 1,
                label: "unet-regression",
            }));
            methods.push(Box::new(ResidualKriging {
                net,
                kriging: OrdinaryKriging { max_points: 600 },
            }));
        }
        Err(e) => notes.push(format!("regression UNet skipped: {e:#}")),
    }
    match CkmNet::load(diffusion) {
        Ok(net) => methods.push(Box::new(LearnedCompletion {
            net,
            sampler: Sampler::Ddim(20),
            samples,
            label: "diffusion-ddim20",
        })),
        Err(e) => notes.push(format!("diffusion skipped: {e:#}")),
    }
    methods
}

/// The geometry methods: trend+kriging, and the geometry model if it loads (under both view
/// settings on the validation split, where the choice between them is made).
fn geo_methods(
    geo: &std::path::Path,
    split: Split,
    notes: &mut Vec<String>,
) -> Vec<Box<dyn GeoCompletion>> {
    let mut geo_methods: Vec<Box<dyn GeoCompletion>> =
        vec![Box::new(ckmfly_ckm::geo_pool::inner_trend_kriging())];
    match CkmNet::load(geo) {
        Ok(net) => {
            // The other views beside the shipped ones where the choice between them is made.
            if split == Split::Validation {
                let views = match GEO_VIEWS {
                    GeoViews::One => GeoViews::Dihedral,
                    GeoViews::Dihedral => GeoViews::One,
                };
                geo_methods.push(Box::new(GeoUnet {
                    net: net.clone(),
                    views,
                }));
            }
            geo_methods.push(Box::new(GeoUnet::shipped(net)));
        }
        Err(e) => notes.push(format!("geometry model skipped: {e:#}")),
    }
    geo_methods
}

/// What the split's maps are for, for the report.
fn split_roles(split: Split, selection_scene: &str) -> String {
    match split {
        Split::Test => format!(
            "Held-out split: procedural seeds from {EVAL_SEED_BASE} and every fixture scene; \
             `{selection_scene}` is the scene design choices were made on (with the \
             validation seeds), the others only report."
        ),
        Split::Validation => format!(
            "Validation split (where choices are made): procedural seeds from \
             {VALIDATION_SEED_BASE} and the fixture scene `{selection_scene}`."
        ),
    }
}

/// Runs the evaluation, prints the report and writes ckm_eval.{md,json} and ckm_figure.png.
pub fn run(settings: &CkmEvalSettings) -> anyhow::Result<()> {
    let CkmEvalSettings {
        diffusion,
        regression,
        test_maps,
        fixtures,
        coverages,
        samples,
        ddpm_maps,
        out,
        geo,
        split,
        selection_scene,
        noise_db,
        gnss_sigma_m,
        truth,
    } = settings;
    anyhow::ensure!(noise_db.len() == 2, "--noise-db takes LOW,HIGH");
    let noise = MeasurementNoise {
        noise_db: [noise_db[0], noise_db[1]],
        gnss_sigma_m: *gnss_sigma_m,
    };
    noise.validate()?;
    let (test_maps, samples, ddpm_maps) = (*test_maps, *samples, *ddpm_maps);
    anyhow::ensure!(
        coverages.iter().all(|c| *c > 0.0 && *c < 1.0),
        "--coverages must lie in (0, 1)"
    );
    let seed_base = match split {
        Split::Test => EVAL_SEED_BASE,
        Split::Validation => VALIDATION_SEED_BASE,
    };
    let mut cases = ckmfly_ckm::cases::cases_with_truth(
        seed_base,
        test_maps,
        fixtures.exists().then_some(fixtures),
        *truth,
    )?;
    if *split == Split::Validation {
        cases.retain(|c| c.source.is_procedural() || c.source.is_scene(selection_scene));
    }
    let mut notes = Vec::new();
    let methods = sparse_methods(regression, diffusion, samples, &mut notes);
    for n in &notes {
        eprintln!("note: {n}");
    }
    let refs: Vec<&dyn Completion> = methods.iter().map(|m| m.as_ref()).collect();
    let geo_methods = geo_methods(geo, *split, &mut notes);
    let geo_refs: Vec<&dyn GeoCompletion> = geo_methods.iter().map(|m| m.as_ref()).collect();
    let rows = evaluate(
        &cases,
        &refs,
        &geo_refs,
        coverages,
        &[MaskKind::Random, MaskKind::Path],
        &noise,
        2026,
    );
    let measured = if noise.is_exact() {
        "exact measurements".to_string()
    } else {
        format!(
            "measurement noise σ {}–{} dB per map and {} m GNSS error per axis",
            noise.noise_db[0], noise.noise_db[1], noise.gnss_sigma_m
        )
    };
    let roles = split_roles(*split, selection_scene);
    let mut report = format!(
        "{roles} {measured}; masks and measurements the same for every method. Intervals: 95 %, \
         over maps (t quantile); `vs kriging` is paired per map.\n\n{}\n{}",
        table(&rows),
        map_statistics(&cases)
    );
    if let Ok(net) = CkmNet::load(diffusion) {
        report.push('\n');
        report.push_str(&sampler_comparison(&net, &cases, ddpm_maps)?);
        report.push_str(&spread_calibration(&net, &cases, samples, &noise)?);
        if let Some(case) = cases.iter().find(|c| c.source.is_procedural()) {
            write_figure(&net, case, samples, out)?;
        }
    }
    for n in &notes {
        report.push_str(&format!("\nnote: {n}\n"));
    }
    print!("{report}");
    write_atomic(&out.join("ckm_eval.md"), report.as_bytes())?;
    write_atomic(
        &out.join("ckm_eval.json"),
        serde_json::to_string_pretty(&rows)?.as_bytes(),
    )?;
    println!("wrote {}", out.join("ckm_eval.json").display());
    Ok(())
}

/// The maps' statistics per source (procedural, each fixture scene): how far the training
/// distribution is from real geometry.
fn map_statistics(cases: &[Case]) -> String {
    let mut lines = vec![
        "| maps | no-fly | LoS of free cells | RSS σ dB | shadow run m | trend residual dB | neighbour RMS dB | nugget dB |"
            .to_string(),
        "| --- | --- | --- | --- | --- | --- | --- | --- |".to_string(),
    ];
    for source in sources(cases) {
        let stats: Vec<_> = cases
            .iter()
            .filter(|c| &c.source == source)
            .filter_map(|c| {
                let geometry = c.geometry.as_ref()?;
                Some(map_stats(&c.map, &GeoInputs::new(geometry)))
            })
            .collect();
        if stats.is_empty() {
            continue;
        }
        lines.push(stats_row(source.name(), &stats));
    }
    // The geometry model's training distribution, on as many held-out seeds as there are
    // procedural cases.
    let procedural = cases.iter().filter(|c| c.source.is_procedural()).count();
    if procedural > 0 {
        let stats: Vec<_> = (0..procedural as u64)
            .map(|k| {
                let (map, inputs) =
                    procedural_map_with_geometry(Cities::Varied, EVAL_SEED_BASE + k);
                map_stats(&map, &inputs)
            })
            .collect();
        lines.push(stats_row("procedural, varied (not scored above)", &stats));
    }
    lines.join("\n") + "\n"
}

fn stats_row(label: &str, stats: &[crate::map_stats::MapStats]) -> String {
    let m = mean_stats(stats);
    format!(
        "| {label} ×{} | {:.1} % | {:.1} % | {:.1} | {:.1} | {:.1} | {:.1} | {:.1} |",
        stats.len(),
        100.0 * m.no_fly_fraction,
        100.0 * m.los_fraction,
        m.rss_std_db,
        m.shadow_run_m,
        m.trend_residual_db,
        m.neighbour_rms_db,
        m.nugget_db
    )
}

/// DDIM-20 against DDPM-1000, one sample each, on the first `ddpm_maps` procedural maps at 5 %
/// random cells: a Markdown table of RMSE and seconds per map.
fn sampler_comparison(net: &CkmNet, cases: &[Case], ddpm_maps: usize) -> anyhow::Result<String> {
    let mut lines = vec![
        "| sampler (exact measurements) | maps | RMSE dB | s/map |".to_string(),
        "| --- | --- | --- | --- |".to_string(),
    ];
    for (label, sampler) in [("DDIM-20", Sampler::Ddim(20)), ("DDPM-1000", Sampler::Ddpm)] {
        let (mut rmse, mut secs, mut n) = (0.0, 0.0, 0);
        for case in cases
            .iter()
            .filter(|c| c.source.is_procedural())
            .take(ddpm_maps)
        {
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
            let obs = Observation::draw(&case.map, 0.05, MaskKind::Random, &mut rng);
            let sparse = obs.sparse();
            let start = std::time::Instant::now();
            let done = net.complete(&sparse, sampler, 1, 5)?;
            secs += start.elapsed().as_secs_f64();
            rmse += rmse_unobserved(&done.mean_dbm, &case.map, &sparse);
            n += 1;
        }
        if n > 0 {
            lines.push(format!(
                "| {label} | {n} | {:.2} | {:.2} |",
                rmse / n as f64,
                secs / n as f64
            ));
        }
    }
    Ok(lines.join("\n") + "\n")
}

/// Is the spread worth a lower confidence bound? At 5 % random cells on every test map: RMSE
/// against RMS spread, how often the truth clears mean − 1.645·spread, and whether large spread
/// marks large error.
fn spread_calibration(
    net: &CkmNet,
    cases: &[Case],
    samples: usize,
    noise: &MeasurementNoise,
) -> anyhow::Result<String> {
    let z = 1.645;
    let mut lines = vec![
        format!(
            "\nSpread scaled by {:.3} (calibration.json, fitted on validation cities; 1 = raw).\n",
            net.spread_scale
        ),
        format!(
            "| maps | samples | RMSE dB | RMS spread dB | truth ≥ mean − {z}·spread | corr(abs error, spread) |"
        ),
        "| --- | --- | --- | --- | --- | --- |".to_string(),
    ];
    for source in sources(cases) {
        let subset: Vec<_> = cases.iter().filter(|c| &c.source == source).collect();
        let mut sums = [0.0f64; 4];
        for (k, case) in subset.iter().enumerate() {
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(17 + k as u64);
            let obs =
                Observation::draw_measured(&case.map, 0.05, MaskKind::Random, noise, &mut rng);
            let done = net.complete(&obs.sparse(), Sampler::Ddim(20), samples.max(2), 5)?;
            let c = calibration(
                &done.mean_dbm,
                &done.std_db,
                &case.map,
                &obs.observed_dbm,
                z,
            );
            for (s, v) in sums.iter_mut().zip([
                c.rmse_db,
                c.rms_spread_db,
                c.lower_bound_coverage,
                c.error_spread_correlation,
            ]) {
                *s += v / subset.len() as f64;
            }
        }
        if !subset.is_empty() {
            lines.push(format!(
                "| {source} ×{} | {} | {:.2} | {:.2} | {:.1} % | {:.2} |",
                subset.len(),
                samples.max(2),
                sums[0],
                sums[1],
                100.0 * sums[2],
                sums[3]
            ));
        }
    }
    Ok(lines.join("\n") + "\n")
}

/// The CKM figure on `case` at 5 % random cells: (a) measurements, (b) mask, (c) DDIM-20 mean,
/// (d) truth, (e) |error|, (f) spread, as out/ckm_figure.png.
fn write_figure(net: &CkmNet, case: &Case, samples: usize, out: &Path) -> anyhow::Result<()> {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
    let obs = Observation::draw(&case.map, 0.05, MaskKind::Random, &mut rng);
    let (mask, observed, free) = (
        obs.mask.as_slice(),
        obs.observed_dbm.as_slice(),
        obs.free.as_slice(),
    );
    let sparse = obs.sparse();
    let done = net.complete(&sparse, Sampler::Ddim(20), samples.max(2), 9)?;
    let (lo, hi) = finite_range(&case.map.rss_dbm);
    let mask_img: Vec<f32> = mask
        .iter()
        .zip(free)
        .map(|(&m, &f)| {
            if !f {
                f32::NAN
            } else if m {
                1.0
            } else {
                0.0
            }
        })
        .collect();
    let error: Vec<f32> = done
        .mean_dbm
        .iter()
        .zip(&case.map.rss_dbm)
        .map(|(e, t)| (e - t).abs())
        .collect();
    let spread: Vec<f32> = done
        .std_db
        .iter()
        .zip(free)
        .map(|(&s, &f)| if f { s } else { f32::NAN })
        .collect();
    let max_spread = spread
        .iter()
        .copied()
        .filter(|v| v.is_finite())
        .fold(0.0f32, f32::max);
    let figure = out.join("ckm_figure.png");
    let legend = draw(
        &figure,
        &format!(
            "CKM construction on {} (5 % random cells, diffusion DDIM-20)",
            case.name
        ),
        (case.map.rows(), case.map.cols()),
        &[
            Panel {
                title: "(a) measurements",
                values: observed,
                lo,
                hi,
                unit: "RSS (dBm)",
            },
            Panel {
                title: "(b) mask (1 = measured)",
                values: &mask_img,
                lo: 0.0,
                hi: 1.0,
                unit: "measured",
            },
            Panel {
                title: "(c) DDIM-20 mean",
                values: &done.mean_dbm,
                lo,
                hi,
                unit: "RSS (dBm)",
            },
            Panel {
                title: "(d) ground truth",
                values: &case.map.rss_dbm,
                lo,
                hi,
                unit: "RSS (dBm)",
            },
            Panel {
                title: "(e) |mean − truth|",
                values: &error,
                lo: 0.0,
                hi: 15.0,
                unit: "|error| (dB)",
            },
            Panel {
                title: "(f) spread of the samples",
                values: &spread,
                lo: 0.0,
                hi: max_spread.max(0.1),
                unit: "spread (dB)",
            },
        ],
    )?;
    println!("wrote {} (viridis, low = dark):", figure.display());
    for line in &legend {
        println!("  {line}");
    }
    Ok(())
}
