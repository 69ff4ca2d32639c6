//! Unit tests of the QAP solver's parts against brute force: the tabu search's swap gains,
//! the bounds and optima of both searches, the dual-ascent form's invariants, the parallel
//! reduction, the location symmetries, and input validation.

use super::dual_ascent::{ascent, balance, mismatches, reduce_with, transfer, AscentWork, Sub};
use super::tabu::{robust_tabu, swap_delta};
use super::*;

fn no_interrupt() -> bool {
    false
}

/// A random instance with about a third zeros, asymmetric unless `sym`.
fn random(n: usize, rng: &mut Rng, sym: bool, integer: bool) -> (Vec<f64>, Vec<f64>) {
    let gen = |rng: &mut Rng| {
        let mut m = vec![0.0; n * n];
        for i in 0..n {
            for k in 0..n {
                if rng.uniform() > 0.35 {
                    let x = rng.uniform() * 10.0 - 2.0;
                    m[i * n + k] = if integer { x.round() } else { x };
                }
            }
        }
        if sym {
            for i in 0..n {
                for k in 0..i {
                    m[i * n + k] = m[k * n + i];
                }
            }
        }
        m
    };
    let a = gen(rng);
    let b = gen(rng);
    (a, b)
}

fn brute(n: usize, a: &[f64], b: &[f64]) -> f64 {
    fn rec(n: usize, a: &[f64], b: &[f64], p: &mut Vec<usize>, used: &mut [bool]) -> f64 {
        if p.len() == n {
            return qap_cost(n, a, b, p);
        }
        let mut best = f64::INFINITY;
        for j in 0..n {
            if !used[j] {
                used[j] = true;
                p.push(j);
                best = best.min(rec(n, a, b, p, used));
                p.pop();
                used[j] = false;
            }
        }
        best
    }
    rec(n, a, b, &mut Vec::new(), &mut vec![false; n])
}

#[test]
fn swap_gains_match_recomputation() {
    let mut rng = Rng::new(3);
    for n in 2..8 {
        let (a, b) = random(n, &mut rng, false, false);
        let p: Vec<usize> = (0..n).rev().collect();
        let base = qap_cost(n, &a, &b, &p);
        for r in 0..n {
            for s in r + 1..n {
                let mut q = p.clone();
                q.swap(r, s);
                let d = swap_delta(n, &a, &b, &p, r, s);
                assert!((base + d - qap_cost(n, &a, &b, &q)).abs() < 1e-9);
            }
        }
        // The tabu search's incremental gains keep its reported cost exact.
        let stop = Stopper::new(None, &no_interrupt);
        let mut q = p.clone();
        let c = robust_tabu(n, &a, &b, &mut q, 200, &mut rng, &stop);
        assert!((c - qap_cost(n, &a, &b, &q)).abs() < 1e-9);
    }
}

#[test]
fn bounds_and_optima_against_brute_force() {
    let mut rng = Rng::new(11);
    let stop = Stopper::new(None, &no_interrupt);
    for case in 0..60 {
        let n = 1 + case % 8;
        let (a, b) = random(n, &mut rng, case % 3 == 0, case % 2 == 0);
        let opt = brute(n, &a, &b);
        let tol = 1e-9 * opt.abs().max(1.0);
        for (tabu_starts, bound, ascent_depth, root_subgradient, node_subgradient) in [
            (0, QapBound::GilmoreLawler, None, 0, 0),
            (2, QapBound::GilmoreLawler, None, 0, 0),
            (0, QapBound::DualAscent, None, 150, 0),
            (2, QapBound::DualAscent, None, 0, 0),
            (0, QapBound::DualAscent, Some(usize::MAX), 150, 0),
            (0, QapBound::DualAscent, Some(usize::MAX), 300, 5),
            (0, QapBound::DualAscent, Some(1), 150, 0),
        ] {
            let opts = QapOptions {
                tabu_starts,
                tabu_iters: 20,
                bound,
                ascent_depth,
                root_subgradient,
                node_subgradient,
                ..QapOptions::default()
            };
            let s = solve_qap(n, &a, &b, &opts, &stop).unwrap();
            assert_eq!(s.status, Status::Optimal);
            assert!(s.root_bound <= opt + tol, "root bound above the optimum");
            assert!((s.objective - opt).abs() <= tol, "{} vs {opt}", s.objective);
            let p: Vec<usize> = s.vars.iter().enumerate().map(|(i, v)| v - i * n).collect();
            assert!((qap_cost(n, &a, &b, &p) - s.objective).abs() <= tol);
            // A node limit leaves a valid bound.
            let lim = QapOptions {
                tabu_starts: 0,
                bound,
                ascent_depth,
                root_subgradient,
                node_subgradient,
                limits: Limits {
                    node_limit: Some(2),
                    ..Limits::default()
                },
                ..QapOptions::default()
            };
            let s = solve_qap(n, &a, &b, &lim, &stop).unwrap();
            assert!(s.lower_bound <= opt + tol && s.objective >= opt - tol);
            if s.status == Status::Optimal {
                assert!((s.objective - opt).abs() <= tol);
            } else {
                assert_eq!(s.status, Status::NodeLimit);
            }
        }
    }
}

