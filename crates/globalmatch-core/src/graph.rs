//! Cost graphs: the support pairs of a (p1 x p2) problem and their costs.
//!
//! A support pair is a variable that exists; a pair outside the support does not exist at all
//! (the paper's squeezed `q^c`, Sec. 2.8). Costs are finite `f64`. Two storage layouts:
//!
//! * [`DenseCost`]: a row-major `p1 x p2` slice, every pair in the support;
//! * [`CsrCost`]: compressed sparse rows, borrowing or owning its arrays, O(nnz) memory.
//!
//! Both are validated by their constructors (index ranges, duplicates, finiteness) so that the
//! solvers can trust them.

use std::borrow::Cow;

use crate::error::{Error, Result};

/// Largest number of rows or columns: indices are stored as `u32` internally.
pub const MAX_DIM: usize = (u32::MAX - 1) as usize;

/// Read access to the support pairs and costs of a bipartite problem, row by row.
pub trait CostGraph: Sync {
    /// Number of rows (points of the first set).
    fn n_rows(&self) -> usize;
    /// Number of columns (points of the second set).
    fn n_cols(&self) -> usize;
    /// Number of support pairs.
    fn nnz(&self) -> usize;
    /// Calls `f(col, cost)` for every support pair of row `i`, in storage order.
    fn for_each_in_row<F: FnMut(usize, f64)>(&self, i: usize, f: F);
    /// The costs of row `i` for columns `0..n_cols` when every pair is in the support
    /// (dense storage); `None` for sparse graphs. Solvers use it to pick array-based searches.
    #[inline]
    fn dense_row(&self, _i: usize) -> Option<&[f64]> {
        None
    }
}

fn check_dims(n_rows: usize, n_cols: usize) -> Result<()> {
    if n_rows > MAX_DIM || n_cols > MAX_DIM {
        return Err(Error::invalid(
            "cost",
            format!("shape ({n_rows}, {n_cols}) is too large: at most {MAX_DIM} rows and columns"),
        ));
    }
    Ok(())
}

fn non_finite(i: usize, j: usize, v: f64) -> Error {
    Error::invalid(
        "cost",
        format!("must be finite; got {v} at (row {i}, col {j}) (use the support to exclude pairs)"),
    )
}

/// Every pair is in the support; costs in row-major order.
#[derive(Debug, Clone, Copy)]
pub struct DenseCost<'a> {
    n_rows: usize,
    n_cols: usize,
    values: &'a [f64],
}

impl<'a> DenseCost<'a> {
    /// Wraps a row-major `n_rows x n_cols` cost slice, checking its length and finiteness.
    pub fn new(n_rows: usize, n_cols: usize, values: &'a [f64]) -> Result<Self> {
        check_dims(n_rows, n_cols)?;
        let expected = n_rows.checked_mul(n_cols);
        if expected != Some(values.len()) {
            return Err(Error::invalid(
                "cost",
                format!("has {} values, expected {n_rows} x {n_cols}", values.len()),
            ));
        }
        if let Some(pos) = values.iter().position(|v| !v.is_finite()) {
            return Err(non_finite(pos / n_cols, pos % n_cols, values[pos]));
        }
        Ok(DenseCost {
            n_rows,
            n_cols,
            values,
        })
    }
}

impl CostGraph for DenseCost<'_> {
    fn n_rows(&self) -> usize {
        self.n_rows
    }
    fn n_cols(&self) -> usize {
        self.n_cols
    }
    fn nnz(&self) -> usize {
        self.values.len()
    }
    #[inline]
    fn for_each_in_row<F: FnMut(usize, f64)>(&self, i: usize, mut f: F) {
        let row = &self.values[i * self.n_cols..(i + 1) * self.n_cols];
        for (j, &c) in row.iter().enumerate() {
            f(j, c);
        }
    }
    #[inline]
    fn dense_row(&self, i: usize) -> Option<&[f64]> {
        Some(&self.values[i * self.n_cols..(i + 1) * self.n_cols])
    }
}

/// An index type of a CSR structure: `u32` when we build it, `i64` when borrowed from numpy.
pub trait Index: Copy + Send + Sync {
    /// The index as `usize`, or `None` when negative or too large.
    fn to_usize(self) -> Option<usize>;
}

