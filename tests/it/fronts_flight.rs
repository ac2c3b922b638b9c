//! The front planner's corridors flown end to end: planned over the leg fronts of held-out
//! procedural cities, written into packages with every via-point, parsed by the firmware and
//! flown by its proportional law in the HIL harness. Every waypoint (targets and via-points)
//! is captured, nothing unsafe happens, and the flown worst link stays close to the planned one
//! (the plan is made on the truth here, so what is left is the flight's own deviation).

use ckmfly_fronts::mission::route_mission_fronts;
use ckmfly_fronts::p0::P0Form;
use ckmfly_hil::disturbance::Disturbances;
use ckmfly_hil::runner::run;
use ckmfly_hil::score::RunConfig;
use ckmfly_package::build::{FlightLimits, QualityRange, build_package};
use ckmfly_radio::procedural::procedural_map;
use ckmfly_route::instances::draw_points;
use ckmfly_route::legs::Route;
use ckmfly_route::plan::{Partition, SolveOptions};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

#[test]
fn front_corridors_are_flown_through_every_via_point_by_the_firmware() {
    let limits = FlightLimits::default();
    let mut via_points = 0;
    for seed in 0..3u64 {
        let truth = procedural_map(1_000_100 + seed);
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let points = draw_points(&truth, 8, 40.0, &mut rng);
        let plan = route_mission_fronts(
            &truth,
            &points[..2],
            &points[2..],
            Partition::Kmeans,
            P0Form::DEFAULT,
            limits.capture_radius_m,
            &SolveOptions::default(),
        )
        .unwrap();
        let routes: Vec<Route> = plan
            .uavs
            .iter()
            .map(|u| Route {
                depot_m: u.route.depot_m,
                waypoints_m: u.waypoints_m.clone(),
                is_target: u.is_target.clone(),
            })
            .collect();
        via_points += routes
            .iter()
            .map(|r| r.is_target.iter().filter(|t| !**t).count())
            .sum::<usize>();
        let package = build_package(
            &truth,
            &routes,
            &limits,
            &QualityRange::default(),
            None,
            "front corridors",
            seed,
        )
        .to_bytes()
        .unwrap();
        for (uav, planned) in plan.uavs.iter().enumerate() {
            let config = RunConfig {
                uav,
                seed: 11 + seed,
                disturbances: Disturbances::at_level(0.5),
                ..RunConfig::default()
            };
            let s = run(&package, &truth, &config).unwrap().score;
            assert!(s.completed, "city {seed} UAV {uav}: {s:?}");
            assert_eq!(
                s.waypoints_captured, s.waypoints_planned,
                "city {seed} UAV {uav}: every via-point and target captured"
            );
            assert_eq!(s.waypoints_planned as usize, planned.waypoints_m.len());
            assert_eq!(s.waypoints_skipped, 0);
            assert_eq!((s.geofence_exits, s.no_fly_entries), (0, 0), "{s:?}");
            // The corridor's planned worst link, flown: within 2 dB (measured: 0–0.9 dB; the
            // aircraft leaves the polyline by a few metres around its turns).
            let planned_dbm = planned.route.score.worst_link_dbm;
            assert!(
                s.min_rss_dbm >= planned_dbm - 2.0,
                "city {seed} UAV {uav}: flown {:.1} dBm, planned {planned_dbm:.1}",
                s.min_rss_dbm
            );
            eprintln!(
                "city {seed} UAV {uav}: planned {planned_dbm:.1} dBm, flown {:.1} dBm",
                s.min_rss_dbm
            );
        }
    }
    assert!(via_points > 0, "the corridors carried via-points");
}
