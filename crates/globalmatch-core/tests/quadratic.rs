//! Quadratic solvers against brute-force enumeration of the vertices.
#![allow(clippy::needless_range_loop)]

use globalmatch_core::assign::Constraint;
use globalmatch_core::quadratic::concave::{concave_value, default_margin, diagonal_eps};
use globalmatch_core::quadratic::{
    branch_and_bound, frank_wolfe, frank_wolfe_general, heuristic, ranking, Block, BnbOptions,
    FwOptions, GeneralOptions, Limits, QuadraticProblem, Status, Stopper,
};
use globalmatch_core::Error;
use proptest::prelude::*;

/// Every vertex (a partial matching per block in its family) as its selected variables.
fn vertices(p: &QuadraticProblem) -> Vec<Vec<usize>> {
    let mut per_block: Vec<Vec<Vec<usize>>> = Vec::new();
    for b in 0..p.n_blocks() {
        let vars: Vec<usize> = p.block_vars(b).collect();
        let mut out = Vec::new();
        let n = vars.len();
        for mask in 0u32..(1u32 << n) {
            let chosen: Vec<usize> = (0..n)
                .filter(|t| mask >> t & 1 == 1)
                .map(|t| vars[t])
                .collect();
            if p.is_vertex_of_block(b, &chosen) {
                out.push(chosen);
            }
        }
        per_block.push(out);
    }
    let mut all = vec![Vec::new()];
    for opts in per_block {
        let mut next = Vec::new();
        for a in &all {
            for o in &opts {
                let mut v: Vec<usize> = a.clone();
                v.extend(o);
                next.push(v);
            }
        }
        all = next;
    }
    all
}

trait BlockVertex {
    fn is_vertex_of_block(&self, b: usize, vars: &[usize]) -> bool;
}
impl BlockVertex for QuadraticProblem {
    fn is_vertex_of_block(&self, b: usize, vars: &[usize]) -> bool {
        let mut rows = std::collections::HashSet::new();
        let mut cols = std::collections::HashSet::new();
        for &v in vars {
            let (i, j) = self.pair(v);
            if !rows.insert(i) || !cols.insert(j) {
                return false;
            }
        }
        self.block_k(b).is_none_or(|k| k == vars.len())
    }
}

#[derive(Debug, Clone)]
struct Spec {
    blocks: Vec<Block>,
    c: Vec<f64>,
    q: Vec<(usize, usize, f64)>,
}

fn spec() -> impl Strategy<Value = Spec> {
    let block =
        (1usize..=3, 1usize..=3, 0usize..4, any::<u64>()).prop_map(|(n1, n2, fam, bits)| {
            let mut rows = Vec::new();
            let mut cols = Vec::new();
            for e in 0..n1 * n2 {
                if bits >> e & 1 == 1 || e % (n2 + 1) == 0 {
                    rows.push(e / n2);
                    cols.push(e % n2);
                }
            }
            let constraint = match fam {
                0 => Constraint::Exact(Some(1.min(n1.min(n2)))),
                1 => Constraint::Exact(None),
                2 if n1 <= n2 => Constraint::Rows,
                _ => Constraint::Free,
            };
            Block {
                n_rows: n1,
                n_cols: n2,
                rows,
                cols,
                constraint,
            }
        });
    (
        proptest::collection::vec(block, 1..=2),
        any::<u64>(),
        0.0f64..1.0,
    )
        .prop_flat_map(|(blocks, seed, density)| {
            let n: usize = blocks.iter().map(|b| b.rows.len()).sum();
            let cs = proptest::collection::vec(-5i32..=5, n);
            let qs = proptest::collection::vec((0..n.max(1), 0..n.max(1), -5i32..=5), 0..=2 * n);
            (Just(blocks), cs, qs, Just(seed), Just(density)).prop_map(
                |(blocks, cs, qs, _seed, _density)| {
                    let c = cs.into_iter().map(f64::from).collect();
                    let mut q = Vec::new();
                    for (i, j, v) in qs {
                        // Symmetric by construction.
                        q.push((i, j, f64::from(v)));
                        q.push((j, i, f64::from(v)));
                    }
                    Spec { blocks, c, q }
                },
            )
        })
}

