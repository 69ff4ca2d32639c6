//! The dense Jonker-Volgenant path (`curve: false`, every row or every column matched, dense
//! storage) against brute-force enumeration, against the shortest-path solver (the curve run,
//! which does not take this path) and against its own LP certificate, checked from the costs.
//! Dense problems with a side below 64 take the row-at-a-time path instead (scipy's choice
//! among equal optima): the brute-force cases check that dispatch, the larger problems the
//! Jonker-Volgenant path itself.
#![allow(clippy::needless_range_loop)]

use globalmatch_core::assign::{solve, Assignment, Constraint, Options};
use globalmatch_core::graph::{CsrCost, DenseCost};
use globalmatch_core::Error;
use proptest::prelude::*;

/// Least total cost over the matchings of size `min(n1, n2)`, by enumeration.
fn brute_force(n1: usize, n2: usize, c: &[f64]) -> f64 {
    fn rec(i: usize, n1: usize, n2: usize, c: &[f64], used: &mut [bool], acc: f64) -> f64 {
        if i == n1 {
            return acc;
        }
        let mut best = f64::INFINITY;
        for j in 0..n2 {
            if !used[j] {
                used[j] = true;
                best = best.min(rec(i + 1, n1, n2, c, used, acc + c[i * n2 + j]));
                used[j] = false;
            }
        }
        best
    }
    if n1 <= n2 {
        rec(0, n1, n2, c, &mut vec![false; n2], 0.0)
    } else {
        let t: Vec<f64> = (0..n1 * n2).map(|e| c[(e % n1) * n2 + e / n1]).collect();
        rec(0, n2, n1, &t, &mut vec![false; n1], 0.0)
    }
}

/// The LP certificate of `a` for the dense costs `c`, from the costs alone (see
/// `Assignment`): duals feasible with tolerance, matched pairs tight, signs and zeros of the
/// family, and no duality gap. Maximisation is checked as minimisation of `-c`.
fn check_certificate(n1: usize, n2: usize, c: &[f64], a: &Assignment, cons: Constraint, max: bool) {
    let s = if max { -1.0 } else { 1.0 };
    let scale = c.iter().fold(1.0f64, |m, x| m.max(x.abs()));
    let tol = 1e-9 * scale;
    assert_eq!(a.row_dual.len(), n1);
    assert_eq!(a.col_dual.len(), n2);
    let u: Vec<f64> = a.row_dual.iter().map(|x| s * x).collect();
    let v: Vec<f64> = a.col_dual.iter().map(|x| s * x).collect();
    let lam = s * a.k_dual;
    let mut col_of_row = vec![None; n1];
    let mut row_of_col = vec![None; n2];
    for (t, (&i, &j)) in a.row_ind.iter().zip(&a.col_ind).enumerate() {
        assert!(t == 0 || a.row_ind[t - 1] < i, "rows not increasing");
        assert!(
            col_of_row[i].is_none() && row_of_col[j].is_none(),
            "not a matching"
        );
        col_of_row[i] = Some(j);
        row_of_col[j] = Some(i);
    }
    assert_eq!(a.len(), n1.min(n2), "not every row (column) matched");
    let mut primal = 0.0;
    for i in 0..n1 {
        for j in 0..n2 {
            let slack = s * c[i * n2 + j] - u[i] - v[j] - lam;
            assert!(slack >= -tol, "dual infeasible on ({i},{j}): slack {slack}");
            if col_of_row[i] == Some(j) {
                assert!(slack.abs() <= tol, "matched ({i},{j}) not tight: {slack}");
                primal += s * c[i * n2 + j];
            }
        }
    }
    for j in 0..n2 {
        assert!(v[j] <= tol, "col dual {} > 0", v[j]);
        if row_of_col[j].is_none() {
            assert!(v[j] == 0.0, "free col {j} has dual {}", v[j]);
        }
    }
    if cons == Constraint::Rows {
        assert_eq!(lam, 0.0);
    } else {
        for i in 0..n1 {
            assert!(u[i] <= tol, "row dual {} > 0", u[i]);
            if col_of_row[i].is_none() {
                assert!(u[i] == 0.0, "free row {i} has dual {}", u[i]);
            }
        }
    }
    let dual = u.iter().sum::<f64>() + v.iter().sum::<f64>() + a.len() as f64 * lam;
    let gap_tol = tol * (n1 + n2 + 1) as f64;
    assert!(
        (primal - s * a.cost).abs() <= gap_tol,
        "cost {} vs {primal}",
        a.cost
    );
    assert!((primal - dual).abs() <= gap_tol, "gap {primal} vs {dual}");
    assert!(a.curve.is_none());
}

fn opts(constraint: Constraint, maximize: bool, curve: bool) -> Options {
    Options {
        constraint,
        maximize,
        curve,
    }
}

