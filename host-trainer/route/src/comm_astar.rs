//! The paper's "TSP + A*" baseline with the link in the path cost: 8-connected A* over the
//! planner's CKM where a step into a cell costs its length × (1 + μ·max(0, q_min − q_cell)),
//! so a metre flown 10 dB under q_min at μ = 0.1 /dB counts as two. The cell path becomes
//! via-points at its corners (no line-of-sight shortening, which would cut the detours the
//! cost asked for); the aircraft flies them with the path-following (fallback) controller.

use crate::astar::FlyGrid;
use ckmfly_radio::map::RadioMap;

/// Link penalty of the cost grid.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinkCost {
    /// q_min (dBm).
    pub q_min_dbm: f64,
    /// μ: extra cost per metre and per dB under q_min.
    pub per_db: f64,
}

impl Default for LinkCost {
    fn default() -> Self {
        LinkCost {
            q_min_dbm: -95.0,
            per_db: 0.1,
        }
    }
}

/// Via-points from `a_m` to `b_m` (ending with `b_m`) minimising length plus link penalty over
/// `ckm`; `None` when no clear path exists.
pub fn plan_leg(
    fly: &FlyGrid,
    ckm: &RadioMap,
    cost: LinkCost,
    a_m: [f64; 2],
    b_m: [f64; 2],
) -> Option<Vec<[f64; 2]>> {
    let multiplier = |cell: usize| {
        let q = ckm.rss_dbm.get(cell).copied().unwrap_or(f32::NAN) as f64;
        if q.is_finite() {
            1.0 + cost.per_db * (cost.q_min_dbm - q).max(0.0)
        } else {
            1.0
        }
    };
    let cells = fly.astar_weighted(fly.cell_of(a_m), fly.cell_of(b_m), multiplier)?;
    let centre =
        |(r, c): (usize, usize)| [(c as f64 + 0.5) * fly.cell_m, (r as f64 + 0.5) * fly.cell_m];
    let mut out = Vec::new();
    for k in 1..cells.len().saturating_sub(1) {
        let (p, h, n) = (cells[k - 1], cells[k], cells[k + 1]);
        let d1 = (h.0 as isize - p.0 as isize, h.1 as isize - p.1 as isize);
        let d2 = (n.0 as isize - h.0 as isize, n.1 as isize - h.1 as isize);
        if d1 != d2 {
            out.push(centre(h));
        }
    }
    out.push(b_m);
    Some(out)
}

/// A closed tour's waypoints: legs depot → targets → depot through [`plan_leg`], the final
/// depot left out (the controller returns there itself).
pub fn expand_tour(
    fly: &FlyGrid,
    ckm: &RadioMap,
    cost: LinkCost,
    depot_m: [f64; 2],
    targets_m: &[[f64; 2]],
) -> Result<(Vec<[f64; 2]>, Vec<bool>), crate::error::RouteError> {
    let mut stops = vec![depot_m];
    stops.extend_from_slice(targets_m);
    stops.push(depot_m);
    let mut waypoints = Vec::new();
    let mut is_target = Vec::new();
    for leg in stops.windows(2) {
        let via = plan_leg(fly, ckm, cost, leg[0], leg[1])
            .ok_or_else(|| crate::legs::no_path_between(leg[0], leg[1]))?;
        // Each leg ends at its stop (the target); the points before it are via-points.
        is_target.extend((0..via.len()).map(|k| k + 1 == via.len()));
        waypoints.extend(via);
    }
    waypoints.pop();
    is_target.pop();
    Ok((waypoints, is_target))
}

#[cfg(test)]
mod tests {
    use super::*;
    use ckmfly_shared::grid::GridSpec;

    /// 12 × 12 cells of 1 m, all free; a weak band (−120 dBm) across columns 3..9 of rows
    /// 0..=8, the rest −60 dBm: the direct path from (0.5, 4.5) to (11.5, 4.5) crosses it.
    fn banded() -> (FlyGrid, RadioMap) {
        let mut rss = vec![-60.0f32; 144];
        for r in 0..9 {
            for c in 3..9 {
                rss[r * 12 + c] = -120.0;
            }
        }
        let fly = FlyGrid {
            rows: 12,
            cols: 12,
            cell_m: 1.0,
            clear: vec![true; 144],
        };
        (
            fly,
            RadioMap {
                grid: GridSpec::square_cells(0, 0, 12, 12, 1000),
                rss_dbm: rss,
            },
        )
    }

    #[test]
    fn detours_around_weak_cells_when_the_penalty_pays() {
        let (fly, map) = banded();
        let (a, b) = ([0.5, 4.5], [11.5, 4.5]);
        // No penalty: straight.
        let flat = plan_leg(
            &fly,
            &map,
            LinkCost {
                q_min_dbm: -95.0,
                per_db: 0.0,
            },
            a,
            b,
        )
        .unwrap();
        assert_eq!(flat, vec![b]);
        // 25 dB under q_min at 0.1 /dB: 3.5× per metre; going round via row 9 is cheaper.
        let via = plan_leg(&fly, &map, LinkCost::default(), a, b).unwrap();
        assert!(via.len() > 1);
        assert!(via.iter().any(|p| p[1] >= 9.0), "{via:?}");
        assert_eq!(*via.last().unwrap(), b);
    }
}
