//! Jonker-Volgenant (LAPJV) for dense costs with every row matched.
//!
//! Jonker & Volgenant, *A shortest augmenting path algorithm for dense and sparse linear
//! assignment problems*, Computing 38 (1987). Column prices `v` and the implicit row duals
//! `u_i = min_j (c_ij - v_j)` keep every reduced cost `c_ij - u_i - v_j` non-negative, with
//! equality on the matched pairs. Three phases:
//!
//! 1. (square only) column reduction: `v_j = min_i c_ij`, each column offered to its cheapest
//!    row (ties: the smallest row; a row keeps its first such column), then reduction
//!    transfer: a row that got exactly one column lowers that column's price by its second
//!    best reduced cost;
//! 2. augmenting row reduction, two passes: a free row takes its cheapest column, lowering
//!    its price so that the second best column ties, and the row it displaces is processed
//!    next (an auction step that keeps the duals exact);
//! 3. one shortest augmenting path per remaining free row: an array-based Dijkstra over the
//!    columns that settles every column at the current minimum distance at once (the "todo"
//!    list of LAPJV), then lowers the prices of the settled columns.
//!
//! Prices only go down in phases 2 and 3 and only on columns that are (and stay) matched, so
//! with `v = 0` at the start (every rectangular problem skips phase 1) the columns left
//! unmatched keep `v_j = 0` and every `v_j <= 0`: the certificate of the rows-complete family
//! needs nothing more. A square problem shifts `v` by its maximum into `u` instead.
//!
//! Problems with at least [`SPARSE_MIN_ROWS`] rows first try a sparse warm start: the about
//! [`CANDIDATES`] cheapest pairs of each row (plus `(i, i)`, so that every row can be
//! matched) are solved exactly by the shortest-path solver, and its column duals are checked
//! against the whole matrix in one pass (`min_j (c_ij - v_j)` for every row). On costs
//! without structure the optimum almost always lies among the cheap pairs: the answer is then
//! certified by that pass, after about three reads of the matrix instead of dozens. Rows whose
//! check fails (by more than `1e-12 max |c|`) are unmatched and re-matched by phase 3 with
//! those prices (square problems); when more than 1/64 of the rows fail, or a
//! rectangular problem has any, the run starts over with phases 1-3. When the cheap pairs of
//! all rows crowd into less than half of the columns (rows alike), the warm start is skipped.
//! Either way the certificate is the one described here, checked on every pair.
//!
//! Floating point: a reduced cost that rounds below the current distance is treated as equal
//! to it (Dijkstra labels never decrease), and the row duals are read off at the end as
//! `u_i = c_{i,x(i)} - v_{x(i)}`, so matched pairs are tight to one rounding. Ties are broken
//! by index throughout: the result is deterministic.

use super::checks::check_magnitude;
use super::{ssp, Assignment, Constraint};
use crate::error::{Error, Result};
use crate::graph::{CostGraph, CsrCost};

const NONE: u32 = u32::MAX;

/// A candidate pair `(row, column, signed cost)`.
type Pair = (usize, usize, f64);

/// Dense problems with fewer rows or columns than this take the shortest augmenting path
/// method of [`super::ssp`] instead.
const JV_MIN_SIDE: usize = 64;