/// `k + sum lin x + sum r x x` of the form `s` at the permutation `p` of its facilities.
fn form_cost(s: &Sub, p: &[usize]) -> f64 {
    let m = s.fac.len();
    let mut c = s.k;
    for a in 0..m {
        c += s.lin[a * m + p[a]];
        for (cc, &d) in p.iter().enumerate() {
            if cc != a {
                c += s.r[(a * m + p[a]) * m * m + cc * m + d];
            }
        }
    }
    c
}

fn permutations(n: usize) -> Vec<Vec<usize>> {
    fn rec(n: usize, p: &mut Vec<usize>, out: &mut Vec<Vec<usize>>) {
        if p.len() == n {
            out.push(p.clone());
            return;
        }
        for j in 0..n {
            if !p.contains(&j) {
                p.push(j);
                rec(n, p, out);
                p.pop();
            }
        }
    }
    let mut out = Vec::new();
    rec(n, &mut Vec::new(), &mut out);
    out
}

#[test]
fn ascent_and_subgradient_keep_the_cost_and_bound_it() {
    // Every step (Hahn-Grant rounds, subgradient transfers, reductions on some pairs
    // only, a child) keeps k + lin + couplings equal to the QAP cost at every
    // permutation, and k (after a reduction) at most the optimum: zeros, asymmetric,
    // integer and real data.
    let mut rng = Rng::new(21);
    for case in 0..24 {
        let n = 2 + case % 5;
        let (a, b) = if case % 8 == 7 {
            (vec![0.0; n * n], vec![0.0; n * n])
        } else {
            random(n, &mut rng, case % 3 == 0, case % 2 == 0)
        };
        let perms = permutations(n);
        let opt = brute(n, &a, &b);
        let tol = 1e-8 * opt.abs().max(1.0);
        let mut s = Sub::root(n, &a, &b);
        let mut w = AscentWork::default();
        let check = |s: &Sub| {
            for p in &perms {
                assert!((form_cost(s, p) - qap_cost(n, &a, &b, p)).abs() <= tol);
            }
        };
        let mut best = f64::NEG_INFINITY;
        for round in 0..6 {
            let k = ascent(&mut s, round > 0, &mut w, f64::INFINITY);
            check(&s);
            assert!(k <= opt + tol, "dual ascent {k} above the optimum {opt}");
            best = best.max(k);
        }
        for step in 0..20 {
            let mis = mismatches(&s, &w);
            let t = 0.5 * (opt + 1.0 - s.k).max(0.0) / mis.len().max(1) as f64;
            transfer(&mut s, &mis, t);
            check(&s);
            // Some rounds reduce only the pairs cheaper than a limit.
            let limit = if step % 3 == 2 { 1.0 } else { f64::INFINITY };
            let k = ascent(&mut s, step % 4 == 3, &mut w, limit);
            check(&s);
            assert!(k <= opt + tol, "subgradient {k} above the optimum {opt}");
            best = best.max(k);
        }
        assert!(best <= opt + tol);
        if n >= 3 {
            let c = s.child(1, 2);
            for q in &permutations(n - 1) {
                // Facility 1 at location 2 (the root's numbering), the rest by q.
                let mut full = vec![0; n];
                full[1] = 2;
                for (x, &y) in q.iter().enumerate() {
                    full[c.fac[x]] = c.loc[y];
                }
                assert!((form_cost(&c, q) - qap_cost(n, &a, &b, &full)).abs() <= tol);
            }
        }
    }
}

