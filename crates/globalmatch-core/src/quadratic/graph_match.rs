//! Graph matching with unmatched points: a Lagrangian (dual-decomposition) bound with dual
//! ascent, primal rounding with local search, and branch-and-bound on top.
//!
//! # Problem
//!
//! Variables are the support pairs ("assignments") `v = (i, j)`. A labeling gives every row
//! `i` one label: a column `j` with `(i, j)` in the support, or *unmatched* (`eps`). Columns
//! are used at most once, and the constraint family says how many rows are matched (exactly
//! `k`, every row, or any number). The objective is
//!
//! `J = sum_v u_v x_v + sum_t w_t x_{v_t} x_{v'_t}`
//!
//! with unary costs `u` and pairwise costs `w` on pairs of assignments of two different rows
//! and columns (the `.dd` file semantics; for a symmetric `Q`, `w = 2 Q_vv'` and
//! `u = c + diag Q`). The pairwise terms of two rows `a < b` form one *edge* of the row graph
//! with a sparse table over their labels; pairs that are not stored cost 0.
//!
//! # Bound
//!
//! The problem is split into an assignment subproblem (LAP) over the rows and columns and one
//! subproblem per edge: the two rows' labels (`eps` included, never the same column). With
//! edge multipliers `lam_(e,i)(x)` the reparametrised edge table is
//! `w'_e(x, y) = w_e(x, y) - lam_(e,a)(x) - lam_(e,b)(y)` and the rows' costs are
//! `phi_i(x) = u_i(x) + sum_(e ∋ i) lam_(e,i)(x)` (`u_i(eps) = 0`). Every labeling feasible for
//! the problem is feasible for each subproblem, so for any multipliers
//!
//! `J >= LAP(phi) + sum_e min_(x,y) w'_e(x, y)`.
//!
//! The LAP term is bounded by any feasible point of its LP dual: with column duals `v <= 0` and
//! the cardinality dual `t` of the exact solver, it is the separable
//! `sum_i min_x psi_i(x) + sum_j v_j + k t` where `psi_i(x) = phi_i(x) - v_col(x) - t` and
//! `psi_i(eps) = phi_i(eps)`. The bound is evaluated in this form after every step, so it is
//! valid whatever the multipliers are (tested against brute force).
//!
//! Dual ascent alternates an exact LAP solve on `phi` (new `v`, `t`: the bound can only rise)
//! with sweeps of star updates (MPLP, Globerson & Jaakkola 2007) on the row graph with unaries
//! `psi`: a row collects the min-marginals of its edges, then hands back a share
//! `psi_i / (deg_i + 4)` to each edge and keeps the rest (`4 / (deg_i + 4)`) for the LAP. Each step keeps or raises the bound.
//! This is the decomposition family of Torresani et al. (2013) and Swoboda et al. (2017),
//! with one exact LAP factor in place of per-column uniqueness factors.
//!
//! # Primal
//!
//! Each LAP solution is a labeling; it is improved by local search (relabel one row to a free
//! column or to `eps`, swap the columns of two rows) and the best is the incumbent.
//!
//! # Branch-and-bound
//!
//! When the gap stays open, best-first branch-and-bound on one row's label: the child fixing
//! row `i` to the label of the node's LAP solution (its row and column leave the LAP), and the
//! child forbidding that label. Children start from the parent's multipliers.

use std::collections::BinaryHeap;

use crate::assign::{self, Constraint, Options};
use crate::error::{Error, Result};
use crate::graph::CsrCost;
use crate::heap::min_first_order;
use crate::status::{Limits, Status, Stopper};

const INF: f64 = f64::INFINITY;

/// In a star update a row keeps `NODE_SHARE / (deg + NODE_SHARE)` of its belief (for the
/// LAP) and gives `1 / (deg + NODE_SHARE)` to each edge. 1 is MPLP's split; 4 gave 3-20 %
/// smaller gaps on CMU hotel with outliers (measured), 10-100 no better.
const NODE_SHARE: f64 = 4.0;

/// A graph matching problem over sparse assignments with unary and pairwise costs.
#[derive(Debug, Clone)]
pub struct GraphMatchProblem {
    n_rows: usize,
    n_cols: usize,
    /// `Some(k)` exactly `k` pairs (every row: `k = n_rows` with `eps` forbidden), `None` free.
    k: Option<usize>,
    every_row: bool,
    /// Labels of row `i`: `start[i]..start[i + 1]` (assignments sorted by row, then column).
    start: Vec<usize>,
    /// Column of each sorted assignment.
    col: Vec<usize>,
    /// Unary cost of each sorted assignment.
    unary: Vec<f64>,
    /// Caller's index of each sorted assignment.
    orig: Vec<usize>,
    edges: Vec<Edge>,
    /// Edges of each row: (edge, side 0 = a / 1 = b).
    incident: Vec<Vec<(usize, u8)>>,
    scale: f64,
}

#[derive(Debug, Clone)]
struct Edge {
    a: usize,
    b: usize,
    /// Stored entries by label of `a`: `a_ptr[x]..a_ptr[x + 1]` hold (label of `b`, cost),
    /// sorted by label of `b`.
    a_ptr: Vec<usize>,
    a_ent: Vec<(u32, f64)>,
    b_ptr: Vec<usize>,
    b_ent: Vec<(u32, f64)>,
    /// Offset of this edge's multipliers in the dual state (`na + 1` for side a, then
    /// `nb + 1` for side b).
    off: usize,
}

/// Options of [`solve_graph_matching`].
#[derive(Debug, Clone)]
pub struct GmOptions {
    /// Time and node limits and the relative optimality tolerance.
    pub limits: Limits,
    /// Dual-ascent iterations (LAP solve + sweep) at the root at most.
    pub root_iters: usize,
    /// Dual-ascent iterations per branch-and-bound node at most.
    pub node_iters: usize,
    /// Run branch-and-bound when the root gap stays open.
    pub branch: bool,
    /// Free problems: the LAP factor passes its exact min-marginals (one LAP solve and one
    /// Dijkstra per row and sweep) instead of the reduced costs of one dual solution. A
    /// tighter bound per iteration (on a 17-point hotel instance -21.28 against -21.72, LP
    /// -20.68, optimum -19.70), about 40x slower per iteration on 45 x 45.
    pub exact_lap: bool,
}

