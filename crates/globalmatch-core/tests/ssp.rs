//! The assignment solver against brute-force enumeration and its own LP certificate.
#![allow(clippy::needless_range_loop)]

use globalmatch_core::assign::{solve, Assignment, Constraint, Options};
use globalmatch_core::graph::{CsrCost, DenseCost};
use globalmatch_core::Error;
use proptest::prelude::*;

type Triplets = Vec<(usize, usize, f64)>;

/// Best total cost for every number of pairs, by enumerating all partial matchings.
fn brute_force(n1: usize, n2: usize, pairs: &Triplets) -> Vec<Option<f64>> {
    let mut best = vec![None::<f64>; n1.min(n2) + 1];
    let mut by_row = vec![Vec::new(); n1];
    for &(i, j, c) in pairs {
        by_row[i].push((j, c));
    }
    fn rec(
        i: usize,
        by_row: &[Vec<(usize, f64)>],
        used: &mut Vec<bool>,
        size: usize,
        cost: f64,
        best: &mut Vec<Option<f64>>,
    ) {
        if i == by_row.len() {
            let b = &mut best[size];
            if b.is_none_or(|v| cost < v) {
                *b = Some(cost);
            }
            return;
        }
        rec(i + 1, by_row, used, size, cost, best);
        for &(j, c) in &by_row[i] {
            if !used[j] {
                used[j] = true;
                rec(i + 1, by_row, used, size + 1, cost + c, best);
                used[j] = false;
            }
        }
    }
    rec(0, &by_row, &mut vec![false; n2], 0, 0.0, &mut best);
    best
}

/// Best total with every row matched, by enumeration.
fn brute_force_rows(n1: usize, n2: usize, pairs: &Triplets) -> Option<f64> {
    if n1 > n2 {
        return None;
    }
    // A matching of size n1 is exactly a row-complete one.
    brute_force(n1, n2, pairs)[n1]
}

/// Checks the LP certificate from the costs, independently of the solver's reasoning.
fn check_certificate(
    n1: usize,
    n2: usize,
    pairs: &Triplets,
    a: &Assignment,
    c: Constraint,
    maximize: bool,
) {
    if maximize {
        // The maximisation certificate is the minimisation one of the negated costs, negated.
        let neg: Triplets = pairs.iter().map(|&(i, j, x)| (i, j, -x)).collect();
        let flip = |v: &[f64]| v.iter().map(|x| -x).collect::<Vec<_>>();
        let b = Assignment {
            cost: -a.cost,
            row_dual: flip(&a.row_dual),
            col_dual: flip(&a.col_dual),
            k_dual: -a.k_dual,
            ..a.clone()
        };
        return check_certificate(n1, n2, &neg, &b, c, false);
    }
    let tol = 1e-9 * (1.0 + pairs.iter().map(|p| p.2.abs()).fold(0.0, f64::max));
    let mut row_of_col = vec![None; n2];
    let mut col_of_row = vec![None; n1];
    for (&i, &j) in a.row_ind.iter().zip(&a.col_ind) {
        assert!(
            col_of_row[i].is_none() && row_of_col[j].is_none(),
            "not a matching"
        );
        col_of_row[i] = Some(j);
        row_of_col[j] = Some(i);
    }
    let lam = a.k_dual;
    if c != Constraint::Rows {
        for (i, &u) in a.row_dual.iter().enumerate() {
            assert!(u <= tol, "row dual {u} > 0");
            if col_of_row[i].is_none() {
                assert!(u.abs() <= tol, "free row {i} has dual {u}");
            }
        }
    }
    for (j, &v) in a.col_dual.iter().enumerate() {
        assert!(v <= tol, "col dual {v} > 0");
        if row_of_col[j].is_none() {
            assert!(v.abs() <= tol, "free col {j} has dual {v}");
        }
    }
    if matches!(c, Constraint::Rows | Constraint::Free) {
        assert_eq!(lam, 0.0);
    }
    let mut primal = 0.0;
    for &(i, j, cij) in pairs {
        let slack = cij - a.row_dual[i] - a.col_dual[j] - lam;
        assert!(slack >= -tol, "dual infeasible on ({i},{j}): slack {slack}");
        if col_of_row[i] == Some(j) {
            assert!(slack.abs() <= tol, "matched ({i},{j}) not tight: {slack}");
            primal += cij;
        }
    }
    let dual: f64 =
        a.row_dual.iter().sum::<f64>() + a.col_dual.iter().sum::<f64>() + a.len() as f64 * lam;
    assert!((primal - a.cost).abs() <= tol * 10.0);
    assert!(
        (primal - dual).abs() <= tol * 10.0,
        "gap {primal} vs {dual}"
    );
}