impl Index for u32 {
    #[inline]
    fn to_usize(self) -> Option<usize> {
        Some(self as usize)
    }
}

impl Index for i64 {
    #[inline]
    fn to_usize(self) -> Option<usize> {
        usize::try_from(self).ok()
    }
}

/// Compressed sparse rows: row `i` holds the pairs `indptr[i]..indptr[i+1]` of `indices` (the
/// columns, strictly increasing within a row after validation) and `values` (the costs).
#[derive(Debug, Clone)]
pub struct CsrCost<'a, I: Index + 'static> {
    n_rows: usize,
    n_cols: usize,
    indptr: Cow<'a, [usize]>,
    indices: Cow<'a, [I]>,
    values: Cow<'a, [f64]>,
}

impl<'a, I: Index + 'static> CsrCost<'a, I>
where
    [I]: ToOwned<Owned = Vec<I>>,
{
    pub(crate) fn validated(
        n_rows: usize,
        n_cols: usize,
        indptr: Cow<'a, [usize]>,
        indices: Cow<'a, [I]>,
        values: Cow<'a, [f64]>,
    ) -> Result<Self> {
        check_dims(n_rows, n_cols)?;
        if indices.len() != values.len() {
            return Err(Error::invalid(
                "cost",
                format!(
                    "has {} column indices but {} values",
                    indices.len(),
                    values.len()
                ),
            ));
        }
        if indptr.len() != n_rows + 1 || indptr[0] != 0 || indptr[n_rows] != indices.len() {
            return Err(Error::invalid(
                "cost",
                format!(
                    "row pointer must have {} entries from 0 to {}",
                    n_rows + 1,
                    indices.len()
                ),
            ));
        }
        // One pass: monotone rows, columns in range and unique within the row, finite costs.
        // `seen[j]` holds 1 + the last row that used column j.
        let mut seen = vec![0u32; n_cols];
        for i in 0..n_rows {
            let (lo, hi) = (indptr[i], indptr[i + 1]);
            if hi < lo || hi > indices.len() {
                return Err(Error::invalid(
                    "cost",
                    format!("row pointer decreases at row {i}"),
                ));
            }
            let stamp = i as u32 + 1;
            for e in lo..hi {
                let j = match indices[e].to_usize() {
                    Some(j) if j < n_cols => j,
                    _ => {
                        return Err(Error::invalid(
                            "cost",
                            format!(
                                "column index at entry {e} (row {i}) is out of range for {n_cols} columns"
                            ),
                        ))
                    }
                };
                if seen[j] == stamp {
                    return Err(Error::invalid(
                        "cost",
                        format!("has the pair (row {i}, col {j}) more than once"),
                    ));
                }
                seen[j] = stamp;
                let v = values[e];
                if !v.is_finite() {
                    return Err(non_finite(i, j, v));
                }
            }
        }
        Ok(CsrCost {
            n_rows,
            n_cols,
            indptr,
            indices,
            values,
        })
    }

    /// Borrows a CSR structure (as scipy stores it: row pointer, column indices, values).
    /// Columns need not be sorted within a row, but must be unique.
    pub fn from_csr(
        n_rows: usize,
        n_cols: usize,
        indptr: &[i64],
        indices: &'a [I],
        values: &'a [f64],
    ) -> Result<Self> {
        check_dims(n_rows, n_cols)?;
        let mut ptr = Vec::with_capacity(indptr.len());
        for (i, &p) in indptr.iter().enumerate() {
            let p = usize::try_from(p).map_err(|_| {
                Error::invalid("cost", format!("row pointer is negative at entry {i}"))
            })?;
            ptr.push(p);
        }
        if ptr.len() != n_rows + 1 {
            return Err(Error::invalid(
                "cost",
                format!(
                    "row pointer has {} entries, expected {}",
                    ptr.len(),
                    n_rows + 1
                ),
            ));
        }
        Self::validated(
            n_rows,
            n_cols,
            Cow::Owned(ptr),
            Cow::Borrowed(indices),
            Cow::Borrowed(values),
        )
    }
}