/// Solves a dense problem with [`solve_dense_rows`] when it fits: every pair in the support
/// (`g.dense_row` is `Some`), and every row matched (`Rows`, or `Exact(Some(n_rows))` /
/// `Exact(None)` with `n_rows <= n_cols`) or every column matched (`Exact(Some(n_cols))` /
/// `Exact(None)` with `n_rows > n_cols`: solved on the transposed copy). Returns `None` for
/// any other problem. `sign` is `1` to minimise, `-1` to maximise; the result is in the
/// signed costs, as the shortest-path solver returns it.
pub(super) fn try_solve<G: CostGraph>(
    g: &G,
    constraint: Constraint,
    sign: f64,
) -> Result<Option<Assignment>> {
    let (n1, n2) = (g.n_rows(), g.n_cols());
    // Small problems keep the row-at-a-time path: as fast at that size, and its choice among
    // equal optima is scipy's (row i takes the first cheapest column left), which
    // `globalmatch.compat` reproduces.
    if n1.min(n2) < JV_MIN_SIDE {
        return Ok(None);
    }
    let Some(rows) = (0..n1)
        .map(|i| g.dense_row(i).filter(|r| r.len() == n2))
        .collect::<Option<Vec<&[f64]>>>()
    else {
        return Ok(None);
    };
    let exact = match constraint {
        Constraint::Rows if n1 <= n2 => false,
        Constraint::Exact(None) => true,
        Constraint::Exact(Some(k)) if k == n1.min(n2) => true,
        _ => return Ok(None),
    };
    if n1 <= n2 {
        let mut a = solve_dense_rows(&rows, n2, sign)?;
        if exact {
            to_exact(&mut a.row_dual, &mut a.k_dual);
        }
        return Ok(Some(a));
    }
    // Every column matched: solve the transposed problem and swap the roles back.
    let mut t = vec![0.0; n1 * n2];
    for (i, row) in rows.iter().enumerate() {
        for (j, &c) in row.iter().enumerate() {
            t[j * n1 + i] = c;
        }
    }
    let t_rows: Vec<&[f64]> = t.chunks_exact(n1).collect();
    let b = solve_dense_rows(&t_rows, n1, sign)?;
    let mut pairs: Vec<(usize, usize)> = b.col_ind.iter().copied().zip(b.row_ind).collect();
    pairs.sort_unstable();
    let mut a = Assignment {
        row_ind: pairs.iter().map(|p| p.0).collect(),
        col_ind: pairs.iter().map(|p| p.1).collect(),
        cost: b.cost,
        row_dual: b.col_dual,
        col_dual: b.row_dual,
        k_dual: 0.0,
        curve: None,
        n_searches: b.n_searches,
    };
    to_exact(&mut a.col_dual, &mut a.k_dual);
    Ok(Some(a))
}

/// Moves the largest of the free-sign duals `w` (every one of them on a matched line) into
/// the cardinality dual, so that `w <= 0`: the certificate of `Exact(Some(k))` with `k` the
/// number of rows (or columns).
fn to_exact(w: &mut [f64], lam: &mut f64) {
    let top = w.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    if top.is_finite() {
        for x in w.iter_mut() {
            *x = (*x - top).min(0.0) + 0.0;
        }
        *lam = top + 0.0;
    }
}

/// Jonker-Volgenant on a dense problem given by its rows (`rows[i]` has the `n_cols` costs of
/// row `i`), `rows.len() <= n_cols`, every row matched. `sign` is `1` to minimise, `-1` to
/// maximise (costs are multiplied by it). The result carries the certificate of
/// [`Constraint::Rows`] in the signed costs: `u_i + v_j <= sign c_ij`, tight on the matched
/// pairs, `v <= 0`, `v_j = 0` on unmatched columns, `u` of free sign.
///
/// # Errors
/// [`Error::InvalidInput`] when there are more rows than columns, a row has the wrong length,
/// or the costs are too large for exact arithmetic.
pub(super) fn solve_dense_rows(rows: &[&[f64]], n_cols: usize, sign: f64) -> Result<Assignment> {
    let n1 = rows.len();
    if n1 > n_cols {
        return Err(Error::invalid(
            "cost",
            format!("has more rows than columns ({n1} > {n_cols}): every row cannot be matched"),
        ));
    }
    if let Some(i) = rows.iter().position(|r| r.len() != n_cols) {
        return Err(Error::invalid(
            "cost",
            format!("row {i} has {} values, expected {n_cols}", rows[i].len()),
        ));
    }
    if sign < 0.0 {
        Jv::<true>::new(rows, n_cols).run()
    } else {
        Jv::<false>::new(rows, n_cols).run()
    }
}

/// Problems with at least this many rows start from the solution on candidate pairs
/// ([`Jv::warm_start`]).
const SPARSE_MIN_ROWS: usize = 256;
/// Candidate pairs per row, about.
const CANDIDATES: usize = 24;
/// Columns sampled per row to set the candidate threshold.
const SAMPLE: usize = 256;
/// The warm start is dropped when more than `1 / MAX_REPAIR_FRACTION` of the rows need a
/// dense search: a repair search starts from prices that are optimal for the candidates, and
/// can be long (with 10 candidates per row on uniform 3000^2 costs, 656 repairs took 3 s
/// where the dense initialisation takes 0.15 s).
const MAX_REPAIR_FRACTION: usize = 64;

