//! Distance-only closed tour from a depot: nearest neighbour, then 2-opt to a local optimum.
//! This is the paper's distance-only TSP baseline; the communication-aware GAT + 3-opt order
//! replaces it in the full pipeline.

fn dist(a: [f64; 2], b: [f64; 2]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt()
}

/// Length of depot → targets in `order` → depot (m).
pub fn tour_length(depot: [f64; 2], targets: &[[f64; 2]], order: &[usize]) -> f64 {
    let mut points = vec![depot];
    points.extend(order.iter().filter_map(|&i| targets.get(i).copied()));
    points.push(depot);
    points.windows(2).map(|w| dist(w[0], w[1])).sum()
}

/// Visiting order of `targets` from and back to `depot`.
pub fn order(depot: [f64; 2], targets: &[[f64; 2]]) -> Vec<usize> {
    let mut left: Vec<usize> = (0..targets.len()).collect();
    let mut tour = Vec::with_capacity(targets.len());
    let mut here = depot;
    while !left.is_empty() {
        let (k, _) = left
            .iter()
            .enumerate()
            .map(|(k, &i)| (k, dist(here, targets[i])))
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .unwrap_or((0, 0.0));
        let next = left.swap_remove(k);
        here = targets[next];
        tour.push(next);
    }
    // 2-opt on the closed tour with the depot fixed at both ends.
    let mut improved = true;
    while improved {
        improved = false;
        for i in 0..tour.len() {
            for j in i + 1..tour.len() {
                let before = tour_length(depot, targets, &tour);
                tour[i..=j].reverse();
                if tour_length(depot, targets, &tour) + 1e-9 < before {
                    improved = true;
                } else {
                    tour[i..=j].reverse();
                }
            }
        }
    }
    tour
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn square_is_visited_around_not_across() {
        let targets = [[10.0, 0.0], [0.0, 10.0], [10.0, 10.0]];
        let o = order([0.0, 0.0], &targets);
        assert!(
            (tour_length([0.0, 0.0], &targets, &o) - 40.0).abs() < 1e-9,
            "{o:?}"
        );
    }
}
