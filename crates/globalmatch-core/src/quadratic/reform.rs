//! Dual-based reformulation of full-permutation problems (Carraresi & Malucelli 1992): an
//! equivalent objective on the vertices whose Gilmore-Lawler bound is larger.
//!
//! In a block where every row and every column is matched, for a pair `v` and any `alpha`,
//! `beta`, every vertex satisfies `x_v sum_j Q_vj x_j = x_v (sum_j (Q_vj - alpha_{row j} -
//! beta_{col j}) x_j + sum_{r != row v} alpha_r + sum_{s != col v} beta_s)`. Taking the LP
//! duals of `v`'s Gilmore-Lawler inner problem as `alpha`, `beta` moves its value into `c_v`
//! and leaves non-negative reduced couplings `R_vj`; since only `R_vj + R_jv` matters at a
//! vertex, `Q' = (R + R^T) / 2` is symmetric again and its inner problems are worth more.
//! Each round keeps the objective at every vertex and never lowers the bound.

use super::frank_wolfe::Stopper;
use super::lap::Hungarian;
use super::problem::QuadraticProblem;
use crate::error::Result;

/// Largest number of variables reformulated (the dense coupling matrix has `n^2` entries).
const MAX_VARS: usize = 1600;

/// A round that raises the bound by less than this fraction of the remaining gap to the
/// incumbent ends the rounds: later rounds gain less and less, and each costs about as much as
/// a few branch-and-bound nodes.
const MIN_GAIN: f64 = 0.01;

/// The reformulated problem after at most `rounds` rounds, with the number of rounds applied;
/// `None` when the problem is not a single full-permutation block on a full support, is too
/// large, or does not gain. The rounds stop when one adds less than 1e-6 relative to the
/// bound, or, given the value of an incumbent vertex, when the bound comes within `close` of it
/// (the search then ends at the root) or a round closes less than [`MIN_GAIN`] of the gap.
pub(crate) fn reformulate(
    p: &QuadraticProblem,
    rounds: usize,
    stop: &Stopper<'_>,
    incumbent: Option<(f64, f64)>,
) -> Result<Option<(QuadraticProblem, usize)>> {
    if p.n_blocks() != 1 || rounds == 0 {
        return Ok(None);
    }
    let blk = &p.blocks[0];
    let n = blk.n_rows;
    let nv = p.n_vars();
    if blk.n_cols != n || blk.k != Some(n) || nv != n * n || nv > MAX_VARS || n < 3 {
        return Ok(None);
    }
    // Dense Q over (row, col) = r * n + s; variable v is pair (rows[v], cols[v]).
    let id = |v: usize| {
        let (r, s) = p.pair(v);
        r * n + s
    };
    let mut var_of = vec![0usize; nv];
    for v in 0..nv {
        var_of[id(v)] = v;
    }
    let mut q = vec![0.0f64; nv * nv];
    let mut c = vec![0.0f64; nv];
    for v in 0..nv {
        let a = id(v);
        c[a] = p.c[v];
        let (idx, val) = p.q_row(v);
        for (&j, &x) in idx.iter().zip(val) {
            let b = id(j);
            if a == b {
                c[a] += x;
            } else if a / n != b / n && a % n != b % n {
                q[a * nv + b] += x;
            }
        }
    }
    let mut h = Hungarian::default();
    let m = n - 1;
    let mut sub = vec![0.0; m * m];
    let mut r_mat = vec![0.0; nv * nv];
    let mut l = vec![0.0; nv];
    let mut best = f64::NEG_INFINITY;
    let mut n_rounds = 0;
    for _ in 0..rounds {
        if stop.should_stop() {
            break;
        }
        // Inner problems with duals: l = c + inner, reduced couplings R >= 0.
        for a in 0..nv {
            let (r0, s0) = (a / n, a % n);
            for (ri, r) in (0..n).filter(|&r| r != r0).enumerate() {
                for (si, s) in (0..n).filter(|&s| s != s0).enumerate() {
                    sub[ri * m + si] = q[a * nv + r * n + s];
                }
            }
            let Some(val) = h.solve(m, m, &sub) else {
                return Ok(None);
            };
            let (u, w) = h.duals();
            l[a] = c[a] + val;
            for (ri, r) in (0..n).filter(|&r| r != r0).enumerate() {
                for (si, s) in (0..n).filter(|&s| s != s0).enumerate() {
                    r_mat[a * nv + r * n + s] = (sub[ri * m + si] - u[ri] - w[si]).max(0.0);
                }
            }
        }
        // The Gilmore-Lawler bound of the current form: an assignment on l.
        let Some(bound) = h.solve(n, n, &l) else {
            return Ok(None);
        };
        if n_rounds > 0 && bound <= best + 1e-6 * best.abs().max(1.0) {
            break;
        }
        let last = std::mem::replace(&mut best, bound);
        n_rounds += 1;
        c.copy_from_slice(&l);
        for a in 0..nv {
            for b in a..nv {
                let x = 0.5 * (r_mat[a * nv + b] + r_mat[b * nv + a]);
                q[a * nv + b] = x;
                q[b * nv + a] = x;
            }
        }
        if let Some((inc, close)) = incumbent {
            let stalled = n_rounds > 1 && bound - last < MIN_GAIN * (inc - last);
            if bound >= inc - close || stalled {
                break;
            }
        }
    }
    if n_rounds < 2 {
        return Ok(None); // the first round only restates the original bound
    }
    // Compressed rows in variable order (q is symmetric by construction).
    let mut q_ptr = Vec::with_capacity(nv + 1);
    q_ptr.push(0);
    let mut q_idx = Vec::new();
    let mut q_val = Vec::new();
    let mut row: Vec<(usize, f64)> = Vec::with_capacity(nv);
    for v in 0..nv {
        let a = id(v);
        row.clear();
        for (b, &x) in q[a * nv..(a + 1) * nv].iter().enumerate() {
            if x != 0.0 {
                row.push((var_of[b], x));
            }
        }
        if row.windows(2).any(|w| w[0].0 > w[1].0) {
            row.sort_unstable_by_key(|t| t.0);
        }
        q_idx.extend(row.iter().map(|t| t.0));
        q_val.extend(row.iter().map(|t| t.1));
        q_ptr.push(q_idx.len());
    }
    let cv: Vec<f64> = (0..nv).map(|v| c[id(v)]).collect();
    let reformed = p.with_objective(cv, q_ptr, q_idx, q_val);
    Ok(Some((reformed, n_rounds)))
}
