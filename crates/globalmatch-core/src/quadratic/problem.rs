//! The quadratic problem over the support pairs of one or more blocks.
//!
//! The variables are the support pairs of every block, concatenated in block order (variable
//! `offset[b] + e` is pair `e` of block `b`). A vertex of the feasible polytope is a partial
//! permutation per block, each in its own family (exactly `k` pairs, every row matched, or
//! free); the constraint matrix is block-diagonal and totally unimodular (Appendix A.4).
//! The objective is `J(q) = q^T Q q + c^T q` with a sparse **symmetric** `Q` over the variables
//! (coupling within and across blocks).

use std::collections::HashMap;

use crate::assign::{self, Constraint, Options};
use crate::error::{Error, Result};
use crate::graph::CsrCost;

/// One block: the support pairs of an image pair and its constraint family.
#[derive(Debug, Clone, PartialEq)]
pub struct Block {
    /// Number of rows (points of the first set).
    pub n_rows: usize,
    /// Number of columns (points of the second set).
    pub n_cols: usize,
    /// Row of each support pair.
    pub rows: Vec<usize>,
    /// Column of each support pair.
    pub cols: Vec<usize>,
    /// The family of the block's matchings.
    pub constraint: Constraint,
}

/// A validated block with its cardinality resolved.
#[derive(Debug, Clone)]
pub(crate) struct BlockData {
    pub n_rows: usize,
    pub n_cols: usize,
    pub rows: Vec<usize>,
    pub cols: Vec<usize>,
    /// `Some(k)`: exactly `k` pairs (every row matched is `k = n_rows`); `None`: free.
    pub k: Option<usize>,
    pub index: HashMap<(usize, usize), usize>,
    /// The block's pairs by row: `row_pairs[row_start[i]..row_start[i + 1]]` are the entries
    /// (indices into `rows` / `cols`) of row `i`, by increasing column.
    pub row_start: Vec<usize>,
    pub row_pairs: Vec<usize>,
}

/// The per-variable state of a branch-and-bound node (or of a restricted linear solve).
pub(crate) const FREE: u8 = 0;
pub(crate) const FORCED: u8 = 1;
pub(crate) const FORBIDDEN: u8 = 2;

/// A validated quadratic problem.
#[derive(Debug, Clone)]
pub struct QuadraticProblem {
    pub(crate) blocks: Vec<BlockData>,
    pub(crate) offsets: Vec<usize>,
    pub(crate) c: Vec<f64>,
    pub(crate) q_ptr: Vec<usize>,
    pub(crate) q_idx: Vec<usize>,
    pub(crate) q_val: Vec<f64>,
    /// Block of each variable.
    pub(crate) var_block: Vec<usize>,
    /// Largest |entry| of Q and c (for tolerances).
    pub(crate) scale: f64,
}

impl QuadraticProblem {
    /// The Koopmans-Beckmann QAP `min_p sum_ij a_ij b_p(i)p(j)` of two row-major `n x n`
    /// matrices: one full block with every row matched, variable `i * n + k` meaning
    /// `p(i) = k`, `Q_(ik),(jl) = (a_ij b_kl + a_ji b_lk) / 2` for `i != j`, `k != l` (the
    /// other entries never contribute at a vertex) and `c_ik = a_ii b_kk`.
    ///
    /// # Errors
    /// [`Error::InvalidInput`] when `a` or `b` does not hold `n * n` values, or for a
    /// non-finite value.
    pub fn from_qap(n: usize, a: &[f64], b: &[f64]) -> Result<Self> {
        let nn = n
            .checked_mul(n)
            .ok_or_else(|| Error::invalid("A", format!("size {n} is too large")))?;
        for (arg, m) in [("A", a), ("B", b)] {
            if m.len() != nn {
                return Err(Error::invalid(
                    arg,
                    format!("must hold n * n = {nn} values, got {}", m.len()),
                ));
            }
        }
        let (rows, cols): (Vec<usize>, Vec<usize>) = (0..nn).map(|v| (v / n, v % n)).unzip();
        let mut c = vec![0.0; nn];
        let mut q = Vec::new();
        for i in 0..n {
            for k in 0..n {
                c[i * n + k] = a[i * n + i] * b[k * n + k];
                for j in (0..n).filter(|&j| j != i) {
                    for l in (0..n).filter(|&l| l != k) {
                        let v = 0.5 * (a[i * n + j] * b[k * n + l] + a[j * n + i] * b[l * n + k]);
                        if v != 0.0 {
                            q.push((i * n + k, j * n + l, v));
                        }
                    }
                }
            }
        }
        let block = Block {
            n_rows: n,
            n_cols: n,
            rows,
            cols,
            constraint: Constraint::Rows,
        };
        QuadraticProblem::new(vec![block], c, &q)
    }

