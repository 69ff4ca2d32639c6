//! Three views in a chain: matchings `P12` and `P23` coupled through the compound `P13 = P12 P23`
//! (paper Sec. 4.2), solved exactly by Lagrangian relaxation and branch-and-bound.
//!
//! Variables: the support pairs `e = (a, b)` of views 1-2 (`x_e`) and `f = (b, c)` of views 2-3
//! (`y_f`), each family a partial matching (no point used twice, any number of pairs). The
//! objective is
//!
//! `J(x, y) = sum_e c12_e x_e + sum_f c23_f y_f + sum_{(e, f)} t_ef x_e y_f`,
//!
//! where a triplet cost `t_ef` couples two pairs through the same point `b` of view 2: it is the
//! cost of the implied pair `(a, c)` of `P13 = P12 P23`. This is the quadratic problem of
//! [`QuadraticProblem`](super::QuadraticProblem) with two free blocks and `Q` between them, but
//! its structure allows a much stronger bound than Gilmore-Lawler.
//!
//! **Options.** Each point `b` of view 2 takes one *option* `(e or none, f or none)`, both pairs
//! through `b`. `J` is the sum of the option costs, and the constraints left are that no point
//! `a` of view 1 and no point `c` of view 3 is used twice. In these option variables the problem
//! is a 0-1 program whose LP relaxation is the three-index assignment LP: every product
//! `x_e y_f` is one variable, so the relaxation has no gap from linearisation.
//!
//! **Bound.** Relaxing the view-1 constraints with multipliers `mu_a >= 0` leaves, for each
//! `b`, the choice of `c` (or none) at cost `w_b(f) = min_e [cost_b(e, f) + mu_a(e)]`, under
//! the view-3 constraints only: a free bipartite assignment between views 2 and 3, solved
//! exactly by the crate's linear solver. Its value minus `sum_a mu_a` is a lower bound for any
//! `mu >= 0` (weak duality); since the assignment polytope is integral, its maximum over `mu`
//! is the LP bound. The multipliers are raised by projected subgradient steps (Polyak's step
//! towards the incumbent, halved when the bound stalls). When the relaxed solution uses every
//! point `a` at most once and every `a` with `mu_a > 0` exactly once, it is feasible and its
//! value equals the bound: the node is solved exactly.
//!
//! **Search.** Best-first branch-and-bound: a node fixes, for some points `a` of view 1, which
//! pair `a` takes (or that it stays unmatched); the branching point is the `a` most used by
//! the relaxed solution (else one whose multiplier is not complementary); the children, one
//! per pair of `a` and one leaving `a` unmatched, partition the node. Children start from their
//! parent's multipliers. Incumbents come from block-coordinate descent: given `y`, the best
//! `x` is a linear free assignment (each pair pays its triplet cost with the `y` pair through
//! its `b`), and vice versa; each step is exact and never increases `J`. It starts from both
//! pairwise optima and from every relaxed solution. The search stops when the smallest open
//! bound reaches the incumbent within the tolerance (status optimal) or at a limit.

use std::collections::BinaryHeap;

use super::bnb::{Limits, Status};
use super::frank_wolfe::Stopper;
use crate::assign::{self, Constraint, Options};
use crate::error::{Error, Result};
use crate::graph::CsrCost;
use crate::heap::min_first_order;

/// A trinocular (chained) problem; see the module documentation.
#[derive(Debug, Clone)]
pub struct TrinocularProblem {
    n: [usize; 3],
    pairs12: Vec<(usize, usize)>,
    c12: Vec<f64>,
    pairs23: Vec<(usize, usize)>,
    c23: Vec<f64>,
    /// Pairs `e` through each `b` (CSR by `b`), and the position of `e` in its `b`'s list.
    xb_start: Vec<usize>,
    xb: Vec<usize>,
    pos_x: Vec<usize>,
    /// Pairs `f` through each `b` (CSR by `b`), and the position of `f` in its `b`'s list.
    yb_start: Vec<usize>,
    yb: Vec<usize>,
    pos_y: Vec<usize>,
    /// Pairs `e` of each point `a` of view 1 (CSR by `a`).
    xa_start: Vec<usize>,
    xa: Vec<usize>,
    /// Triplet costs per `b`: a dense `nx_b x ny_b` table (0 where no triplet was given).
    t_start: Vec<usize>,
    t: Vec<f64>,
    n_triplets: usize,
}

