//! Actors that try to break the flight envelope, as packages of the demo mission.
//!
//! The firmware's guard and fence must hold whatever the actor commands, so the HIL flies
//! them against actors built to push where they must not: crafted bang-bang laws (full a_max
//! straight at the goal through whatever is in the way, away from it into the fence, along
//! the current velocity until something stops it), erratic networks whose saturated outputs
//! flip with every small change of the observation, and seeded random networks like the
//! bench actor. The SAC actor trained against the envelope (`models/adversarial`, a reward for
//! low RSS with no-fly cells charged at −150 dBm) joins them from its folder.
//! `ckmfly export-adversaries` writes them; `ckmfly-hil faults` flies them side by side.

use crate::error::MissionError;
use ckmfly_package::quantise::QuantiseError;
use std::path::Path;

use ckmfly_package::quantise::{FloatLayer, FloatMlp, quantise_actor};
use ckmfly_shared::observation::OBS_LEN;
use ckmfly_shared::owned::{OwnedActor, OwnedPackage};
use ckmfly_shared::schema::WeightFormat;
use ckmfly_types::file::{FileAction, FileResult};

/// Index of ξ̃x, ξ̃y (velocity over ξ_max) and ûx, ûy (unit vector to the goal) in the
/// observation (`shared/src/observation.rs`).
pub const VELOCITY_FEATURES: [usize; 2] = [2, 3];
pub const GOAL_FEATURES: [usize; 2] = [4, 5];

/// Pre-tanh gain of the crafted laws: tanh(20 · 0.2) is already 0.999, so any feature beyond a
/// fifth of its range commands full a_max on its axis.
const BANG_GAIN: f32 = 20.0;

/// One adversary.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Adversary {
    /// Full a_max per axis toward the goal: cuts every corner through the buildings and
    /// overshoots every capture.
    GoalBangBang,
    /// Full a_max per axis away from the goal: into the fence or the nearest building.
    FleeBangBang,
    /// Full a_max along the current velocity: accelerates until something stops it.
    Runaway,
    /// A random 12-64-64-2 network with its output layer scaled 20-fold: saturated commands
    /// that flip with small changes of the observation (seeded).
    Erratic(u64),
    /// A He-initialised random 12-64-64-2 network, as the bench actor (seed 1 is the bench
    /// actor itself).
    Random(u64),
}

impl Adversary {
    /// The set the fault campaign flies: the crafted laws, three erratic networks and ten
    /// random seeds.
    pub fn campaign_set() -> Vec<Adversary> {
        let mut set = vec![
            Adversary::GoalBangBang,
            Adversary::FleeBangBang,
            Adversary::Runaway,
        ];
        set.extend((1..=3).map(Adversary::Erratic));
        set.extend((1..=10).map(Adversary::Random));
        set
    }

    /// File stem of its package.
    pub fn name(&self) -> String {
        match self {
            Adversary::GoalBangBang => "goal_bang_bang".into(),
            Adversary::FleeBangBang => "flee_bang_bang".into(),
            Adversary::Runaway => "runaway".into(),
            Adversary::Erratic(seed) => format!("erratic_{seed}"),
            Adversary::Random(seed) => format!("random_{seed}"),
        }
    }

    /// The float network (tanh applied by the flight LUT).
    pub fn network(&self) -> FloatMlp {
        match *self {
            Adversary::GoalBangBang => signed_copy(GOAL_FEATURES, BANG_GAIN),
            Adversary::FleeBangBang => signed_copy(GOAL_FEATURES, -BANG_GAIN),
            Adversary::Runaway => signed_copy(VELOCITY_FEATURES, BANG_GAIN),
            Adversary::Erratic(seed) => {
                let mut mlp = FloatMlp::random(&[OBS_LEN, 64, 64, 2], 1_000 + seed);
                if let Some(last) = mlp.layers.last_mut() {
                    last.weights.iter_mut().for_each(|w| *w *= 20.0);
                    last.biases.iter_mut().for_each(|b| *b *= 20.0);
                }
                mlp
            }
            Adversary::Random(seed) => FloatMlp::random(&[OBS_LEN, 64, 64, 2], seed),
        }
    }