    /// Validates the blocks, `c` (one value per variable) and `Q` (triplets over variable
    /// indices; duplicates are summed) and resolves each block's cardinality.
    ///
    /// # Errors
    /// [`Error::InvalidInput`] for an index out of range, a duplicated support pair, a
    /// non-finite value, `c` of the wrong length or a non-symmetric `Q` (it must satisfy
    /// `|Q_ij - Q_ji| <= 1e-12 max|Q|`; the objective only depends on `(Q + Q^T) / 2`, which
    /// the caller passes); [`Error::Infeasible`] when a block's support cannot hold its
    /// matchings (the message names the block).
    pub fn new(blocks: Vec<Block>, c: Vec<f64>, q: &[(usize, usize, f64)]) -> Result<Self> {
        if blocks.is_empty() {
            return Err(Error::invalid(
                "blocks",
                "must hold at least one block, got none",
            ));
        }
        let mut offsets = vec![0usize];
        let mut data = Vec::with_capacity(blocks.len());
        let mut var_block = Vec::new();
        for (b, blk) in blocks.into_iter().enumerate() {
            if blk.rows.len() != blk.cols.len() {
                return Err(Error::invalid(
                    "blocks",
                    format!(
                        "block {b}: rows and cols must have equal lengths, got {} and {}",
                        blk.rows.len(),
                        blk.cols.len()
                    ),
                ));
            }
            let mut index = HashMap::with_capacity(blk.rows.len());
            let mut triplets = Vec::with_capacity(blk.rows.len());
            for (e, (&i, &j)) in blk.rows.iter().zip(&blk.cols).enumerate() {
                if i >= blk.n_rows || j >= blk.n_cols {
                    return Err(Error::invalid(
                        "blocks",
                        format!(
                            "block {b}: pair ({i}, {j}) at entry {e} is out of range for shape ({}, {})",
                            blk.n_rows, blk.n_cols
                        ),
                    ));
                }
                if index.insert((i, j), e).is_some() {
                    return Err(Error::invalid(
                        "blocks",
                        format!("block {b}: has the pair ({i}, {j}) more than once"),
                    ));
                }
                triplets.push((i, j, 0.0));
            }
            // Feasibility and the resolved cardinality, from the exact solver itself.
            let g = CsrCost::from_triplets(blk.n_rows, blk.n_cols, &triplets)?;
            let opts = Options {
                constraint: blk.constraint,
                maximize: false,
                curve: false,
            };
            let k = match assign::solve(&g, &opts) {
                Ok(a) => match blk.constraint {
                    Constraint::Free => None,
                    Constraint::Rows => Some(blk.n_rows),
                    Constraint::Exact(_) => Some(a.len()),
                },
                Err(Error::Infeasible { message, maximum }) => {
                    return Err(Error::Infeasible {
                        message: format!("block {b}: {message}"),
                        maximum,
                    })
                }
                Err(Error::InvalidInput { arg, message }) => {
                    return Err(Error::InvalidInput {
                        arg,
                        message: format!("(block {b}) {message}"),
                    })
                }
                Err(other) => return Err(other),
            };
            let mut row_pairs: Vec<usize> = (0..blk.rows.len()).collect();
            row_pairs.sort_unstable_by_key(|&e| (blk.rows[e], blk.cols[e]));
            let mut row_start = vec![0usize; blk.n_rows + 1];
            for &i in &blk.rows {
                row_start[i + 1] += 1;
            }
            for i in 0..blk.n_rows {
                row_start[i + 1] += row_start[i];
            }
            var_block.extend(std::iter::repeat_n(b, blk.rows.len()));
            offsets.push(offsets[b] + blk.rows.len());
            data.push(BlockData {
                n_rows: blk.n_rows,
                n_cols: blk.n_cols,
                rows: blk.rows,
                cols: blk.cols,
                k,
                index,
                row_start,
                row_pairs,
            });
        }
        let n = var_block.len();
        if c.len() != n {
            return Err(Error::invalid(
                "c",
                format!(
                    "must have one value per support pair ({n}), got {}",
                    c.len()
                ),
            ));
        }
        if let Some(e) = c.iter().position(|v| !v.is_finite()) {
            return Err(Error::invalid(
                "c",
                format!("must be finite, got {} at entry {e}", c[e]),
            ));
        }
        // Q: counting sort by row, then sort each row by column and sum duplicates.
        let mut counts = vec![0usize; n + 1];
        for (e, &(i, j, v)) in q.iter().enumerate() {
            if i >= n || j >= n {
                return Err(Error::invalid(
                    "Q",
                    format!("entry {e} at ({i}, {j}) is out of range for {n} support pairs"),
                ));
            }
            if !v.is_finite() {
                return Err(Error::invalid(
                    "Q",
                    format!("must be finite, got {v} at ({i}, {j})"),
                ));
            }
            counts[i + 1] += 1;
        }
        for i in 0..n {
            counts[i + 1] += counts[i];
        }
        let mut next = counts.clone();
        let mut raw = vec![(0usize, 0.0f64); q.len()];
        for &(i, j, v) in q {
            raw[next[i]] = (j, v);
            next[i] += 1;
        }
        let mut q_ptr = vec![0usize];
        let mut q_idx = Vec::with_capacity(q.len());
        let mut q_val = Vec::with_capacity(q.len());
        for i in 0..n {
            let row = &mut raw[counts[i]..counts[i + 1]];
            row.sort_by_key(|t| t.0);
            for &(j, v) in row.iter() {
                if q_idx.len() > q_ptr[i] && q_idx.last() == Some(&j) {
                    if let Some(last) = q_val.last_mut() {
                        *last += v;
                    }
                } else {
                    q_idx.push(j);
                    q_val.push(v);
                }
            }
            q_ptr.push(q_idx.len());
        }
        let scale = q_val
            .iter()
            .chain(&c)
            .fold(0.0f64, |m, v| m.max(v.abs()))
            .max(f64::MIN_POSITIVE);
        let mut p = QuadraticProblem {
            blocks: data,
            offsets,
            c,
            q_ptr,
            q_idx,
            q_val,
            var_block,
            scale,
        };
        p.check_symmetric()?;
        p.scale = p.scale.max(1e-300);
        Ok(p)
    }

