//! The Gilmore-Lawler bound of a node of a quadratic problem over partial permutations
//! (Gilmore 1962, Lawler 1963), shared by branch-and-bound ([`super::bnb`]), the bounds of a
//! node's children at once ([`super::child_bounds`]) and extreme-point ranking
//! ([`super::ranking`]).
//!
//! A node fixes some pairs to 1 (forced) and some to 0 (forbidden). Write `F` for the forced
//! variables and `V` for the free ones compatible with them ([`NodeSets`]). For a vertex `x`
//! of the node,
//!
//! `J(x) = J(F) + sum_{v in V} x_v (c_v + Q_vv + 2 sum_{f in F} Q_vf + sum_{j in V, j != v} Q_vj x_j)`,
//!
//! and the last sum is at least `inner_v`, the least `sum_j Q_vj y_j` over the completions `y`
//! of the node that select `v` (one exact linear assignment per block that `v` is coupled to,
//! with `v`'s row and column removed). So with `l_v = c_v + Q_vv + 2 sum_F Q_vf + inner_v`,
//!
//! `J(x) >= J(F) + min_x sum_v l_v x_v`,
//!
//! a linear assignment on the same polytope, exact for any sparse symmetric `Q` and any mix
//! of constraint families ([`gl_bound`]). Its LP duals give every free variable a reduced
//! cost `r_v`, and `bound + r_v` bounds the node with `v` forced.

use super::lap::Hungarian;
use super::problem::{LinearVertex, QuadraticProblem, FORBIDDEN, FORCED, FREE};
use crate::error::Result;

/// A Gilmore-Lawler bound of a node.
pub(crate) struct Bound {
    pub value: f64,
    pub vertex: LinearVertex,
    /// `l_v` of each variable (`+inf` where not selectable).
    pub l: Vec<f64>,
}

/// Computes the Gilmore-Lawler bound of the node `state`; `None` when the node is empty.
pub(crate) fn gl_bound(p: &QuadraticProblem, state: &[u8]) -> Result<Option<Bound>> {
    let Some(node) = NodeSets::new(p, state) else {
        return Ok(None);
    };
    let inner_state = node.inner_state(state);
    let dense: Vec<Option<DenseBlock>> = (0..p.n_blocks())
        .map(|b| DenseBlock::new(p, b, &node))
        .collect();
    let l = linear_terms(p, &node, &inner_state, &dense)?;
    // Outer problem: min sum l_v x_v over the node's vertices.
    let mut outer_state = inner_state;
    let mut lw = vec![0.0; p.n_vars()];
    for v in 0..p.n_vars() {
        if node.in_v[v] {
            if l[v].is_finite() {
                lw[v] = l[v];
            } else {
                outer_state[v] = FORBIDDEN;
            }
        }
    }
    let Some(vertex) = p.linear_vertex(&lw, Some(&outer_state))? else {
        return Ok(None);
    };
    Ok(Some(Bound {
        value: node.forced_value(p) + vertex.value,
        vertex,
        l,
    }))
}

/// The variables of a node: forced `F`, free and compatible with them `V`, and the rows and
/// columns that the forced pairs take in each block.
pub(crate) struct NodeSets {
    pub forced: Vec<usize>,
    pub is_forced: Vec<bool>,
    pub in_v: Vec<bool>,
    pub row_used: Vec<Vec<bool>>,
    pub col_used: Vec<Vec<bool>>,
}

