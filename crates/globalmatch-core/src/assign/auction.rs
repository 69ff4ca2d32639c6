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

use std::collections::BinaryHeap;
use std::sync::atomic::{AtomicBool, Ordering};

use crate::graph::CostGraph;

const NONE: u32 = u32::MAX;
/// Factor by which `eps` shrinks between phases.
const SCALE: f64 = 8.0;

/// Least and largest of `sign * c` over the support (`(inf, -inf)` when it is empty).
fn cost_bounds<G: CostGraph>(g: &G, sign: f64) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for i in 0..g.n_rows() {
        g.for_each_in_row(i, |_, c| {
            lo = lo.min(sign * c);
            hi = hi.max(sign * c);
        });
    }
    (lo, hi)
}

/// Row `i`'s least and second least reduced cost `sign * c_ij - v_j` and the column of the
/// least (`NONE` for a row without pairs); one unit of `budget` per pair read.
#[inline]
fn two_least<G: CostGraph>(
    g: &G,
    i: usize,
    sign: f64,
    v: &[f64],
    budget: &mut i64,
) -> (f64, f64, u32) {
    let (mut r1, mut r2, mut j1) = (f64::INFINITY, f64::INFINITY, NONE);
    g.for_each_in_row(i, |j, c| {
        *budget -= 1;
        let r = sign * c - v[j];
        if r < r1 {
            r2 = r1;
            r1 = r;
            j1 = j as u32;
        } else if r < r2 {
            r2 = r;
        }
    });
    (r1, r2, j1)
}

/// Column prices from an epsilon-scaling auction, or `None` when it gives up: when it has
/// read `budget_per_arc` times as many pairs as the support holds, or a third of that in
/// the first phase, where price wars on long chains of overlapping rows (banded supports)
/// show. The caller then starts from zero prices. `sign` multiplies the costs (`-1` maximises). Needs every row to have a pair
/// and the support to match every row.
pub(super) fn prices<G: CostGraph>(g: &G, sign: f64, budget_per_arc: f64) -> Option<Vec<f64>> {
    prices_until(g, sign, budget_per_arc, &AtomicBool::new(false))
}