impl Default for GmOptions {
    fn default() -> Self {
        GmOptions {
            limits: Limits::default(),
            root_iters: 500,
            node_iters: 60,
            branch: true,
            exact_lap: false,
        }
    }
}

/// The result of [`solve_graph_matching`].
#[derive(Debug, Clone, PartialEq)]
pub struct GmSolution {
    /// Caller's indices of the selected assignments, increasing.
    pub vars: Vec<usize>,
    /// `J` at the labeling.
    pub objective: f64,
    /// A proven lower bound on the minimum.
    pub lower_bound: f64,
    /// The bound after dual ascent at the root.
    pub root_bound: f64,
    /// How the solve ended.
    pub status: Status,
    /// Branch-and-bound nodes bounded (the root is 1).
    pub nodes: usize,
    /// Dual-ascent iterations run in all.
    pub iterations: usize,
    /// Seconds spent.
    pub seconds: f64,
}

impl GraphMatchProblem {
    /// Builds the problem from the support pairs `(rows[v], cols[v])` with unary costs
    /// `unary[v]` and pairwise costs `pair_cost[t]` paid when both `pair_u[t]` and
    /// `pair_v[t]` are selected (each unordered pair once; repeats are summed). Pairwise
    /// terms between two assignments of one row or of one column never count (no labeling
    /// selects both) and are dropped.
    ///
    /// # Errors
    /// [`Error::InvalidInput`] for mismatched lengths, an index out of range, a repeated
    /// support pair or a non-finite value; [`Error::Infeasible`] when the support cannot hold
    /// the matchings of `constraint`.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        n_rows: usize,
        n_cols: usize,
        rows: &[usize],
        cols: &[usize],
        unary: &[f64],
        pair_u: &[usize],
        pair_v: &[usize],
        pair_cost: &[f64],
        constraint: Constraint,
    ) -> Result<Self> {
        let m = rows.len();
        if cols.len() != m || unary.len() != m {
            return Err(Error::invalid(
                "support",
                format!(
                    "rows, cols and unary must have equal lengths, got {}, {} and {}",
                    m,
                    cols.len(),
                    unary.len()
                ),
            ));
        }
        if pair_v.len() != pair_u.len() || pair_cost.len() != pair_u.len() {
            return Err(Error::invalid(
                "pairwise",
                "the two index arrays and the costs must have equal lengths",
            ));
        }
        for e in 0..m {
            if rows[e] >= n_rows || cols[e] >= n_cols {
                return Err(Error::invalid(
                    "support",
                    format!(
                        "pair ({}, {}) at entry {e} is out of range for shape ({n_rows}, {n_cols})",
                        rows[e], cols[e]
                    ),
                ));
            }
            if !unary[e].is_finite() {
                return Err(Error::invalid(
                    "unary",
                    format!("must be finite, got {} at entry {e}", unary[e]),
                ));
            }
        }
        let mut order: Vec<usize> = (0..m).collect();
        order.sort_unstable_by_key(|&e| (rows[e], cols[e]));
        for w in order.windows(2) {
            if rows[w[0]] == rows[w[1]] && cols[w[0]] == cols[w[1]] {
                return Err(Error::invalid(
                    "support",
                    format!(
                        "has the pair ({}, {}) more than once",
                        rows[w[0]], cols[w[0]]
                    ),
                ));
            }
        }
        let mut pos = vec![0usize; m];
        for (s, &e) in order.iter().enumerate() {
            pos[e] = s;
        }
        let mut start = vec![0usize; n_rows + 1];
        for &i in rows {
            start[i + 1] += 1;
        }
        for i in 0..n_rows {
            start[i + 1] += start[i];
        }
        let col: Vec<usize> = order.iter().map(|&e| cols[e]).collect();
        let un: Vec<f64> = order.iter().map(|&e| unary[e]).collect();
        let row_of: Vec<usize> = order.iter().map(|&e| rows[e]).collect();

        // Feasibility and the resolved cardinality, from the exact linear solver.
        let trip: Vec<(usize, usize, f64)> = (0..m).map(|e| (rows[e], cols[e], 0.0)).collect();
        let g = CsrCost::from_triplets(n_rows, n_cols, &trip)?;
        let opts = Options {
            constraint,
            maximize: false,
            curve: false,
        };
        let a = assign::solve(&g, &opts)?;
        let (k, every_row) = match constraint {
            Constraint::Free => (None, false),
            Constraint::Rows => (Some(n_rows), true),
            Constraint::Exact(_) => (Some(a.len()), false),
        };

        // Pairwise terms grouped by row pair.
        let mut terms: Vec<(usize, usize, u32, u32, f64)> = Vec::with_capacity(pair_u.len());
        for t in 0..pair_u.len() {
            let (p, q, w) = (pair_u[t], pair_v[t], pair_cost[t]);
            if p >= m || q >= m {
                return Err(Error::invalid(
                    "pairwise",
                    format!("entry {t} refers to assignment ({p}, {q}) out of range for {m} support pairs"),
                ));
            }
            if !w.is_finite() {
                return Err(Error::invalid(
                    "pairwise",
                    format!("must be finite, got {w} at entry {t}"),
                ));
            }
            let (sp, sq) = (pos[p], pos[q]);
            let (ip, iq) = (row_of[sp], row_of[sq]);
            if ip == iq || col[sp] == col[sq] || w == 0.0 {
                continue;
            }
            let (sa, sb) = if ip < iq { (sp, sq) } else { (sq, sp) };
            let (ia, ib) = (row_of[sa], row_of[sb]);
            terms.push((ia, ib, (sa - start[ia]) as u32, (sb - start[ib]) as u32, w));
        }
        terms.sort_unstable_by_key(|x| (x.0, x.1, x.2, x.3));
        let mut edges = Vec::new();
        let mut incident = vec![Vec::new(); n_rows];
        let mut off = 0usize;
        let mut s = 0;
        while s < terms.len() {
            let (ia, ib) = (terms[s].0, terms[s].1);
            let mut e_end = s;
            while e_end < terms.len() && terms[e_end].0 == ia && terms[e_end].1 == ib {
                e_end += 1;
            }
            // Sum repeats.
            let mut ents: Vec<(u32, u32, f64)> = Vec::with_capacity(e_end - s);
            for t in &terms[s..e_end] {
                match ents.last_mut() {
                    Some(last) if last.0 == t.2 && last.1 == t.3 => last.2 += t.4,
                    _ => ents.push((t.2, t.3, t.4)),
                }
            }
            let na = start[ia + 1] - start[ia];
            let nb = start[ib + 1] - start[ib];
            let (a_ptr, a_ent) = by_first(na, ents.iter().map(|&(x, y, w)| (x, y, w)));
            let (b_ptr, b_ent) = by_first(nb, ents.iter().map(|&(x, y, w)| (y, x, w)));
            let id = edges.len();
            incident[ia].push((id, 0u8));
            incident[ib].push((id, 1u8));
            edges.push(Edge {
                a: ia,
                b: ib,
                a_ptr,
                a_ent,
                b_ptr,
                b_ent,
                off,
            });
            off += na + nb + 2;
            s = e_end;
        }
        let scale = un
            .iter()
            .chain(pair_cost)
            .fold(0.0f64, |acc, v| acc.max(v.abs()))
            .max(1e-300);
        Ok(GraphMatchProblem {
            n_rows,
            n_cols,
            k,
            every_row,
            start,
            col,
            unary: un,
            orig: order,
            edges,
            incident,
            scale,
        })
    }

    /// Number of support pairs.
    pub fn n_vars(&self) -> usize {
        self.col.len()
    }

    /// Number of row pairs with pairwise terms (edges of the row graph).
    pub fn n_edges(&self) -> usize {
        self.edges.len()
    }

    fn n_labels(&self, i: usize) -> usize {
        self.start[i + 1] - self.start[i]
    }

    /// Offset of the multipliers that edge `e` holds on the labels of its row `side`
    /// (0: `a`, 1: `b`): `a`'s labels (with "unmatched") come first, then `b`'s.
    fn lam_offset(&self, e: usize, side: u8) -> usize {
        let ed = &self.edges[e];
        if side == 0 {
            ed.off
        } else {
            ed.off + self.n_labels(ed.a) + 1
        }
    }

    fn n_duals(&self) -> usize {
        self.edges
            .last()
            .map_or(0, |e| e.off + self.n_labels(e.a) + self.n_labels(e.b) + 2)
    }

    /// Cost of edge `e` at labels `(x, y)` (`eps` = the row's label count).
    fn edge_cost(&self, e: &Edge, x: usize, y: usize) -> f64 {
        if x >= e.a_ptr.len() - 1 {
            return 0.0;
        }
        let ents = &e.a_ent[e.a_ptr[x]..e.a_ptr[x + 1]];
        match ents.binary_search_by_key(&(y as u32), |t| t.0) {
            Ok(t) => ents[t].1,
            Err(_) => 0.0,
        }
    }

    /// `J` of a labeling (`lab[i]` in `0..=n_labels(i)`, the last being `eps`).
    fn labeling_value(&self, lab: &[usize]) -> f64 {
        let mut total = 0.0;
        for (i, &x) in lab.iter().enumerate() {
            if x < self.n_labels(i) {
                total += self.unary[self.start[i] + x];
            }
        }
        for e in &self.edges {
            total += self.edge_cost(e, lab[e.a], lab[e.b]);
        }
        total
    }

    /// `J` at the vertex whose selected assignments (caller's indices) are `vars`; `None`
    /// when they are not a matching of the constraint family.
    pub fn vertex_value(&self, vars: &[usize]) -> Option<f64> {
        let mut pos = vec![0usize; self.n_vars()];
        for (s, &e) in self.orig.iter().enumerate() {
            pos[e] = s;
        }
        let mut lab: Vec<usize> = (0..self.n_rows).map(|i| self.n_labels(i)).collect();
        let mut used = vec![false; self.n_cols];
        for &v in vars {
            if v >= self.n_vars() {
                return None;
            }
            let s = pos[v];
            let i = self.start.partition_point(|&st| st <= s) - 1;
            if lab[i] != self.n_labels(i) || used[self.col[s]] {
                return None;
            }
            used[self.col[s]] = true;
            lab[i] = s - self.start[i];
        }
        if self.k.is_some_and(|k| k != vars.len()) {
            return None;
        }
        Some(self.labeling_value(&lab))
    }
}

