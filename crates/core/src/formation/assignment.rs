//! Step C: followers to slots, "according to their shortest distance for
//! each position".
//!
//! [`greedy`] is the paper's rule: repeatedly take the closest free
//! (follower, slot) pair. [`optimal`] minimises the total distance (the
//! Hungarian method, in the shortest-augmenting-path form of Jonker and
//! Volgenant), O(n³), for one squad at a time.

/// Which rule assigns followers to slots.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Assignment {
    Greedy,
    Optimal,
}

/// For each row (follower) the column (slot) it takes, given a cost matrix
/// `cost[row][col]` with at least as many columns as rows.
pub fn assign(rule: Assignment, cost: &[Vec<f64>]) -> Vec<usize> {
    match rule {
        Assignment::Greedy => greedy(cost),
        Assignment::Optimal => optimal(cost),
    }
}

/// The paper's rule: the globally nearest free pair first; ties go to the
/// lower follower, then the lower slot, so the result is deterministic.
pub fn greedy(cost: &[Vec<f64>]) -> Vec<usize> {
    let n = cost.len();
    let m = cost.first().map_or(0, Vec::len);
    let mut pairs: Vec<(f64, usize, usize)> = Vec::with_capacity(n * m);
    for (i, row) in cost.iter().enumerate() {
        for (j, &c) in row.iter().enumerate() {
            pairs.push((c, i, j));
        }
    }
    pairs.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)).then(a.2.cmp(&b.2)));
    let mut row_of = vec![usize::MAX; n];
    let mut taken = vec![false; m];
    let mut left = n;
    for (_, i, j) in pairs {
        if left == 0 {
            break;
        }
        if row_of[i] == usize::MAX && !taken[j] {
            row_of[i] = j;
            taken[j] = true;
            left -= 1;
        }
    }
    row_of
}

/// Costs beyond this magnitude (or not finite) leave the potentials no
/// room to be summed without overflow: such a matrix is assigned by
/// [`greedy`] instead.
const LARGEST_COST: f64 = 1e150;

/// Least-total-cost assignment of rows to distinct columns. A matrix with
/// a cost that is not finite or beyond [`LARGEST_COST`] is assigned by
/// [`greedy`], which orders any floats: the search below would never end
/// on infinite reduced costs.
pub fn optimal(cost: &[Vec<f64>]) -> Vec<usize> {
    let n = cost.len();
    if n == 0 {
        return Vec::new();
    }
    if cost
        .iter()
        .flatten()
        .any(|c| !c.is_finite() || c.abs() > LARGEST_COST)
    {
        return greedy(cost);
    }
    let m = cost[0].len();
    // Potentials and matching, 1-based with a virtual column 0.
    let mut u = vec![0.0; n + 1];
    let mut v = vec![0.0; m + 1];
    let mut p = vec![0usize; m + 1];
    let mut way = vec![0usize; m + 1];
    for i in 1..=n {
        p[0] = i;
        let mut j0 = 0;
        let mut minv = vec![f64::INFINITY; m + 1];
        let mut used = vec![false; m + 1];
        loop {
            used[j0] = true;
            let i0 = p[j0];
            let mut delta = f64::INFINITY;
            let mut j1 = 0;
            for j in 1..=m {
                if !used[j] {
                    let cur = cost[i0 - 1][j - 1] - u[i0] - v[j];
                    if cur < minv[j] {
                        minv[j] = cur;
                        way[j] = j0;
                    }
                    if minv[j] < delta {
                        delta = minv[j];
                        j1 = j;
                    }
                }
            }
            for j in 0..=m {
                if used[j] {
                    u[p[j]] += delta;
                    v[j] -= delta;
                } else {
                    minv[j] -= delta;
                }
            }
            if j1 == 0 {
                // No free column is reachable (more rows than columns):
                // the augmenting search cannot go on.
                return greedy(cost);
            }
            j0 = j1;
            if p[j0] == 0 {
                break;
            }
        }
        loop {
            let j1 = way[j0];
            p[j0] = p[j1];
            j0 = j1;
            if j0 == 0 {
                break;
            }
        }
    }
    let mut row_of = vec![0; n];
    for j in 1..=m {
        if p[j] != 0 {
            row_of[p[j] - 1] = j - 1;
        }
    }
    row_of
}

/// Total cost of an assignment.
pub fn total(cost: &[Vec<f64>], row_of: &[usize]) -> f64 {
    row_of.iter().enumerate().map(|(i, &j)| cost[i][j]).sum()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Rng;

    fn brute_best(cost: &[Vec<f64>]) -> f64 {
        fn rec(cost: &[Vec<f64>], i: usize, used: &mut Vec<bool>) -> f64 {
            if i == cost.len() {
                return 0.0;
            }
            let mut best = f64::INFINITY;
            for j in 0..used.len() {
                if !used[j] {
                    used[j] = true;
                    best = best.min(cost[i][j] + rec(cost, i + 1, used));
                    used[j] = false;
                }
            }
            best
        }
        rec(cost, 0, &mut vec![false; cost[0].len()])
    }

    #[test]
    fn optimal_matches_brute_force_and_beats_greedy() {
        let mut rng = Rng::new(3);
        let mut greedy_worse = 0;
        for trial in 0..200 {
            let n = 1 + trial % 8;
            let m = n + trial % 2;
            let cost: Vec<Vec<f64>> = (0..n)
                .map(|_| (0..m).map(|_| rng.uniform(0.0, 10.0)).collect())
                .collect();
            let o = optimal(&cost);
            let g = greedy(&cost);
            for a in [&o, &g] {
                let mut cols = a.to_vec();
                cols.sort();
                cols.dedup();
                assert_eq!(cols.len(), n, "not a matching: {a:?}");
            }
            assert!((total(&cost, &o) - brute_best(&cost)).abs() < 1e-9);
            assert!(total(&cost, &g) >= total(&cost, &o) - 1e-9);
            if total(&cost, &g) > total(&cost, &o) + 1e-9 {
                greedy_worse += 1;
            }
        }
        assert!(
            greedy_worse > 0,
            "greedy was never worse: the test is too easy"
        );
    }

    #[test]
    fn greedy_takes_the_nearest_pair_first() {
        // Follower 0 is nearest slot 1 overall; follower 1 gets what is left.
        let cost = vec![vec![5.0, 1.0], vec![2.0, 1.5]];
        assert_eq!(greedy(&cost), vec![1, 0]);
        assert_eq!(optimal(&cost), vec![1, 0]);
        let cost = vec![vec![1.0, 2.0], vec![1.0, 10.0]];
        assert_eq!(greedy(&cost), vec![0, 1]);
        assert_eq!(optimal(&cost), vec![1, 0]);
    }

    #[test]
    fn costs_too_large_or_not_finite_end_in_an_assignment() {
        // Every cost infinite (a formation spaced at 1e154 m squares to
        // inf): the search used to spin for ever.
        for bad in [f64::INFINITY, f64::NAN, 1e300] {
            let cost = vec![vec![bad; 3]; 3];
            let row_of = optimal(&cost);
            let mut cols = row_of.clone();
            cols.sort();
            assert_eq!(cols, [0, 1, 2], "{bad}: {row_of:?}");
        }
        // One bad entry among good ones: still a full assignment.
        let cost = vec![vec![1.0, f64::INFINITY], vec![2.0, 3.0]];
        assert_eq!(optimal(&cost), greedy(&cost));
    }
}