/// Every constraint that asks for all rows (or all columns) of an `n1 x n2` problem.
fn full_constraints(n1: usize, n2: usize) -> Vec<Constraint> {
    let mut v = vec![Constraint::Exact(None), Constraint::Exact(Some(n1.min(n2)))];
    if n1 <= n2 {
        v.push(Constraint::Rows);
    }
    v
}

/// Solves on the dense path and on the shortest-path solver (curve run, sparse storage),
/// checks the certificate of the dense answer and that both agree; returns the dense answer.
fn solve_checked(n1: usize, n2: usize, c: &[f64], cons: Constraint, max: bool) -> Assignment {
    let d = DenseCost::new(n1, n2, c).unwrap();
    let a = solve(&d, &opts(cons, max, false)).unwrap();
    check_certificate(n1, n2, c, &a, cons, max);
    let t: Vec<(usize, usize, f64)> = (0..n1 * n2).map(|e| (e / n2, e % n2, c[e])).collect();
    let g = CsrCost::from_triplets(n1, n2, &t).unwrap();
    let b = solve(&g, &opts(cons, max, true)).unwrap();
    let scale = c.iter().fold(1.0f64, |m, x| m.max(x.abs()));
    assert!(
        (a.cost - b.cost).abs() <= 1e-9 * scale * (n1.min(n2) as f64 + 1.0),
        "jv {} vs ssp {}",
        a.cost,
        b.cost
    );
    a
}

/// Seeded xorshift costs: integers in `0..range` divided by `div` (small ranges: many ties).
fn costs(n: usize, seed: u64, range: u64, div: f64) -> Vec<f64> {
    let mut x = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
    (0..n)
        .map(|_| {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            (x % range) as f64 / div
        })
        .collect()
}

/// Tiny dense instances: integer (many ties) or fractional costs of both signs.
fn instance() -> impl Strategy<Value = (usize, usize, Vec<f64>)> {
    (1usize..6, 1usize..6).prop_flat_map(|(n1, n2)| {
        (
            Just(n1),
            Just(n2),
            proptest::collection::vec((-20i32..20, any::<bool>()), n1 * n2),
        )
            .prop_map(|(n1, n2, cells)| {
                let c = cells
                    .into_iter()
                    .map(|(c, frac)| if frac { c as f64 / 7.0 } else { c as f64 })
                    .collect();
                (n1, n2, c)
            })
    })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(1500))]

    #[test]
    fn matches_brute_force((n1, n2, c) in instance(), max in any::<bool>()) {
        let s = if max { -1.0 } else { 1.0 };
        let neg: Vec<f64> = c.iter().map(|x| s * x).collect();
        let best = s * brute_force(n1, n2, &neg);
        for cons in full_constraints(n1, n2) {
            let a = solve_checked(n1, n2, &c, cons, max);
            prop_assert!((a.cost - best).abs() < 1e-9, "{:?}: {} vs {}", cons, a.cost, best);
        }
    }

    #[test]
    fn tiny_ranges_many_ties((n1, n2) in (1usize..7, 1usize..7), seed in any::<u64>()) {
        let c = costs(n1 * n2, seed, 3, 1.0);
        let best = brute_force(n1, n2, &c);
        for cons in full_constraints(n1, n2) {
            let a = solve_checked(n1, n2, &c, cons, false);
            prop_assert_eq!(a.cost, best);
        }
    }
}

#[test]
fn agrees_with_shortest_paths_on_larger_problems() {
    let shapes = [
        (50, 50),
        (80, 80),
        (120, 120),
        (200, 200),
        (60, 90),
        (200, 300),
        (300, 200),
        (150, 151),
        (1, 40),
        (40, 1),
    ];
    for (t, &(n1, n2)) in shapes.iter().enumerate() {
        for (range, div) in [(1_000_000, 1e6), (10, 1.0), (2_000_001, -1e3)] {
            let c = costs(n1 * n2, t as u64 + 7, range, div);
            for cons in full_constraints(n1, n2) {
                for max in [false, true] {
                    solve_checked(n1, n2, &c, cons, max);
                }
            }
        }
    }
}

#[test]
fn deterministic_and_independent_of_the_constraint_spelling() {
    let (n1, n2) = (90, 90);
    let c = costs(n1 * n2, 3, 4, 1.0);
    let d = DenseCost::new(n1, n2, &c).unwrap();
    let a = solve(&d, &opts(Constraint::Rows, false, false)).unwrap();
    let b = solve(&d, &opts(Constraint::Rows, false, false)).unwrap();
    assert_eq!(a, b);
    let e = solve(&d, &opts(Constraint::Exact(None), false, false)).unwrap();
    assert_eq!(
        (&a.row_ind, &a.col_ind, a.cost),
        (&e.row_ind, &e.col_ind, e.cost)
    );
}