fn csr_by(keys: impl Iterator<Item = usize> + Clone, n: usize) -> (Vec<usize>, Vec<usize>) {
    let mut start = vec![0usize; n + 1];
    for k in keys.clone() {
        start[k + 1] += 1;
    }
    for i in 0..n {
        start[i + 1] += start[i];
    }
    let mut fill = start.clone();
    let mut items = vec![0usize; start[n]];
    for (e, k) in keys.enumerate() {
        items[fill[k]] = e;
        fill[k] += 1;
    }
    (start, items)
}

fn check_pairs(
    pairs: &[(usize, usize)],
    costs: &[f64],
    shape: (usize, usize),
    arg: &'static str,
    cost_arg: &'static str,
) -> Result<()> {
    if pairs.len() != costs.len() {
        return Err(Error::invalid(
            cost_arg,
            format!(
                "must have one value per pair of `{arg}`: {} pairs, {} costs",
                pairs.len(),
                costs.len()
            ),
        ));
    }
    let mut seen = std::collections::HashSet::with_capacity(pairs.len());
    for (e, &(i, j)) in pairs.iter().enumerate() {
        if i >= shape.0 || j >= shape.1 {
            return Err(Error::invalid(
                arg,
                format!(
                    "pair {e} = ({i}, {j}) is out of range for {} x {} points",
                    shape.0, shape.1
                ),
            ));
        }
        if !seen.insert((i, j)) {
            return Err(Error::invalid(
                arg,
                format!("pair ({i}, {j}) appears twice"),
            ));
        }
    }
    if let Some(e) = costs.iter().position(|c| !c.is_finite()) {
        return Err(Error::invalid(
            cost_arg,
            format!("must be finite, got {} at pair {e}", costs[e]),
        ));
    }
    Ok(())
}

impl TrinocularProblem {
    /// Builds a problem on `n = [n1, n2, n3]` points.
    ///
    /// `pairs12` are the support pairs `(a, b)` of views 1-2 with costs `c12`, `pairs23` the
    /// pairs `(b, c)` of views 2-3 with costs `c23`, and `triplets` the couplings `(e, f, t)`:
    /// pair `e` of `pairs12` and pair `f` of `pairs23`, through the same `b`, cost `t` when
    /// both are selected.
    ///
    /// # Errors
    /// [`Error::InvalidInput`] for pairs out of range or repeated, lengths that differ,
    /// non-finite costs, a triplet whose pairs do not share their view-2 point, or a repeated
    /// triplet.
    pub fn new(
        n: [usize; 3],
        pairs12: Vec<(usize, usize)>,
        c12: Vec<f64>,
        pairs23: Vec<(usize, usize)>,
        c23: Vec<f64>,
        triplets: &[(usize, usize, f64)],
    ) -> Result<Self> {
        check_pairs(&pairs12, &c12, (n[0], n[1]), "pairs12", "cost12")?;
        check_pairs(&pairs23, &c23, (n[1], n[2]), "pairs23", "cost23")?;
        let (xb_start, xb) = csr_by(pairs12.iter().map(|p| p.1), n[1]);
        let (yb_start, yb) = csr_by(pairs23.iter().map(|p| p.0), n[1]);
        let (xa_start, xa) = csr_by(pairs12.iter().map(|p| p.0), n[0]);
        let mut pos_x = vec![0usize; pairs12.len()];
        let mut pos_y = vec![0usize; pairs23.len()];
        let mut t_start = vec![0usize; n[1] + 1];
        for b in 0..n[1] {
            for (k, &e) in xb[xb_start[b]..xb_start[b + 1]].iter().enumerate() {
                pos_x[e] = k;
            }
            for (k, &f) in yb[yb_start[b]..yb_start[b + 1]].iter().enumerate() {
                pos_y[f] = k;
            }
            let nx = xb_start[b + 1] - xb_start[b];
            let ny = yb_start[b + 1] - yb_start[b];
            t_start[b + 1] = t_start[b] + nx * ny;
        }
        let mut t = vec![0.0; t_start[n[1]]];
        let mut given = vec![false; t.len()];
        for (k, &(e, f, v)) in triplets.iter().enumerate() {
            if e >= pairs12.len() || f >= pairs23.len() {
                return Err(Error::invalid(
                    "triplets",
                    format!(
                        "triplet {k} = ({e}, {f}) is out of range for {} pairs12 and {} pairs23",
                        pairs12.len(),
                        pairs23.len()
                    ),
                ));
            }
            let b = pairs12[e].1;
            if pairs23[f].0 != b {
                return Err(Error::invalid(
                    "triplets",
                    format!(
                        "triplet {k} couples pair12 {e} = {:?} with pair23 {f} = {:?}: they must \
                         share their view-2 point",
                        pairs12[e], pairs23[f]
                    ),
                ));
            }
            if !v.is_finite() {
                return Err(Error::invalid(
                    "triplet_cost",
                    format!("must be finite, got {v} at triplet {k}"),
                ));
            }
            let ny = yb_start[b + 1] - yb_start[b];
            let slot = t_start[b] + pos_x[e] * ny + pos_y[f];
            if given[slot] {
                return Err(Error::invalid(
                    "triplets",
                    format!("triplet ({e}, {f}) appears twice"),
                ));
            }
            given[slot] = true;
            t[slot] = v;
        }
        Ok(TrinocularProblem {
            n,
            pairs12,
            c12,
            pairs23,
            c23,
            xb_start,
            xb,
            pos_x,
            yb_start,
            yb,
            pos_y,
            xa_start,
            xa,
            t_start,
            t,
            n_triplets: triplets.len(),
        })
    }