/// Tiny instances: random supports (complete ones a third of the time, to exercise the dense
/// layout), integer or fractional costs with many ties.
fn instance() -> impl Strategy<Value = (usize, usize, Triplets)> {
    (0usize..5, 0usize..5, 0u8..3).prop_flat_map(|(n1, n2, complete)| {
        let cells = n1 * n2;
        (
            Just(n1),
            Just(n2),
            proptest::collection::vec((any::<bool>(), -20i32..20, any::<bool>()), cells),
        )
            .prop_map(move |(n1, n2, cells)| {
                let mut t = Vec::new();
                for (e, (keep, c, frac)) in cells.into_iter().enumerate() {
                    if keep || complete == 0 {
                        let c = if frac { c as f64 / 7.0 } else { c as f64 };
                        t.push((e / n2.max(1), e % n2.max(1), c));
                    }
                }
                (n1, n2, t)
            })
    })
}

fn opts(constraint: Constraint) -> Options {
    Options {
        constraint,
        ..Options::default()
    }
}

/// Solves one instance through both storage layouts when it is complete (every pair in the
/// support), checking that they agree on the cost; returns the sparse answer.
fn solve_both(n1: usize, n2: usize, t: &Triplets, o: &Options) -> Result<Assignment, Error> {
    let g = CsrCost::from_triplets(n1, n2, t)?;
    let a = solve(&g, o);
    if t.len() == n1 * n2 && n1 > 0 {
        let mut vals = vec![0.0; n1 * n2];
        for &(i, j, c) in t {
            vals[i * n2 + j] = c;
        }
        let d = DenseCost::new(n1, n2, &vals)?;
        let b = solve(&d, o);
        match (&a, &b) {
            (Ok(a), Ok(b)) => {
                assert!(
                    (a.cost - b.cost).abs() < 1e-9,
                    "dense {} vs sparse {}",
                    b.cost,
                    a.cost
                );
                check_certificate(n1, n2, t, b, o.constraint, o.maximize);
            }
            (Err(e), Err(f)) => assert_eq!(e, f),
            _ => panic!("dense {b:?} vs sparse {a:?}"),
        }
    }
    a
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(400))]

    #[test]
    fn exact_k_matches_brute_force((n1, n2, t) in instance()) {
        let best = brute_force(n1, n2, &t);
        let kmax = best.iter().rposition(|b| b.is_some()).unwrap_or(0);
        let a = solve_both(n1, n2, &t, &opts(Constraint::Exact(None))).unwrap();
        prop_assert_eq!(a.len(), kmax);
        let curve = a.curve.clone().unwrap();
        for (t_, b) in best.iter().enumerate().take(kmax + 1) {
            prop_assert!((curve[t_] - b.unwrap()).abs() < 1e-9);
        }
        check_certificate(n1, n2, &t, &a, Constraint::Exact(None), false);
        for k in 0..=n1.min(n2) {
            let r = solve_both(n1, n2, &t, &opts(Constraint::Exact(Some(k))));
            if k <= kmax {
                let a = r.unwrap();
                prop_assert_eq!(a.len(), k);
                prop_assert!((a.cost - best[k].unwrap()).abs() < 1e-9);
                check_certificate(n1, n2, &t, &a, Constraint::Exact(Some(k)), false);
                if k == n1 {
                    // Every row matched: without a curve the rows go one at a time.
                    let c = Constraint::Exact(Some(k));
                    let o = Options { constraint: c, curve: false, ..Options::default() };
                    let b = solve_both(n1, n2, &t, &o).unwrap();
                    prop_assert!(b.curve.is_none());
                    prop_assert!((b.cost - best[k].unwrap()).abs() < 1e-9);
                    check_certificate(n1, n2, &t, &b, c, false);
                }
            } else {
                match r {
                    Err(Error::Infeasible { maximum, .. }) => prop_assert_eq!(maximum, kmax),
                    other => prop_assert!(false, "expected infeasible, got {:?}", other),
                }
            }
        }
    }

    #[test]
    fn free_and_rows_match_brute_force((n1, n2, t) in instance()) {
        let best = brute_force(n1, n2, &t);
        let free_best = best.iter().flatten().fold(f64::INFINITY, |a, &b| a.min(b));
        let a = solve_both(n1, n2, &t, &opts(Constraint::Free)).unwrap();
        prop_assert!((a.cost - free_best).abs() < 1e-9, "free {} vs {}", a.cost, free_best);
        check_certificate(n1, n2, &t, &a, Constraint::Free, false);
        let kmax = best.iter().rposition(|b| b.is_some()).unwrap_or(0);
        for curve in [true, false] {
            let o = Options { constraint: Constraint::Rows, curve, ..Options::default() };
            match (solve_both(n1, n2, &t, &o), brute_force_rows(n1, n2, &t)) {
                (Ok(a), Some(b)) => {
                    prop_assert!((a.cost - b).abs() < 1e-9);
                    prop_assert_eq!(a.len(), n1);
                    prop_assert_eq!(a.curve.is_some(), curve);
                    check_certificate(n1, n2, &t, &a, Constraint::Rows, false);
                }
                (Err(Error::Infeasible { maximum, .. }), None) if n1 <= n2 => {
                    prop_assert_eq!(maximum, kmax);
                }
                (Err(Error::InvalidInput { arg, .. }), None) if n1 > n2 => {
                    prop_assert_eq!(arg, "cost");
                }
                (r, b) => prop_assert!(false, "rows: {:?} vs brute force {:?}", r, b),
            }
        }
    }

    #[test]
    fn maximize_is_minimize_of_negated((n1, n2, t) in instance()) {
        let neg: Triplets = t.iter().map(|&(i, j, c)| (i, j, -c)).collect();
        for c in [Constraint::Exact(None), Constraint::Free] {
            let o = Options { constraint: c, maximize: true, ..Options::default() };
            let a = solve_both(n1, n2, &t, &o).unwrap();
            check_certificate(n1, n2, &t, &a, c, true);
            let b = solve_both(n1, n2, &neg, &opts(c)).unwrap();
            prop_assert_eq!(&a.row_ind, &b.row_ind);
            prop_assert_eq!(&a.col_ind, &b.col_ind);
            prop_assert!((a.cost + b.cost).abs() < 1e-9);
        }
    }
}