impl NodeSets {
    /// `None` when two forced pairs share a row or a column (an empty node).
    pub(crate) fn new(p: &QuadraticProblem, state: &[u8]) -> Option<Self> {
        let n = p.n_vars();
        let mut row_used: Vec<Vec<bool>> = p.blocks.iter().map(|b| vec![false; b.n_rows]).collect();
        let mut col_used: Vec<Vec<bool>> = p.blocks.iter().map(|b| vec![false; b.n_cols]).collect();
        let forced: Vec<usize> = (0..n).filter(|&v| state[v] == FORCED).collect();
        let mut is_forced = vec![false; n];
        for &f in &forced {
            let b = p.var_block[f];
            let (i, j) = p.pair(f);
            if row_used[b][i] || col_used[b][j] {
                return None;
            }
            row_used[b][i] = true;
            col_used[b][j] = true;
            is_forced[f] = true;
        }
        let in_v = (0..n)
            .map(|v| {
                let (b, (i, j)) = (p.var_block[v], p.pair(v));
                state[v] == FREE && !row_used[b][i] && !col_used[b][j]
            })
            .collect();
        Some(NodeSets {
            forced,
            is_forced,
            in_v,
            row_used,
            col_used,
        })
    }

    /// `J(F)`: the objective of the forced pairs alone.
    pub(crate) fn forced_value(&self, p: &QuadraticProblem) -> f64 {
        let mut value = 0.0;
        for &f in &self.forced {
            value += p.c[f];
            let (idx, val) = p.q_row(f);
            for (&j, &q) in idx.iter().zip(val) {
                if self.is_forced[j] {
                    value += q;
                }
            }
        }
        value
    }

    /// The node's state restricted to `V` for the inner problems: everything not in `V` and
    /// not forced is forbidden.
    fn inner_state(&self, state: &[u8]) -> Vec<u8> {
        let mut inner = state.to_vec();
        for (v, s) in inner.iter_mut().enumerate() {
            if *s == FREE && !self.in_v[v] {
                *s = FORBIDDEN;
            }
        }
        inner
    }
}

/// `l_v = c_v + Q_vv + 2 sum_F Q_vf + inner_v` for every `v` in `V` (`+inf` elsewhere, and
/// where a coupled block has no completion).
fn linear_terms(
    p: &QuadraticProblem,
    node: &NodeSets,
    inner_state: &[u8],
    dense: &[Option<DenseBlock>],
) -> Result<Vec<f64>> {
    let n = p.n_vars();
    let mut hungarian = Hungarian::default();
    let mut scratch: Vec<f64> = Vec::new();
    let mut l = vec![f64::INFINITY; n];
    let mut w = vec![0.0; n];
    let mut touched: Vec<usize> = Vec::new();
    let mut blocks_hit = vec![false; p.n_blocks()];
    for (v, lv) in l.iter_mut().enumerate() {
        if !node.in_v[v] {
            continue;
        }
        let (idx, val) = p.q_row(v);
        let mut lin = p.c[v];
        let mut hit: Vec<usize> = Vec::new();
        for (&j, &q) in idx.iter().zip(val) {
            if j == v {
                lin += q;
            } else if node.is_forced[j] {
                lin += 2.0 * q;
            } else if node.in_v[j] && q != 0.0 {
                w[j] = q;
                touched.push(j);
                let b = p.var_block[j];
                if !blocks_hit[b] {
                    blocks_hit[b] = true;
                    hit.push(b);
                }
            }
        }
        let own = p.var_block[v];
        let mut inner = Some(0.0);
        for &b in &hit {
            // Nothing to gain from non-negative couplings into a free block.
            let only_nonneg = p.blocks[b].k.is_none()
                && touched.iter().all(|&j| p.var_block[j] != b || w[j] >= 0.0);
            if only_nonneg && b != own {
                continue;
            }
            let value = match &dense[b] {
                Some(d) => {
                    let skip = (b == own).then(|| p.pair(v));
                    d.fill(p, b, skip, &touched, &w, &mut scratch);
                    let (nr, nc) = if b == own {
                        (d.nr - 1, d.nc - 1)
                    } else {
                        (d.nr, d.nc)
                    };
                    hungarian.solve(nr, nc, &scratch)
                }
                None => {
                    let exclude = (b == own).then_some(v);
                    p.block_vertex(b, &w, Some(inner_state), exclude)?
                        .map(|t| t.0)
                }
            };
            inner = inner.zip(value).map(|(a, x)| a + x);
            if inner.is_none() {
                break;
            }
        }
        for &j in &touched {
            w[j] = 0.0;
        }
        touched.clear();
        for &b in &hit {
            blocks_hit[b] = false;
        }
        if let Some(x) = inner {
            *lv = lin + x;
        }
    }
    Ok(l)
}