    /// Point counts of the three views.
    pub fn n_points(&self) -> [usize; 3] {
        self.n
    }

    /// Number of pairs of views 1-2 and of views 2-3.
    pub fn n_pairs(&self) -> (usize, usize) {
        (self.pairs12.len(), self.pairs23.len())
    }

    /// Number of triplet couplings given.
    pub fn n_triplets(&self) -> usize {
        self.n_triplets
    }

    fn xs(&self, b: usize) -> &[usize] {
        &self.xb[self.xb_start[b]..self.xb_start[b + 1]]
    }

    fn ys(&self, b: usize) -> &[usize] {
        &self.yb[self.yb_start[b]..self.yb_start[b + 1]]
    }

    /// Triplet cost of pairs `e` and `f` (through the same `b`).
    fn triplet(&self, e: usize, f: usize) -> f64 {
        let b = self.pairs12[e].1;
        let ny = self.yb_start[b + 1] - self.yb_start[b];
        self.t[self.t_start[b] + self.pos_x[e] * ny + self.pos_y[f]]
    }

    /// `J` at the selection `x` (pairs of views 1-2) and `y` (pairs of views 2-3). Pairs are not
    /// checked for conflicts; see [`TrinocularProblem::is_feasible`].
    pub fn value(&self, x: &[usize], y: &[usize]) -> f64 {
        let mut y_of_b = vec![usize::MAX; self.n[1]];
        for &f in y {
            y_of_b[self.pairs23[f].0] = f;
        }
        let mut total: f64 = x.iter().map(|&e| self.c12[e]).sum::<f64>()
            + y.iter().map(|&f| self.c23[f]).sum::<f64>();
        for &e in x {
            let f = y_of_b[self.pairs12[e].1];
            if f != usize::MAX {
                total += self.triplet(e, f);
            }
        }
        total
    }

    /// Whether `x` and `y` are partial matchings (indices in range, no point used twice).
    pub fn is_feasible(&self, x: &[usize], y: &[usize]) -> bool {
        let mut used = [
            vec![false; self.n[0]],
            vec![false; self.n[1]],
            vec![false; self.n[1]],
            vec![false; self.n[2]],
        ];
        for &e in x {
            let Some(&(a, b)) = self.pairs12.get(e) else {
                return false;
            };
            if std::mem::replace(&mut used[0][a], true) || std::mem::replace(&mut used[1][b], true)
            {
                return false;
            }
        }
        for &f in y {
            let Some(&(b, c)) = self.pairs23.get(f) else {
                return false;
            };
            if std::mem::replace(&mut used[2][b], true) || std::mem::replace(&mut used[3][c], true)
            {
                return false;
            }
        }
        true
    }