proptest! {
    // Exact ties are rare in random instances: more cases for the tie-breaking of free mode.
    #![proptest_config(ProptestConfig::with_cases(3000))]

    #[test]
    fn free_without_curve_matches_brute_force_and_the_curve_run((n1, n2, t) in instance()) {
        // curve=false solves the free problem one row at a time with dummy columns. The costs
        // times 7 are integers: ties are exact, and the fewest pairs can be asserted.
        let t7: Triplets = t.iter().map(|&(i, j, c)| (i, j, (7.0 * c).round())).collect();
        for (t, integral) in [(t, false), (t7, true)] {
            let best = brute_force(n1, n2, &t);
            let free_best = best.iter().flatten().fold(f64::INFINITY, |a, &b| a.min(b));
            let fewest = best
                .iter()
                .position(|b| b.is_some_and(|b| (b - free_best).abs() < 1e-9))
                .unwrap();
            for maximize in [false, true] {
                let s = if maximize { -1.0 } else { 1.0 };
                let signed: Triplets = t.iter().map(|&(i, j, c)| (i, j, s * c)).collect();
                let fast = Options { constraint: Constraint::Free, maximize, curve: false };
                let a = solve_both(n1, n2, &signed, &fast).unwrap();
                let b = solve_both(n1, n2, &signed, &Options { curve: true, ..fast }).unwrap();
                prop_assert!(a.curve.is_none());
                prop_assert!((s * a.cost - free_best).abs() < 1e-9, "{} vs {}", a.cost, free_best);
                prop_assert!((a.cost - b.cost).abs() < 1e-9, "{} vs curve run {}", a.cost, b.cost);
                check_certificate(n1, n2, &signed, &a, Constraint::Free, maximize);
                if integral {
                    // A pair only if it strictly helps: the fewest pairs, as the curve run.
                    prop_assert_eq!(a.len(), fewest);
                    prop_assert_eq!(a.len(), b.len());
                }
                for (&i, &j) in a.row_ind.iter().zip(&a.col_ind) {
                    let c = signed.iter().find(|p| p.0 == i && p.1 == j).unwrap().2;
                    prop_assert!(s * c < 0.0, "pair ({}, {}) of cost {} does not help", i, j, c);
                }
            }
        }
    }
}