fn never() -> bool {
    false
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]

    #[test]
    fn bnb_and_fw_against_enumeration(s in spec(), seed in any::<u64>()) {
        let p = match QuadraticProblem::new(s.blocks.clone(), s.c.clone(), &s.q) {
            Ok(p) => p,
            Err(Error::Infeasible { .. }) => return Ok(()),
            Err(e) => panic!("{e}"),
        };
        let all = vertices(&p);
        prop_assert!(!all.is_empty());
        let best = all.iter().map(|v| p.vertex_value(v)).fold(f64::INFINITY, f64::min);
        let stop = Stopper::new(None, &never);
        let opts = BnbOptions { fw: FwOptions { n_starts: 2, seed, ..FwOptions::default() }, ..BnbOptions::default() };
        let sol = branch_and_bound(&p, &opts, &stop).unwrap();
        prop_assert_eq!(sol.status, Status::Optimal);
        prop_assert!(p.is_vertex(&sol.vars));
        prop_assert!((sol.objective - best).abs() < 1e-9, "{} vs {}", sol.objective, best);
        prop_assert!((p.vertex_value(&sol.vars) - sol.objective).abs() < 1e-9);
        prop_assert!(sol.lower_bound <= best + 1e-9);
        prop_assert!(sol.root_bound <= best + 1e-9);
        let rk = ranking(&p, &opts, &stop).unwrap();
        prop_assert_eq!(rk.status, Status::Optimal);
        prop_assert!(p.is_vertex(&rk.vars));
        prop_assert!((rk.objective - best).abs() < 1e-9, "ranking {} vs {}", rk.objective, best);
        prop_assert!(rk.lower_bound <= best + 1e-9);
        let h = heuristic(&p, &FwOptions { n_starts: 2, seed, ..FwOptions::default() }, &stop).unwrap();
        prop_assert!(h.lower_bound <= best + 1e-9 && h.objective >= best - 1e-9);
        prop_assert!(h.status != Status::Optimal || (h.objective - best).abs() < 1e-9);
        // General C^2 path with the quadratic as a callable.
        let qd: Vec<f64> = {
            let n = p.n_vars();
            let mut d = vec![0.0; n * n];
            for &(i, j, v) in &s.q { d[i * n + j] += v; }
            d
        };
        let n = p.n_vars();
        let fun = |x: &[f64]| -> Result<(f64, Vec<f64>), Error> {
            let mut g = vec![0.0; n];
            let mut v = 0.0;
            for i in 0..n {
                let mut row = 0.0;
                for j in 0..n { row += qd[i * n + j] * x[j]; }
                v += x[i] * (row + s.c[i]);
                g[i] = 2.0 * row + s.c[i];
            }
            Ok((v, g))
        };
        let bound: f64 = (0..n).map(|i| (0..n).map(|j| qd[i * n + j].abs()).sum::<f64>()).fold(0.0, f64::max);
        let gen = frank_wolfe_general(&p, fun, &GeneralOptions { eps: bound + 1e-9, n_starts: 3, max_iter: 100, seed }, &stop).unwrap();
        prop_assert!(p.is_vertex(&gen.vars));
        prop_assert!(gen.value >= best - 1e-9);
        prop_assert!((p.vertex_value(&gen.vars) - gen.value).abs() < 1e-9);
        let fw = frank_wolfe(&p, &FwOptions { n_starts: 2, seed, ..FwOptions::default() }, &stop).unwrap();
        prop_assert!(p.is_vertex(&fw.vars));
        prop_assert!(fw.value >= best - 1e-9);
        // Concavification: J_eps == J at every vertex, and J_eps is concave.
        let eps = diagonal_eps(&p, default_margin(&p));
        for v in &all {
            let mut x = vec![0.0; p.n_vars()];
            for &i in v { x[i] = 1.0; }
            prop_assert!((concave_value(&p, &eps, &x) - p.vertex_value(v)).abs() < 1e-9);
        }
    }
}

