//! Frank-Wolfe vertex descent on the concavified objective, with pair-exchange local search
//! and multi-start.
//!
//! At a vertex `x` the linearisation of `J_eps` is `g = 2 Q x + c + eps (1 - 2 x)`; the linear
//! assignment `y = argmin g^T y` over the polytope is a vertex, and because `J_eps` is concave,
//! `J(y) = J_eps(y) <= J_eps(x) + g^T (y - x) < J(x)` whenever `g^T y < g^T x`: each step moves
//! from vertex to vertex and strictly descends; it stops at a vertex that is a KKT point of
//! `J_eps`. Between Frank-Wolfe phases, a local search applies improving exchanges between
//! adjacent vertices (two matched pairs swap their columns; a matched pair moves to a free row
//! or column; in a free block a pair is added or removed) until none improves: passes over the
//! variables in order, each taking the best move that its variable takes part in, with
//! `h = c + 2 Q x` updated along the `Q` rows of the flipped pairs (a pass costs about the
//! support and `Q` entries it touches).
//! Starts: the vertex minimising the linear part at vertices (`c_i + Q_ii`), then vertices
//! minimising random linear costs drawn from the seeded generator.

use super::concave::{default_margin, diagonal_eps};
use super::problem::QuadraticProblem;
use crate::error::Result;
pub use crate::status::{Rng, Stopper};

/// Options of [`frank_wolfe`].
#[derive(Debug, Clone)]
pub struct FwOptions {
    /// Number of starts (at least 1).
    pub n_starts: usize,
    /// Largest number of Frank-Wolfe steps per start.
    pub max_iter: usize,
    /// Seed of the random starts.
    pub seed: u64,
    /// Concavification weights; `None`: diagonal dominance.
    pub eps: Option<Vec<f64>>,
    /// Run the exchange local search between Frank-Wolfe phases.
    pub local_search: bool,
}

impl Default for FwOptions {
    fn default() -> Self {
        FwOptions {
            n_starts: 8,
            max_iter: 1000,
            seed: 0,
            eps: None,
            local_search: true,
        }
    }
}

/// The best vertex found by [`frank_wolfe`].
#[derive(Debug, Clone, PartialEq)]
pub struct FwResult {
    /// Selected variables, increasing.
    pub vars: Vec<usize>,
    /// `J` at that vertex.
    pub value: f64,
    /// Linear solves run (Frank-Wolfe steps and starts).
    pub n_linear: usize,
    /// Starts completed.
    pub n_starts: usize,
}

/// Current vertex with `h = c + 2 Q x` maintained for exchange moves.
struct State<'p> {
    p: &'p QuadraticProblem,
    x: Vec<bool>,
    h: Vec<f64>,
    value: f64,
    /// Per block: selected variable of each row / column.
    row_var: Vec<Vec<Option<usize>>>,
    col_var: Vec<Vec<Option<usize>>>,
    count: Vec<usize>,
}

impl<'p> State<'p> {
    fn new(p: &'p QuadraticProblem, vars: &[usize]) -> Self {
        let mut s = State {
            p,
            x: vec![false; p.n_vars()],
            h: p.c.clone(),
            value: 0.0,
            row_var: p.blocks.iter().map(|b| vec![None; b.n_rows]).collect(),
            col_var: p.blocks.iter().map(|b| vec![None; b.n_cols]).collect(),
            count: vec![0; p.n_blocks()],
        };
        for &v in vars {
            s.flip(v, 1.0);
        }
        s.value = p.vertex_value(vars);
        s
    }

    fn flip(&mut self, v: usize, sign: f64) {
        let p = self.p;
        let b = p.var_block[v];
        let (i, j) = p.pair(v);
        if sign > 0.0 {
            self.x[v] = true;
            self.row_var[b][i] = Some(v);
            self.col_var[b][j] = Some(v);
            self.count[b] += 1;
        } else {
            self.x[v] = false;
            self.row_var[b][i] = None;
            self.col_var[b][j] = None;
            self.count[b] -= 1;
        }
        let (idx, val) = p.q_row(v);
        for (&j, &q) in idx.iter().zip(val) {
            self.h[j] += 2.0 * sign * q;
        }
    }

    /// Change of `J` when the selected variables `out` leave and the unselected `inn` enter:
    /// `h^T d + d^T Q d` for the move `d` (`h = c + 2 Q x`).
    fn delta(&self, out: &[usize], inn: &[usize]) -> f64 {
        let p = self.p;
        let mut d = 0.0;
        for &v in inn {
            d += self.h[v];
        }
        for &v in out {
            d -= self.h[v];
        }
        let sign = |t: usize| if t < out.len() { -1.0 } else { 1.0 };
        let moves = || out.iter().chain(inn).copied().enumerate();
        for (t, v) in moves() {
            d += p.q_entry(v, v);
            for (u, w) in moves().skip(t + 1) {
                d += 2.0 * sign(t) * sign(u) * p.q_entry(v, w);
            }
        }
        d
    }

