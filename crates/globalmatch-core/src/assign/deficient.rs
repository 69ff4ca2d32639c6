//! A least-cost maximum matching that leaves rows and columns over, by the
//! Dulmage-Mendelsohn split of [`deficiency_split`]: part `B` (rows outside `Z`)
//! row-complete, part `A` (columns in `Z`) column-complete, each solved on the row-complete
//! path (part `A` as its transpose). [`split`] builds the two parts, [`join`] reads the
//! answer of the whole problem off their answers.
//!
//! The two certificates join into one of `Exact(k_max)`: with `lam` at least every row dual
//! of `B`, every column dual of `A` and `u_i + v_j - c_ij` on the pairs between them (in no
//! maximum matching), `B`'s rows and `A`'s columns move by `-lam`; every pair stays feasible,
//! the signs hold, and the duality gap stays zero because exactly `|B rows| + |A cols|` =
//! `k_max` pairs take `lam`.

use std::borrow::Cow;

use super::cardinality::deficiency_split;
use super::Assignment;
use crate::error::{Error, Result};
use crate::graph::{CostGraph, CsrCost};

const NONE: u32 = u32::MAX;

/// The two parts of the split, with the maps back to the problem's rows and columns.
pub(super) struct Parts {
    /// Part `B`, row-complete: the rows outside `Z` and the columns outside `Z`.
    pub(super) b: CsrCost<'static, u32>,
    /// Part `A` transposed, row-complete: the columns in `Z` as rows, the rows in `Z` as
    /// columns.
    pub(super) a: CsrCost<'static, u32>,
    b_rows: Vec<usize>,
    b_cols: Vec<usize>,
    a_rows: Vec<usize>,
    a_cols: Vec<usize>,
    /// Per column of the problem, its row in part `A` (`NONE`: not in `Z`).
    a_col: Vec<u32>,
    /// The size of a maximum matching.
    size: usize,
}

/// Splits the problem into part `B` and the transpose of part `A`.
///
/// # Errors
/// [`Error::Internal`] if a part is not a valid graph (it always is).
pub(super) fn split<G: CostGraph>(g: &G) -> Result<Parts> {
    let (n1, n2) = (g.n_rows(), g.n_cols());
    let split = deficiency_split(g);
    // New indices: B's rows and columns, and A's columns (the rows of its transpose) and rows.
    let number = |keep: &dyn Fn(usize) -> bool, n: usize| -> (Vec<u32>, Vec<usize>) {
        let mut index = vec![NONE; n];
        let mut back = Vec::new();
        for (x, slot) in index.iter_mut().enumerate() {
            if keep(x) {
                *slot = back.len() as u32;
                back.push(x);
            }
        }
        (index, back)
    };
    let (_, b_rows) = number(&|i| !split.row_in_z[i], n1);
    let (b_col, b_cols) = number(&|j| !split.col_in_z[j], n2);
    let (a_row, a_rows) = number(&|i| split.row_in_z[i], n1);
    let (a_col, a_cols) = number(&|j| split.col_in_z[j], n2);
    // Part B in CSR order; part A transposed by a counting sort on its columns.
    let (mut b_ptr, mut b_idx, mut b_val) = (vec![0usize], Vec::new(), Vec::new());
    let mut a_count = vec![0usize; a_cols.len() + 1];
    for &i in &b_rows {
        g.for_each_in_row(i, |j, c| {
            if b_col[j] != NONE {
                b_idx.push(b_col[j]);
                b_val.push(c);
            }
        });
        b_ptr.push(b_idx.len());
    }
    for &i in &a_rows {
        g.for_each_in_row(i, |j, _| a_count[a_col[j] as usize + 1] += 1);
    }
    for t in 0..a_cols.len() {
        a_count[t + 1] += a_count[t];
    }
    let mut next = a_count.clone();
    let mut a_idx = vec![0u32; a_count[a_cols.len()]];
    let mut a_val = vec![0f64; a_idx.len()];
    for &i in &a_rows {
        g.for_each_in_row(i, |j, c| {
            let t = a_col[j] as usize;
            a_idx[next[t]] = a_row[i];
            a_val[next[t]] = c;
            next[t] += 1;
        });
    }
    let b = CsrCost::validated(
        b_rows.len(),
        b_cols.len(),
        Cow::Owned(b_ptr),
        Cow::Owned(b_idx),
        Cow::Owned(b_val),
    )
    .map_err(|e| Error::from_validated("maximum matching, row-complete part", e))?;
    let a = CsrCost::validated(
        a_cols.len(),
        a_rows.len(),
        Cow::Owned(a_count),
        Cow::Owned(a_idx),
        Cow::Owned(a_val),
    )
    .map_err(|e| Error::from_validated("maximum matching, column-complete part", e))?;
    Ok(Parts {
        b,
        a,
        b_rows,
        b_cols,
        a_rows,
        a_cols,
        a_col,
        size: split.size,
    })
}

/// The matching and certificate of the whole problem from the row-complete answers `b` of
/// part `B` and `a` of part `A` transposed (internal minimisation duals: `sign` times the
/// costs).
pub(super) fn join<G: CostGraph>(
    g: &G,
    sign: f64,
    parts: &Parts,
    b: &Assignment,
    a: &Assignment,
) -> Assignment {
    let (n1, n2) = (g.n_rows(), g.n_cols());
    let Parts {
        b_rows,
        b_cols,
        a_rows,
        a_cols,
        a_col,
        ..
    } = parts;
    // Internal (minimisation) duals: B's row duals and A's column duals (the row duals of
    // its transpose) have free sign; the others are <= 0 and 0 where unmatched.
    let mut lam = b
        .row_dual
        .iter()
        .chain(&a.row_dual)
        .copied()
        .fold(f64::NEG_INFINITY, f64::max);
    for (t, &i) in b_rows.iter().enumerate() {
        g.for_each_in_row(i, |j, c| {
            if a_col[j] != NONE {
                lam = lam.max(b.row_dual[t] + a.row_dual[a_col[j] as usize] - sign * c);
            }
        });
    }
    if !lam.is_finite() {
        lam = 0.0;
    }
    let mut row_dual = vec![0.0; n1];
    let mut col_dual = vec![0.0; n2];
    for (t, &i) in b_rows.iter().enumerate() {
        row_dual[i] = b.row_dual[t] - lam;
    }
    for (t, &j) in b_cols.iter().enumerate() {
        col_dual[j] = b.col_dual[t];
    }
    for (t, &i) in a_rows.iter().enumerate() {
        row_dual[i] = a.col_dual[t];
    }
    for (t, &j) in a_cols.iter().enumerate() {
        col_dual[j] = a.row_dual[t] - lam;
    }
    let mut pairs: Vec<(usize, usize)> = b
        .row_ind
        .iter()
        .zip(&b.col_ind)
        .map(|(&r, &c)| (b_rows[r], b_cols[c]))
        .chain(
            a.row_ind
                .iter()
                .zip(&a.col_ind)
                .map(|(&c, &r)| (a_rows[r], a_cols[c])),
        )
        .collect();
    pairs.sort_unstable();
    debug_assert_eq!(pairs.len(), parts.size);
    let (row_ind, col_ind) = pairs.into_iter().unzip();
    Assignment {
        row_ind,
        col_ind,
        cost: b.cost + a.cost,
        row_dual,
        col_dual,
        k_dual: lam,
        curve: None,
        n_searches: b.n_searches + a.n_searches,
    }
}