#[test]
fn node_limit_keeps_a_valid_bound() {
    // A 4x4 QAP-like problem: Q couples every two compatible pairs.
    let n = 4;
    let mut rows = Vec::new();
    let mut cols = Vec::new();
    for i in 0..n {
        for j in 0..n {
            rows.push(i);
            cols.push(j);
        }
    }
    let a = [
        [0., 3., 1., 2.],
        [3., 0., 4., 1.],
        [1., 4., 0., 5.],
        [2., 1., 5., 0.],
    ];
    let b = [
        [0., 1., 2., 6.],
        [1., 0., 3., 1.],
        [2., 3., 0., 2.],
        [6., 1., 2., 0.],
    ];
    let mut q = Vec::new();
    for i in 0..n {
        for k in 0..n {
            for j in 0..n {
                for l in 0..n {
                    if i != j && k != l {
                        q.push((i * n + k, j * n + l, a[i][j] * b[k][l]));
                    }
                }
            }
        }
    }
    let blocks = vec![Block {
        n_rows: n,
        n_cols: n,
        rows,
        cols,
        constraint: Constraint::Rows,
    }];
    let p = QuadraticProblem::new(blocks, vec![0.0; n * n], &q).unwrap();
    let stop = Stopper::new(None, &never);
    let exact = branch_and_bound(&p, &BnbOptions::default(), &stop).unwrap();
    assert_eq!(exact.status, Status::Optimal);
    let opts = BnbOptions {
        limits: Limits {
            node_limit: Some(1),
            ..Limits::default()
        },
        fw: FwOptions {
            n_starts: 1,
            local_search: false,
            ..FwOptions::default()
        },
        ..BnbOptions::default()
    };
    let limited = branch_and_bound(&p, &opts, &stop).unwrap();
    assert!(limited.lower_bound <= exact.objective + 1e-9);
    assert!(limited.objective >= exact.objective - 1e-9);
    if limited.status != Status::Optimal {
        assert_eq!(limited.status, Status::NodeLimit);
    }
}

#[test]
fn bad_input_is_an_error() {
    let blk = || {
        vec![Block {
            n_rows: 2,
            n_cols: 2,
            rows: vec![0, 1],
            cols: vec![0, 1],
            constraint: Constraint::Rows,
        }]
    };
    let e = QuadraticProblem::new(blk(), vec![0.0; 2], &[(0, 1, 1.0)]).unwrap_err();
    assert!(e.to_string().contains("symmetric"), "{e}");
    let e = QuadraticProblem::new(blk(), vec![0.0; 2], &[(0, 0, f64::NAN)]).unwrap_err();
    assert!(e.to_string().contains("finite"), "{e}");
    let e = QuadraticProblem::new(blk(), vec![0.0; 3], &[]).unwrap_err();
    assert!(e.to_string().contains("one value per support pair"), "{e}");
    let e = QuadraticProblem::new(blk(), vec![0.0; 2], &[(0, 2, 1.0)]).unwrap_err();
    assert!(e.to_string().contains("out of range"), "{e}");
    let bad = vec![Block {
        n_rows: 2,
        n_cols: 2,
        rows: vec![0, 1],
        cols: vec![0, 0],
        constraint: Constraint::Rows,
    }];
    assert!(matches!(
        QuadraticProblem::new(bad, vec![0.0; 2], &[]),
        Err(Error::Infeasible { maximum: 1, .. })
    ));
}

/// Every permutation of 0..n.
fn permutations(n: usize) -> Vec<Vec<usize>> {
    if n == 0 {
        return vec![Vec::new()];
    }
    let mut out = Vec::new();
    for p in permutations(n - 1) {
        for pos in 0..n {
            let mut q = p.clone();
            q.insert(pos, n - 1);
            out.push(q);
        }
    }
    out
}

/// A random Koopmans-Beckmann QAP of size n (full block, every row matched).
fn random_qap(n: usize, seed: u64) -> QuadraticProblem {
    let mut rng = globalmatch_core::quadratic::Rng::new(seed);
    let mut m = |_: usize| (rng.uniform() * 10.0).floor();
    let a: Vec<f64> = (0..n * n).map(&mut m).collect();
    let b: Vec<f64> = (0..n * n).map(&mut m).collect();
    QuadraticProblem::from_qap(n, &a, &b).unwrap()
}