    fn apply(&mut self, out: &[usize], inn: &[usize], delta: f64) {
        for &v in out {
            self.flip(v, -1.0);
        }
        for &v in inn {
            self.flip(v, 1.0);
        }
        self.value += delta;
    }

    fn vars(&self) -> Vec<usize> {
        (0..self.x.len()).filter(|&v| self.x[v]).collect()
    }

    /// One pass over the variables in order: for each, the best exchange move it takes part
    /// in is applied at once when it improves by more than `tol`. Moves: a selected pair
    /// swaps columns with the selected pair of another column of its row (both new pairs in
    /// the support); an unselected pair replaces the selected pair of its row or column (in a
    /// free block, the pairs of both), or, when its row and column are both free, is added
    /// (free block) or traded for any selected pair (fixed cardinality); in a free block a
    /// selected pair is dropped. A pass costs the support and `Q` entries it touches (about
    /// linear in the problem size), not the square of the number of pairs. Returns whether
    /// it moved.
    fn pass(&mut self, tol: f64) -> bool {
        let p = self.p;
        let mut moved = false;
        for b in 0..p.n_blocks() {
            let blk = &p.blocks[b];
            let off = p.offsets[b];
            let free = blk.k.is_none();
            for e in 0..blk.rows.len() {
                let v = off + e;
                let (i, j) = (blk.rows[e], blk.cols[e]);
                let mut best = Move::none(tol);
                if self.x[v] {
                    if free {
                        best.offer(self.delta(&[v], &[]), &[v], &[]);
                    }
                    let row = &blk.row_pairs[blk.row_start[i]..blk.row_start[i + 1]];
                    for &e2 in row {
                        let j2 = blk.cols[e2];
                        if j2 == j {
                            continue;
                        }
                        let Some(w) = self.col_var[b][j2] else {
                            continue;
                        };
                        let i2 = blk.rows[w - off];
                        let Some(&e3) = blk.index.get(&(i2, j)) else {
                            continue;
                        };
                        let (out, inn) = ([v, w], [off + e2, off + e3]);
                        best.offer(self.delta(&out, &inn), &out, &inn);
                    }
                } else {
                    match (self.row_var[b][i], self.col_var[b][j]) {
                        (None, None) if free => best.offer(self.delta(&[], &[v]), &[], &[v]),
                        (None, None) => {
                            for a in self.row_var[b].iter().flatten() {
                                best.offer(self.delta(&[*a], &[v]), &[*a], &[v]);
                            }
                        }
                        (Some(a), None) | (None, Some(a)) => {
                            best.offer(self.delta(&[a], &[v]), &[a], &[v]);
                        }
                        (Some(a), Some(c)) if free => {
                            best.offer(self.delta(&[a, c], &[v]), &[a, c], &[v]);
                        }
                        (Some(_), Some(_)) => {}
                    }
                }
                if best.d < -tol {
                    let (out, inn) = (
                        best.out[..best.n_out].to_vec(),
                        best.inn[..best.n_in].to_vec(),
                    );
                    self.apply(&out, &inn, best.d);
                    moved = true;
                }
            }
        }
        moved
    }
}

/// The best exchange move seen so far (at most two pairs leave and two enter).
struct Move {
    d: f64,
    out: [usize; 2],
    n_out: usize,
    inn: [usize; 2],
    n_in: usize,
}

impl Move {
    fn none(tol: f64) -> Self {
        Move {
            d: -tol,
            out: [0; 2],
            n_out: 0,
            inn: [0; 2],
            n_in: 0,
        }
    }

    fn offer(&mut self, d: f64, out: &[usize], inn: &[usize]) {
        if d < self.d {
            self.d = d;
            self.n_out = out.len();
            self.n_in = inn.len();
            self.out[..out.len()].copy_from_slice(out);
            self.inn[..inn.len()].copy_from_slice(inn);
        }
    }
}