/// The state of one run; `NEG` negates the costs (maximisation).
struct Jv<'a, const NEG: bool> {
    rows: &'a [&'a [f64]],
    n_cols: usize,
    /// Column prices.
    v: Vec<f64>,
    /// Column of each row (`NONE`: free).
    x: Vec<u32>,
    /// Row of each column (`NONE`: free).
    y: Vec<u32>,
    n_searches: usize,
}

impl<'a, const NEG: bool> Jv<'a, NEG> {
    #[inline(always)]
    fn c(c: f64) -> f64 {
        if NEG {
            -c
        } else {
            c
        }
    }

    fn new(rows: &'a [&'a [f64]], n_cols: usize) -> Self {
        Jv {
            rows,
            n_cols,
            v: vec![0.0; n_cols],
            x: vec![NONE; rows.len()],
            y: vec![NONE; n_cols],
            n_searches: 0,
        }
    }

    fn run(mut self) -> Result<Assignment> {
        let n1 = self.rows.len();
        let square = n1 == self.n_cols;
        if n1 >= SPARSE_MIN_ROWS {
            let (pairs, max_abs) = self.candidates();
            check_magnitude(max_abs, n1)?;
            if let Some(pairs) = pairs {
                if self.warm_start(&pairs, max_abs)? {
                    return Ok(self.finish(square));
                }
                // Too many repairs: start over with the dense initialisation.
                self.v.fill(0.0);
                self.x.fill(NONE);
                self.y.fill(NONE);
            }
        }
        let (mut free, max_abs) = if square {
            self.column_reduction()
        } else {
            let max_abs = self.rows.iter().fold(0.0f64, |m, r| m.max(max_abs(r)));
            ((0..n1 as u32).collect(), max_abs)
        };
        check_magnitude(max_abs, n1)?;
        for _ in 0..2 {
            if free.is_empty() {
                break;
            }
            self.augmenting_row_reduction(&mut free);
        }
        let mut scratch = Scratch::new(self.n_cols);
        for &i in &free {
            self.augment(i, &mut scratch);
        }
        Ok(self.finish(square))
    }

    /// The candidate pairs of the sparse warm start, in signed costs: the about
    /// [`CANDIDATES`] cheapest pairs of each row (every pair at or below a threshold read
    /// off a sample of the row), plus `(i, i)` so that the candidates always admit a
    /// matching of every row. Also returns the largest |c|.
    ///
    /// The pairs are `None` when the cheap pairs crowd into less than half of the columns
    /// (rows alike, as in `a_i + b_j` or many equal costs): the candidates' optimum would
    /// then fail the check on many rows, and the run goes straight to the dense phases.
    fn candidates(&self) -> (Option<Vec<Pair>>, f64) {
        let mut top = 0.0f64;
        let mut hit = vec![false; self.n_cols];
        let n = self.n_cols;
        let n_sample = n.min(SAMPLE);
        let stride = n / n_sample; // >= 1; columns 0, stride, 2 stride, ...
        let rank = (CANDIDATES * n_sample).div_ceil(n).clamp(1, n_sample);
        let mut sample = vec![0.0; n_sample];
        let mut pairs = Vec::with_capacity(self.rows.len() * (CANDIDATES + 8));
        for (i, row) in self.rows.iter().enumerate() {
            let row = &row[..n];
            for (t, x) in sample.iter_mut().enumerate() {
                *x = Self::c(row[t * stride]);
            }
            sample.select_nth_unstable_by(rank - 1, f64::total_cmp);
            let threshold = sample[rank - 1];
            let first = pairs.len();
            collect_at_most::<NEG>(row, threshold, i, &mut pairs);
            top = top.max(max_abs(row)); // the row is in cache now
            let mut has_diagonal = pairs[first..].iter().any(|p| p.1 == i);
            let found = &mut pairs[first..];
            if found.len() > 4 * CANDIDATES {
                // Many ties at the threshold: keep the cheapest, by cost then column.
                found.select_nth_unstable_by(CANDIDATES, |a, b| {
                    a.2.total_cmp(&b.2).then(a.1.cmp(&b.1))
                });
                has_diagonal = found[..CANDIDATES].iter().any(|p| p.1 == i);
                pairs.truncate(first + CANDIDATES);
            }
            for p in &pairs[first..] {
                hit[p.1] = true;
            }
            if !has_diagonal {
                pairs.push((i, i, Self::c(row[i])));
            }
        }
        let covered = hit.iter().filter(|&&h| h).count();
        ((2 * covered >= self.n_cols).then_some(pairs), top)
    }

    /// Solves the problem restricted to the candidate pairs (every row matched) with the
    /// shortest-path solver, takes its matching and column duals, and checks them on the
    /// whole matrix: a row whose least reduced cost `min_j (c_ij - v_j)` is below that of its
    /// pair by more than rounding is unmatched and re-matched by a dense shortest path (square
    /// problems; a rectangular one starts over instead, as a freed column would keep a
    /// non-zero dual). Returns `false`, leaving the state to be reset, when too many rows need
    /// it.
    fn warm_start(&mut self, pairs: &[Pair], max_abs: f64) -> Result<bool> {
        let (n1, n2) = (self.rows.len(), self.n_cols);
        let g = CsrCost::from_triplets(n1, n2, pairs)?;
        let a = ssp::solve_rows(&g, 1.0)?;
        self.n_searches += a.n_searches;
        self.v.copy_from_slice(&a.col_dual);
        for (&i, &j) in a.row_ind.iter().zip(&a.col_ind) {
            self.x[i] = j as u32;
            self.y[j] = i as u32;
        }
        if self.x.contains(&NONE) {
            return Ok(false);
        }
        let eps = 1e-12 * max_abs;
        // Rectangular problems start over at the first failing row, square ones past the
        // repair budget.
        let budget = if n1 == n2 {
            n1 / MAX_REPAIR_FRACTION
        } else {
            0
        };
        let mut bad = Vec::new();
        for (i, row) in self.rows.iter().enumerate() {
            let j = self.x[i] as usize;
            let u = Self::c(row[j]) - self.v[j];
            if min_reduced::<NEG>(row, &self.v) < u - eps {
                if bad.len() == budget {
                    return Ok(false);
                }
                bad.push(i as u32);
            }
        }
        if bad.is_empty() {
            return Ok(true);
        }
        for &i in &bad {
            let j = std::mem::replace(&mut self.x[i as usize], NONE);
            self.y[j as usize] = NONE;
        }
        let mut scratch = Scratch::new(n2);
        for &i in &bad {
            self.augment(i, &mut scratch);
        }
        Ok(true)
    }

    /// Column reduction and reduction transfer (square problems). Returns the free rows and
    /// the largest |c|.
    fn column_reduction(&mut self) -> (Vec<u32>, f64) {
        let n = self.n_cols;
        self.v.fill(f64::INFINITY);
        // The cheapest row of each column (as f64 to keep the loop in one lane width).
        let mut arg = vec![0.0f64; n];
        let mut max_abs = 0.0f64;
        for (i, row) in self.rows.iter().enumerate() {
            max_abs = max_abs.max(column_minima::<NEG>(row, &mut self.v, &mut arg, i as f64));
        }
        // Each column goes to its cheapest row; a row keeps the first one it gets.
        let mut unique = vec![true; self.rows.len()];
        for (j, &a) in arg.iter().enumerate() {
            let i = a as usize;
            if self.x[i] == NONE {
                self.x[i] = j as u32;
                self.y[j] = i as u32;
            } else {
                unique[i] = false;
            }
        }
        let mut free = Vec::new();
        for (i, row) in self.rows.iter().enumerate() {
            let j = self.x[i];
            if j == NONE {
                free.push(i as u32);
            } else if unique[i] {
                // Reduction transfer: u_i becomes the second best reduced cost of row i.
                let j = j as usize;
                let best = min_reduced::<NEG>(&row[..j], &self.v[..j])
                    .min(min_reduced::<NEG>(&row[j + 1..], &self.v[j + 1..]));
                if best.is_finite() {
                    self.v[j] -= best;
                }
            }
        }
        (free, max_abs)
    }

    /// One pass of augmenting row reduction over the free rows; leaves the rows still free
    /// in `free`.
    fn augmenting_row_reduction(&mut self, free: &mut Vec<u32>) {
        let n = self.n_cols;
        let n_free = free.len();
        let (mut current, mut new_free, mut count) = (0usize, 0usize, 0usize);
        while current < n_free {
            count += 1;
            let fi = free[current] as usize;
            current += 1;
            // Best and second best reduced cost of row fi (u2 = inf with one column).
            let row = self.rows[fi];
            let (u1, u2) = two_least::<NEG>(row, &self.v);
            let mut j1 = first_equal::<NEG>(row, &self.v, u1, usize::MAX).unwrap_or(0);
            let mut i0 = self.y[j1];
            let v1_new = if u2 < f64::INFINITY {
                self.v[j1] - (u2 - u1)
            } else {
                self.v[j1]
            };
            let lowers = v1_new < self.v[j1];
            if count < current.saturating_mul(n) {
                if lowers {
                    self.v[j1] = v1_new;
                } else if i0 != NONE && u2 < f64::INFINITY {
                    // A tie: take the second column instead and displace its row (if any).
                    if let Some(j2) = first_equal::<NEG>(row, &self.v, u2, j1) {
                        j1 = j2;
                        i0 = self.y[j1];
                    }
                }
                if i0 != NONE {
                    if lowers {
                        current -= 1;
                        free[current] = i0;
                    } else {
                        free[new_free] = i0;
                        new_free += 1;
                    }
                }
            } else if i0 != NONE {
                free[new_free] = i0;
                new_free += 1;
            }
            if i0 != NONE {
                self.x[i0 as usize] = NONE;
            }
            self.x[fi] = j1 as u32;
            self.y[j1] = fi as u32;
        }
        free.truncate(new_free);
    }

    /// One shortest augmenting path from the free row `start` (LAPJV's `find_path` with its
    /// todo list), then the price update and the flip of the path.
    ///
    /// The loops over `hi..n` grow `hi` on purpose: a column moved to the todo list swaps
    /// with `cols[hi]`, which this loop has already passed.
    #[allow(clippy::mut_range_bound)]
    fn augment(&mut self, start: u32, s: &mut Scratch) {
        self.n_searches += 1;
        let n = self.n_cols;
        let Scratch { cols, d, pred } = s;
        let row = self.rows[start as usize];
        for (j, ((dj, pj), (&c, &vj))) in d
            .iter_mut()
            .zip(pred.iter_mut())
            .zip(row.iter().zip(self.v.iter()))
            .enumerate()
        {
            *dj = Self::c(c) - vj;
            *pj = start;
            cols[j] = j as u32;
        }
        // cols[..lo]: settled; cols[lo..hi]: at distance `mind`, to scan; cols[hi..]: rest.
        let (mut lo, mut hi, mut n_ready) = (0usize, 0usize, 0usize);
        let mut mind = 0.0;
        let end: usize = 'search: loop {
            if lo == hi {
                // Everything at the next smallest distance goes on the todo list at once.
                n_ready = lo;
                hi = lo + 1;
                mind = d[cols[lo] as usize];
                for k in hi..n {
                    let j = cols[k];
                    let dj = d[j as usize];
                    if dj <= mind {
                        if dj < mind {
                            hi = lo;
                            mind = dj;
                        }
                        cols[k] = cols[hi];
                        cols[hi] = j;
                        hi += 1;
                    }
                }
                for &j in &cols[lo..hi] {
                    if self.y[j as usize] == NONE {
                        break 'search j as usize;
                    }
                }
            }
            // Scan the rows of the columns at distance mind.
            while lo < hi {
                let j = cols[lo] as usize;
                lo += 1;
                let i = self.y[j];
                let r = self.rows[i as usize];
                let h = Self::c(r[j]) - self.v[j] - mind;
                for k in hi..n {
                    let jk = cols[k] as usize;
                    let red = Self::c(r[jk]) - self.v[jk] - h;
                    if red < d[jk] {
                        pred[jk] = i;
                        if red <= mind {
                            d[jk] = mind;
                            if self.y[jk] == NONE {
                                break 'search jk;
                            }
                            cols[k] = cols[hi];
                            cols[hi] = jk as u32;
                            hi += 1;
                        } else {
                            d[jk] = red;
                        }
                    }
                }
            }
        };
        // Settled columns move by their distance below mind.
        for &j in &cols[..n_ready] {
            let j = j as usize;
            self.v[j] += d[j] - mind;
        }
        // Flip the path.
        let mut j = end as u32;
        loop {
            let i = pred[j as usize];
            self.y[j as usize] = i;
            let prev = std::mem::replace(&mut self.x[i as usize], j);
            if i == start {
                break;
            }
            j = prev;
        }
    }

    /// The matching and the certificate of [`Constraint::Rows`].
    fn finish(mut self, square: bool) -> Assignment {
        if square {
            // Every column is matched: shift the prices so that v <= 0.
            let top = self.v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            if top.is_finite() {
                for v in &mut self.v {
                    *v -= top;
                }
            }
        }
        let n1 = self.rows.len();
        let mut row_ind = Vec::with_capacity(n1);
        let mut col_ind = Vec::with_capacity(n1);
        let mut row_dual = Vec::with_capacity(n1);
        let mut cost = 0.0;
        for (i, (&j, row)) in self.x.iter().zip(self.rows).enumerate() {
            let j = j as usize;
            let c = Self::c(row[j]);
            row_ind.push(i);
            col_ind.push(j);
            cost += c;
            row_dual.push(c - self.v[j] + 0.0);
        }
        let col_dual = self
            .v
            .iter()
            .zip(&self.y)
            .map(|(&v, &i)| if i == NONE { 0.0 } else { v.min(0.0) + 0.0 })
            .collect();
        Assignment {
            row_ind,
            col_ind,
            cost,
            row_dual,
            col_dual,
            k_dual: 0.0,
            curve: None,
            n_searches: self.n_searches,
        }
    }
}