fn by_first(
    n: usize,
    ents: impl Iterator<Item = (u32, u32, f64)>,
) -> (Vec<usize>, Vec<(u32, f64)>) {
    let mut v: Vec<(u32, u32, f64)> = ents.collect();
    v.sort_unstable_by_key(|p| (p.0, p.1));
    let mut ptr = vec![0usize; n + 1];
    for t in &v {
        ptr[t.0 as usize + 1] += 1;
    }
    for x in 0..n {
        ptr[x + 1] += ptr[x];
    }
    (ptr, v.into_iter().map(|t| (t.1, t.2)).collect())
}

/// The dual state of one branch-and-bound node.
#[derive(Debug, Clone)]
struct State {
    /// Edge multipliers.
    lam: Vec<f64>,
    /// Row unaries of the MRF part, `n_labels(i) + 1` per row (the last is `eps`).
    psi: Vec<f64>,
    /// Column duals and the cardinality dual of the last LAP solve.
    v: Vec<f64>,
    t: f64,
    /// Allowed labels, laid out as `psi`.
    allowed: Vec<bool>,
    /// `Some(x)`: row fixed to label `x` (left out of the LAP).
    fixed: Vec<Option<usize>>,
}

struct Solver<'a> {
    p: &'a GraphMatchProblem,
    /// Offset of each row in `psi`.
    poff: Vec<usize>,
    best: f64,
    best_lab: Vec<usize>,
    iterations: usize,
    exact_lap: bool,
    scratch_mark: Vec<u32>,
    stamp: u32,
    order: Vec<(f64, u32)>,
    mm: Vec<f64>,
}

impl<'a> Solver<'a> {
    fn new(p: &'a GraphMatchProblem) -> Self {
        let mut poff = vec![0usize; p.n_rows + 1];
        for i in 0..p.n_rows {
            poff[i + 1] = poff[i] + p.n_labels(i) + 1;
        }
        let maxl = (0..p.n_rows).map(|i| p.n_labels(i)).max().unwrap_or(0) + 1;
        Solver {
            p,
            poff,
            best: INF,
            best_lab: Vec::new(),
            iterations: 0,
            exact_lap: false,
            scratch_mark: vec![0; maxl],
            stamp: 0,
            order: Vec::with_capacity(maxl),
            mm: vec![0.0; maxl],
        }
    }