#[test]
fn reformulation_keeps_the_optimum_and_raises_the_bound() {
    let stop = Stopper::new(None, &never);
    for seed in 0..6 {
        let p = random_qap(5, seed);
        let best = permutations(5)
            .iter()
            .map(|perm| p.vertex_value(&(0..5).map(|i| i * 5 + perm[i]).collect::<Vec<_>>()))
            .fold(f64::INFINITY, f64::min);
        let plain = BnbOptions {
            reformulate: 0,
            ..BnbOptions::default()
        };
        let a = branch_and_bound(&p, &plain, &stop).unwrap();
        let b = branch_and_bound(&p, &BnbOptions::default(), &stop).unwrap();
        let r = ranking(&p, &BnbOptions::default(), &stop).unwrap();
        for s in [&a, &b, &r] {
            assert_eq!(s.status, Status::Optimal);
            assert!(
                (s.objective - best).abs() < 1e-9,
                "{} vs {best}",
                s.objective
            );
            assert!(s.lower_bound <= best + 1e-9);
        }
        assert!(
            b.root_bound >= a.root_bound - 1e-9,
            "{} < {}",
            b.root_bound,
            a.root_bound
        );
        assert!(b.root_bound <= best + 1e-9);
    }
}

/// A square block on a random support (the identity always in it) with random symmetric
/// couplings between any two pairs: exercises row and column branching and the warm-started
/// children bounds.
fn random_square(n: usize, seed: u64, keep: f64) -> QuadraticProblem {
    let mut rng = globalmatch_core::quadratic::Rng::new(seed);
    let (mut rows, mut cols) = (Vec::new(), Vec::new());
    for i in 0..n {
        for j in 0..n {
            if i == j || rng.uniform() < keep {
                rows.push(i);
                cols.push(j);
            }
        }
    }
    let nv = rows.len();
    let c: Vec<f64> = (0..nv).map(|_| (rng.uniform() * 10.0).floor()).collect();
    let mut q = Vec::new();
    for a in 0..nv {
        for b in a..nv {
            let x = (rng.uniform() * 20.0 - 6.0).floor();
            q.push((a, b, x));
            if a != b {
                q.push((b, a, x));
            }
        }
    }
    let blocks = vec![Block {
        n_rows: n,
        n_cols: n,
        rows,
        cols,
        constraint: Constraint::Rows,
    }];
    QuadraticProblem::new(blocks, c, &q).unwrap()
}

#[test]
fn bnb_on_square_blocks_against_enumeration() {
    let stop = Stopper::new(None, &never);
    for seed in 0..12 {
        let n = 5 + (seed as usize) % 2;
        let keep = if seed % 3 == 0 { 1.0 } else { 0.7 };
        let p = random_square(n, seed, keep);
        let best = permutations(n)
            .iter()
            .filter_map(|perm| {
                let vars: Option<Vec<usize>> = (0..n)
                    .map(|i| (0..p.n_vars()).find(|&v| p.pair(v) == (i, perm[i])))
                    .collect();
                vars.map(|v| p.vertex_value(&v))
            })
            .fold(f64::INFINITY, f64::min);
        for reformulate in [0, 50] {
            // A weak incumbent (one start, no local search) so that the search has to work.
            let opts = BnbOptions {
                reformulate,
                fw: FwOptions {
                    n_starts: 1,
                    local_search: false,
                    max_iter: 1,
                    ..FwOptions::default()
                },
                ..BnbOptions::default()
            };
            let s = branch_and_bound(&p, &opts, &stop).unwrap();
            assert_eq!(s.status, Status::Optimal);
            assert!(p.is_vertex(&s.vars));
            assert!(
                (s.objective - best).abs() < 1e-9,
                "seed {seed}: {} vs {best}",
                s.objective
            );
            assert!(s.lower_bound <= best + 1e-9 && s.root_bound <= best + 1e-9);
        }
    }
}