    /// The best `x` for a fixed `y` (`y_of_b[b]`: the pair `f` through `b`, or `usize::MAX`).
    fn best_x(&self, y_of_b: &[usize]) -> Result<Vec<usize>> {
        let partner = |e: usize| y_of_b[self.pairs12[e].1];
        let by_row = |a: usize| &self.xa[self.xa_start[a]..self.xa_start[a + 1]];
        best_side(
            &self.pairs12,
            &self.c12,
            [self.n[0], self.n[1]],
            by_row,
            |e| {
                let f = partner(e);
                (f != usize::MAX).then(|| self.triplet(e, f))
            },
        )
    }

    /// The best `y` for a fixed `x` (`x_of_b[b]`: the pair `e` through `b`, or `usize::MAX`).
    fn best_y(&self, x_of_b: &[usize]) -> Result<Vec<usize>> {
        let partner = |f: usize| x_of_b[self.pairs23[f].0];
        best_side(
            &self.pairs23,
            &self.c23,
            [self.n[1], self.n[2]],
            |b| self.ys(b),
            |f| {
                let e = partner(f);
                (e != usize::MAX).then(|| self.triplet(e, f))
            },
        )
    }

    /// Block-coordinate descent from `y`: alternately the exact best `x` given `y` and the
    /// best `y` given `x`, until `J` stops decreasing. Returns `(x, y, J)`.
    fn descend(&self, y: Vec<usize>) -> Result<(Vec<usize>, Vec<usize>, f64)> {
        let mut y = y;
        let mut best: Option<(Vec<usize>, Vec<usize>, f64)> = None;
        for _ in 0..100 {
            let mut y_of_b = vec![usize::MAX; self.n[1]];
            for &f in &y {
                y_of_b[self.pairs23[f].0] = f;
            }
            let x = self.best_x(&y_of_b)?;
            let mut x_of_b = vec![usize::MAX; self.n[1]];
            for &e in &x {
                x_of_b[self.pairs12[e].1] = e;
            }
            let y_new = self.best_y(&x_of_b)?;
            let value = self.value(&x, &y_new);
            let improved = best
                .as_ref()
                .is_none_or(|b| value < b.2 - 1e-12 * b.2.abs().max(1.0));
            if !improved {
                break;
            }
            y = y_new.clone();
            best = Some((x, y_new, value));
        }
        Ok(best.unwrap_or_else(|| (Vec::new(), Vec::new(), 0.0)))
    }
}

/// The best matching of one side (`pairs` with `costs`, on `shape` points) when each pair also
/// pays its triplet cost with the fixed other side (`coupled(pair)`, `None` without a
/// partner); `by_row(row)` lists the pairs of a row. Returns the selected pairs, increasing.
fn best_side<'a>(
    pairs: &[(usize, usize)],
    costs: &[f64],
    shape: [usize; 2],
    by_row: impl Fn(usize) -> &'a [usize],
    coupled: impl Fn(usize) -> Option<f64>,
) -> Result<Vec<usize>> {
    let triplets: Vec<(usize, usize, f64)> = pairs
        .iter()
        .enumerate()
        .map(|(e, &(i, j))| (i, j, costs[e] + coupled(e).unwrap_or(0.0)))
        .filter(|t| t.2 < 0.0) // never selected in a free minimisation
        .collect();
    let (sol, _) = free_assignment(shape[0], shape[1], &triplets)?;
    let mut chosen: Vec<usize> = sol
        .into_iter()
        .filter_map(|(i, j)| by_row(i).iter().copied().find(|&e| pairs[e].1 == j))
        .collect();
    chosen.sort_unstable();
    Ok(chosen)
}

/// Minimum-cost matching of any size on the given (row, col, cost) triplets, and its cost
/// (the linear solver's free mode without the curve: one row at a time, each row with a
/// private zero-cost column that leaves it unmatched).
fn free_assignment(
    n_rows: usize,
    n_cols: usize,
    triplets: &[(usize, usize, f64)],
) -> Result<(Vec<(usize, usize)>, f64)> {
    if triplets.is_empty() {
        return Ok((Vec::new(), 0.0));
    }
    let g = CsrCost::from_triplets(n_rows, n_cols, triplets)?;
    let a = assign::solve(
        &g,
        &Options {
            constraint: Constraint::Free,
            maximize: false,
            curve: false,
        },
    )?;
    Ok((a.row_ind.into_iter().zip(a.col_ind).collect(), a.cost))
}