    fn root_state(&self) -> State {
        let p = self.p;
        let mut psi = vec![0.0; self.poff[p.n_rows]];
        let mut allowed = vec![true; psi.len()];
        for i in 0..p.n_rows {
            let o = self.poff[i];
            let n = p.n_labels(i);
            psi[o..o + n].copy_from_slice(&p.unary[p.start[i]..p.start[i + 1]]);
            if p.every_row {
                allowed[o + n] = false;
                psi[o + n] = INF;
            }
        }
        State {
            lam: vec![0.0; p.n_duals()],
            psi,
            v: vec![0.0; p.n_cols],
            t: 0.0,
            allowed,
            fixed: vec![None; p.n_rows],
        }
    }

    /// Min-marginals of edge `e` to its side `side` into `self.mm` (`INF` at forbidden labels).
    fn min_marginals(&mut self, st: &State, e: usize, side: u8) {
        let p = self.p;
        let ed = &p.edges[e];
        let (me, other, ptr, ent) = if side == 0 {
            (ed.a, ed.b, &ed.a_ptr, &ed.a_ent)
        } else {
            (ed.b, ed.a, &ed.b_ptr, &ed.b_ent)
        };
        let (nme, noth) = (p.n_labels(me), p.n_labels(other));
        let (lme, loth) = (p.lam_offset(e, side), p.lam_offset(e, 1 - side));
        let am = &st.allowed[self.poff[me]..self.poff[me] + nme + 1];
        let ao = &st.allowed[self.poff[other]..self.poff[other] + noth + 1];
        let lam_o = &st.lam[loth..loth + noth + 1];
        let lam_m = &st.lam[lme..lme + nme + 1];
        self.order.clear();
        for y in 0..=noth {
            if ao[y] {
                self.order.push((-lam_o[y], y as u32));
            }
        }
        self.order
            .sort_unstable_by(|x, y| x.0.total_cmp(&y.0).then(x.1.cmp(&y.1)));
        let col_me = &p.col[p.start[me]..p.start[me + 1]];
        let col_o = &p.col[p.start[other]..p.start[other + 1]];
        for x in 0..=nme {
            if !am[x] {
                self.mm[x] = INF;
                continue;
            }
            let mut best = INF;
            let conflict = if x < nme { Some(col_me[x]) } else { None };
            if x < nme {
                self.stamp = self.stamp.wrapping_add(1);
                if self.stamp == 0 {
                    self.scratch_mark.iter_mut().for_each(|m| *m = 0);
                    self.stamp = 1;
                }
                for &(y, w) in &ent[ptr[x]..ptr[x + 1]] {
                    self.scratch_mark[y as usize] = self.stamp;
                    let yu = y as usize;
                    if ao[yu] {
                        let c = w - lam_o[yu];
                        if c < best {
                            best = c;
                        }
                    }
                }
            }
            for &(val, y) in &self.order {
                if val >= best {
                    break;
                }
                let yu = y as usize;
                if x < nme && self.scratch_mark[yu] == self.stamp {
                    continue;
                }
                if yu < noth && conflict == Some(col_o[yu]) {
                    continue;
                }
                best = val;
                break;
            }
            self.mm[x] = best - lam_m[x];
        }
    }

    /// Moves every incident edge's min-marginals on row `i`'s labels into the row
    /// (`lam` and `psi` of the edge side gain them); a label that no label of the other row
    /// fits is in no feasible labeling and is disallowed.
    fn gather(&mut self, st: &mut State, i: usize) {
        let p = self.p;
        let n = p.n_labels(i);
        let o = self.poff[i];
        for &(e, side) in &p.incident[i] {
            self.min_marginals(st, e, side);
            let l = p.lam_offset(e, side);
            for x in 0..=n {
                if st.allowed[o + x] {
                    let m = self.mm[x];
                    if m == INF {
                        st.allowed[o + x] = false;
                        st.psi[o + x] = INF;
                        continue;
                    }
                    st.lam[l + x] += m;
                    st.psi[o + x] += m;
                }
            }
        }
    }

    /// MPLP star update of row `i`.
    fn star(&mut self, st: &mut State, i: usize) {
        let p = self.p;
        let deg = p.incident[i].len();
        if deg == 0 {
            return;
        }
        let n = p.n_labels(i);
        let o = self.poff[i];
        self.gather(st, i);
        let w = 1.0 / (deg as f64 + NODE_SHARE);
        for &(e, side) in &p.incident[i] {
            let l = p.lam_offset(e, side);
            for x in 0..=n {
                if st.allowed[o + x] {
                    st.lam[l + x] -= w * st.psi[o + x];
                }
            }
        }
        for x in 0..=n {
            if st.allowed[o + x] {
                st.psi[o + x] *= 1.0 - deg as f64 * w;
            }
        }
    }

    /// The bound of the state: `sum_i min psi_i + sum_e min w'_e + sum_j v_j + k t`;
    /// `INF` when a row has no allowed label.
    fn bound(&mut self, st: &State) -> f64 {
        let p = self.p;
        let mut total = 0.0;
        for i in 0..p.n_rows {
            let o = self.poff[i];
            let mut m = INF;
            for x in 0..=p.n_labels(i) {
                if st.allowed[o + x] && st.psi[o + x] < m {
                    m = st.psi[o + x];
                }
            }
            total += m;
        }
        for e in 0..p.edges.len() {
            self.min_marginals(st, e, 0);
            let n = p.n_labels(p.edges[e].a);
            total += self.mm[..=n].iter().fold(INF, |a, &b| a.min(b));
        }
        let n_fixed_matched = st
            .fixed
            .iter()
            .enumerate()
            .filter(|(i, f)| f.is_some_and(|x| x < p.n_labels(*i)))
            .count();
        total += st.v.iter().sum::<f64>();
        if let Some(k) = p.k {
            total += (k as f64 - n_fixed_matched as f64) * st.t;
        }
        total
    }

