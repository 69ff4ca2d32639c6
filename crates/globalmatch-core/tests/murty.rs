//! Murty's k-best ranking against full enumeration of the partial matchings.

use globalmatch_core::assign::{k_best, Constraint, KBest, Options};
use globalmatch_core::graph::CsrCost;
use globalmatch_core::Error;
use proptest::prelude::*;

type Triplets = Vec<(usize, usize, f64)>;

/// Every partial matching of the support as (sorted pairs, cost).
fn enumerate(n1: usize, n2: usize, pairs: &Triplets) -> Vec<(Vec<(usize, usize)>, f64)> {
    let mut by_row = vec![Vec::new(); n1];
    for &(i, j, c) in pairs {
        by_row[i].push((j, c));
    }
    let mut out = Vec::new();
    #[allow(clippy::too_many_arguments)]
    fn rec(
        i: usize,
        by_row: &[Vec<(usize, f64)>],
        used: &mut Vec<bool>,
        cur: &mut Vec<(usize, usize)>,
        cost: f64,
        out: &mut Vec<(Vec<(usize, usize)>, f64)>,
    ) {
        if i == by_row.len() {
            out.push((cur.clone(), cost));
            return;
        }
        rec(i + 1, by_row, used, cur, cost, out);
        for &(j, c) in &by_row[i] {
            if !used[j] {
                used[j] = true;
                cur.push((i, j));
                rec(i + 1, by_row, used, cur, cost + c, out);
                cur.pop();
                used[j] = false;
            }
        }
    }
    rec(
        0,
        &by_row,
        &mut vec![false; n2],
        &mut Vec::new(),
        0.0,
        &mut out,
    );
    out
}

fn feasible(
    family: Constraint,
    n1: usize,
    all: &[(Vec<(usize, usize)>, f64)],
) -> Vec<(Vec<(usize, usize)>, f64)> {
    let max = all.iter().map(|m| m.0.len()).max().unwrap_or(0);
    all.iter()
        .filter(|m| match family {
            Constraint::Exact(Some(k)) => m.0.len() == k,
            Constraint::Exact(None) => m.0.len() == max,
            Constraint::Rows => m.0.len() == n1,
            Constraint::Free => true,
        })
        .cloned()
        .collect()
}

fn instance() -> impl Strategy<Value = (usize, usize, Triplets)> {
    (1usize..=4, 1usize..=4).prop_flat_map(|(n1, n2)| {
        let cells = proptest::collection::vec((any::<bool>(), -6i32..=6), n1 * n2);
        cells.prop_map(move |cells| {
            let mut t = Vec::new();
            for (e, (on, c)) in cells.into_iter().enumerate() {
                if on {
                    t.push((e / n2, e % n2, f64::from(c)));
                }
            }
            (n1, n2, t)
        })
    })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(300))]

    #[test]
    fn ranking_matches_enumeration(
        (n1, n2, pairs) in instance(),
        fam in 0usize..4,
        kfrac in 0usize..=4,
        maximize in any::<bool>(),
    ) {
        let g = CsrCost::from_triplets(n1, n2, &pairs).unwrap();
        let family = match fam {
            0 => Constraint::Exact(Some(kfrac.min(n1.min(n2)))),
            1 => Constraint::Exact(None),
            2 => Constraint::Rows,
            _ => Constraint::Free,
        };
        let all = enumerate(n1, n2, &pairs);
        let mut want = feasible(family, n1, &all);
        let sign = if maximize { -1.0 } else { 1.0 };
        want.sort_by(|a, b| (sign * a.1).total_cmp(&(sign * b.1)));
        let opts = Options { constraint: family, maximize, curve: false };
        let got = match k_best(&g, usize::MAX, &opts) {
            Ok(got) => got,
            Err(Error::Infeasible { .. }) => {
                prop_assert!(want.is_empty());
                return Ok(());
            }
            Err(Error::InvalidInput { .. }) => {
                prop_assert!(matches!(family, Constraint::Rows) && n1 > n2);
                return Ok(());
            }
            Err(e @ Error::Internal { .. }) => {
                prop_assert!(false, "{e}");
                return Ok(());
            }
        };
        prop_assert_eq!(got.len(), want.len());
        let mut seen = std::collections::HashSet::new();
        for (g, w) in got.iter().zip(&want) {
            prop_assert!((g.cost - w.1).abs() < 1e-9, "{} vs {}", g.cost, w.1);
            let pairs: Vec<(usize, usize)> =
                g.row_ind.iter().copied().zip(g.col_ind.iter().copied()).collect();
            let recomputed: f64 = pairs
                .iter()
                .map(|p| all.iter().find(|m| m.0 == vec![*p]).map_or(0.0, |m| m.1))
                .sum();
            prop_assert!((recomputed - g.cost).abs() < 1e-9);
            prop_assert!(g.row_ind.windows(2).all(|w| w[0] < w[1]));
            prop_assert!(seen.insert(pairs), "duplicate matching");
        }
    }
}

#[test]
fn lazy_ranking_peeks_the_next_cost() {
    let c = [(0, 0, 1.0), (0, 1, 2.0), (1, 0, 3.0), (1, 1, 5.0)];
    let g = CsrCost::from_triplets(2, 2, &c).unwrap();
    let opts = Options {
        constraint: Constraint::Free,
        ..Options::default()
    };
    let mut r = KBest::new(&g, &opts).unwrap();
    let mut costs = Vec::new();
    while let Some(p) = r.peek_cost() {
        let m = r.next_matching().unwrap().unwrap();
        assert_eq!(m.cost, p);
        costs.push(m.cost);
    }
    // empty, {00}, {01}, {10}, {11}, {00,11}, {01,10}
    assert_eq!(costs, vec![0.0, 1.0, 2.0, 3.0, 5.0, 5.0, 6.0]);
}

#[test]
fn infeasible_root_is_an_error() {
    let g = CsrCost::from_triplets(2, 2, &[(0, 0, 1.0), (1, 0, 1.0)]).unwrap();
    let opts = Options {
        constraint: Constraint::Exact(Some(2)),
        ..Options::default()
    };
    assert!(matches!(
        k_best(&g, 3, &opts),
        Err(Error::Infeasible { maximum: 1, .. })
    ));
}

#[test]
fn exact_none_without_curve_reaches_the_maximum() {
    // Regression: with `curve: false` the row-by-row path stopped at row 0 (no support).
    let g = CsrCost::from_triplets(2, 2, &[(1, 1, 1.0)]).unwrap();
    let opts = Options {
        constraint: Constraint::Exact(None),
        maximize: false,
        curve: false,
    };
    let a = globalmatch_core::assign::solve(&g, &opts).unwrap();
    assert_eq!((a.row_ind, a.col_ind, a.cost), (vec![1], vec![1], 1.0));
}
