//! K-means over targets, one cluster per UAV, seeded by the UAVs' start positions (Lloyd).

/// Cluster index of every target (m). Iterates until no assignment changes (at most 100 rounds).
pub fn cluster(targets_m: &[[f64; 2]], starts_m: &[[f64; 2]]) -> Vec<usize> {
    let mut centres: Vec<[f64; 2]> = starts_m.to_vec();
    let mut assignment = vec![usize::MAX; targets_m.len()];
    if centres.is_empty() {
        return vec![0; targets_m.len()];
    }
    for _ in 0..100 {
        let mut changed = false;
        for (t, slot) in targets_m.iter().zip(assignment.iter_mut()) {
            let best = centres
                .iter()
                .enumerate()
                .map(|(k, c)| (k, (t[0] - c[0]).powi(2) + (t[1] - c[1]).powi(2)))
                .min_by(|a, b| a.1.total_cmp(&b.1))
                .map_or(0, |(k, _)| k);
            changed |= *slot != best;
            *slot = best;
        }
        if !changed {
            break;
        }
        for (k, centre) in centres.iter_mut().enumerate() {
            let members: Vec<&[f64; 2]> = targets_m
                .iter()
                .zip(&assignment)
                .filter(|(_, a)| **a == k)
                .map(|(t, _)| t)
                .collect();
            if !members.is_empty() {
                let n = members.len() as f64;
                *centre = [
                    members.iter().map(|m| m[0]).sum::<f64>() / n,
                    members.iter().map(|m| m[1]).sum::<f64>() / n,
                ];
            }
        }
    }
    assignment
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn two_obvious_groups() {
        let targets = [
            [0.0, 0.0],
            [1.0, 1.0],
            [0.5, 0.0],
            [100.0, 100.0],
            [101.0, 99.0],
        ];
        let a = cluster(&targets, &[[90.0, 90.0], [10.0, 10.0]]);
        assert_eq!(a, vec![1, 1, 1, 0, 0]);
    }
}