/// Options of [`solve_trinocular`].
#[derive(Debug, Clone)]
pub struct TrinocularOptions {
    /// Time and node limits and the optimality tolerance (default `1e-6`).
    pub limits: Limits,
    /// Subgradient steps at the root.
    pub root_iterations: usize,
    /// Subgradient steps at every other node.
    pub node_iterations: usize,
}

impl Default for TrinocularOptions {
    fn default() -> Self {
        TrinocularOptions {
            limits: Limits {
                tol: 1e-6,
                ..Limits::default()
            },
            root_iterations: 3000,
            node_iterations: 300,
        }
    }
}

/// The result of [`solve_trinocular`].
#[derive(Debug, Clone, PartialEq)]
pub struct TrinocularSolution {
    /// Selected pairs of views 1-2 (indices into `pairs12`), increasing.
    pub x: Vec<usize>,
    /// Selected pairs of views 2-3 (indices into `pairs23`), increasing.
    pub y: Vec<usize>,
    /// `J` at the selection.
    pub objective: f64,
    /// A proven lower bound on the global minimum.
    pub lower_bound: f64,
    /// How the solve ended.
    pub status: Status,
    /// Nodes bounded.
    pub nodes: usize,
    /// The Lagrangian bound at the root.
    pub root_bound: f64,
    /// Subgradient steps (relaxed assignments solved) over all nodes.
    pub iterations: usize,
    /// Seconds spent.
    pub seconds: f64,
}

/// A branching decision: point `a` takes pair `e`, or stays unmatched.
#[derive(Debug, Clone, Copy)]
enum Decision {
    Force(usize),
    Unmatched(usize),
}

/// The restrictions of a node.
struct NodeState {
    allowed: Vec<bool>,
    /// The pair forced through each `b`, or `usize::MAX`.
    forced_b: Vec<usize>,
    /// Points of view 1 whose use is decided (no multiplier).
    fixed_a: Vec<bool>,
}

impl NodeState {
    fn new(p: &TrinocularProblem, decisions: &[Decision]) -> Self {
        let mut s = NodeState {
            allowed: vec![true; p.pairs12.len()],
            forced_b: vec![usize::MAX; p.n[1]],
            fixed_a: vec![false; p.n[0]],
        };
        for &d in decisions {
            match d {
                Decision::Force(e) => {
                    let (a, b) = p.pairs12[e];
                    for &e2 in &p.xa[p.xa_start[a]..p.xa_start[a + 1]] {
                        s.allowed[e2] = e2 == e;
                    }
                    for &e2 in p.xs(b) {
                        s.allowed[e2] = e2 == e;
                    }
                    s.forced_b[b] = e;
                    s.fixed_a[a] = true;
                }
                Decision::Unmatched(a) => {
                    for &e2 in &p.xa[p.xa_start[a]..p.xa_start[a + 1]] {
                        s.allowed[e2] = false;
                    }
                    s.fixed_a[a] = true;
                }
            }
        }
        // A point with no allowed pair is decided too.
        for a in 0..p.n[0] {
            if !p.xa[p.xa_start[a]..p.xa_start[a + 1]]
                .iter()
                .any(|&e| s.allowed[e])
            {
                s.fixed_a[a] = true;
            }
        }
        s
    }
}

/// The relaxed (Lagrangian) solution at some multipliers.
struct Relaxed {
    value: f64,
    /// Chosen pairs (the option of each `b`).
    x: Vec<usize>,
    y: Vec<usize>,
    /// Projected subgradient.
    g: Vec<f64>,
}

struct Scratch {
    w: Vec<f64>,
    arg: Vec<usize>,
    c23b: Vec<f64>,
    edges: Vec<(usize, usize, f64)>,
    /// The best pair `e` (or `usize::MAX`) to go with each pair `f`.
    e_of_f: Vec<usize>,
    /// The best pair `e` (or `usize::MAX`) of each `b` without a pair `f`.
    e_alone: Vec<usize>,
}

impl Scratch {
    fn new(p: &TrinocularProblem) -> Self {
        Scratch {
            w: Vec::new(),
            arg: Vec::new(),
            c23b: Vec::new(),
            edges: Vec::new(),
            e_of_f: vec![usize::MAX; p.pairs23.len()],
            e_alone: vec![usize::MAX; p.n[1]],
        }
    }
}

