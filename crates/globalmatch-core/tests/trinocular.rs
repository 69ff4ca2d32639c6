//! The trinocular solver against brute-force enumeration and the generic branch-and-bound.

use globalmatch_core::assign::Constraint;
use globalmatch_core::quadratic::{
    branch_and_bound, solve_trinocular, Block, BnbOptions, Limits, QuadraticProblem, Status,
    Stopper, TrinocularOptions, TrinocularProblem,
};
use globalmatch_core::Error;
use proptest::prelude::*;

/// Every partial matching of `pairs` (as sorted pair indices).
fn matchings(pairs: &[(usize, usize)]) -> Vec<Vec<usize>> {
    let mut out = Vec::new();
    for mask in 0u32..(1u32 << pairs.len()) {
        let chosen: Vec<usize> = (0..pairs.len()).filter(|&e| mask >> e & 1 == 1).collect();
        let mut rows = std::collections::HashSet::new();
        let mut cols = std::collections::HashSet::new();
        if chosen
            .iter()
            .all(|&e| rows.insert(pairs[e].0) && cols.insert(pairs[e].1))
        {
            out.push(chosen);
        }
    }
    out
}

/// A random instance: `n` points per view, support pairs with probability `density`.
#[derive(Debug, Clone)]
struct Instance {
    n: [usize; 3],
    pairs12: Vec<(usize, usize)>,
    c12: Vec<f64>,
    pairs23: Vec<(usize, usize)>,
    c23: Vec<f64>,
    triplets: Vec<(usize, usize, f64)>,
}

impl Instance {
    fn problem(&self) -> TrinocularProblem {
        TrinocularProblem::new(
            self.n,
            self.pairs12.clone(),
            self.c12.clone(),
            self.pairs23.clone(),
            self.c23.clone(),
            &self.triplets,
        )
        .unwrap()
    }
}

fn instance() -> impl Strategy<Value = Instance> {
    (1usize..=4, 1usize..=4, 1usize..=4, any::<u64>()).prop_map(|(n1, n2, n3, seed)| {
        // A small deterministic generator, so that shrinking keeps the instance.
        let mut s = seed | 1;
        let mut next = move || {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            (s >> 11) as f64 / (1u64 << 53) as f64
        };
        let mut pairs12 = Vec::new();
        let mut c12 = Vec::new();
        for a in 0..n1 {
            for b in 0..n2 {
                if next() < 0.6 && pairs12.len() < 9 {
                    pairs12.push((a, b));
                    c12.push((next() * 3.0 - 2.0).round() / 2.0 - 0.25);
                }
            }
        }
        let mut pairs23 = Vec::new();
        let mut c23 = Vec::new();
        for b in 0..n2 {
            for c in 0..n3 {
                if next() < 0.6 && pairs23.len() < 9 {
                    pairs23.push((b, c));
                    c23.push((next() * 3.0 - 2.0).round() / 2.0 - 0.25);
                }
            }
        }
        let mut triplets = Vec::new();
        for (e, &(_, b)) in pairs12.iter().enumerate() {
            for (f, &(b2, _)) in pairs23.iter().enumerate() {
                if b == b2 && next() < 0.8 {
                    triplets.push((e, f, next() * 6.0 - 4.0));
                }
            }
        }
        Instance {
            n: [n1, n2, n3],
            pairs12,
            c12,
            pairs23,
            c23,
            triplets,
        }
    })
}

fn no_interrupt() -> bool {
    false
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(300))]

    #[test]
    fn optimum_matches_enumeration(inst in instance()) {
        let p = inst.problem();
        let mut best = f64::INFINITY;
        for x in matchings(&inst.pairs12) {
            for y in matchings(&inst.pairs23) {
                best = best.min(p.value(&x, &y));
            }
        }
        let stop = Stopper::new(None, &no_interrupt);
        let s = solve_trinocular(&p, &TrinocularOptions::default(), &stop).unwrap();
        prop_assert_eq!(s.status, Status::Optimal);
        prop_assert!(p.is_feasible(&s.x, &s.y));
        prop_assert!((p.value(&s.x, &s.y) - s.objective).abs() < 1e-9);
        prop_assert!((s.objective - best).abs() < 1e-6 * best.abs().max(1.0),
            "solver {} brute force {}", s.objective, best);
        prop_assert!(s.lower_bound <= best + 1e-6 * best.abs().max(1.0));
        prop_assert!(s.root_bound <= best + 1e-6 * best.abs().max(1.0));
    }

    #[test]
    fn agrees_with_generic_branch_and_bound(inst in instance()) {
        let p = inst.problem();
        let m1 = inst.pairs12.len();
        let blocks = vec![
            Block {
                n_rows: inst.n[0],
                n_cols: inst.n[1],
                rows: inst.pairs12.iter().map(|p| p.0).collect(),
                cols: inst.pairs12.iter().map(|p| p.1).collect(),
                constraint: Constraint::Free,
            },
            Block {
                n_rows: inst.n[1],
                n_cols: inst.n[2],
                rows: inst.pairs23.iter().map(|p| p.0).collect(),
                cols: inst.pairs23.iter().map(|p| p.1).collect(),
                constraint: Constraint::Free,
            },
        ];
        let mut c = inst.c12.clone();
        c.extend(&inst.c23);
        let mut q = Vec::new();
        for &(e, f, t) in &inst.triplets {
            q.push((e, m1 + f, t / 2.0));
            q.push((m1 + f, e, t / 2.0));
        }
        let qp = QuadraticProblem::new(blocks, c, &q).unwrap();
        let stop = Stopper::new(None, &no_interrupt);
        let generic = branch_and_bound(&qp, &BnbOptions::default(), &stop).unwrap();
        let s = solve_trinocular(&p, &TrinocularOptions::default(), &stop).unwrap();
        prop_assert!((generic.objective - s.objective).abs() < 1e-6 * s.objective.abs().max(1.0));
    }
}