    /// Exact LAP on `phi = psi + beta`; updates `v`, `t`, `psi` and returns the labeling it
    /// selects, or `None` when the node is infeasible.
    fn lap(&mut self, st: &mut State) -> Result<Option<Vec<usize>>> {
        let p = self.p;
        // phi with the old duals.
        for i in 0..p.n_rows {
            let o = self.poff[i];
            let n = p.n_labels(i);
            if st.fixed[i].is_some() {
                continue;
            }
            for x in 0..n {
                if st.allowed[o + x] {
                    st.psi[o + x] += st.v[p.col[p.start[i] + x]] + st.t;
                }
            }
        }
        let mut col_taken = vec![false; p.n_cols];
        let mut n_fixed_matched = 0usize;
        for i in 0..p.n_rows {
            if let Some(x) = st.fixed[i] {
                if x < p.n_labels(i) {
                    col_taken[p.col[p.start[i] + x]] = true;
                    n_fixed_matched += 1;
                }
            }
        }
        let mut trip = Vec::new();
        for i in 0..p.n_rows {
            if st.fixed[i].is_some() {
                continue;
            }
            let o = self.poff[i];
            let n = p.n_labels(i);
            let base = if p.every_row { 0.0 } else { st.psi[o + n] };
            for x in 0..n {
                let j = p.col[p.start[i] + x];
                if st.allowed[o + x] && !col_taken[j] {
                    trip.push((i, j, st.psi[o + x] - base));
                }
            }
        }
        // Rows left out (fixed) must not be required by `Rows`: fixed rows have no pairs, so
        // use Exact(n_free_rows) there.
        let n_free_rows = st.fixed.iter().filter(|f| f.is_none()).count();
        let constraint = match p.k {
            None => Constraint::Free,
            Some(k) => {
                if k < n_fixed_matched {
                    return Ok(None);
                }
                if p.every_row {
                    Constraint::Exact(Some(n_free_rows))
                } else {
                    Constraint::Exact(Some(k - n_fixed_matched))
                }
            }
        };
        let g = CsrCost::from_triplets(p.n_rows, p.n_cols, &trip)
            .map_err(|e| Error::from_validated("graph matching LAP", e))?;
        let opts = Options {
            constraint,
            maximize: false,
            curve: false,
        };
        let a = match assign::solve(&g, &opts) {
            Ok(a) => a,
            Err(Error::Infeasible { .. }) | Err(Error::InvalidInput { .. }) => return Ok(None),
            Err(e) => return Err(e),
        };
        st.t = a.k_dual;
        for (j, (vj, &taken)) in st.v.iter_mut().zip(&col_taken).enumerate() {
            *vj = if taken { 0.0 } else { a.col_dual[j].min(0.0) };
        }
        let mut lab: Vec<usize> = (0..p.n_rows)
            .map(|i| st.fixed[i].unwrap_or(p.n_labels(i)))
            .collect();
        for (&i, &j) in a.row_ind.iter().zip(&a.col_ind) {
            let cols = &p.col[p.start[i]..p.start[i + 1]];
            if let Ok(x) = cols.binary_search(&j) {
                lab[i] = x;
            }
        }
        self.shift_by_duals(st, -1.0);
        Ok(Some(lab))
    }

    /// Adds `sign * (v[column] + t)` to `psi` on every allowed label of a free row (`sign`
    /// is +1 or -1: exact, the same as adding or subtracting).
    fn shift_by_duals(&self, st: &mut State, sign: f64) {
        let p = self.p;
        for i in 0..p.n_rows {
            if st.fixed[i].is_some() {
                continue;
            }
            let o = self.poff[i];
            for x in 0..p.n_labels(i) {
                if st.allowed[o + x] {
                    st.psi[o + x] += sign * (st.v[p.col[p.start[i] + x]] + st.t);
                }
            }
        }
    }

    /// Moves `st` to the form `psi = phi` (column and cardinality duals zero): the
    /// separable bound stays valid (`v = 0` is dual feasible), the next [`Self::lap`]
    /// restores the tight form.
    fn to_phi(&self, st: &mut State) {
        self.shift_by_duals(st, 1.0);
        st.v.iter_mut().for_each(|v| *v = 0.0);
        st.t = 0.0;
    }