#[test]
fn planted_permutation_is_found() {
    // Cost 0 on a permutation, 1 elsewhere: the permutation is the unique optimum.
    let n = 64;
    let perm: Vec<usize> = (0..n).map(|i| (i * 37 + 11) % n).collect();
    let mut c = vec![1.0; n * n];
    for i in 0..n {
        c[i * n + perm[i]] = 0.0;
    }
    let a = solve_checked(n, n, &c, Constraint::Rows, false);
    assert_eq!(a.col_ind, perm);
    assert_eq!(a.cost, 0.0);
}

#[test]
fn rejects_costs_too_large() {
    let big = [1e307, -1e307, 3e306, 2e307];
    let d = DenseCost::new(2, 2, &big).unwrap();
    let e = solve(&d, &opts(Constraint::Rows, false, false)).unwrap_err();
    assert!(matches!(e, Error::InvalidInput { arg: "cost", .. }), "{e}");
    assert!(e.to_string().contains("too large"), "{e}");
    let e = solve(&d, &opts(Constraint::Exact(None), true, false)).unwrap_err();
    assert!(e.to_string().contains("too large"), "{e}");
}

#[test]
fn more_rows_than_columns_under_rows_is_rejected() {
    let c = [1.0; 6];
    let d = DenseCost::new(3, 2, &c).unwrap();
    let e = solve(&d, &opts(Constraint::Rows, false, false)).unwrap_err();
    assert!(matches!(e, Error::InvalidInput { arg: "cost", .. }), "{e}");
}

/// Large enough (>= 256 rows) to start from the solution on candidate pairs.
#[test]
fn warm_start_from_candidate_pairs() {
    let n = 300;
    for (seed, range, div) in [(1u64, 1_000_000u64, 1e6), (2, 3, 1.0), (3, 2_000_001, -1e3)] {
        let c = costs(n * n, seed, range, div);
        for cons in full_constraints(n, n) {
            for max in [false, true] {
                solve_checked(n, n, &c, cons, max);
            }
        }
        // Rectangular, both ways round.
        let c = costs(n * (n + 57), seed, range, div);
        for (n1, n2) in [(n, n + 57), (n + 57, n)] {
            for cons in full_constraints(n1, n2) {
                solve_checked(n1, n2, &c, cons, false);
            }
        }
    }
}

/// Copies of one row share their candidate pairs, so the candidates' optimum cannot be the
/// whole optimum once there are about as many copies as candidates per row: then the solver
/// starts over with the dense initialisation (more than 1/64 of the rows fail the check;
/// rectangular problems always start over); a sum `a_i + b_j` makes every matching optimal
/// (and every row fails). A row whose cheap pairs are all taken by rows with a much cheaper
/// pair needs a column outside its candidates: it is repaired by a dense search.
#[test]
fn warm_start_repairs_and_fallback() {
    let n = 300;
    for copies in [10, 40] {
        let mut c = costs(n * n, 11 + copies as u64, 1_000_000, 1e6);
        for i in 1..=copies {
            let (head, tail) = c.split_at_mut(i * n);
            tail[..n].copy_from_slice(&head[..n]);
        }
        for max in [false, true] {
            solve_checked(n, n, &c, Constraint::Rows, max);
            solve_checked(n, n, &c, Constraint::Exact(None), max);
        }
        // The same rows with 20 more columns (copies stay copies).
        let r: Vec<f64> = c
            .chunks_exact(n)
            .flat_map(|row| {
                row.iter()
                    .copied()
                    .chain((0..20).map(|t| 0.5 + t as f64 / 64.0))
            })
            .collect();
        solve_checked(n, n + 20, &r, Constraint::Rows, false);
    }
    let a = costs(n, 5, 1000, 10.0);
    let b = costs(n, 6, 1000, 10.0);
    let c: Vec<f64> = (0..n * n).map(|e| a[e / n] + b[e % n]).collect();
    let s = solve_checked(n, n, &c, Constraint::Rows, false);
    let total: f64 = a.iter().sum::<f64>() + b.iter().sum::<f64>();
    assert!((s.cost - total).abs() < 1e-9 * total);
}

#[test]
fn warm_start_repairs_a_row() {
    let n = 300;
    let mut c: Vec<f64> = costs(n * n, 21, 500_000, 1e6)
        .iter()
        .map(|x| 0.5 + x)
        .collect();
    // Row 0: cheap (0.1) on columns 1..=30, 0.3 elsewhere, 0.9 on its diagonal; rows
    // 1..=30 take their own column at cost 0, so row 0 must go outside its candidates.
    for j in 0..n {
        c[j] = match j {
            0 => 0.9,
            1..=30 => 0.1,
            _ => 0.3,
        };
    }
    for r in 1..=30 {
        c[r * n + r] = 0.0;
    }
    for max in [false, true] {
        let a = solve_checked(n, n, &c, Constraint::Rows, max);
        if !max {
            assert!(a.col_ind[0] > 30);
        }
    }
}
