//! Flying a package with a chosen pilot, and turning the trained actor into the package's
//! int8 actor (calibrated on states from the policy's own flights).

use crate::error::SacError;
use ckmfly_nn::ModelError;
use std::path::Path;

use ckmfly_firmware::StepRequest;
use ckmfly_hil::disturbance::Disturbances;
use ckmfly_hil::flight::{ActorSource, Flight, FlightOptions};
use ckmfly_hil::map::RadioMap;
use ckmfly_hil::score::{RunConfig, RunScore};
use ckmfly_shared::observation::OBS_LEN;
use ckmfly_shared::owned::OwnedActor;
use ckmfly_shared::schema::WeightFormat;

use crate::VALIDATION_SEED_BASE;
use crate::env::{action_to_q15, obs_to_f32};
use crate::scenario::{ScenarioConfig, ScenarioPool};
use ckmfly_package::quantise::{FloatMlp, quantise_actor};

/// Who flies the actor ticks.
#[derive(Debug, Clone, Copy)]
pub enum Pilot<'m> {
    /// The package's onboard actor (int8, the firmware's own inference), or the fallback when
    /// the package carries none.
    Onboard,
    /// The float actor (host), through the same controller, guard and envelope.
    Float(&'m FloatMlp),
}

/// A flown mission: scores, the true trajectory and the actor's observations.
#[derive(Debug, Clone)]
pub struct Flown {
    /// Scores on the true map.
    pub score: RunScore,
    /// True positions, one per control tick (m).
    pub trajectory_m: Vec<[f64; 2]>,
    /// Observations the actor was asked on (Q12), when recorded.
    pub observations_q12: Vec<[i16; OBS_LEN]>,
}

/// Flies UAV `run.uav` of `package` over `truth` with `pilot`.
pub fn fly(
    package: &[u8],
    truth: &RadioMap,
    run: &RunConfig,
    pilot: Pilot<'_>,
    record_observations: bool,
) -> Result<Flown, SacError> {
    let parsed = ckmfly_firmware::parse(package).map_err(SacError::Package)?;
    let actor = match pilot {
        Pilot::Onboard => ActorSource::Onboard,
        Pilot::Float(_) => ActorSource::External,
    };
    let options = FlightOptions {
        actor,
        record_trace: false,
    };
    let mut flight = Flight::new(&parsed, truth, run, options)?;
    let mut trajectory_m = Vec::new();
    let mut observations_q12 = Vec::new();
    loop {
        let p = flight.plant().position_m;
        trajectory_m.push([p.x, p.y]);
        let sensors = flight.sense();
        let command = match (pilot, flight.controller.begin_step(&sensors)) {
            (_, StepRequest::Ready(command)) => command,
            (Pilot::Float(mlp), StepRequest::Action(request)) => {
                if record_observations {
                    observations_q12.push(request.observation_q12);
                }
                let a = mlp.forward(&obs_to_f32(&request.observation_q12));
                let action = [
                    a.first().copied().unwrap_or(0.0),
                    a.get(1).copied().unwrap_or(0.0),
                ];
                flight
                    .controller
                    .finish_step(&request, Some(action_to_q15(action)))
            }
            (Pilot::Onboard, StepRequest::Action(request)) => {
                if record_observations {
                    observations_q12.push(request.observation_q12);
                }
                flight.controller.finish_onboard(&request)
            }
        };
        if flight.apply(sensors, command) {
            break;
        }
    }
    Ok(Flown {
        score: flight.score(),
        trajectory_m,
        observations_q12,
    })
}

/// Quantises `mlp` for the package, calibrated on observations from its own flights.
pub fn quantise_from_rollouts(
    mlp: &FloatMlp,
    rollout_observations: &[[i16; OBS_LEN]],
) -> Result<OwnedActor, SacError> {
    Ok(quantise_actor(
        mlp,
        rollout_observations,
        WeightFormat::I16RowPairs,
    )?)
}

/// Where the shipped actor is named in the repository (found by [`ckmfly_radio::shipped`]).
pub const DEFAULT_ACTOR_DIR: &str = "models/sac";

/// The actor folder `explicit` names, else the shipped one.
pub fn actor_dir(explicit: Option<&Path>) -> Result<std::path::PathBuf, SacError> {
    Ok(ckmfly_radio::shipped::resolve(explicit, DEFAULT_ACTOR_DIR)?)
}

/// The trained float actor and its int8 export, calibrated on its own flights over
/// validation cities (never the test maps).
pub fn load_actor(dir: &Path, seed: u64) -> Result<(FloatMlp, OwnedActor), SacError> {
    let path = dir.join("actor_float.json");
    if !path.exists() {
        let hint = Some("train with `ckmfly train-sac`".to_string());
        return Err(ModelError::config(path, "no such file", hint).into());
    }
    let mlp: FloatMlp = ckmfly_types::file::read_json(&path, "float actor")?;
    let pool = ScenarioPool::build(
        VALIDATION_SEED_BASE..VALIDATION_SEED_BASE + 2,
        &ScenarioConfig {
            missions_per_city: 4,
            ..ScenarioConfig::default()
        },
        seed,
    )?;
    let mut observations: Vec<[i16; OBS_LEN]> = Vec::new();
    for (k, s) in pool.scenarios.iter().enumerate() {
        let run = RunConfig {
            seed: seed + k as u64,
            disturbances: Disturbances::NOMINAL,
            ..RunConfig::default()
        };
        let flown = fly(
            &s.package,
            &pool.cities[s.city_index].truth,
            &run,
            Pilot::Float(&mlp),
            true,
        )?;
        observations.extend(flown.observations_q12);
    }
    let actor = quantise_from_rollouts(&mlp, &observations)?;
    Ok((mlp, actor))
}