    /// Exact min-marginals of the free LAP (costs `psi`, in the `phi` form) at row `i`:
    /// `M(x) = LAP(row i takes x) - LAP`, `INF` where no matching gives `i` the label `x`.
    /// The free problem is the perfect matching of rows and private dummy columns against
    /// columns and private dummy rows (dummy-dummy pairs along the support); with its
    /// optimal duals, `M(x)` is the reduced cost of `(i, x)` plus the shortest alternating
    /// path back to `i`'s partner (one reverse Dijkstra).
    #[allow(clippy::needless_range_loop)]
    fn lap_min_marginals(&self, st: &State, i: usize) -> Result<Option<Vec<f64>>> {
        let p = self.p;
        let none = usize::MAX;
        let mut col_taken = vec![false; p.n_cols];
        for r in 0..p.n_rows {
            if let Some(x) = st.fixed[r] {
                if x < p.n_labels(r) {
                    col_taken[p.col[p.start[r] + x]] = true;
                }
            }
        }
        let mut frow = vec![none; p.n_rows];
        let mut nf = 0;
        for r in 0..p.n_rows {
            if st.fixed[r].is_none() {
                frow[r] = nf;
                nf += 1;
            }
        }
        let mut ccol = vec![none; p.n_cols];
        let mut nc = 0;
        for j in 0..p.n_cols {
            if !col_taken[j] {
                ccol[j] = nc;
                nc += 1;
            }
        }
        let n = nf + nc;
        let mut trip: Vec<(usize, usize, f64)> = Vec::new();
        for r in 0..p.n_rows {
            let fr = frow[r];
            if fr == none {
                continue;
            }
            let o = self.poff[r];
            let nl = p.n_labels(r);
            if !st.allowed[o + nl] {
                return Ok(None);
            }
            let base = st.psi[o + nl];
            for x in 0..nl {
                let j = p.col[p.start[r] + x];
                if st.allowed[o + x] && ccol[j] != none {
                    trip.push((fr, ccol[j], st.psi[o + x] - base));
                    trip.push((nf + ccol[j], nc + fr, 0.0));
                }
            }
            trip.push((fr, nc + fr, 0.0));
        }
        for c in 0..nc {
            trip.push((nf + c, c, 0.0));
        }
        let g = CsrCost::from_triplets(n, n, &trip)
            .map_err(|e| Error::from_validated("graph matching LAP min-marginals", e))?;
        let opts = Options {
            constraint: Constraint::Rows,
            maximize: false,
            curve: false,
        };
        let a = match assign::solve(&g, &opts) {
            Ok(a) => a,
            Err(Error::Infeasible { .. }) | Err(Error::InvalidInput { .. }) => return Ok(None),
            Err(e) => return Err(e),
        };
        let mut mate_row = vec![none; n];
        let mut mate_col = vec![none; n];
        for (&s, &c) in a.row_ind.iter().zip(&a.col_ind) {
            mate_row[s] = c;
            mate_col[c] = s;
        }
        let red = |s: usize, c: usize, w: f64| (w - a.row_dual[s] - a.col_dual[c]).max(0.0);
        // Column adjacency (row, cost).
        let mut cstart = vec![0usize; n + 1];
        for t in &trip {
            cstart[t.1 + 1] += 1;
        }
        for c in 0..n {
            cstart[c + 1] += cstart[c];
        }
        let mut next = cstart.clone();
        let mut cadj = vec![(0usize, 0.0f64); trip.len()];
        for t in &trip {
            cadj[next[t.1]] = (t.0, t.2);
            next[t.1] += 1;
        }
        let fi = frow[i];
        let target = mate_row[fi];
        // Reverse Dijkstra from `target`: dist of every row to it.
        let mut dist_row = vec![INF; n];
        let mut dist_col = vec![INF; n];
        let mut heap = BinaryHeap::new();
        dist_col[target] = 0.0;
        heap.push(HeapItem {
            d: 0.0,
            node: target,
        });
        while let Some(HeapItem { d, node }) = heap.pop() {
            let (is_row, idx) = (node >= n, node % n);
            if is_row {
                if d > dist_row[idx] {
                    continue;
                }
                let c = mate_row[idx];
                if c != none && d < dist_col[c] {
                    dist_col[c] = d;
                    heap.push(HeapItem { d, node: c });
                }
            } else {
                if d > dist_col[idx] {
                    continue;
                }
                for &(s, w) in &cadj[cstart[idx]..cstart[idx + 1]] {
                    if mate_row[s] == idx {
                        continue;
                    }
                    let nd = d + red(s, idx, w);
                    if nd < dist_row[s] {
                        dist_row[s] = nd;
                        heap.push(HeapItem { d: nd, node: n + s });
                    }
                }
            }
        }
        let nl = p.n_labels(i);
        let o = self.poff[i];
        let mut out = vec![INF; nl + 1];
        let base = st.psi[o + nl];
        let one = |cx: usize, w: f64| -> f64 {
            if cx == target {
                0.0
            } else {
                let m = mate_col[cx];
                if m == none {
                    INF
                } else {
                    red(fi, cx, w) + dist_row[m]
                }
            }
        };
        for x in 0..nl {
            let j = p.col[p.start[i] + x];
            if st.allowed[o + x] && ccol[j] != none {
                out[x] = one(ccol[j], st.psi[o + x] - base);
            }
        }
        out[nl] = one(nc + fi, 0.0);
        Ok(Some(out))
    }

    /// One sweep of star updates where the LAP factor gives its exact min-marginals
    /// (free problems): per row, the edges' min-marginals go into the row's costs, the
    /// LAP's exact min-marginals `M` come out, and each edge gets `M / (deg + NODE_SHARE)`.
    /// Taking at most `M` from one row leaves the LAP's optimum unchanged, and edges only
    /// gain, so the bound cannot fall.
    #[allow(clippy::needless_range_loop)]
    fn exact_sweep(&mut self, st: &mut State, forward: bool) -> Result<()> {
        let p = self.p;
        self.to_phi(st);
        let order: Vec<usize> = if forward {
            (0..p.n_rows).collect()
        } else {
            (0..p.n_rows).rev().collect()
        };
        for i in order {
            let deg = p.incident[i].len();
            if deg == 0 || st.fixed[i].is_some() {
                continue;
            }
            let n = p.n_labels(i);
            let o = self.poff[i];
            self.gather(st, i);
            let Some(mm) = self.lap_min_marginals(st, i)? else {
                continue;
            };
            let w = 1.0 / (deg as f64 + NODE_SHARE);
            for &(e, side) in &p.incident[i] {
                let l = p.lam_offset(e, side);
                for x in 0..=n {
                    if st.allowed[o + x] && mm[x].is_finite() {
                        st.lam[l + x] -= w * mm[x];
                    }
                }
            }
            for x in 0..=n {
                if st.allowed[o + x] && mm[x].is_finite() {
                    st.psi[o + x] -= deg as f64 * w * mm[x];
                }
            }
        }
        Ok(())
    }

    /// Local search, then linearised LAP moves while they lower `J`, then the incumbent update.
    fn improve(&mut self, lab: Vec<usize>, st: &State) -> Result<()> {
        let p = self.p;
        let mut lab = self.local_search(lab, st);
        let mut val = p.labeling_value(&lab);
        if val < self.best + 0.02 * self.best.abs() {
            // Linearised moves: the best matching for the unaries plus the pairwise costs
            // to the other rows' current labels, kept while it lowers `J`.
            for _ in 0..10 {
                let Some(next) = self.linearised(&lab, st)? else {
                    break;
                };
                let next = self.local_search(next, st);
                let nv = p.labeling_value(&next);
                if nv < val - 1e-12 * p.scale {
                    lab = next;
                    val = nv;
                } else {
                    break;
                }
            }
        }
        if val < self.best {
            self.best = val;
            self.best_lab = lab;
        }
        Ok(())
    }

