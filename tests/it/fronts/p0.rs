use super::map;
use ckmfly_fronts::fronts::{LegGrid, NodeFronts};
use ckmfly_fronts::p0::*;
use ckmfly_radio::map::RadioMap;
use ckmfly_route::RouteError;
use rand::{Rng, SeedableRng};

#[test]
fn a_p0_form_out_of_range_is_refused_by_name() {
    assert_eq!(P0Form::from_options(None, None), Ok(P0Form::DEFAULT));
    assert_eq!(
        P0Form::from_options(Some(0.1), Some(5.0)),
        Ok(P0Form::Budget { max_detour: 0.1 })
    );
    assert_eq!(
        P0Form::from_options(None, Some(5.0)),
        Ok(P0Form::Lambda {
            lambda_m_per_db: 5.0
        })
    );
    for bad in [-0.01, 2.01, f64::NAN, f64::INFINITY] {
        assert!(matches!(
            P0Form::budget(bad),
            Err(P0FormError::MaxDetour(v)) if v.to_bits() == bad.to_bits()
        ));
    }
    for bad in [-1.0, 1.0e5, f64::NAN] {
        assert!(matches!(P0Form::lambda(bad), Err(P0FormError::Lambda(_))));
    }
    assert!(P0Form::budget(2.0).is_ok() && P0Form::budget(0.0).is_ok());
}

/// A random map of 1 m cells with weak patches, and `n` nodes on it.
fn instance(seed: u64, n: usize) -> (RadioMap, Vec<[f64; 2]>) {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let (rows, cols) = (10usize, 10usize);
    let rss: Vec<f32> = (0..rows * cols)
        .map(|_| -60.0 - rng.random_range(0..5) as f32 * 8.0)
        .collect();
    let map = map(rows as u16, cols as u16, 1000, rss);
    let mut nodes: Vec<[f64; 2]> = Vec::new();
    while nodes.len() < n {
        let p = [
            rng.random_range(0..cols) as f64 + 0.5,
            rng.random_range(0..rows) as f64 + 0.5,
        ];
        if !nodes.contains(&p) {
            nodes.push(p);
        }
    }
    (map, nodes)
}

/// Every order (depot first) × every front path per leg, scored directly.
fn enumerate(fronts: &NodeFronts, form: P0Form) -> (f64, f64, f64) {
    let n = fronts.len();
    let mut rest: Vec<usize> = (1..n).collect();
    let mut orders = Vec::new();
    permute(&mut rest, 0, &mut orders);
    // The shortest tour over shortest legs.
    let leg_choices = |order: &[usize]| -> Vec<Vec<(f64, f64)>> {
        (0..n)
            .map(|k| {
                fronts
                    .front(order[k], order[(k + 1) % n])
                    .iter()
                    .map(|p| (p.length_m, p.bottleneck_dbm))
                    .collect()
            })
            .collect()
    };
    let mut tours: Vec<(f64, f64)> = Vec::new();
    for rest in &orders {
        let mut order = vec![0];
        order.extend_from_slice(rest);
        // Every combination of one path per leg.
        let choices = leg_choices(&order);
        let mut combos: Vec<(f64, f64)> = vec![(0.0, f64::INFINITY)];
        for leg in &choices {
            combos = combos
                .iter()
                .flat_map(|&(l, b)| leg.iter().map(move |&(ll, bb)| (l + ll, b.min(bb))))
                .collect();
        }
        tours.extend(combos);
    }
    let shortest = tours.iter().map(|t| t.0).fold(f64::INFINITY, f64::min);
    match form {
        P0Form::Lambda { lambda_m_per_db } => {
            let best = tours
                .iter()
                .map(|&(l, b)| l - lambda_m_per_db * b)
                .fold(f64::INFINITY, f64::min);
            (best, shortest, f64::NAN)
        }
        P0Form::Budget { max_detour } => {
            let best_b = tours
                .iter()
                .filter(|t| t.0 <= shortest * (1.0 + max_detour) + 1e-9)
                .map(|t| t.1)
                .fold(f64::NEG_INFINITY, f64::max);
            (f64::NAN, shortest, best_b)
        }
    }
}

fn permute(items: &mut Vec<usize>, k: usize, out: &mut Vec<Vec<usize>>) {
    if k == items.len() {
        out.push(items.clone());
        return;
    }
    for i in k..items.len() {
        items.swap(k, i);
        permute(items, k + 1, out);
        items.swap(k, i);
    }
}