#[test]
fn rejects_bad_input() {
    let nan = [1.0, f64::NAN];
    let e = DenseCost::new(1, 2, &nan).unwrap_err();
    assert!(e.to_string().contains("finite"), "{e}");
    let e = CsrCost::from_coo(2, 2, &[0, 0], &[1, 1], &[1.0, 2.0]).unwrap_err();
    assert!(e.to_string().contains("more than once"), "{e}");
    let e = CsrCost::from_coo(2, 2, &[0, 5], &[1, 1], &[1.0, 2.0]).unwrap_err();
    assert!(e.to_string().contains("out of range"), "{e}");
    let e = CsrCost::from_coo(2, 2, &[1, 0], &[1, -1], &[1.0, 2.0]).unwrap_err();
    assert!(e.to_string().contains("out of range"), "{e}");
    let g = CsrCost::from_triplets(2, 2, &[(0, 0, 1.0)]).unwrap();
    let e = solve(&g, &opts(Constraint::Exact(Some(3)))).unwrap_err();
    assert!(matches!(e, Error::InvalidInput { arg: "k", .. }), "{e}");
    let e = solve(&g, &opts(Constraint::Rows)).unwrap_err();
    assert!(
        matches!(&e, Error::Infeasible { message, maximum: 1 } if message.contains("row 1")),
        "{e}"
    );
    let big = [1e307, -1e307, 3e306, 2e307];
    let e = solve(&DenseCost::new(2, 2, &big).unwrap(), &Options::default()).unwrap_err();
    assert!(matches!(e, Error::InvalidInput { arg: "cost", .. }), "{e}");
    assert!(e.to_string().contains("too large"), "{e}");
    // The same on the hubs path (k near the maximum, no curve), and k above the maximum
    // named before any weighted work.
    let n = 600;
    let t: Triplets = (0..n)
        .flat_map(|i| [(i, i, 1e306 * (i % 7) as f64), (i, (i + 1) % n, -1e306)])
        .collect();
    let g = CsrCost::from_triplets(n, n, &t).unwrap();
    let near = Options {
        constraint: Constraint::Exact(Some(n - 1)),
        curve: false,
        ..Options::default()
    };
    let e = solve(&g, &near).unwrap_err();
    assert!(matches!(e, Error::InvalidInput { arg: "cost", .. }), "{e}");
    let t: Triplets = (0..n).map(|i| (i, i / 2, i as f64)).collect();
    let g = CsrCost::from_triplets(n, n, &t).unwrap();
    let e = solve(&g, &near).unwrap_err();
    assert!(matches!(e, Error::Infeasible { maximum: 300, .. }), "{e}");
}

