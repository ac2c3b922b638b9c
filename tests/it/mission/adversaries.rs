use ckmfly_mission::adversaries::*;
use ckmfly_shared::observation::OBS_LEN;

#[test]
fn the_crafted_laws_saturate_the_way_they_say() {
    let mut obs = [0.0f32; OBS_LEN];
    obs[GOAL_FEATURES[0]] = 0.6;
    obs[GOAL_FEATURES[1]] = -0.8;
    obs[VELOCITY_FEATURES[0]] = -0.5;
    obs[VELOCITY_FEATURES[1]] = 0.3;
    let goal = Adversary::GoalBangBang.network().forward(&obs);
    let flee = Adversary::FleeBangBang.network().forward(&obs);
    let run = Adversary::Runaway.network().forward(&obs);
    assert!(goal[0] > 0.99 && goal[1] < -0.99, "{goal:?}");
    assert!(flee[0] < -0.99 && flee[1] > 0.99, "{flee:?}");
    assert!(run[0] < -0.99 && run[1] > 0.99, "{run:?}");
}

#[test]
fn the_campaign_set_has_unique_names() {
    let names: std::collections::BTreeSet<String> = Adversary::campaign_set()
        .iter()
        .map(Adversary::name)
        .collect();
    assert_eq!(names.len(), Adversary::campaign_set().len());
    assert!(names.contains("random_1") && names.contains("goal_bang_bang"));
}