/// Scratch arrays of the shortest-path phase, allocated once per run.
struct Scratch {
    cols: Vec<u32>,
    d: Vec<f64>,
    pred: Vec<u32>,
}

impl Scratch {
    fn new(n: usize) -> Self {
        Scratch {
            cols: vec![0; n],
            d: vec![0.0; n],
            pred: vec![NONE; n],
        }
    }
}

// Kernels. Each one keeps `L` independent lanes of one width (f64, indices as f64: exact
// below 2^53) so that the compiler vectorises it, then merges the lanes in index order.

/// Lanes of the vectorisable loops.
const L: usize = 8;

#[inline(always)]
fn sel(b: bool, x: f64, y: f64) -> f64 {
    if b {
        x
    } else {
        y
    }
}

#[inline(always)]
fn signed<const NEG: bool>(c: f64) -> f64 {
    if NEG {
        -c
    } else {
        c
    }
}

/// Largest |c| of a row.
fn max_abs(r: &[f64]) -> f64 {
    let mut m = [0.0f64; L];
    let mut it = r.chunks_exact(L);
    for c in &mut it {
        for l in 0..L {
            let a = c[l].abs();
            m[l] = sel(a > m[l], a, m[l]);
        }
    }
    let tail = it.remainder().iter().fold(0.0f64, |a, &c| a.max(c.abs()));
    m.iter().fold(tail, |a, &b| a.max(b))
}