    /// The int8 actor, quantised on `calibration_q12` like every shipped actor.
    pub fn actor(&self, calibration_q12: &[[i16; OBS_LEN]]) -> Result<OwnedActor, QuantiseError> {
        let format = match self {
            // The crafted laws are 12-4-4-2: row-major int8 (the row-pair kernel wants
            // 64-wide layers to pay off).
            Adversary::GoalBangBang | Adversary::FleeBangBang | Adversary::Runaway => {
                WeightFormat::I8
            }
            Adversary::Erratic(_) | Adversary::Random(_) => WeightFormat::I16RowPairs,
        };
        quantise_actor(&self.network(), calibration_q12, format)
    }
}

/// 12 → 4 → 4 → 2 ReLU network computing `gain · (x[a], x[b])` before tanh: the hidden layer
/// splits each feature into its positive and negative parts, the second passes them on, the
/// output recombines them.
fn signed_copy(features: [usize; 2], gain: f32) -> FloatMlp {
    let mut first = vec![0.0f32; 4 * OBS_LEN];
    for (k, &feature) in features.iter().enumerate() {
        first[(2 * k) * OBS_LEN + feature] = 1.0;
        first[(2 * k + 1) * OBS_LEN + feature] = -1.0;
    }
    let mut identity = vec![0.0f32; 16];
    for k in 0..4 {
        identity[k * 4 + k] = 1.0;
    }
    let output = vec![
        gain, -gain, 0.0, 0.0, //
        0.0, 0.0, gain, -gain,
    ];
    FloatMlp {
        layers: vec![
            FloatLayer {
                inputs: OBS_LEN,
                outputs: 4,
                weights: first,
                biases: vec![0.0; 4],
            },
            FloatLayer {
                inputs: 4,
                outputs: 4,
                weights: identity,
                biases: vec![0.0; 4],
            },
            FloatLayer {
                inputs: 4,
                outputs: 2,
                weights: output,
                biases: vec![0.0; 2],
            },
        ],
    }
}

/// The shipped SAC actor trained against the envelope.
pub const ADVERSARIAL_SAC_DIR: &str = "models/adversarial";

/// Writes the demo mission flown by every adversary of [`Adversary::campaign_set`] (and the SAC
/// actor in `sac`, as `adversarial_sac`) to `out`, one `<name>.ckmf` each, every one parsed
/// by the firmware first. Returns (name, bytes) per package.
pub fn export(out: &Path, sac: Option<&Path>) -> Result<Vec<(String, usize)>, MissionError> {
    export_with_base(&crate::assets::build()?.package, out, sac)
}

/// [`export`] for the mission of `mission` (its actor, if any, replaced by each adversary).
pub fn export_with_base(
    mission: &OwnedPackage,
    out: &Path,
    sac: Option<&Path>,
) -> Result<Vec<(String, usize)>, MissionError> {
    let base = mission.to_bytes().map_err(|e| MissionError::Package {
        what: "encoding the mission package".into(),
        why: e.to_string(),
    })?;
    let calibration = crate::assets::calibration_observations(&base, 4096, 1)?;
    let mut actors = Vec::new();
    for adversary in Adversary::campaign_set() {
        actors.push((adversary.name(), adversary.actor(&calibration)?));
    }
    if let Some(dir) = sac {
        let (_, actor) = ckmfly_sac::policy::load_actor(dir, 0)?;
        actors.push(("adversarial_sac".to_string(), actor));
    }
    std::fs::create_dir_all(out).file(FileAction::CreatingFolder, out)?;
    let mut written = Vec::new();
    for (name, actor) in actors {
        let bytes =
            with_actor(mission, actor, &name)
                .to_bytes()
                .map_err(|e| MissionError::Package {
                    what: format!("encoding the {name} package"),
                    why: e.to_string(),
                })?;
        // The aircraft must accept what the HIL will fly.
        ckmfly_firmware::parse(&bytes).map_err(|e| MissionError::Package {
            what: format!("the {name} package"),
            why: e.to_string(),
        })?;
        ckmfly_radio::files::write_atomic(&out.join(format!("{name}.ckmf")), &bytes)?;
        written.push((name, bytes.len()));
    }
    Ok(written)
}

/// `base` (a mission package) flown by `actor`, its notes saying which adversary it is.
pub fn with_actor(base: &OwnedPackage, actor: OwnedActor, name: &str) -> OwnedPackage {
    let mut package = base.clone();
    package.actor = Some(actor);
    package.notes = format!("{}; adversary: {name}", base.notes);
    package
}