/// A block whose remaining rows must all be matched, as a dense matrix of its free pairs.
struct DenseBlock {
    nr: usize,
    nc: usize,
    row_pos: Vec<usize>,
    col_pos: Vec<usize>,
    base: Vec<f64>,
}

impl DenseBlock {
    /// Block `b` of the node as a dense matrix (0 on its free pairs, `+inf` elsewhere) when
    /// its remaining rows must all be matched and it is small; the Hungarian method solves
    /// its inner problems then.
    fn new(p: &QuadraticProblem, b: usize, node: &NodeSets) -> Option<Self> {
        let blk = &p.blocks[b];
        let n_forced = node.forced.iter().filter(|&&f| p.var_block[f] == b).count();
        let rows: Vec<usize> = (0..blk.n_rows).filter(|&i| !node.row_used[b][i]).collect();
        let cols: Vec<usize> = (0..blk.n_cols).filter(|&j| !node.col_used[b][j]).collect();
        let ok = blk
            .k
            .is_some_and(|k| k >= n_forced && k - n_forced == rows.len())
            && rows.len() <= cols.len()
            && rows.len() * cols.len() <= 1 << 16;
        if !ok {
            return None;
        }
        let mut row_pos = vec![usize::MAX; blk.n_rows];
        let mut col_pos = vec![usize::MAX; blk.n_cols];
        for (t, &i) in rows.iter().enumerate() {
            row_pos[i] = t;
        }
        for (t, &j) in cols.iter().enumerate() {
            col_pos[j] = t;
        }
        let mut base = vec![f64::INFINITY; rows.len() * cols.len()];
        for v in p.block_vars(b) {
            if node.in_v[v] {
                let (i, j) = p.pair(v);
                base[row_pos[i] * cols.len() + col_pos[j]] = 0.0;
            }
        }
        Some(DenseBlock {
            nr: rows.len(),
            nc: cols.len(),
            row_pos,
            col_pos,
            base,
        })
    }

    /// Writes into `scratch` the inner cost matrix of block `b`: the base matrix without the
    /// row and column of `skip` (the pair `v` itself, in its own block), with the couplings
    /// `w` of the `touched` variables of this block.
    fn fill(
        &self,
        p: &QuadraticProblem,
        b: usize,
        skip: Option<(usize, usize)>,
        touched: &[usize],
        w: &[f64],
        scratch: &mut Vec<f64>,
    ) {
        let (skip_r, skip_c) = skip.map_or((usize::MAX, usize::MAX), |(i, j)| {
            (self.row_pos[i], self.col_pos[j])
        });
        let nc = if skip.is_some() { self.nc - 1 } else { self.nc };
        // Position of a row / column of the base matrix in the sub-matrix.
        let shift = |t: usize, skip: usize| if t > skip { t - 1 } else { t };
        scratch.clear();
        if skip.is_some() {
            for r in (0..self.nr).filter(|&r| r != skip_r) {
                let row = &self.base[r * self.nc..(r + 1) * self.nc];
                scratch.extend(
                    row.iter()
                        .enumerate()
                        .filter(|&(c, _)| c != skip_c)
                        .map(|t| *t.1),
                );
            }
        } else {
            scratch.extend_from_slice(&self.base);
        }
        for &j in touched {
            if p.var_block[j] != b {
                continue;
            }
            let (i2, j2) = p.pair(j);
            let (r, c) = (self.row_pos[i2], self.col_pos[j2]);
            if r == skip_r || c == skip_c {
                continue;
            }
            scratch[shift(r, skip_r) * nc + shift(c, skip_c)] = w[j];
        }
    }
}