    /// The LAP labeling of the unaries plus the pairwise costs to `lab`'s other labels.
    fn linearised(&self, lab: &[usize], st: &State) -> Result<Option<Vec<usize>>> {
        let p = self.p;
        let mut col_taken = vec![false; p.n_cols];
        let mut n_fixed_matched = 0usize;
        for i in 0..p.n_rows {
            if let Some(x) = st.fixed[i] {
                if x < p.n_labels(i) {
                    col_taken[p.col[p.start[i] + x]] = true;
                    n_fixed_matched += 1;
                }
            }
        }
        let mut trip = Vec::new();
        for i in 0..p.n_rows {
            if st.fixed[i].is_some() {
                continue;
            }
            let o = self.poff[i];
            let n = p.n_labels(i);
            let mut cost: Vec<f64> = p.unary[p.start[i]..p.start[i + 1]].to_vec();
            cost.push(0.0);
            for &(e, side) in &p.incident[i] {
                let ed = &p.edges[e];
                for (x, c) in cost.iter_mut().enumerate() {
                    *c += if side == 0 {
                        p.edge_cost(ed, x, lab[ed.b])
                    } else {
                        p.edge_cost(ed, lab[ed.a], x)
                    };
                }
            }
            let base = if p.every_row { 0.0 } else { cost[n] };
            for (x, &cx) in cost.iter().enumerate().take(n) {
                let j = p.col[p.start[i] + x];
                if st.allowed[o + x] && !col_taken[j] {
                    trip.push((i, j, cx - base));
                }
            }
        }
        let n_free_rows = st.fixed.iter().filter(|f| f.is_none()).count();
        let constraint = match p.k {
            None => Constraint::Free,
            Some(_) if p.every_row => Constraint::Exact(Some(n_free_rows)),
            Some(k) if k >= n_fixed_matched => Constraint::Exact(Some(k - n_fixed_matched)),
            Some(_) => return Ok(None),
        };
        let g = CsrCost::from_triplets(p.n_rows, p.n_cols, &trip)
            .map_err(|e| Error::from_validated("graph matching linearised LAP", e))?;
        let opts = Options {
            constraint,
            maximize: false,
            curve: false,
        };
        let a = match assign::solve(&g, &opts) {
            Ok(a) => a,
            Err(Error::Infeasible { .. }) | Err(Error::InvalidInput { .. }) => return Ok(None),
            Err(e) => return Err(e),
        };
        let mut out: Vec<usize> = (0..p.n_rows)
            .map(|i| st.fixed[i].unwrap_or(p.n_labels(i)))
            .collect();
        for (&i, &j) in a.row_ind.iter().zip(&a.col_ind) {
            if let Ok(x) = p.col[p.start[i]..p.start[i + 1]].binary_search(&j) {
                out[i] = x;
            }
        }
        Ok(Some(out))
    }

    /// Local search from `lab` (relabel to a free column or `eps`, swap two rows' columns).
    fn local_search(&self, mut lab: Vec<usize>, st: &State) -> Vec<usize> {
        let p = self.p;
        let mut owner = vec![usize::MAX; p.n_cols];
        for (i, &x) in lab.iter().enumerate() {
            if x < p.n_labels(i) {
                owner[p.col[p.start[i] + x]] = i;
            }
        }
        let delta = |lab: &[usize], i: usize, nx: usize| -> f64 {
            let n = p.n_labels(i);
            let ux = |x: usize| if x < n { p.unary[p.start[i] + x] } else { 0.0 };
            let mut d = ux(nx) - ux(lab[i]);
            for &(e, side) in &p.incident[i] {
                let ed = &p.edges[e];
                if side == 0 {
                    d += p.edge_cost(ed, nx, lab[ed.b]) - p.edge_cost(ed, lab[i], lab[ed.b]);
                } else {
                    d += p.edge_cost(ed, lab[ed.a], nx) - p.edge_cost(ed, lab[ed.a], lab[i]);
                }
            }
            d
        };
        let tol = 1e-12 * p.scale;
        for _round in 0..50 {
            let mut improved = false;
            for i in 0..p.n_rows {
                if st.fixed[i].is_some() {
                    continue;
                }
                let n = p.n_labels(i);
                let o = self.poff[i];
                for nx in 0..=n {
                    if nx == lab[i] || !st.allowed[o + nx] {
                        continue;
                    }
                    let cur_matched = lab[i] < n;
                    if nx == n {
                        // to eps: only free problems
                        if p.k.is_some() {
                            continue;
                        }
                        let d = delta(&lab, i, nx);
                        if d < -tol {
                            owner[p.col[p.start[i] + lab[i]]] = usize::MAX;
                            lab[i] = nx;
                            improved = true;
                        }
                        continue;
                    }
                    let j = p.col[p.start[i] + nx];
                    let k = owner[j];
                    if k == usize::MAX {
                        if !cur_matched && p.k.is_some() {
                            continue;
                        }
                        let d = delta(&lab, i, nx);
                        if d < -tol {
                            if cur_matched {
                                owner[p.col[p.start[i] + lab[i]]] = usize::MAX;
                            }
                            owner[j] = i;
                            lab[i] = nx;
                            improved = true;
                        }
                    } else if k != i && st.fixed[k].is_none() {
                        // swap: k takes i's current label's column (or eps when i is unmatched).
                        let nk = p.n_labels(k);
                        let ok_label = if cur_matched {
                            let ci = p.col[p.start[i] + lab[i]];
                            p.col[p.start[k]..p.start[k + 1]].binary_search(&ci).ok()
                        } else {
                            Some(nk)
                        };
                        let Some(kx) = ok_label else { continue };
                        if !st.allowed[self.poff[k] + kx] {
                            continue;
                        }
                        let old_i = lab[i];
                        let d1 = delta(&lab, i, nx);
                        lab[i] = nx;
                        let d2 = delta(&lab, k, kx);
                        if d1 + d2 < -tol {
                            lab[k] = kx;
                            owner[j] = i;
                            if kx < nk {
                                owner[p.col[p.start[k] + kx]] = k;
                            }
                            improved = true;
                        } else {
                            lab[i] = old_i;
                        }
                    }
                }
            }
            if !improved {
                break;
            }
        }
        lab
    }

    /// Dual ascent on `st` for at most `iters` iterations; returns the best bound reached.
    fn ascend(
        &mut self,
        st: &mut State,
        iters: usize,
        stop: &Stopper<'_>,
        limits: &Limits,
    ) -> Result<f64> {
        let mut best_bound = -INF;
        let mut history: Vec<f64> = Vec::new();
        for _ in 0..iters {
            self.iterations += 1;
            let Some(lab) = self.lap(st)? else {
                return Ok(INF);
            };
            self.improve(lab, st)?;
            let p = self.p;
            if p.k.is_none() && self.exact_lap {
                self.exact_sweep(st, true)?;
                let Some(lab) = self.lap(st)? else {
                    return Ok(INF);
                };
                self.improve(lab, st)?;
                self.exact_sweep(st, false)?;
                let Some(lab) = self.lap(st)? else {
                    return Ok(INF);
                };
                self.improve(lab, st)?;
            } else {
                for i in 0..p.n_rows {
                    self.star(st, i);
                }
                for i in (0..p.n_rows).rev() {
                    self.star(st, i);
                }
            }
            let b = self.bound(st);
            if b > best_bound {
                best_bound = b;
            }
            history.push(best_bound);
            if best_bound >= self.best - limits.gap(self.best) {
                break;
            }
            let h = history.len();
            if h > 20 {
                let old = history[h - 21];
                if best_bound - old <= 1e-6 * best_bound.abs().max(p.scale) {
                    break;
                }
            }
            if stop.should_stop() {
                break;
            }
        }
        Ok(best_bound)
    }
}