impl<I: Index + 'static> CsrCost<'_, I> {
    /// The same support (row pointer and columns, borrowed, not re-checked) with other costs,
    /// in this graph's storage order: `values[e]` is the cost of the `e`-th stored pair. Only
    /// the length and the finiteness of `values` are checked.
    pub fn with_values<'b>(&'b self, values: &'b [f64]) -> Result<CsrCost<'b, I>> {
        if values.len() != self.values.len() {
            return Err(Error::invalid(
                "cost",
                format!(
                    "has {} values, expected {} (one per support pair)",
                    values.len(),
                    self.values.len()
                ),
            ));
        }
        if let Some(e) = values.iter().position(|v| !v.is_finite()) {
            // The row whose range holds entry e: the last i with indptr[i] <= e.
            let i = self.indptr.partition_point(|&p| p <= e).saturating_sub(1);
            let j = self.indices[e].to_usize().unwrap_or(0);
            return Err(non_finite(i, j, values[e]));
        }
        Ok(CsrCost {
            n_rows: self.n_rows,
            n_cols: self.n_cols,
            indptr: Cow::Borrowed(&self.indptr),
            indices: Cow::Borrowed(&self.indices),
            values: Cow::Borrowed(values),
        })
    }
}

impl<'a> CsrCost<'a, i64> {
    /// Builds from coordinate (COO) triplets without copying the columns and values when the
    /// rows are already sorted (non-decreasing); otherwise a counting sort by row copies them.
    pub fn from_coo(
        n_rows: usize,
        n_cols: usize,
        rows: &'a [i64],
        cols: &'a [i64],
        values: &'a [f64],
    ) -> Result<CooCsr<'a>> {
        check_dims(n_rows, n_cols)?;
        if rows.len() != cols.len() || rows.len() != values.len() {
            return Err(Error::invalid(
                "cost",
                format!(
                    "rows, cols and values must have equal lengths, got {}, {} and {}",
                    rows.len(),
                    cols.len(),
                    values.len()
                ),
            ));
        }
        let mut counts = vec![0usize; n_rows + 1];
        let mut sorted = true;
        let mut prev = 0usize;
        for (e, &r) in rows.iter().enumerate() {
            let r = match r.to_usize() {
                Some(r) if r < n_rows => r,
                _ => {
                    return Err(Error::invalid(
                        "cost",
                        format!("row index {r} at entry {e} is out of range for {n_rows} rows"),
                    ))
                }
            };
            sorted &= r >= prev;
            prev = r;
            counts[r + 1] += 1;
        }
        for i in 0..n_rows {
            counts[i + 1] += counts[i];
        }
        if sorted {
            let csr = CsrCost::validated(
                n_rows,
                n_cols,
                Cow::Owned(counts),
                Cow::Borrowed(cols),
                Cow::Borrowed(values),
            )?;
            return Ok(CooCsr::Borrowed(csr));
        }
        // Counting sort by row, stable (so ties keep input order), into owned u32 columns.
        let m = rows.len();
        let mut next = counts.clone();
        let mut new_cols = vec![0u32; m];
        let mut new_vals = vec![0f64; m];
        for e in 0..m {
            let r = rows[e] as usize; // checked above
            let j = match cols[e].to_usize() {
                Some(j) if j < n_cols => j,
                _ => {
                    return Err(Error::invalid(
                        "cost",
                        format!(
                            "column index {} at entry {e} is out of range for {n_cols} columns",
                            cols[e]
                        ),
                    ))
                }
            };
            let slot = next[r];
            next[r] += 1;
            new_cols[slot] = j as u32;
            new_vals[slot] = values[e];
        }
        let csr = CsrCost::validated(
            n_rows,
            n_cols,
            Cow::Owned(counts),
            Cow::Owned(new_cols),
            Cow::Owned(new_vals),
        )?;
        Ok(CooCsr::Sorted(csr))
    }
}