#[test]
fn node_limit_is_an_outcome() {
    // Three views of 5 points, every pair a candidate, with rewards that make the
    // three-index LP fractional: the bound needs branching.
    let n = 5;
    let mut pairs12 = Vec::new();
    let mut pairs23 = Vec::new();
    for i in 0..n {
        for j in 0..n {
            pairs12.push((i, j));
            pairs23.push((i, j));
        }
    }
    let c12: Vec<f64> = (0..pairs12.len())
        .map(|e| -((e * 7 % 5) as f64) / 4.0)
        .collect();
    let c23: Vec<f64> = (0..pairs23.len())
        .map(|e| -((e * 3 % 4) as f64) / 3.0)
        .collect();
    let mut triplets = Vec::new();
    for (e, &(a, b)) in pairs12.iter().enumerate() {
        for (f, &(b2, c)) in pairs23.iter().enumerate() {
            if b == b2 {
                triplets.push((e, f, -(((a * 5 + c * 3 + b) % 7) as f64)));
            }
        }
    }
    let p = TrinocularProblem::new([n; 3], pairs12, c12, pairs23, c23, &triplets).unwrap();
    let stop = Stopper::new(None, &no_interrupt);
    let full = solve_trinocular(&p, &TrinocularOptions::default(), &stop).unwrap();
    assert_eq!(full.status, Status::Optimal);
    let opts = TrinocularOptions {
        limits: Limits {
            node_limit: Some(1),
            ..TrinocularOptions::default().limits
        },
        root_iterations: 5,
        ..TrinocularOptions::default()
    };
    let limited = solve_trinocular(&p, &opts, &stop).unwrap();
    assert!(full.nodes > 1, "the instance must need branching");
    assert!(limited.lower_bound <= full.objective + 1e-9);
    assert!(limited.objective >= full.objective - 1e-9);
    assert_eq!(limited.status, Status::NodeLimit);
    assert!(limited.lower_bound < limited.objective);
}

#[test]
fn bad_input_names_the_argument() {
    let err = |r: Result<TrinocularProblem, Error>| match r {
        Err(Error::InvalidInput { arg, message }) => format!("{arg}: {message}"),
        other => panic!("expected an error, got {other:?}"),
    };
    let e = err(TrinocularProblem::new(
        [2, 2, 2],
        vec![(0, 2)],
        vec![0.0],
        vec![],
        vec![],
        &[],
    ));
    assert!(
        e.starts_with("pairs12") && e.contains("out of range"),
        "{e}"
    );
    let e = err(TrinocularProblem::new(
        [2, 2, 2],
        vec![(0, 1), (0, 1)],
        vec![0.0; 2],
        vec![],
        vec![],
        &[],
    ));
    assert!(e.starts_with("pairs12") && e.contains("twice"), "{e}");
    let e = err(TrinocularProblem::new(
        [2, 2, 2],
        vec![],
        vec![],
        vec![(0, 0)],
        vec![f64::NAN],
        &[],
    ));
    assert!(e.starts_with("cost23") && e.contains("finite"), "{e}");
    let e = err(TrinocularProblem::new(
        [2, 2, 2],
        vec![(0, 1)],
        vec![0.0],
        vec![(0, 0)],
        vec![0.0],
        &[(0, 0, 1.0)],
    ));
    assert!(e.starts_with("triplets") && e.contains("share"), "{e}");
    let e = err(TrinocularProblem::new(
        [2, 2, 2],
        vec![(0, 0)],
        vec![0.0],
        vec![(0, 0)],
        vec![0.0],
        &[(0, 0, 1.0), (0, 0, 2.0)],
    ));
    assert!(e.starts_with("triplets") && e.contains("twice"), "{e}");
}

#[test]
fn empty_problem() {
    let p = TrinocularProblem::new([0, 3, 0], vec![], vec![], vec![], vec![], &[]).unwrap();
    let stop = Stopper::new(None, &no_interrupt);
    let s = solve_trinocular(&p, &TrinocularOptions::default(), &stop).unwrap();
    assert_eq!(
        (s.objective, s.status, s.x.len(), s.y.len()),
        (0.0, Status::Optimal, 0, 0)
    );
}