/// Every exchange neighbour of `x` (the moves of the local search, built from their
/// definition): drop or add a pair (free blocks), replace the selected pairs in conflict with
/// an unselected one (any selected pair of the block when none conflicts and the cardinality
/// is fixed), swap the columns of two selected pairs.
fn neighbours(p: &QuadraticProblem, x: &[usize]) -> Vec<Vec<usize>> {
    let mut out = Vec::new();
    let sel = |v: usize| x.contains(&v);
    let find = |b: usize, i: usize, j: usize| p.block_vars(b).find(|&v| p.pair(v) == (i, j));
    for b in 0..p.n_blocks() {
        let free = p.block_k(b).is_none();
        let chosen: Vec<usize> = x.iter().copied().filter(|&v| p.block_of(v) == b).collect();
        for v in p.block_vars(b).filter(|&v| !sel(v)) {
            let (i, j) = p.pair(v);
            let clash: Vec<usize> = chosen
                .iter()
                .copied()
                .filter(|&a| p.pair(a).0 == i || p.pair(a).1 == j)
                .collect();
            let outs: Vec<Vec<usize>> = match (clash.len(), free) {
                (0, true) => vec![Vec::new()],
                (0, false) => chosen.iter().map(|&a| vec![a]).collect(),
                (1, _) => vec![clash.clone()],
                (_, true) => vec![clash.clone()],
                _ => Vec::new(),
            };
            for o in outs {
                let mut y: Vec<usize> = x.iter().copied().filter(|a| !o.contains(a)).collect();
                y.push(v);
                out.push(y);
            }
        }
        if free {
            for &a in &chosen {
                out.push(x.iter().copied().filter(|&w| w != a).collect());
            }
        }
        for &a in &chosen {
            for &c in &chosen {
                let ((r1, c1), (r2, c2)) = (p.pair(a), p.pair(c));
                if a < c {
                    if let (Some(a2), Some(b2)) = (find(b, r1, c2), find(b, r2, c1)) {
                        let mut y: Vec<usize> =
                            x.iter().copied().filter(|&w| w != a && w != c).collect();
                        y.push(a2);
                        y.push(b2);
                        out.push(y);
                    }
                }
            }
        }
    }
    out
}

#[test]
fn frank_wolfe_ends_at_an_exchange_local_optimum() {
    let stop = Stopper::new(None, &never);
    let mut rng = globalmatch_core::quadratic::Rng::new(11);
    for trial in 0..30 {
        let mut blocks = Vec::new();
        for b in 0..2 {
            let (n1, n2) = (3 + (trial + b) % 3, 5);
            let (mut rows, mut cols) = (Vec::new(), Vec::new());
            for i in 0..n1 {
                for j in 0..n2 {
                    if i == j || rng.uniform() < 0.5 {
                        rows.push(i);
                        cols.push(j);
                    }
                }
            }
            let constraint = match (trial + b) % 3 {
                0 => Constraint::Free,
                1 => Constraint::Exact(Some(2)),
                _ => Constraint::Rows,
            };
            blocks.push(Block {
                n_rows: n1,
                n_cols: n2,
                rows,
                cols,
                constraint,
            });
        }
        let n: usize = blocks.iter().map(|b| b.rows.len()).sum();
        let c: Vec<f64> = (0..n).map(|_| rng.uniform() * 2.0 - 1.5).collect();
        let mut q = Vec::new();
        for a in 0..n {
            for b in a..n {
                if rng.uniform() < 0.15 {
                    let v = rng.uniform() * 2.0 - 1.0;
                    q.push((a, b, v));
                    if a != b {
                        q.push((b, a, v));
                    }
                }
            }
        }
        let p = QuadraticProblem::new(blocks, c, &q).unwrap();
        let opts = FwOptions {
            n_starts: 3,
            seed: trial as u64,
            ..FwOptions::default()
        };
        let fw = frank_wolfe(&p, &opts, &stop).unwrap();
        assert!(p.is_vertex(&fw.vars));
        assert!((p.vertex_value(&fw.vars) - fw.value).abs() < 1e-9);
        for y in neighbours(&p, &fw.vars) {
            assert!(p.is_vertex(&y), "trial {trial}: bad neighbour {y:?}");
            let vy = p.vertex_value(&y);
            assert!(vy >= fw.value - 1e-9, "trial {trial}: {vy} < {}", fw.value);
        }
        // Deterministic: the same input gives the same output.
        assert_eq!(frank_wolfe(&p, &opts, &stop).unwrap(), fw);
    }
}