    /// The same blocks with another objective: `c` and `Q` in compressed rows (`q_idx`
    /// increasing within each row, no duplicates, symmetric; the caller guarantees it).
    pub(crate) fn with_objective(
        &self,
        c: Vec<f64>,
        q_ptr: Vec<usize>,
        q_idx: Vec<usize>,
        q_val: Vec<f64>,
    ) -> Self {
        debug_assert!(c.len() == self.n_vars() && q_ptr.len() == self.n_vars() + 1);
        let scale = q_val
            .iter()
            .chain(&c)
            .fold(0.0f64, |m, v| m.max(v.abs()))
            .max(1e-300);
        let p = QuadraticProblem {
            blocks: self.blocks.clone(),
            offsets: self.offsets.clone(),
            c,
            q_ptr,
            q_idx,
            q_val,
            var_block: self.var_block.clone(),
            scale,
        };
        debug_assert!(p.check_symmetric().is_ok());
        p
    }

    fn check_symmetric(&self) -> Result<()> {
        let qmax = self.q_val.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let tol = 1e-12 * qmax;
        for i in 0..self.n_vars() {
            for t in self.q_ptr[i]..self.q_ptr[i + 1] {
                let j = self.q_idx[t];
                let v = self.q_val[t];
                let w = self.q_entry(j, i);
                if (v - w).abs() > tol {
                    return Err(Error::invalid(
                        "Q",
                        format!(
                            "must be symmetric: Q[{i}, {j}] = {v} but Q[{j}, {i}] = {w} \
                             (J uses q^T Q q, which only depends on (Q + Q^T) / 2: pass that)"
                        ),
                    ));
                }
            }
        }
        Ok(())
    }