impl TrinocularProblem {
    /// Solves the Lagrangian subproblem of `state` at `mu`.
    fn relax(&self, state: &NodeState, mu: &[f64], s: &mut Scratch) -> Result<Relaxed> {
        let mut value = 0.0;
        s.edges.clear();
        for b in 0..self.n[1] {
            let xs = self.xs(b);
            let ys = self.ys(b);
            let ny = ys.len();
            let forced = state.forced_b[b];
            let tb = &self.t[self.t_start[b]..self.t_start[b + 1]];
            // w[jy], jy < ny: the best option with pair ys[jy]; w[ny]: without a pair of
            // views 2-3. Ties keep "no pair of views 1-2", then the first pair.
            let none = if forced == usize::MAX {
                0.0
            } else {
                f64::INFINITY
            };
            s.w.clear();
            s.w.extend(ys.iter().map(|&f| none + self.c23[f]));
            s.w.push(none);
            s.arg.clear();
            s.arg.resize(ny + 1, usize::MAX);
            s.c23b.clear();
            s.c23b.extend(ys.iter().map(|&f| self.c23[f]));
            for (ix, &e) in xs.iter().enumerate() {
                if !state.allowed[e] {
                    continue;
                }
                let ce = self.c12[e] + mu[self.pairs12[e].0];
                let row = &tb[ix * ny..(ix + 1) * ny];
                for (jy, (&c23, &t)) in s.c23b.iter().zip(row).enumerate() {
                    let v = ce + c23 + t;
                    if v < s.w[jy] {
                        s.w[jy] = v;
                        s.arg[jy] = e;
                    }
                }
                if ce < s.w[ny] {
                    s.w[ny] = ce;
                    s.arg[ny] = e;
                }
            }
            let base = s.w[ny];
            value += base;
            s.e_alone[b] = s.arg[ny];
            for (jy, &f) in ys.iter().enumerate() {
                s.e_of_f[f] = s.arg[jy];
                let d = s.w[jy] - base;
                if d < 0.0 {
                    s.edges.push((b, self.pairs23[f].1, d));
                }
            }
        }
        let (matched, cost) = free_assignment(self.n[1], self.n[2], &s.edges)?;
        value += cost;
        let mut y_of_b = vec![usize::MAX; self.n[1]];
        for &(b, c) in &matched {
            if let Some(&f) = self.ys(b).iter().find(|&&f| self.pairs23[f].1 == c) {
                y_of_b[b] = f;
            }
        }
        let mut x = Vec::new();
        let mut y = Vec::new();
        for (b, &f) in y_of_b.iter().enumerate() {
            let e = if f == usize::MAX {
                s.e_alone[b]
            } else {
                y.push(f);
                s.e_of_f[f]
            };
            if e != usize::MAX {
                x.push(e);
            }
        }
        let mut uses = vec![0.0f64; self.n[0]];
        for &e in &x {
            uses[self.pairs12[e].0] += 1.0;
        }
        let mut g = vec![0.0; self.n[0]];
        for a in 0..self.n[0] {
            if state.fixed_a[a] {
                continue;
            }
            value -= mu[a];
            let d = uses[a] - 1.0;
            g[a] = if mu[a] <= 0.0 && d < 0.0 { 0.0 } else { d };
        }
        x.sort_unstable();
        y.sort_unstable();
        Ok(Relaxed { value, x, y, g })
    }
}

/// Smallest subgradient step factor below the root (the search branches once steps are
/// this small).
const MIN_THETA: f64 = 1e-2;

/// An open node: the bound of its parent (or its own), its decisions and warm-start multipliers.
struct Node {
    bound: f64,
    seq: u64,
    decisions: Vec<Decision>,
    mu: Vec<f64>,
}

min_first_order!(Node, bound, seq);

/// The outcome of bounding one node.
struct NodeBound {
    bound: f64,
    mu: Vec<f64>,
    relaxed: Relaxed,
    /// The relaxed solution is feasible and its value equals the bound.
    exact: bool,
}

/// The incumbent and the search counters.
struct Search<'p> {
    p: &'p TrinocularProblem,
    best: (Vec<usize>, Vec<usize>, f64),
    iterations: usize,
}