#[test]
fn the_solve_equals_enumeration_of_every_order_and_every_front_path() {
    for seed in 0..10u64 {
        let n = 3 + (seed as usize % 5); // 3..=7 nodes
        let (map, nodes) = instance(seed, n);
        let grid = LegGrid::new(&map, 0.0);
        let fronts = NodeFronts::build(&grid, &nodes).unwrap();
        for form in [
            P0Form::Lambda {
                lambda_m_per_db: 0.4,
            },
            P0Form::Lambda {
                lambda_m_per_db: 2.0,
            },
            P0Form::Budget { max_detour: 0.0 },
            P0Form::Budget { max_detour: 0.25 },
        ] {
            let tour = solve(&fronts, form, None, 0).unwrap();
            let (best_value, shortest, best_b) = enumerate(&fronts, form);
            assert!(
                (tour.shortest_length_m - shortest).abs() < 1e-6,
                "seed {seed}"
            );
            match form {
                P0Form::Lambda { .. } => assert!(
                    (tour.value - best_value).abs() < 1e-6,
                    "seed {seed} {form:?}: {} vs {best_value}",
                    tour.value
                ),
                P0Form::Budget { max_detour } => {
                    assert_eq!(tour.bottleneck_dbm, best_b, "seed {seed} {form:?}");
                    assert!(tour.length_m <= shortest * (1.0 + max_detour) + 1e-6);
                }
            }
            // The legs join the order's nodes in order and close the tour.
            assert_eq!(tour.legs.len(), n);
            for (k, leg) in tour.legs.iter().enumerate() {
                assert_eq!(leg.points_m[0], nodes[tour.order[k]]);
                assert_eq!(
                    *leg.points_m.last().unwrap(),
                    nodes[tour.order[(k + 1) % n]]
                );
            }
        }
    }
}

/// With the planning map itself as the only draw and a rule that lets every candidate
/// compete, scenario P0 reaches the best bottleneck within the budget that enumeration of
/// every order and every front path finds.
#[test]
fn scenario_p0_on_the_map_itself_equals_enumeration() {
    for seed in 0..8u64 {
        let n = 3 + (seed as usize % 4);
        let (map, nodes) = instance(seed, n);
        let grid = LegGrid::new(&map, 0.0);
        let fronts = NodeFronts::build(&grid, &nodes).unwrap();
        let form = P0Form::Budget { max_detour: 0.25 };
        let (_, _, best_b) = enumerate(&fronts, form);
        let lenient = ScenarioRule {
            quantile: 0.5,
            regret_alpha: 0.999,
        };
        let chosen = solve_scenario(
            &[&fronts],
            0.25,
            std::slice::from_ref(&grid),
            lenient,
            None,
            0,
        )
        .unwrap();
        assert_eq!(chosen.draw_minima_dbm, vec![best_b], "seed {seed}");
        assert!(chosen.tour.length_m <= chosen.tour.shortest_length_m * 1.25 + 1e-6);
    }
}