/// Column minima: `v_k = min(v_k, c_k)`, `arg_k = i` where it strictly improves (so ties keep
/// the smallest row). Returns the largest |c| of the row.
#[inline(always)]
fn column_minima<const NEG: bool>(r: &[f64], v: &mut [f64], arg: &mut [f64], i: f64) -> f64 {
    let n = v.len();
    let (r, arg) = (&r[..n], &mut arg[..n]);
    let full = n - n % L;
    let mut m = [0.0f64; L];
    for ((rc, vc), ac) in r[..full]
        .chunks_exact(L)
        .zip(v[..full].chunks_exact_mut(L))
        .zip(arg[..full].chunks_exact_mut(L))
    {
        for l in 0..L {
            let a = rc[l].abs();
            m[l] = sel(a > m[l], a, m[l]);
            let c = signed::<NEG>(rc[l]);
            let lt = c < vc[l];
            vc[l] = sel(lt, c, vc[l]);
            ac[l] = sel(lt, i, ac[l]);
        }
    }
    let mut top = m.iter().fold(0.0f64, |a, &b| a.max(b));
    for k in full..n {
        top = top.max(r[k].abs());
        let c = signed::<NEG>(r[k]);
        if c < v[k] {
            v[k] = c;
            arg[k] = i;
        }
    }
    top
}

