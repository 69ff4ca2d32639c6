//! Epsilon-scaling auction (Bertsekas 1988; forward, Gauss-Seidel) for near-optimal column
//! prices of a problem that matches every row.
//!
//! The auction is not used for its matching: its prices seed the exact shortest augmenting
//! path phase ([`super::ssp`]), whose searches are short when the potentials are close to
//! optimal. The answer and its certificate come from that exact phase alone, so the prices
//! only need to be good, not exact.
//!
//! Minimisation form: row `i` bids for its column of least reduced cost `c_ij - v_j` and
//! lowers that column's price `v_j` by the gap to its second least plus `eps`, displacing the
//! row that held it. Each phase ends when every row holds a column (a perfect matching of the
//! rows, which the caller guarantees exists); `eps` then shrinks by [`SCALE`].

use crate::graph::CostGraph;

const NONE: u32 = u32::MAX;
/// Factor by which `eps` shrinks between phases.
const SCALE: f64 = 8.0;

/// Column prices from an epsilon-scaling auction, or `None` when it gives up: when it has
/// read `budget_per_arc` times as many pairs as the support holds, or a third of that in
/// the first phase, where price wars on long chains of overlapping rows (banded supports)
/// show. The caller then starts from zero prices. `sign` multiplies the costs (`-1` maximises). Needs every row to have a pair
/// and the support to match every row.
pub(super) fn prices<G: CostGraph>(g: &G, sign: f64, budget_per_arc: f64) -> Option<Vec<f64>> {
    let (n1, n2) = (g.n_rows(), g.n_cols());
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for i in 0..n1 {
        g.for_each_in_row(i, |_, c| {
            lo = lo.min(sign * c);
            hi = hi.max(sign * c);
        });
    }
    if n1 == 0 || !lo.is_finite() {
        return Some(vec![0.0; n2]);
    }
    let range = (hi - lo).max(f64::MIN_POSITIVE);
    // A row with a single pair bids as if its second pair cost `range` more.
    let lone_gap = range;
    let eps_final = range / (1e3 * (n1 as f64 + 1.0));
    let mut eps = range / 4.0;
    let mut v = vec![0.0f64; n2];
    let mut col_owner = vec![NONE; n2];
    let mut row_col = vec![NONE; n1];
    // Work budget in pairs read.
    let mut budget = (budget_per_arc * g.nnz() as f64) as i64 + 16 * n1 as i64;
    let first_phase_end = budget - budget / 3;
    let mut free: Vec<u32> = Vec::with_capacity(n1);
    let mut first = true;
    loop {
        col_owner.fill(NONE);
        row_col.fill(NONE);
        free.clear();
        free.extend((0..n1 as u32).rev());
        while let Some(i) = free.pop() {
            if budget <= 0 || (first && budget < first_phase_end) {
                return None;
            }
            let iu = i as usize;
            let (mut r1, mut r2, mut j1) = (f64::INFINITY, f64::INFINITY, NONE);
            g.for_each_in_row(iu, |j, c| {
                budget -= 1;
                let r = sign * c - v[j];
                if r < r1 {
                    r2 = r1;
                    r1 = r;
                    j1 = j as u32;
                } else if r < r2 {
                    r2 = r;
                }
            });
            if j1 == NONE {
                return None;
            }
            let gap = if r2.is_finite() { r2 - r1 } else { lone_gap };
            let ju = j1 as usize;
            v[ju] -= gap + eps;
            let prev = col_owner[ju];
            col_owner[ju] = i;
            row_col[iu] = j1;
            if prev != NONE {
                row_col[prev as usize] = NONE;
                free.push(prev);
            }
        }
        if eps <= eps_final {
            return Some(v);
        }
        first = false;
        eps = (eps / SCALE).max(eps_final);
    }
}