impl CsrCost<'static, u32> {
    /// Collects the support of a dense cost matrix given by a row-major boolean mask.
    pub fn from_dense_mask(
        n_rows: usize,
        n_cols: usize,
        cost: &[f64],
        mask: &[bool],
    ) -> Result<Self> {
        check_dims(n_rows, n_cols)?;
        let expected = n_rows.checked_mul(n_cols);
        if expected != Some(cost.len()) {
            return Err(Error::invalid(
                "cost",
                format!("has {} values, expected {n_rows} x {n_cols}", cost.len()),
            ));
        }
        if mask.len() != cost.len() {
            return Err(Error::invalid(
                "support",
                format!(
                    "has {} entries, expected {n_rows} x {n_cols} like `cost`",
                    mask.len()
                ),
            ));
        }
        let mut indptr = Vec::with_capacity(n_rows + 1);
        indptr.push(0usize);
        let mut indices = Vec::new();
        let mut values = Vec::new();
        for i in 0..n_rows {
            for j in 0..n_cols {
                let e = i * n_cols + j;
                if mask[e] {
                    let v = cost[e];
                    if !v.is_finite() {
                        return Err(non_finite(i, j, v));
                    }
                    indices.push(j as u32);
                    values.push(v);
                }
            }
            indptr.push(indices.len());
        }
        Ok(CsrCost {
            n_rows,
            n_cols,
            indptr: Cow::Owned(indptr),
            indices: Cow::Owned(indices),
            values: Cow::Owned(values),
        })
    }

    /// Builds an owned CSR structure from `(row, col, cost)` triplets (any order).
    pub fn from_triplets(
        n_rows: usize,
        n_cols: usize,
        triplets: &[(usize, usize, f64)],
    ) -> Result<Self> {
        check_dims(n_rows, n_cols)?;
        let mut counts = vec![0usize; n_rows + 1];
        for (e, &(r, c, _)) in triplets.iter().enumerate() {
            if r >= n_rows || c >= n_cols {
                return Err(Error::invalid(
                    "cost",
                    format!("pair ({r}, {c}) at entry {e} is out of range for shape ({n_rows}, {n_cols})"),
                ));
            }
            counts[r + 1] += 1;
        }
        for i in 0..n_rows {
            counts[i + 1] += counts[i];
        }
        let mut next = counts.clone();
        let mut indices = vec![0u32; triplets.len()];
        let mut values = vec![0f64; triplets.len()];
        for &(r, c, v) in triplets {
            indices[next[r]] = c as u32;
            values[next[r]] = v;
            next[r] += 1;
        }
        CsrCost::validated(
            n_rows,
            n_cols,
            Cow::Owned(counts),
            Cow::Owned(indices),
            Cow::Owned(values),
        )
    }
}

/// The transpose of a cost graph (columns as rows) as an owned CSR structure, in `O(nnz)`
/// time and memory (a counting sort by column). Columns stay increasing within each new row
/// when the rows of `g` are visited in order, so ties keep the same index order.
pub fn transpose<G: CostGraph>(g: &G) -> Result<CsrCost<'static, u32>> {
    let (n1, n2) = (g.n_rows(), g.n_cols());
    let mut counts = vec![0usize; n2 + 1];
    for i in 0..n1 {
        g.for_each_in_row(i, |j, _| counts[j + 1] += 1);
    }
    for j in 0..n2 {
        counts[j + 1] += counts[j];
    }
    let m = counts[n2];
    let mut next = counts.clone();
    let mut indices = vec![0u32; m];
    let mut values = vec![0f64; m];
    for i in 0..n1 {
        g.for_each_in_row(i, |j, c| {
            indices[next[j]] = i as u32;
            values[next[j]] = c;
            next[j] += 1;
        });
    }
    CsrCost::validated(
        n2,
        n1,
        Cow::Owned(counts),
        Cow::Owned(indices),
        Cow::Owned(values),
    )
}

/// What [`CsrCost::from_coo`] built: borrowed columns (rows were sorted) or sorted copies.
#[derive(Debug, Clone)]
pub enum CooCsr<'a> {
    /// The input rows were sorted: columns and values are borrowed.
    Borrowed(CsrCost<'a, i64>),
    /// The input was sorted by row into owned arrays.
    Sorted(CsrCost<'static, u32>),
}

impl<I: Index + 'static> CostGraph for CsrCost<'_, I> {
    fn n_rows(&self) -> usize {
        self.n_rows
    }
    fn n_cols(&self) -> usize {
        self.n_cols
    }
    fn nnz(&self) -> usize {
        self.values.len()
    }
    #[inline]
    fn for_each_in_row<F: FnMut(usize, f64)>(&self, i: usize, mut f: F) {
        let (lo, hi) = (self.indptr[i], self.indptr[i + 1]);
        for (&j, &c) in self.indices[lo..hi].iter().zip(&self.values[lo..hi]) {
            // Validated at construction: in range and non-negative.
            f(j.to_usize().unwrap_or(0), c);
        }
    }
}