#[test]
fn huge_sparse_problem_is_cheap() {
    let n = 1_000_000;
    let t: Triplets = (0..10)
        .map(|e| (e * 99_991, e * 77_777, e as f64 - 5.0))
        .collect();
    let g = CsrCost::from_triplets(n, n, &t).unwrap();
    let a = solve(&g, &Options::default()).unwrap();
    assert_eq!(a.len(), 10);
    assert_eq!(a.cost, -5.0);
    let f = solve(&g, &opts(Constraint::Free)).unwrap();
    assert_eq!(f.curve, Some(vec![0.0, -5.0, -9.0, -12.0, -14.0, -15.0]));
    assert_eq!(f.len(), 5);
    assert_eq!(f.cost, -15.0);
    let o = Options {
        curve: false,
        ..opts(Constraint::Free)
    };
    let fast = solve(&g, &o).unwrap();
    assert_eq!((&fast.row_ind, &fast.col_ind), (&f.row_ind, &f.col_ind));
    assert_eq!(fast.cost, -15.0);
    assert_eq!(fast.n_searches, 5);
    check_certificate(n, n, &t, &fast, Constraint::Free, false);
}

#[test]
fn free_without_curve_adds_no_pair_that_only_ties() {
    // {(1, 0)} and {(0, 0), (1, 1)} both cost -2: the free rule takes the single pair. Row 1's
    // search reaches column 1 and, through column 0, row 0's dummy at the same distance.
    let t: Triplets = vec![(0, 0, -1.0), (1, 0, -2.0), (1, 1, -1.0)];
    for curve in [true, false] {
        for maximize in [false, true] {
            let s = if maximize { -1.0 } else { 1.0 };
            let signed: Triplets = t.iter().map(|&(i, j, c)| (i, j, s * c)).collect();
            let o = Options {
                constraint: Constraint::Free,
                maximize,
                curve,
            };
            let a = solve_both(2, 2, &signed, &o).unwrap();
            assert_eq!(
                (a.row_ind.clone(), a.col_ind.clone()),
                (vec![1], vec![0]),
                "{o:?}"
            );
            assert_eq!(a.cost, s * -2.0);
            check_certificate(2, 2, &signed, &a, Constraint::Free, maximize);
        }
    }
}

/// Medium instances for the paths that small ones do not reach (auction prices from 64 rows
/// on, exact bidding, Hopcroft-Karp, the transpose): a random support of a few pairs per row,
/// with or without a planted perfect matching, integer costs (many ties) or fractional ones,
/// sometimes more rows than columns.
fn medium_instance() -> impl Strategy<Value = (usize, usize, Triplets)> {
    sized_instance(20..160)
}