#[test]
fn parallel_reduction_matches_sequential() {
    let mut rng = Rng::new(8);
    let n = 11;
    let (a, b) = random(n, &mut rng, false, false);
    let mut s1 = Sub::root(n, &a, &b);
    let mut w1 = AscentWork::default();
    let all = vec![true; n * n];
    reduce_with(&mut s1, &mut w1, &all, false);
    balance(&mut s1);
    let mut s2 = s1.clone();
    let mut w2 = AscentWork::default();
    let some: Vec<bool> = (0..n * n).map(|ab| ab % 3 != 1).collect();
    let k1 = reduce_with(&mut s1, &mut w1, &some, false);
    let k2 = reduce_with(&mut s2, &mut w2, &some, true);
    assert_eq!(k1.to_bits(), k2.to_bits());
    assert!(s1
        .r
        .iter()
        .zip(&s2.r)
        .all(|(x, y)| x.to_bits() == y.to_bits()));
    assert!(s1
        .lin
        .iter()
        .zip(&s2.lin)
        .all(|(x, y)| x.to_bits() == y.to_bits()));
    assert_eq!(w1.sigma, w2.sigma);
    // Same input, same output: the whole solve, twice, on a size reduced in parallel.
    let stop = Stopper::new(None, &no_interrupt);
    let o = QapOptions {
        ascent_depth: Some(usize::MAX),
        limits: Limits {
            node_limit: Some(40),
            ..Limits::default()
        },
        ..QapOptions::default()
    };
    let x = solve_qap(n, &a, &b, &o, &stop).unwrap();
    let y = solve_qap(n, &a, &b, &o, &stop).unwrap();
    assert_eq!(x.vars, y.vars);
    assert_eq!(x.lower_bound.to_bits(), y.lower_bound.to_bits());
    assert_eq!(x.root_bound.to_bits(), y.root_bound.to_bits());
    assert_eq!(x.nodes, y.nodes);
}

#[test]
fn symmetric_locations_against_brute_force() {
    // B: distances on a cycle (dihedral symmetry) or a 2 x 3 grid; A random, asymmetric.
    let mut rng = Rng::new(5);
    let stop = Stopper::new(None, &no_interrupt);
    for case in 0..12 {
        let n = 5 + case % 3;
        let (a, _) = random(n, &mut rng, false, case % 2 == 0);
        let mut b = vec![0.0; n * n];
        for u in 0..n {
            for v in 0..n {
                b[u * n + v] = if n == 6 && case % 2 == 1 {
                    ((u / 3).abs_diff(v / 3) + (u % 3).abs_diff(v % 3)) as f64
                } else {
                    u.abs_diff(v).min(n - u.abs_diff(v)) as f64
                };
            }
        }
        let orbits = location_orbits(n, &b, &[]).expect("symmetric");
        assert!(orbits.iter().enumerate().all(|(u, &o)| o <= u));
        let opt = brute(n, &a, &b);
        let s = solve_qap(n, &a, &b, &QapOptions::default(), &stop).unwrap();
        assert_eq!(s.status, Status::Optimal);
        assert!((s.objective - opt).abs() <= 1e-9 * opt.abs().max(1.0));
        for bound in [QapBound::DualAscent, QapBound::GilmoreLawler] {
            let opts = QapOptions {
                tabu_starts: 0,
                bound,
                ..QapOptions::default()
            };
            let s = solve_qap(n, &a, &b, &opts, &stop).unwrap();
            assert_eq!(s.status, Status::Optimal);
            assert!((s.objective - opt).abs() <= 1e-9 * opt.abs().max(1.0));
        }
    }
    // Symmetry in A only: the roles are swapped; the permutation is still p.
    for case in 0..4 {
        let n = 6;
        let (_, b) = random(n, &mut rng, false, case % 2 == 0);
        let mut a = vec![0.0; n * n];
        for u in 0..n {
            for v in 0..n {
                a[u * n + v] = u.abs_diff(v).min(n - u.abs_diff(v)) as f64;
            }
        }
        let opt = brute(n, &a, &b);
        let s = solve_qap(n, &a, &b, &QapOptions::default(), &stop).unwrap();
        assert_eq!(s.status, Status::Optimal);
        let p: Vec<usize> = s.vars.iter().enumerate().map(|(i, v)| v - i * n).collect();
        assert!((qap_cost(n, &a, &b, &p) - opt).abs() <= 1e-9 * opt.abs().max(1.0));
        assert!((s.objective - opt).abs() <= 1e-9 * opt.abs().max(1.0));
    }
    // No symmetry: a generic matrix.
    let (_, b) = random(7, &mut rng, false, false);
    assert!(location_orbits(7, &b, &[]).is_none());
}

#[test]
fn bad_input() {
    let stop = Stopper::new(None, &no_interrupt);
    let o = QapOptions::default();
    assert!(solve_qap(2, &[0.0; 4], &[0.0; 3], &o, &stop).is_err());
    assert!(solve_qap(1, &[f64::NAN], &[1.0], &o, &stop).is_err());
    let s = solve_qap(0, &[], &[], &o, &stop).unwrap();
    assert_eq!((s.objective, s.status), (0.0, Status::Optimal));
}