/// A planted trap: on the bound the ring around the block is a clear −60 dBm against the
/// straight street's −90, so P0 on the bound takes the ring; in 7 of 10 draws the ring's
/// far side is at −120. The shipped no-regret rule (α = 0.3) keeps the straight street; a rule that
/// tolerates regret takes the ring. Out-of-range rules are refused by name.
#[test]
fn the_no_regret_rule_refuses_a_detour_that_is_a_trap() {
    let (rows, cols) = (7usize, 9usize);
    let ring_far_dbm = |far: f32| -> RadioMap {
        let rss = (0..rows * cols)
            .map(|i| {
                let (r, c) = (i / cols, i % cols);
                if (c == 0 || c == cols - 1) && r <= 3 {
                    -60.0
                } else if r == 0 {
                    far
                } else if r == 3 {
                    -90.0
                } else {
                    -100.0
                }
            })
            .collect();
        map(rows as u16, cols as u16, 1000, rss)
    };
    let bound = ring_far_dbm(-60.0);
    let nodes = [[0.5, 3.5], [8.5, 3.5]];
    let grid = LegGrid::new(&bound, 0.0);
    let fronts = NodeFronts::build(&grid, &nodes).unwrap();
    let on_bound = solve(&fronts, P0Form::Budget { max_detour: 1.5 }, None, 0).unwrap();
    assert_eq!(
        on_bound.bottleneck_dbm, -60.0,
        "P0 on the bound takes the ring"
    );
    let maps: Vec<RadioMap> = (0..10)
        .map(|k| ring_far_dbm(if k < 7 { -120.0 } else { -60.0 }))
        .collect();
    let draws: Vec<LegGrid<'_>> = maps.iter().map(|m| LegGrid::new(m, 0.0)).collect();
    let cautious = solve_scenario(&[&fronts], 1.5, &draws, ScenarioRule::DEFAULT, None, 0).unwrap();
    assert_eq!(cautious.tour.length_m, cautious.tour.shortest_length_m);
    assert!(cautious.draw_minima_dbm.iter().all(|&m| m == -90.0));
    let tolerant = ScenarioRule {
        quantile: 0.9,
        regret_alpha: 0.8,
    };
    let bold = solve_scenario(&[&fronts], 1.5, &draws, tolerant, None, 0).unwrap();
    assert!(bold.tour.length_m > bold.tour.shortest_length_m);
    assert_eq!(lower_quantile(&bold.draw_minima_dbm, 0.9), -60.0);
    for (quantile, regret_alpha, named) in
        [(0.0, 0.2, "scenario quantile"), (0.5, 1.0, "no-regret α")]
    {
        let error = solve_scenario(
            &[&fronts],
            1.5,
            &draws,
            ScenarioRule {
                quantile,
                regret_alpha,
            },
            None,
            0,
        )
        .unwrap_err();
        assert!(
            matches!(error, RouteError::Setting { name, .. } if name == named),
            "{error}"
        );
    }
}

/// Every order × every simple 8-connected cell path per leg on a tiny map: the best worst
/// link within a length budget by brute force, which the oracle (P0's budget form over the
/// raw-grid fronts) must equal.
#[test]
fn the_oracle_equals_brute_force_over_every_path_of_tiny_missions() {
    for seed in 0..6u64 {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(100 + seed);
        let (rows, cols) = (3usize, 4usize);
        let rss: Vec<f32> = (0..rows * cols)
            .map(|_| -60.0 - rng.random_range(0..5) as f32 * 6.0)
            .collect();
        let map = map(rows as u16, cols as u16, 1000, rss);
        let nodes: Vec<[f64; 2]> = [[0.5, 0.5], [3.5, 0.5], [1.5, 2.5]].to_vec();
        let grid = LegGrid::new(&map, 0.0).with_shortening(false);
        // Every simple cell path between two nodes: (length, bottleneck).
        let all_paths = |a: [f64; 2], b: [f64; 2]| super::legs::all_simple_paths(&grid, a, b);
        // Only a leg's non-dominated paths can be in a best tour (length adds, the worst
        // link is a minimum), so each leg's paths are thinned to those before the product.
        let pareto = |paths: Vec<(f64, f64)>| -> Vec<(f64, f64)> {
            paths
                .iter()
                .copied()
                .filter(|&(l, b)| {
                    !paths
                        .iter()
                        .any(|&(l2, b2)| l2 <= l + 1e-12 && b2 >= b && (l2 < l - 1e-12 || b2 > b))
                })
                .collect()
        };
        let legs = [
            pareto(all_paths(nodes[0], nodes[1])),
            pareto(all_paths(nodes[1], nodes[2])),
            pareto(all_paths(nodes[2], nodes[0])),
        ];
        // Three nodes: one cycle (either direction has the same legs).
        let mut tours = Vec::new();
        for &(l0, b0) in &legs[0] {
            for &(l1, b1) in &legs[1] {
                for &(l2, b2) in &legs[2] {
                    tours.push((l0 + l1 + l2, b0.min(b1).min(b2)));
                }
            }
        }
        let shortest = tours.iter().map(|t| t.0).fold(f64::INFINITY, f64::min);
        let fronts = NodeFronts::build(&grid, &nodes).unwrap();
        for detour in [0.0, 0.2, 0.5, 1.0] {
            let want = tours
                .iter()
                .filter(|t| t.0 <= shortest * (1.0 + detour) + 1e-9)
                .map(|t| t.1)
                .fold(f64::NEG_INFINITY, f64::max);
            let got = solve(&fronts, P0Form::Budget { max_detour: detour }, None, 0).unwrap();
            assert!(
                (got.shortest_length_m - shortest).abs() < 1e-9,
                "seed {seed}"
            );
            assert_eq!(got.bottleneck_dbm, want, "seed {seed} detour {detour}");
        }
    }
}