/// As [`medium_instance`], with `n` rows (give or take a third) drawn from `sizes`.
fn sized_instance(
    sizes: std::ops::Range<usize>,
) -> impl Strategy<Value = (usize, usize, Triplets)> {
    (
        sizes,
        0usize..3,
        1usize..8,
        any::<bool>(),
        any::<bool>(),
        any::<u64>(),
    )
        .prop_map(|(n, shape, degree, planted, integral, seed)| {
            let (n1, n2) = match shape {
                0 => (n, n),
                1 => (n, n + n / 3),
                _ => (n + n / 3, n),
            };
            let mut x = seed | 1;
            let mut next = move || {
                x ^= x << 13;
                x ^= x >> 7;
                x ^= x << 17;
                x
            };
            let mut t = Triplets::new();
            let mut seen = std::collections::HashSet::new();
            for i in 0..n1 {
                let mut cols: Vec<usize> =
                    (0..degree).map(|_| (next() % n2 as u64) as usize).collect();
                if planted && i < n2 {
                    cols.push(i);
                }
                for j in cols {
                    if seen.insert((i, j)) {
                        let c = (next() % 41) as f64 - 20.0;
                        t.push((
                            i,
                            j,
                            if integral {
                                c
                            } else {
                                c / 7.0 + 1e-3 * (next() % 997) as f64
                            },
                        ));
                    }
                }
            }
            (n1, n2, t)
        })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(120))]

    /// Without the curve, the maximum-cardinality and row-complete problems take the fast
    /// paths (Hopcroft-Karp, transpose, auction prices, bidding, one search per row left):
    /// the same optimum as the successive shortest paths run with the curve, and a valid
    /// certificate; infeasible requests state the same maximum.
    #[test]
    fn fast_paths_match_the_curve_run((n1, n2, t) in medium_instance()) {
        let g = CsrCost::from_triplets(n1, n2, &t).unwrap();
        for maximize in [false, true] {
            let curve_run = solve(&g, &Options { constraint: Constraint::Exact(None), maximize, curve: true }).unwrap();
            let kmax = curve_run.len();
            let fast = Options { constraint: Constraint::Exact(None), maximize, curve: false };
            let a = solve(&g, &fast).unwrap();
            prop_assert_eq!(a.len(), kmax);
            prop_assert!((a.cost - curve_run.cost).abs() < 1e-7, "{} vs {}", a.cost, curve_run.cost);
            check_certificate(n1, n2, &t, &a, Constraint::Exact(None), maximize);
            for c in [Constraint::Rows, Constraint::Exact(Some(n1.min(n2)))] {
                let o = Options { constraint: c, maximize, curve: false };
                match solve(&g, &o) {
                    Ok(b) => {
                        prop_assert_eq!(b.len(), kmax);
                        prop_assert!((b.cost - curve_run.cost).abs() < 1e-7);
                        check_certificate(n1, n2, &t, &b, c, maximize);
                    }
                    Err(Error::Infeasible { maximum, .. }) => {
                        prop_assert_eq!(maximum, kmax);
                        prop_assert!(kmax < n1.min(n2) || (c == Constraint::Rows && kmax < n1));
                    }
                    Err(Error::InvalidInput { arg, .. }) => {
                        prop_assert!(c == Constraint::Rows && n1 > n2);
                        prop_assert_eq!(arg, "cost");
                    }
                    Err(e) => prop_assert!(false, "unexpected error {:?}", e),
                }
            }
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(24))]

    /// `k` pairs near the maximum without the curve take the hubs path from 500 rows (an
    /// auction for the problem with hub rows and columns, then exact placement of the rows
    /// it leaves); below 0.9 min(n1, n2) successive shortest paths may hand over to it. At
    /// sampled k from min(n1, n2) / 2 up: the optimum of the curve run and a valid
    /// certificate of exactly k pairs; above the maximum, the maximum in the error.
    #[test]
    fn k_near_the_maximum_matches_the_curve((n1, n2, t) in sized_instance(500..640), pick in any::<u64>()) {
        let g = CsrCost::from_triplets(n1, n2, &t).unwrap();
        let min = n1.min(n2);
        for maximize in [false, true] {
            let c = Constraint::Exact(None);
            let curve_run = solve(&g, &Options { constraint: c, maximize, curve: true }).unwrap();
            let curve = curve_run.curve.clone().unwrap();
            let kmax = curve_run.len();
            let mut ks = vec![kmax.saturating_sub(1).max(1), kmax, (min + kmax) / 2 + 1, min];
            ks.extend((0..4).map(|s| min / 2 + ((pick >> (8 * s)) as usize) % (min - min / 2 + 1)));
            ks.push((9 * min).div_ceil(10));
            for k in ks {
                let c = Constraint::Exact(Some(k.min(min)));
                let k = k.min(min);
                let o = Options { constraint: c, maximize, curve: false };
                match solve(&g, &o) {
                    Ok(a) => {
                        prop_assert!(k <= kmax);
                        prop_assert_eq!(a.len(), k);
                        prop_assert!((a.cost - curve[k]).abs() < 1e-7, "k={}: {} vs {}", k, a.cost, curve[k]);
                        check_certificate(n1, n2, &t, &a, c, maximize);
                    }
                    Err(Error::Infeasible { maximum, .. }) => {
                        prop_assert!(k > kmax);
                        prop_assert_eq!(maximum, kmax);
                    }
                    Err(e) => prop_assert!(false, "k={}: unexpected error {:?}", k, e),
                }
            }
        }
    }
}