/// Least reduced cost `c_k - v_k` of a (part of a) row; `+inf` when empty.
fn min_reduced<const NEG: bool>(r: &[f64], v: &[f64]) -> f64 {
    let n = v.len();
    let r = &r[..n];
    let full = n - n % L;
    let mut m = [f64::INFINITY; L];
    for (rc, vc) in r[..full].chunks_exact(L).zip(v[..full].chunks_exact(L)) {
        for l in 0..L {
            let x = signed::<NEG>(rc[l]) - vc[l];
            m[l] = sel(x < m[l], x, m[l]);
        }
    }
    let tail = (full..n).fold(f64::INFINITY, |a, k| a.min(signed::<NEG>(r[k]) - v[k]));
    m.iter().fold(tail, |a, &b| a.min(b))
}

/// The least and second least reduced cost `c_k - v_k` of a row (`+inf` when missing), from
/// lane-wise pairs of minima.
#[inline(always)]
fn two_least<const NEG: bool>(r: &[f64], v: &[f64]) -> (f64, f64) {
    let n = v.len();
    let r = &r[..n];
    let full = n - n % L;
    let inf = f64::INFINITY;
    let (mut m1, mut m2) = ([inf; L], [inf; L]);
    for (rc, vc) in r[..full].chunks_exact(L).zip(v[..full].chunks_exact(L)) {
        for l in 0..L {
            let x = signed::<NEG>(rc[l]) - vc[l];
            let hi = sel(x > m1[l], x, m1[l]);
            m2[l] = sel(hi < m2[l], hi, m2[l]);
            m1[l] = sel(x < m1[l], x, m1[l]);
        }
    }
    let (mut u1, mut u2) = (inf, inf);
    let tail = (full..n).map(|k| signed::<NEG>(r[k]) - v[k]);
    for x in m1.iter().chain(m2.iter()).copied().chain(tail) {
        if x < u1 {
            u2 = u1;
            u1 = x;
        } else if x < u2 {
            u2 = x;
        }
    }
    (u1, u2)
}

