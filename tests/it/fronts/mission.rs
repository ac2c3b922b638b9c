use ckmfly_fronts::mission::*;
use ckmfly_fronts::p0::P0Form;
use ckmfly_radio::procedural::procedural_map;
use ckmfly_route::instances::draw_points;
use ckmfly_route::plan::{Partition, SolveOptions};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

#[test]
fn the_front_planner_visits_every_target_within_its_budget() {
    let map = procedural_map(1_000_003);
    let mut rng = ChaCha8Rng::seed_from_u64(6);
    let points = draw_points(&map, 10, 24.0, &mut rng);
    let starts = [points[0], points[1]];
    let targets = &points[2..];
    let form = P0Form::Budget { max_detour: 0.10 };
    let plan = route_mission_fronts(
        &map,
        &starts,
        targets,
        Partition::Kmeans,
        form,
        6.0,
        &SolveOptions::default(),
    )
    .unwrap();
    let mut seen: Vec<usize> = plan
        .uavs
        .iter()
        .flat_map(|u| u.route.target_indices.clone())
        .collect();
    seen.sort_unstable();
    assert_eq!(seen, (0..targets.len()).collect::<Vec<_>>());
    for u in &plan.uavs {
        assert!(u.route.score.length_m <= 1.10 * u.shortest_length_m + 1e-6);
        assert!(u.route.score.worst_link_dbm >= u.shortest_bottleneck_dbm);
        assert_eq!(u.waypoints_m.len(), u.is_target.len());
        assert_eq!(
            u.is_target.iter().filter(|t| **t).count(),
            u.route.targets_m.len()
        );
        // The targets appear among the waypoints in the tour's order.
        let flown: Vec<[f64; 2]> = u
            .waypoints_m
            .iter()
            .zip(&u.is_target)
            .filter(|(_, t)| **t)
            .map(|(w, _)| *w)
            .collect();
        assert_eq!(flown, u.route.targets_m);
    }
}