/// [`prices`] that also gives up as soon as `stop` is set (checked every few thousand
/// bids): run beside the maximum matching, which sets it when the rows cannot all be
/// matched (the auction would not end then).
pub(super) fn prices_until<G: CostGraph>(
    g: &G,
    sign: f64,
    budget_per_arc: f64,
    stop: &AtomicBool,
) -> Option<Vec<f64>> {
    let (n1, n2) = (g.n_rows(), g.n_cols());
    let (lo, hi) = cost_bounds(g, sign);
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
        let mut bids = 0u32;
        while let Some(i) = free.pop() {
            if budget <= 0 || (first && budget < first_phase_end) {
                return None;
            }
            bids = bids.wrapping_add(1);
            if bids % 4096 == 0 && stop.load(Ordering::Relaxed) {
                return None;
            }
            let iu = i as usize;
            let (r1, r2, j1) = two_least(g, iu, sign, &v, &mut budget);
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

/// Marks a column held by the hub row ([`prices_k`]).
const HUB: u32 = u32::MAX - 1;

/// A price-ordered entry: largest `v` first, ties by smallest index.
#[derive(Clone, Copy, Debug)]
struct Priced {
    neg_v: f64,
    node: u32,
}

crate::heap::min_first_order!(Priced, neg_v, node);

/// The best valid entry of `heap` (largest price first) under `valid`, left on the heap;
/// invalid entries met on the way are dropped.
fn top_valid(heap: &mut BinaryHeap<Priced>, valid: impl Fn(Priced) -> bool) -> Option<Priced> {
    while let Some(&e) = heap.peek() {
        if valid(e) {
            return Some(e);
        }
        heap.pop();
    }
    None
}

/// The best and second best valid entries (the best is taken off the heap).
fn top_two(
    heap: &mut BinaryHeap<Priced>,
    valid: impl Fn(Priced) -> bool + Copy,
) -> Option<(Priced, Option<Priced>)> {
    let first = top_valid(heap, valid)?;
    heap.pop();
    Some((first, top_valid(heap, valid)))
}

/// Column prices for exactly `k` pairs from an epsilon-scaling auction on the equivalent
/// problem that matches every row: `n_cols - k` copies of a hub row joined to every column at
/// cost 0 take the columns left unmatched, and `n_rows - k` copies of a hub column joined to
/// every row at cost 0 take the rows left unmatched. The copies are alike, so neither hub is
/// stored: the hub column's copies keep one price each in a heap, and the hub row bids for
/// the dearest column it does not hold from a heap of column prices (prices only fall, so
/// stale entries are skipped). A row bids for its best real column or the best hub copy.
///
/// `warm`: column duals of an earlier solve (internal sign) to start from, with a small `eps`.
///
/// Returns the prices (`<= 0` form, as [`prices`]) and, per row, the real column the auction
/// matched it to (`u32::MAX` for none); or `None` when the work budget runs out (as [`prices`]). Needs
/// `k <= ` the size of a maximum matching.
pub(super) fn prices_k<G: CostGraph>(
    g: &G,
    sign: f64,
    k: usize,
    budget_per_arc: f64,
    warm: Option<&[f64]>,
) -> Option<(Vec<f64>, Vec<u32>)> {
    let (n1, n2) = (g.n_rows(), g.n_cols());
    let (lo, hi) = cost_bounds(g, sign);
    let (lo, hi) = (lo.min(0.0), hi.max(0.0)); // the hubs cost 0
    let range = (hi - lo).max(f64::MIN_POSITIVE);
    let lone_gap = range;
    let persons = n1 + n2 - k;
    // Coarser than for `prices`: the exact placement repairs what is left, and the rows it
    // places hardly depend on the last phases (stereo 20k: about 1000 either way).
    let eps_final = range / (10.0 * (persons as f64 + 1.0));
    let mut eps = range / 4.0;
    let (n_hub_cols, n_hub_rows) = (n1 - k, n2 - k);
    let mut v = vec![0.0f64; n2];
    let mut hub_v = vec![0.0f64; n_hub_cols];
    if let Some(w) = warm {
        // Column duals of an earlier solve: the hub column's price is then the cardinality
        // dual, the k-th smallest of the rows' least reduced costs (matched rows lie below
        // it, the others above), and the phases start at a small eps.
        v.copy_from_slice(w);
        let mut least: Vec<f64> = (0..n1)
            .map(|i| {
                let mut m = f64::INFINITY;
                g.for_each_in_row(i, |j, c| m = m.min(sign * c - v[j]));
                m
            })
            .collect();
        if k > 0 && k < n1 {
            let (_, &mut lam, _) = least.select_nth_unstable_by(k - 1, f64::total_cmp);
            if lam.is_finite() {
                hub_v.fill(-lam);
            }
        }
        eps = (range * 1e-3).max(eps_final).min(eps);
    }
    let mut col_owner = vec![NONE; n2];
    let mut hub_owner = vec![NONE; n_hub_cols];
    let mut row_col = vec![NONE; n1];
    let mut row_hub = vec![NONE; n1];
    let mut budget = (budget_per_arc * g.nnz() as f64) as i64 + 16 * persons as i64;
    let first_phase_end = budget - budget / 3;
    let mut free: Vec<u32> = Vec::with_capacity(n1);
    let mut cols: BinaryHeap<Priced> = BinaryHeap::new();
    let mut hubs: BinaryHeap<Priced> = BinaryHeap::new();
    let mut first = true;
    loop {
        col_owner.fill(NONE);
        hub_owner.fill(NONE);
        row_col.fill(NONE);
        row_hub.fill(NONE);
        free.clear();
        free.extend((0..n1 as u32).rev());
        let mut hub_rows_free = n_hub_rows;
        cols.clear();
        cols.extend(v.iter().enumerate().map(|(j, &x)| Priced {
            neg_v: -x,
            node: j as u32,
        }));
        hubs.clear();
        hubs.extend(hub_v.iter().enumerate().map(|(c, &x)| Priced {
            neg_v: -x,
            node: c as u32,
        }));
        loop {
            if budget <= 0 || (first && budget < first_phase_end) {
                return None;
            }
            if let Some(i) = free.pop() {
                let iu = i as usize;
                let (r1, r2, j1) = two_least(g, iu, sign, &v, &mut budget);
                budget -= 2;
                let hub_valid = |e: Priced| -e.neg_v == hub_v[e.node as usize];
                let h = top_two(&mut hubs, hub_valid);
                let (h1, h2) = match h {
                    Some((a, b)) => (Some(a), b),
                    None => (None, None),
                };
                let rh1 = h1.map_or(f64::INFINITY, |e| e.neg_v);
                let rh2 = h2.map_or(f64::INFINITY, |e| e.neg_v);
                if j1 != NONE && r1 <= rh1 {
                    if let Some(e) = h1 {
                        hubs.push(e); // not taken
                    }
                    let second = r2.min(rh1);
                    let gap = if second.is_finite() {
                        second - r1
                    } else {
                        lone_gap
                    };
                    let ju = j1 as usize;
                    v[ju] -= gap + eps;
                    cols.push(Priced {
                        neg_v: -v[ju],
                        node: j1,
                    });
                    match col_owner[ju] {
                        NONE => {}
                        HUB => hub_rows_free += 1,
                        prev => {
                            row_col[prev as usize] = NONE;
                            free.push(prev);
                        }
                    }
                    col_owner[ju] = i;
                    row_col[iu] = j1;
                } else if let Some(e) = h1 {
                    let second = r1.min(rh2);
                    let gap = if second.is_finite() {
                        second - rh1
                    } else {
                        lone_gap
                    };
                    let c = e.node as usize;
                    hub_v[c] -= gap + eps;
                    hubs.push(Priced {
                        neg_v: -hub_v[c],
                        node: e.node,
                    });
                    let prev = hub_owner[c];
                    if prev != NONE {
                        row_hub[prev as usize] = NONE;
                        free.push(prev);
                    }
                    hub_owner[c] = i;
                    row_hub[iu] = e.node;
                } else {
                    return None; // a row with no pair and no hub copy: k is infeasible
                }
            } else if hub_rows_free > 0 {
                // A copy of the hub row bids for the dearest column it does not hold.
                budget -= 2;
                let col_valid =
                    |e: Priced| -e.neg_v == v[e.node as usize] && col_owner[e.node as usize] != HUB;
                let (e1, e2) = top_two(&mut cols, col_valid)?;
                let gap = e2.map_or(lone_gap, |e| e.neg_v - e1.neg_v);
                let ju = e1.node as usize;
                v[ju] -= gap + eps;
                // Held by the hub now: out of its own heap until a row takes it back.
                let prev = col_owner[ju];
                if prev != NONE {
                    row_col[prev as usize] = NONE;
                    free.push(prev);
                }
                col_owner[ju] = HUB;
                hub_rows_free -= 1;
            } else {
                break;
            }
        }
        if eps <= eps_final {
            return Some((v, row_col));
        }
        first = false;
        eps = (eps / SCALE).max(eps_final);
    }
}