impl Search<'_> {
    fn tol(&self, tol: f64) -> f64 {
        tol * self.best.2.abs().max(1.0)
    }

    fn offer(&mut self, x: Vec<usize>, y: Vec<usize>, value: f64) {
        if value < self.best.2 {
            self.best = (x, y, value);
        }
    }

    /// Improves the incumbent by block-coordinate descent from `y`.
    fn improve(&mut self, y: Vec<usize>) -> Result<()> {
        let (x, y, v) = self.p.descend(y)?;
        self.offer(x, y, v);
        Ok(())
    }

    /// Improves the incumbent from a relaxed solution: descent from its `y`, and from its `x`
    /// repaired (a point of view 1 used by several pairs keeps the cheapest one with the `y`
    /// pair through its `b`).
    fn improve_relaxed(&mut self, r: &Relaxed) -> Result<()> {
        let p = self.p;
        self.improve(r.y.clone())?;
        let mut y_of_b = vec![usize::MAX; p.n[1]];
        for &f in &r.y {
            y_of_b[p.pairs23[f].0] = f;
        }
        let mut keep = vec![usize::MAX; p.n[0]];
        let mut keep_cost = vec![f64::INFINITY; p.n[0]];
        for &e in &r.x {
            let (a, b) = p.pairs12[e];
            let f = y_of_b[b];
            let w = p.c12[e]
                + if f == usize::MAX {
                    0.0
                } else {
                    p.triplet(e, f)
                };
            if w < keep_cost[a] {
                keep_cost[a] = w;
                keep[a] = e;
            }
        }
        let mut x_of_b = vec![usize::MAX; p.n[1]];
        for &e in keep.iter().filter(|&&e| e != usize::MAX) {
            x_of_b[p.pairs12[e].1] = e;
        }
        let y = p.best_y(&x_of_b)?;
        self.improve(y)
    }

    /// Projected subgradient ascent on the node's Lagrangian bound, from `mu`.
    fn bound(
        &mut self,
        state: &NodeState,
        mut mu: Vec<f64>,
        root: bool,
        opts: &TrinocularOptions,
        s: &mut Scratch,
        stop: &Stopper<'_>,
    ) -> Result<NodeBound> {
        for (m, &fixed) in mu.iter_mut().zip(&state.fixed_a) {
            if fixed {
                *m = 0.0;
            }
        }
        let mut best: Option<NodeBound> = None;
        let mut theta = 1.0;
        // Below the root, children start from their parent's multipliers: a stalled bound is
        // branched on sooner.
        let (iterations, min_theta) = if root {
            (opts.root_iterations, 1e-6)
        } else {
            (opts.node_iterations, MIN_THETA)
        };
        let mut stall = 0;
        for it in 0..iterations.max(1) {
            let r = self.p.relax(state, &mu, s)?;
            self.iterations += 1;
            let norm2: f64 = r.g.iter().map(|g| g * g).sum();
            let improved = best
                .as_ref()
                .is_none_or(|b| r.value > b.bound + 1e-12 * b.bound.abs().max(1.0));
            if norm2 == 0.0 {
                // Feasible and complementary: the relaxed solution is the node's optimum.
                let value = self.p.value(&r.x, &r.y);
                self.offer(r.x.clone(), r.y.clone(), value);
                return Ok(NodeBound {
                    bound: r.value,
                    mu,
                    relaxed: r,
                    exact: true,
                });
            }
            if it % 25 == 0 {
                self.improve_relaxed(&r)?;
            }
            let target = self.best.2;
            let step = theta * (target - r.value).max(self.tol(opts.limits.tol)) / norm2;
            let next: Vec<f64> = mu
                .iter()
                .zip(&r.g)
                .map(|(m, g)| (m + step * g).max(0.0))
                .collect();
            if improved {
                stall = 0;
                best = Some(NodeBound {
                    bound: r.value,
                    mu: mu.clone(),
                    relaxed: r,
                    exact: false,
                });
            } else {
                stall += 1;
                if stall >= 20 {
                    theta *= 0.5;
                    stall = 0;
                }
            }
            let closed = best
                .as_ref()
                .is_some_and(|b| b.bound >= self.best.2 - self.tol(opts.limits.tol));
            if closed || theta < min_theta || stop.should_stop() {
                break;
            }
            mu = next;
        }
        // `best` is set after the first iteration.
        best.ok_or_else(|| Error::internal("trinocular", "no subgradient step was taken"))
    }
}