    /// Number of variables (support pairs of all blocks).
    pub fn n_vars(&self) -> usize {
        self.var_block.len()
    }

    /// Number of blocks.
    pub fn n_blocks(&self) -> usize {
        self.blocks.len()
    }

    /// The resolved cardinality of block `b`: `Some(k)` exactly `k` pairs, `None` free.
    pub fn block_k(&self, b: usize) -> Option<usize> {
        self.blocks[b].k
    }

    /// Range of the variables of block `b`.
    pub fn block_vars(&self, b: usize) -> std::ops::Range<usize> {
        self.offsets[b]..self.offsets[b + 1]
    }

    /// `(row, col)` of variable `v` in its block.
    pub fn pair(&self, v: usize) -> (usize, usize) {
        let b = self.var_block[v];
        let e = v - self.offsets[b];
        (self.blocks[b].rows[e], self.blocks[b].cols[e])
    }

    /// Block of variable `v`.
    pub fn block_of(&self, v: usize) -> usize {
        self.var_block[v]
    }

    /// The linear coefficients `c`.
    pub fn linear(&self) -> &[f64] {
        &self.c
    }

    /// Columns and values of row `i` of `Q` (sorted by column).
    pub fn q_row(&self, i: usize) -> (&[usize], &[f64]) {
        let (lo, hi) = (self.q_ptr[i], self.q_ptr[i + 1]);
        (&self.q_idx[lo..hi], &self.q_val[lo..hi])
    }

    /// `Q[i, j]` (0 when not stored).
    pub fn q_entry(&self, i: usize, j: usize) -> f64 {
        let (idx, val) = self.q_row(i);
        match idx.binary_search(&j) {
            Ok(t) => val[t],
            Err(_) => 0.0,
        }
    }

    /// `J(q) = q^T Q q + c^T q` at any point `q` (one value per variable).
    pub fn value(&self, q: &[f64]) -> f64 {
        let mut total = 0.0;
        for i in 0..self.n_vars() {
            if q[i] == 0.0 {
                continue;
            }
            let (idx, val) = self.q_row(i);
            let row: f64 = idx.iter().zip(val).map(|(&j, &v)| v * q[j]).sum();
            total += q[i] * (row + self.c[i]);
        }
        total
    }

    /// `J` at the vertex whose selected variables are `vars`.
    pub fn vertex_value(&self, vars: &[usize]) -> f64 {
        let mut x = vec![0.0; self.n_vars()];
        for &v in vars {
            x[v] = 1.0;
        }
        self.value(&x)
    }

    /// Whether `vars` is a vertex: a partial matching per block in its family.
    pub fn is_vertex(&self, vars: &[usize]) -> bool {
        let mut count = vec![0usize; self.n_blocks()];
        let mut rows = HashMap::new();
        let mut cols = HashMap::new();
        for &v in vars {
            if v >= self.n_vars() {
                return false;
            }
            let b = self.var_block[v];
            let (i, j) = self.pair(v);
            if rows.insert((b, i), v).is_some() || cols.insert((b, j), v).is_some() {
                return false;
            }
            count[b] += 1;
        }
        self.blocks
            .iter()
            .zip(&count)
            .all(|(blk, &n)| blk.k.is_none_or(|k| k == n))
    }

    /// The vertex minimising `w^T q` among those that respect `state` (forced variables
    /// selected, forbidden ones not), with its value and the LP duals of each block; `None`
    /// when no vertex respects it.
    pub(crate) fn linear_vertex(
        &self,
        w: &[f64],
        state: Option<&[u8]>,
    ) -> Result<Option<LinearVertex>> {
        let mut total = 0.0;
        let mut vars = Vec::new();
        let mut duals = Vec::with_capacity(self.n_blocks());
        for b in 0..self.n_blocks() {
            match self.block_vertex(b, w, state, None)? {
                Some((value, mut chosen, dual)) => {
                    total += value;
                    vars.append(&mut chosen);
                    duals.push(dual);
                }
                None => return Ok(None),
            }
        }
        vars.sort_unstable();
        Ok(Some(LinearVertex {
            value: total,
            vars,
            duals,
        }))
    }

