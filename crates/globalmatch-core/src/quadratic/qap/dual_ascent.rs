//! The dual-ascent bound of the QAP (Hahn & Grant 1998 style) on the level-1 RLT form: a
//! node's subproblem held as `k + sum lin_ab x_ab + sum r_abcd x_ab x_cd` ([`Sub`]), the
//! rounds that move value into `k` (the bound) while keeping the cost at every permutation,
//! and the subgradient pieces (the twin mismatches and transfers) of the level-1 RLT
//! Lagrangian.

use super::branching::NONE;
use crate::quadratic::lap::Hungarian;

/// From this many free facilities on, the coupling matrices are reduced in parallel.
const PARALLEL_M: usize = 10;

/// A node's subproblem in the dual-ascent form: for the permutations `x` of its `m` free
/// facilities (`fac`) onto its free locations (`loc`), the cost is
/// `k + sum_ab lin_ab x_ab + sum_{ab, cd; a != c, b != d} r_abcd x_ab x_cd`,
/// equal to the QAP cost of the completion at every permutation. Every step below keeps that
/// equality, so the bound read off it is valid whatever the steps did before.
#[derive(Clone)]
pub(super) struct Sub {
    pub(super) fac: Vec<usize>,
    pub(super) loc: Vec<usize>,
    pub(super) k: f64,
    pub(super) lin: Vec<f64>,
    pub(super) r: Vec<f64>,
}

impl Sub {
    pub(super) fn root(n: usize, a: &[f64], b: &[f64]) -> Sub {
        let mut r = vec![0.0; n * n * n * n];
        let mut lin = vec![0.0; n * n];
        for i in 0..n {
            for j in 0..n {
                lin[i * n + j] = a[i * n + i] * b[j * n + j];
                let base = (i * n + j) * n * n;
                for k in (0..n).filter(|&k| k != i) {
                    let aik = a[i * n + k];
                    if aik == 0.0 {
                        continue;
                    }
                    for l in (0..n).filter(|&l| l != j) {
                        r[base + k * n + l] = aik * b[j * n + l];
                    }
                }
            }
        }
        Sub {
            fac: (0..n).collect(),
            loc: (0..n).collect(),
            k: 0.0,
            lin,
            r,
        }
    }

    /// The subproblem with free facility `x` placed at free location `y` (local indices).
    pub(super) fn child(&self, x: usize, y: usize) -> Sub {
        let m = self.fac.len();
        let m1 = m - 1;
        let keep = |skip: usize| (0..m).filter(move |&u| u != skip).enumerate();
        let mut lin = vec![0.0; m1 * m1];
        let mut r = vec![0.0; m1 * m1 * m1 * m1];
        for (a1, a) in keep(x) {
            for (b1, b) in keep(y) {
                let ab = a * m + b;
                lin[a1 * m1 + b1] = self.lin[ab]
                    + self.r[(x * m + y) * m * m + ab]
                    + self.r[ab * m * m + x * m + y];
                let src = &self.r[ab * m * m..(ab + 1) * m * m];
                let dst = &mut r[(a1 * m1 + b1) * m1 * m1..(a1 * m1 + b1 + 1) * m1 * m1];
                // Row c of the coupling matrix without its column y.
                for (c1, c) in keep(x) {
                    let (from, to) = (&src[c * m..(c + 1) * m], &mut dst[c1 * m1..(c1 + 1) * m1]);
                    to[..y].copy_from_slice(&from[..y]);
                    to[y..].copy_from_slice(&from[y + 1..]);
                }
            }
        }
        let drop = |v: &[usize], s: usize| {
            v.iter()
                .enumerate()
                .filter(|&(t, _)| t != s)
                .map(|(_, &u)| u)
                .collect()
        };
        Sub {
            fac: drop(&self.fac, x),
            loc: drop(&self.loc, y),
            k: self.k + self.lin[x * m + y],
            lin,
            r,
        }
    }
}