/// A Dijkstra heap entry (smallest distance first; nodes `>= n` are rows).
struct HeapItem {
    d: f64,
    node: usize,
}
min_first_order!(HeapItem, d, node);

struct Open {
    bound: f64,
    seq: usize,
    state: State,
    lab: Vec<usize>,
}

min_first_order!(Open, bound, seq);

/// Minimises `J` over the labelings by dual ascent, local search and branch-and-bound.
///
/// # Errors
/// Only [`Error::Internal`] (a failed linear solve on the validated problem).
pub fn solve_graph_matching(
    p: &GraphMatchProblem,
    opts: &GmOptions,
    stop: &Stopper<'_>,
) -> Result<GmSolution> {
    let mut s = Solver::new(p);
    s.exact_lap = opts.exact_lap;
    let mut root = s.root_state();
    let root_bound = s.ascend(&mut root, opts.root_iters.max(1), stop, &opts.limits)?;
    let mut lower = root_bound.min(s.best);
    let mut nodes = 1usize;
    let mut status = Status::Optimal;
    let closed = |lb: f64, best: f64| lb >= best - opts.limits.gap(best);
    if !closed(lower, s.best) {
        status = if stop.interrupted.get() {
            Status::Interrupted
        } else if stop.timed_out() {
            Status::TimeLimit
        } else if !opts.branch {
            Status::IterationLimit
        } else {
            Status::Optimal
        };
    }
    if status == Status::Optimal && !closed(lower, s.best) {
        let mut heap = BinaryHeap::new();
        let mut seq = 0usize;
        let lab = root_lab(&mut s, &mut root)?;
        heap.push(Open {
            bound: root_bound,
            seq,
            state: root,
            lab,
        });
        loop {
            let Some(node) = heap.peek() else {
                lower = s.best;
                break;
            };
            lower = node.bound.min(s.best);
            if closed(lower, s.best) {
                break;
            }
            if let Some(st) = stop.stop_status() {
                status = st;
                break;
            }
            if opts.limits.nodes_reached(nodes) {
                status = Status::NodeLimit;
                break;
            }
            let Some(node) = heap.pop() else { break };
            // Branch: the free row with the most edges whose LAP label is allowed and not the
            // only allowed label.
            let mut pick = None;
            let mut best_key = (false, 0usize);
            for i in 0..p.n_rows {
                if node.state.fixed[i].is_some() {
                    continue;
                }
                let o = s.poff[i];
                let n_allowed = (0..=p.n_labels(i))
                    .filter(|&x| node.state.allowed[o + x])
                    .count();
                if n_allowed < 2 {
                    continue;
                }
                // Rows where the node's LAP and the incumbent disagree first, then by degree.
                let key = (node.lab[i] != s.best_lab[i], p.incident[i].len() + 1);
                if pick.is_none() || key > best_key {
                    pick = Some(i);
                    best_key = key;
                }
            }
            let Some(i) = pick else { continue };
            let x = node.lab[i];
            let o = s.poff[i];
            // Children: fix the LAP's label / forbid it; when that label is `eps`, one child
            // per allowed label, each fixing it (the rows' LAP never has to force a match).
            let children: Vec<(usize, bool)> = if x == p.n_labels(i) {
                (0..=p.n_labels(i))
                    .filter(|&y| node.state.allowed[o + y])
                    .map(|y| (y, true))
                    .collect()
            } else {
                vec![(x, true), (x, false)]
            };
            for (x, fix) in children {
                let mut st = node.state.clone();
                if fix {
                    for y in 0..=p.n_labels(i) {
                        if y != x {
                            st.allowed[o + y] = false;
                        }
                    }
                    st.fixed[i] = Some(x);
                    // Its column leaves every other row.
                    if x < p.n_labels(i) {
                        let j = p.col[p.start[i] + x];
                        for r in 0..p.n_rows {
                            if r == i {
                                continue;
                            }
                            let cols = &p.col[p.start[r]..p.start[r + 1]];
                            if let Ok(y) = cols.binary_search(&j) {
                                st.allowed[s.poff[r] + y] = false;
                            }
                        }
                        // psi of a fixed row must not carry the LAP's column dual.
                        st.psi[o + x] += st.v[j] + st.t;
                    }
                } else {
                    st.allowed[o + x] = false;
                }
                for y in 0..=p.n_labels(i) {
                    if !st.allowed[o + y] {
                        st.psi[o + y] = INF;
                    }
                }
                // Rows that lost every label make the child empty.
                let empty =
                    (0..p.n_rows).any(|r| (0..=p.n_labels(r)).all(|y| !st.allowed[s.poff[r] + y]));
                if empty {
                    continue;
                }
                nodes += 1;
                let b = s.ascend(&mut st, opts.node_iters.max(1), stop, &opts.limits)?;
                if b.is_finite() && !closed(b, s.best) {
                    let lab = root_lab(&mut s, &mut st)?;
                    seq += 1;
                    heap.push(Open {
                        bound: b.max(node.bound),
                        seq,
                        state: st,
                        lab,
                    });
                }
            }
        }
    }
    if status == Status::Optimal && !closed(lower, s.best) {
        status = Status::IterationLimit;
    }
    let lower_bound = if lower.is_finite() {
        lower.min(s.best)
    } else {
        s.best
    };
    let mut vars = Vec::new();
    for (i, &x) in s.best_lab.iter().enumerate() {
        if x < p.n_labels(i) {
            vars.push(p.orig[p.start[i] + x]);
        }
    }
    vars.sort_unstable();
    Ok(GmSolution {
        vars,
        objective: s.best,
        lower_bound,
        root_bound,
        status,
        nodes,
        iterations: s.iterations,
        seconds: stop.elapsed(),
    })
}

/// The labeling of one more LAP solve on the state (for branching).
fn root_lab(s: &mut Solver<'_>, st: &mut State) -> Result<Vec<usize>> {
    match s.lap(st)? {
        Some(lab) => Ok(lab),
        None => Ok(s.best_lab.clone()),
    }
}
