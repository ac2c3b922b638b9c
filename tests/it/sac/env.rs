use ckmfly_hil::score::RunConfig;
use ckmfly_sac::env::*;
use ckmfly_sac::reward::RewardConfig;
use ckmfly_sac::scenario::ScenarioConfig;
use ckmfly_sac::scenario::ScenarioPool;
use ckmfly_shared::observation::OBS_LEN;

/// Cascaded P law on the observation alone (ṽ, û, d̃; ξ_max 10 m/s, a_max 3 m/s²): a
/// stand-in pilot that flies every leg.
pub fn observation_pilot(obs: &[f32; OBS_LEN]) -> [f32; 2] {
    let dist = obs[6] * 50.0;
    let speed = (2.0 * 3.0 * dist).sqrt().min(10.0) * 0.7;
    let mut a = [0.0; 2];
    for k in 0..2 {
        let desired = obs[4 + k] * speed;
        let v = obs[2 + k] * 10.0;
        a[k] = ((desired - v) * 0.8 / 3.0).clamp(-1.0, 1.0);
    }
    a
}

fn small_pool() -> ScenarioPool {
    let config = ScenarioConfig {
        missions_per_city: 3,
        max_targets: 2,
        ..ScenarioConfig::default()
    };
    ScenarioPool::build(
        ckmfly_sac::TRAIN_SEED_BASE..ckmfly_sac::TRAIN_SEED_BASE + 1,
        &config,
        4,
    )
    .unwrap()
}

#[test]
fn captures_terminals_and_rewards_add_up() {
    let pool = small_pool();
    let config = EnvConfig {
        envs: 2,
        episode_time_s: 300.0,
        max_disturbance_level: 0.0,
        reward: RewardConfig::default(),
    };
    let mut env = VecEnv::new(&pool, config, 9).unwrap();
    let mut finished = Vec::new();
    let mut returns = [0.0f64; 2];
    let mut terminals = 0;
    for _ in 0..40_000 {
        let actions: Vec<[f32; 2]> = env.observations().iter().map(observation_pilot).collect();
        let transitions = env.step(&actions).unwrap();
        for (k, t) in transitions.iter().enumerate() {
            returns[k] += t.reward as f64;
            assert!(t.reward.is_finite());
            if t.terminal {
                terminals += 1;
            }
        }
        finished.extend(env.take_finished());
        if finished.len() >= 6 {
            break;
        }
    }
    assert!(
        finished.len() >= 6,
        "only {} episodes finished",
        finished.len()
    );
    for e in &finished {
        // The pilot flies every leg: the mission completes, every waypoint and the depot pay.
        assert!(e.completed && !e.watchdog, "{e:?}");
        assert_eq!(e.captures, e.waypoints as u32 + 1, "{e:?}");
        let sum = e.progress + e.link + e.effort + e.captures as f64 * config.reward.capture_bonus;
        assert!((sum - e.episode_return).abs() < 1e-6 * e.episode_return.abs().max(1.0));
        // Progress is paid toward each leg's goal: flying every leg nets a positive sum.
        assert!(e.progress > 0.0, "{e:?}");
    }
    assert_eq!(terminals, finished.len());
}

/// Scores of an erratic actor (large random weights: saturated commands that flip
/// direction) flying every mission of the small pool, disturbance-free.
fn erratic_flights() -> Vec<ckmfly_hil::score::RunScore> {
    use ckmfly_package::quantise::FloatMlp;
    use ckmfly_sac::policy::{Pilot, fly};
    let pool = small_pool();
    let mut mlp = FloatMlp::random(&[OBS_LEN, 16, 16, 2], 3);
    for layer in &mut mlp.layers {
        layer.weights.iter_mut().for_each(|w| *w *= 4.0);
    }
    let run = RunConfig {
        max_time_s: 200.0,
        ..RunConfig::default()
    };
    pool.scenarios
        .iter()
        .map(|scenario| {
            fly(
                &scenario.package,
                &pool.cities[0].truth,
                &run,
                Pilot::Float(&mlp),
                false,
            )
            .unwrap()
            .score
        })
        .collect()
}

#[test]
fn any_action_stays_inside_the_firmware_envelope() {
    for s in erratic_flights() {
        assert_eq!(s.accel_violations, 0);
        assert!(s.max_command_accel_m_s2 <= 3.0 + 1e-3, "{s:?}");
        assert_eq!(s.speed_violation_ticks, 0, "{s:?}");
        assert!(s.max_speed_m_s <= 10.0 * 1.1, "{s:?}");
        assert_eq!(s.geofence_exits, 0, "{s:?}");
        assert!(s.actor_ticks > 0);
    }
}

/// Issue #10: an erratic actor carried the aircraft into a no-fly cell past the guard,
/// which then looked only along the predicted velocity at eight points. The guard now
/// walks every cell along both the current and the predicted velocity.
#[test]
fn erratic_actor_never_enters_no_fly() {
    for s in erratic_flights() {
        assert_eq!(s.no_fly_entries, 0, "{s:?}");
    }
}