/// Scratch of [`ascent`].
#[derive(Default)]
pub(super) struct AscentWork {
    pub(super) hung: Hungarian,
    pub(super) sub: Vec<f64>,
    /// Row of each column of the last outer assignment (local, from 0).
    pub(super) assign: Vec<usize>,
    /// Per pair `ab` and facility `c != a`: the location of `c` in the last assignment of
    /// the coupling matrix of `ab` (`m x m x m`, local).
    pub(super) sigma: Vec<usize>,
    /// Location of each facility in the last outer assignment (local).
    pub(super) pi: Vec<usize>,
    /// The pairs taking part in the last round.
    pub(super) active: Vec<bool>,
}

/// Spreads the linear costs evenly over the rows of each pair's coupling matrix and balances
/// every coupling with its twin (`r_abcd`, `r_cdab` multiply the same product): the Hahn-Grant
/// transfer. Keeps the cost at every permutation.
pub(super) fn balance(s: &mut Sub) {
    let m = s.fac.len();
    let mm = m * m;
    if m < 2 {
        return;
    }
    let share = 1.0 / (m - 1) as f64;
    for a in 0..m {
        for b in 0..m {
            let ab = a * m + b;
            let delta = s.lin[ab] * share;
            s.lin[ab] = 0.0;
            if delta == 0.0 {
                continue;
            }
            let blk = &mut s.r[ab * mm..(ab + 1) * mm];
            for c in (0..m).filter(|&c| c != a) {
                for d in (0..m).filter(|&d| d != b) {
                    blk[c * m + d] += delta;
                }
            }
        }
    }
    for ab in 0..mm {
        for cd in ab + 1..mm {
            let (x, y) = (ab * mm + cd, cd * mm + ab);
            let h = 0.5 * (s.r[x] + s.r[y]);
            s.r[x] = h;
            s.r[y] = h;
        }
    }
}

/// Moves each pair's coupling-matrix assignment value into `lin` (leaving reduced couplings
/// `>= 0`) and the outer assignment's value into `k` (leaving reduced `lin >= 0`); records
/// both assignments in `w`. Returns the bound `k`.
fn reduce(s: &mut Sub, w: &mut AscentWork, active: &[bool]) -> f64 {
    let parallel = s.fac.len() >= PARALLEL_M;
    reduce_with(s, w, active, parallel)
}

/// [`reduce`], on the pairs in parallel or not (same result).
pub(super) fn reduce_with(s: &mut Sub, w: &mut AscentWork, active: &[bool], parallel: bool) -> f64 {
    let m = s.fac.len();
    let mm = m * m;
    w.sigma.clear();
    w.sigma.resize(mm * m, NONE);
    if m >= 2 {
        // The pairs of one facility are one task (their couplings are one contiguous slice):
        // each task writes only its own rows, so the result does not depend on the threads.
        let task = |a: usize,
                    r: &mut [f64],
                    lin: &mut [f64],
                    sigma: &mut [usize],
                    (hung, sub): &mut (Hungarian, Vec<f64>)| {
            let m1 = m - 1;
            let skip = |t: usize, o: usize| if t >= o { t + 1 } else { t };
            for b in 0..m {
                let blk = &mut r[b * mm..(b + 1) * mm];
                if !active[a * m + b] {
                    // Row minima only (a lower bound on the assignment value, O(m^2)).
                    let mut g = 0.0;
                    for c in (0..m).filter(|&c| c != a) {
                        let row = &mut blk[c * m..(c + 1) * m];
                        let lo = (0..m)
                            .filter(|&d| d != b)
                            .map(|d| row[d])
                            .fold(f64::INFINITY, f64::min);
                        for (d, x) in row.iter_mut().enumerate() {
                            if d != b {
                                *x -= lo;
                            }
                        }
                        g += lo;
                    }
                    lin[b] += g;
                    continue;
                }
                sub.clear();
                for c in (0..m).filter(|&c| c != a) {
                    let row = &blk[c * m..(c + 1) * m];
                    sub.extend_from_slice(&row[..b]);
                    sub.extend_from_slice(&row[b + 1..]);
                }
                let Some(g) = hung.solve_square(m1, sub) else {
                    continue;
                };
                let (u, v) = hung.duals();
                for (c1, c) in (0..m).filter(|&c| c != a).enumerate() {
                    let row = &mut blk[c * m..(c + 1) * m];
                    let uc = u[c1];
                    for (x, &vd) in row[..b].iter_mut().zip(&v[..b]) {
                        *x -= uc + vd;
                    }
                    for (x, &vd) in row[b + 1..].iter_mut().zip(&v[b..]) {
                        *x -= uc + vd;
                    }
                }
                for (d1, &c1) in hung.row_of_cols().iter().enumerate() {
                    sigma[b * m + skip(c1 - 1, a)] = skip(d1, b);
                }
                lin[b] += g;
            }
        };
        if parallel {
            use rayon::prelude::*;
            s.r.par_chunks_mut(m * mm)
                .zip(s.lin.par_chunks_mut(m))
                .zip(w.sigma.par_chunks_mut(m * m))
                .enumerate()
                .for_each_init(
                    || (Hungarian::default(), Vec::new()),
                    |scratch, (a, ((r, lin), sigma))| task(a, r, lin, sigma, scratch),
                );
        } else {
            let mut scratch = (std::mem::take(&mut w.hung), std::mem::take(&mut w.sub));
            for (a, ((r, lin), sigma)) in
                s.r.chunks_mut(m * mm)
                    .zip(s.lin.chunks_mut(m))
                    .zip(w.sigma.chunks_mut(m * m))
                    .enumerate()
            {
                task(a, r, lin, sigma, &mut scratch);
            }
            (w.hung, w.sub) = scratch;
        }
    }
    let h = w.hung.solve(m, m, &s.lin).unwrap_or(f64::INFINITY);
    let (u, v) = w.hung.duals();
    for (row, &ua) in s.lin.chunks_mut(m.max(1)).zip(u) {
        for (x, &vb) in row.iter_mut().zip(v) {
            *x -= ua + vb;
        }
    }
    w.assign.clear();
    w.assign.extend(w.hung.row_of_cols().iter().map(|&r| r - 1));
    w.pi.clear();
    w.pi.resize(m, NONE);
    for (col, &row) in w.assign.iter().enumerate() {
        w.pi[row] = col;
    }
    s.k += h;
    s.k
}