    /// The best completion of block `b` for the costs `w`, respecting `state`, with the row
    /// and column of `exclude` (a variable of block `b` taken as selected) also removed and the
    /// cardinality reduced by one. Returns the value (without `exclude`'s own cost), the chosen
    /// variables (forced included, `exclude` not) and the duals.
    pub(crate) fn block_vertex(
        &self,
        b: usize,
        w: &[f64],
        state: Option<&[u8]>,
        exclude: Option<usize>,
    ) -> Result<Option<(f64, Vec<usize>, BlockDual)>> {
        let blk = &self.blocks[b];
        let off = self.offsets[b];
        let nv = blk.rows.len();
        let mut row_used = vec![false; blk.n_rows];
        let mut col_used = vec![false; blk.n_cols];
        let mut chosen = Vec::new();
        let mut base = 0.0;
        let mut n_fixed = 0usize;
        if let Some(x) = exclude {
            let (i, j) = self.pair(x);
            row_used[i] = true;
            col_used[j] = true;
            n_fixed += 1;
        }
        if let Some(st) = state {
            for e in 0..nv {
                if st[off + e] == FORCED {
                    let (i, j) = (blk.rows[e], blk.cols[e]);
                    if row_used[i] || col_used[j] {
                        return Ok(None);
                    }
                    row_used[i] = true;
                    col_used[j] = true;
                    chosen.push(off + e);
                    base += w[off + e];
                    n_fixed += 1;
                }
            }
        }
        let mut triplets = Vec::with_capacity(nv);
        for e in 0..nv {
            let (i, j) = (blk.rows[e], blk.cols[e]);
            if row_used[i] || col_used[j] {
                continue;
            }
            if state.is_some_and(|st| st[off + e] != FREE) {
                continue;
            }
            triplets.push((i, j, w[off + e]));
        }
        let constraint = match blk.k {
            Some(k) if k < n_fixed => return Ok(None),
            Some(k) => Constraint::Exact(Some(k - n_fixed)),
            None => Constraint::Free,
        };
        let g = CsrCost::from_triplets(blk.n_rows, blk.n_cols, &triplets)?;
        let opts = Options {
            constraint,
            maximize: false,
            curve: false,
        };
        let a = match assign::solve(&g, &opts) {
            Ok(a) => a,
            Err(Error::Infeasible { .. }) => return Ok(None),
            Err(Error::InvalidInput { .. }) if matches!(constraint, Constraint::Exact(_)) => {
                return Ok(None)
            }
            Err(e) => return Err(e),
        };
        for (&i, &j) in a.row_ind.iter().zip(&a.col_ind) {
            match blk.index.get(&(i, j)) {
                Some(&e) => chosen.push(off + e),
                None => {
                    return Err(Error::internal(
                        "linear vertex",
                        "the linear solver returned a pair outside the support",
                    ))
                }
            }
        }
        let dual = BlockDual {
            row: a.row_dual,
            col: a.col_dual,
            k: a.k_dual,
        };
        Ok(Some((base + a.cost, chosen, dual)))
    }

    /// Reduced cost of variable `v` for the costs `w` under the duals of its block.
    pub(crate) fn reduced_cost(&self, v: usize, w: &[f64], duals: &[BlockDual]) -> f64 {
        let b = self.var_block[v];
        let (i, j) = self.pair(v);
        let d = &duals[b];
        w[v] - d.row[i] - d.col[j] - d.k
    }
}

/// LP duals of one block's linear solve.
#[derive(Debug, Clone)]
pub(crate) struct BlockDual {
    pub row: Vec<f64>,
    pub col: Vec<f64>,
    pub k: f64,
}

/// A vertex found by a linear solve.
#[derive(Debug, Clone)]
pub(crate) struct LinearVertex {
    pub value: f64,
    pub vars: Vec<usize>,
    pub duals: Vec<BlockDual>,
}