/// The first column other than `skip` whose reduced cost `c_k - v_k` equals `target` (the
/// same expression as in [`two_least`], so equal bit for bit).
#[inline(always)]
fn first_equal<const NEG: bool>(r: &[f64], v: &[f64], target: f64, skip: usize) -> Option<usize> {
    let n = v.len();
    let r = &r[..n];
    let full = n - n % L;
    for (t, (rc, vc)) in r[..full]
        .chunks_exact(L)
        .zip(v[..full].chunks_exact(L))
        .enumerate()
    {
        let mut any = false;
        for l in 0..L {
            any |= signed::<NEG>(rc[l]) - vc[l] == target;
        }
        if any {
            if let Some(l) =
                (0..L).find(|&l| t * L + l != skip && signed::<NEG>(rc[l]) - vc[l] == target)
            {
                return Some(t * L + l);
            }
        }
    }
    (full..n).find(|&k| k != skip && signed::<NEG>(r[k]) - v[k] == target)
}

/// Appends `(i, j, c_j)` for every column with (signed) cost `c_j <= threshold`: lanes test
/// a chunk at once, the rare chunks with a hit are read again one by one.
fn collect_at_most<const NEG: bool>(
    r: &[f64],
    threshold: f64,
    i: usize,
    out: &mut Vec<(usize, usize, f64)>,
) {
    let n = r.len();
    let full = n - n % L;
    for (t, rc) in r[..full].chunks_exact(L).enumerate() {
        let mut any = false;
        for &c in rc {
            any |= signed::<NEG>(c) <= threshold;
        }
        if any {
            for (l, &c) in rc.iter().enumerate() {
                let c = signed::<NEG>(c);
                if c <= threshold {
                    out.push((i, t * L + l, c));
                }
            }
        }
    }
    for (j, &c) in r.iter().enumerate().skip(full) {
        let c = signed::<NEG>(c);
        if c <= threshold {
            out.push((i, j, c));
        }
    }
}