/// One round of Hahn-Grant dual ascent on `s`: optionally [`balance`], then [`reduce`].
/// Only the pairs whose linear cost is below `limit` take part (the others keep their
/// couplings and linear cost: a pair that costs at least the gap cannot be in a better
/// completion, its child is pruned without them).
pub(super) fn ascent(s: &mut Sub, spread: bool, w: &mut AscentWork, limit: f64) -> f64 {
    let mut active = std::mem::take(&mut w.active);
    active.clear();
    active.extend(s.lin.iter().map(|&l| l < limit));
    if spread {
        balance(s);
    }
    let k = reduce(s, w, &active);
    w.active = active;
    k
}

/// The couplings the last [`reduce`] selected (`r_abcd` with `pi(a) = b`, `sigma_ab(c) = d`)
/// whose twin `r_cdab` it did not select: the subgradient of the level-1 RLT Lagrangian
/// (the twin equalities dualised) at the current transfers is `+1` on these and `-1` on
/// their twins.
pub(super) fn mismatches(s: &Sub, w: &AscentWork) -> Vec<(usize, usize)> {
    let m = s.fac.len();
    let mut out = Vec::new();
    if w.pi.len() != m || w.sigma.len() != m * m * m {
        return out;
    }
    for a in 0..m {
        let b = w.pi[a];
        if b == NONE {
            continue;
        }
        let ab = a * m + b;
        for c in (0..m).filter(|&c| c != a) {
            let d = w.sigma[ab * m + c];
            if d == NONE {
                continue;
            }
            let cd = c * m + d;
            if w.pi[c] != d || w.sigma[cd * m + a] != b {
                out.push((ab, cd));
            }
        }
    }
    out
}

/// A subgradient step of size `t` on the twin transfers: each coupling in `mis` gains `t`,
/// its twin loses `t` (the cost at every permutation is kept: twins multiply the same
/// product).
pub(super) fn transfer(s: &mut Sub, mis: &[(usize, usize)], t: f64) {
    let mm = s.fac.len() * s.fac.len();
    for &(ab, cd) in mis {
        s.r[ab * mm + cd] += t;
        s.r[cd * mm + ab] -= t;
    }
}