/// Frank-Wolfe steps from `vars` until no linear step descends; returns the vertex and the
/// number of linear solves.
pub(crate) fn fw_descent(
    p: &QuadraticProblem,
    eps: &[f64],
    vars: Vec<usize>,
    max_iter: usize,
    tol: f64,
) -> Result<(Vec<usize>, f64, usize)> {
    let mut x = vars;
    let mut value = p.vertex_value(&x);
    let mut n_linear = 0;
    let mut g = vec![0.0; p.n_vars()];
    for _ in 0..max_iter {
        // The gradient of J_eps at the vertex x: c + eps (1 - 2 x) + 2 Q x, with Q x the sum
        // of the rows of the selected pairs (Q is symmetric): O(|x| row length), not O(nnz).
        for (i, gi) in g.iter_mut().enumerate() {
            *gi = p.c[i] + eps[i];
        }
        for &v in &x {
            g[v] -= 2.0 * eps[v];
            let (idx, val) = p.q_row(v);
            for (&j, &q) in idx.iter().zip(val) {
                g[j] += 2.0 * q;
            }
        }
        n_linear += 1;
        let Some(y) = p.linear_vertex(&g, None)? else {
            break;
        };
        let gx: f64 = x.iter().map(|&v| g[v]).sum();
        if y.value >= gx - tol {
            break;
        }
        let vy = p.vertex_value(&y.vars);
        if vy >= value - tol {
            break; // cannot happen for a concave J_eps, but rounding may say so
        }
        x = y.vars;
        value = vy;
    }
    Ok((x, value, n_linear))
}

/// Pair-exchange local search from `vars`; returns the local optimum and its value.
pub(crate) fn local_search(
    p: &QuadraticProblem,
    vars: &[usize],
    tol: f64,
    stop: &Stopper<'_>,
) -> (Vec<usize>, f64) {
    let mut s = State::new(p, vars);
    while s.pass(tol) {
        if stop.should_stop() {
            break;
        }
    }
    let v = s.vars();
    let value = p.vertex_value(&v);
    (v, value)
}

/// One start: alternate Frank-Wolfe descent and local search until neither improves.
pub(crate) fn descend(
    p: &QuadraticProblem,
    eps: &[f64],
    start: Vec<usize>,
    opts: &FwOptions,
    tol: f64,
    stop: &Stopper<'_>,
) -> Result<(Vec<usize>, f64, usize)> {
    let (mut x, mut value, mut n_linear) = fw_descent(p, eps, start, opts.max_iter, tol)?;
    if !opts.local_search {
        return Ok((x, value, n_linear));
    }
    loop {
        let (y, vy) = local_search(p, &x, tol, stop);
        if vy >= value - tol || stop.should_stop() {
            if vy < value {
                return Ok((y, vy, n_linear));
            }
            return Ok((x, value, n_linear));
        }
        let (z, vz, nl) = fw_descent(p, eps, y.clone(), opts.max_iter, tol)?;
        n_linear += nl;
        x = z;
        value = vz;
        if vz >= vy - tol {
            // Frank-Wolfe could not move: the exchange optimum is also a KKT point.
            return Ok((x, value, n_linear));
        }
    }
}

/// The start vertex number `s`: `s = 0` minimises `c_i + Q_ii`; later ones random costs.
pub(crate) fn start_vertex(p: &QuadraticProblem, s: usize, rng: &mut Rng) -> Result<Vec<usize>> {
    let w: Vec<f64> = if s == 0 {
        (0..p.n_vars()).map(|i| p.c[i] + p.q_entry(i, i)).collect()
    } else {
        (0..p.n_vars()).map(|_| rng.uniform() - 0.5).collect()
    };
    Ok(p.linear_vertex(&w, None)?
        .map(|v| v.vars)
        .unwrap_or_default())
}

/// Multi-start Frank-Wolfe vertex descent with local search (a heuristic: no certificate).
///
/// # Errors
/// Only internal errors of the linear solver.
pub fn frank_wolfe(p: &QuadraticProblem, opts: &FwOptions, stop: &Stopper<'_>) -> Result<FwResult> {
    let eps = match &opts.eps {
        Some(e) => e.clone(),
        None => diagonal_eps(p, default_margin(p)),
    };
    let tol = 1e-12 * p.scale * (1.0 + p.n_vars() as f64);
    let mut rng = Rng::new(opts.seed);
    let mut best: Option<(Vec<usize>, f64)> = None;
    let mut n_linear = 0;
    let mut n_done = 0;
    for s in 0..opts.n_starts.max(1) {
        if s > 0 && stop.should_stop() {
            break;
        }
        let start = start_vertex(p, s, &mut rng)?;
        n_linear += 1;
        let (x, value, nl) = descend(p, &eps, start, opts, tol, stop)?;
        n_linear += nl;
        n_done += 1;
        if best.as_ref().is_none_or(|b| value < b.1) {
            best = Some((x, value));
        }
    }
    let (vars, value) = best.unwrap_or_default();
    Ok(FwResult {
        vars,
        value,
        n_linear,
        n_starts: n_done,
    })
}