/// Chooses the point `a` to branch on: the most used by the relaxed solution, else the one
/// with the largest multiplier among the unused.
fn branch_point(p: &TrinocularProblem, nb: &NodeBound, state: &NodeState) -> Option<usize> {
    let mut uses = vec![0usize; p.n[0]];
    for &e in &nb.relaxed.x {
        uses[p.pairs12[e].0] += 1;
    }
    let over = (0..p.n[0])
        .filter(|&a| !state.fixed_a[a] && uses[a] >= 2)
        .max_by_key(|&a| (uses[a], std::cmp::Reverse(a)));
    if over.is_some() {
        return over;
    }
    (0..p.n[0])
        .filter(|&a| !state.fixed_a[a] && uses[a] == 0 && nb.mu[a] > 0.0)
        .max_by(|&a, &b| nb.mu[a].total_cmp(&nb.mu[b]).then(b.cmp(&a)))
}

/// Solves a trinocular problem to proven optimality (or to a limit).
///
/// # Errors
/// Only internal errors of the linear solver.
pub fn solve_trinocular(
    p: &TrinocularProblem,
    opts: &TrinocularOptions,
    stop: &Stopper<'_>,
) -> Result<TrinocularSolution> {
    let mut search = Search {
        p,
        best: (Vec::new(), Vec::new(), 0.0),
        iterations: 0,
    };
    // Starting incumbents: descent from the pairwise optimum of either side.
    search.improve(Vec::new())?;
    let x0 = p.best_x(&vec![usize::MAX; p.n[1]])?;
    let mut x_of_b = vec![usize::MAX; p.n[1]];
    for &e in &x0 {
        x_of_b[p.pairs12[e].1] = e;
    }
    search.improve(p.best_y(&vec![usize::MAX; p.n[1]])?)?;
    search.improve(p.best_y(&x_of_b)?)?;

    let mut s = Scratch::new(p);
    let mut heap = BinaryHeap::new();
    let mut seq = 0u64;
    heap.push(Node {
        bound: f64::NEG_INFINITY,
        seq,
        decisions: Vec::new(),
        mu: vec![0.0; p.n[0]],
    });
    let mut nodes = 0usize;
    let mut root_bound = f64::NEG_INFINITY;
    let mut status = Status::Optimal;
    let lower_bound;
    loop {
        let Some(node) = heap.pop() else {
            lower_bound = search.best.2;
            break;
        };
        if node.bound >= search.best.2 - search.tol(opts.limits.tol) {
            lower_bound = node.bound.min(search.best.2);
            break;
        }
        let limit = stop.stop_status().or_else(|| {
            opts.limits
                .nodes_reached(nodes)
                .then_some(Status::NodeLimit)
        });
        if let Some(st) = limit {
            status = st;
            lower_bound = node.bound;
            break;
        }
        let state = NodeState::new(p, &node.decisions);
        let nb = search.bound(&state, node.mu, nodes == 0, opts, &mut s, stop)?;
        let bound = nb.bound.max(node.bound);
        if nodes == 0 {
            root_bound = bound;
        }
        nodes += 1;
        search.improve_relaxed(&nb.relaxed)?;
        if nb.exact || bound >= search.best.2 - search.tol(opts.limits.tol) {
            continue;
        }
        // A relaxed solution that is not exact uses some point twice, or leaves one with a
        // positive multiplier unused: there is always a point to branch on.
        let a = branch_point(p, &nb, &state)
            .ok_or_else(|| Error::internal("trinocular", "no branching point at an open node"))?;
        let pairs = &p.xa[p.xa_start[a]..p.xa_start[a + 1]];
        let mut children: Vec<Decision> = pairs
            .iter()
            .filter(|&&e| state.allowed[e])
            .map(|&e| Decision::Force(e))
            .collect();
        children.push(Decision::Unmatched(a));
        for d in children {
            let mut decisions = node.decisions.clone();
            decisions.push(d);
            seq += 1;
            heap.push(Node {
                bound,
                seq,
                decisions,
                mu: nb.mu.clone(),
            });
        }
    }
    let (x, y, objective) = search.best;
    let lower_bound = lower_bound.min(objective);
    Ok(TrinocularSolution {
        x,
        y,
        objective,
        lower_bound,
        status,
        nodes,
        root_bound,
        iterations: search.iterations,
        seconds: stop.elapsed(),
    })
}
