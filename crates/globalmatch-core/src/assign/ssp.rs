//! Successive shortest augmenting paths for the k-cardinality assignment problem.
//!
//! The residual network has a source `s` with an arc to every free row, the support pairs as
//! arcs row -> column (unmatched) or column -> row (matched, negated cost), and an arc from
//! every free column to a sink `t`. Potentials `p` keep every reduced cost
//! `c(a, b) + p(a) - p(b)` non-negative. Invariants between searches:
//!
//! * free columns have `p = 0 = p(t)`, so the first free column a search settles ends it;
//! * a free row `i` sits in a heap keyed by `-p(i)`; its distance from `s` is `p(s) - p(i)`,
//!   so free rows enter a search lazily, cheapest first, and a search never touches the free
//!   rows it does not reach;
//! * matched pairs are tight (zero reduced cost), so a matched row is settled together with its
//!   column and the Dijkstra runs over columns only.
//!
//! After a search that ends at distance `D`, every settled node moves by `d - D` (the standard
//! update `p += min(d, D)` shifted by `-D`), which touches the settled nodes only, and the
//! marginal cost of the `t`-th pair is `-p(s)`.

mod hubs;
mod start;

use crate::heap::min_first_order;
use std::collections::BinaryHeap;

use super::auction;
use super::cardinality::{deficiency_split, maximum_matching, maximum_matching_size};
use super::{Assignment, Constraint};
use crate::error::{Error, Result};
use crate::graph::{transpose, CostGraph, CsrCost};
use std::borrow::Cow;
use std::sync::atomic::{AtomicBool, Ordering};

const NONE: u32 = u32::MAX;
/// The best target of a free-mode search is a row's own dummy column ([`Solver::dummy_row`]).
/// Real columns are below `MAX_DIM = u32::MAX - 1`, so this value is never a column.
const DUMMY: u32 = u32::MAX - 1;

/// A heap entry ordered by smallest key first, ties by smallest index.
#[derive(Clone, Copy, Debug)]
struct Entry {
    key: f64,
    node: u32,
}

min_first_order!(Entry, key, node);

/// How a search ended.
enum Search {
    /// Reached the free column `col` at reduced distance `dist`.
    Found { col: u32, dist: f64 },
    /// No free column is reachable from any free row: the matching is maximum.
    Exhausted,
}

/// Where a search starts: all free rows at once, collapsed into the source `s`.
enum Sources {
    /// Sparse graphs: free rows (with at least one support pair) in a heap keyed by `-p(i)`,
    /// entered lazily, cheapest first; a search never touches the free rows it does not reach.
    Lazy(BinaryHeap<Entry>),
    /// Dense graphs: through free row `i`, column `j` lies at reduced distance
    /// `p(s) + c_ij - p(j)` whatever `p(i)` is, so the free rows act as one virtual row with
    /// costs `best[j] = min over free i of c_ij` (attained at row `arg[j]`). A search then
    /// starts with one pass over the columns instead of one pass per free row.
    Dense {
        best: Vec<f64>,
        arg: Vec<u32>,
        free: Vec<u32>,
    },
    /// Every row must be matched and no cost curve is wanted: one search per row, in index
    /// order, from that row alone (the classical shortest augmenting path method of
    /// Jonker-Volgenant and scipy). Cheaper per search, but the intermediate matchings are
    /// not optimal for their size.
    Sequential { next: usize },
}

struct Solver<'g, G: CostGraph> {
    g: &'g G,
    /// `1` to minimise, `-1` to maximise (costs are multiplied by it on the fly).
    sign: f64,
    row_match: Vec<u32>,
    row_match_cost: Vec<f64>,
    col_match: Vec<u32>,
    p_row: Vec<f64>,
    p_col: Vec<f64>,
    p_s: f64,
    sources: Sources,
    // Scratch of one search; `stamp` marks which entries belong to the current search.
    stamp: u32,
    col_stamp: Vec<u32>,
    col_done: Vec<u32>,
    col_dist: Vec<f64>,
    col_pred: Vec<u32>,
    col_pred_cost: Vec<f64>,
    heap: BinaryHeap<Entry>,
    settled_rows: Vec<(u32, f64)>,
    settled_cols: Vec<u32>,
    popped_free: Vec<u32>,
    n_searches: usize,
    /// Largest |cost|, for the overflow check.
    max_abs: f64,
    /// Pairs read by the searches so far ([`HUB_SWITCH_READS`]).
    arcs_read: u64,
    /// The free problem solved one row at a time with private dummy columns
    /// ([`Solver::run_free_dummies`]).
    free_dummies: bool,
    /// The row whose dummy column ended the last free-mode search (when it returned `DUMMY`).
    dummy_row: u32,
}

impl<'g, G: CostGraph> Solver<'g, G> {
    fn new(g: &'g G, sign: f64, sequential: bool, free_dummies: bool) -> Self {
        let (n1, n2) = (g.n_rows(), g.n_cols());
        let mut p_row = vec![0.0; n1];
        let mut p_s = f64::NEG_INFINITY;
        let mut max_abs = 0.0f64;
        // The cheapest pair of each row (None for a row without pairs) and the largest |c|.
        let row_minima = |max_abs: &mut f64| -> Vec<Option<f64>> {
            (0..n1)
                .map(|i| {
                    let (mut best, mut worst) = (f64::INFINITY, f64::NEG_INFINITY);
                    g.for_each_in_row(i, |_, c| {
                        best = best.min(sign * c);
                        worst = worst.max(sign * c);
                    });
                    best.is_finite().then(|| {
                        *max_abs = max_abs.max(best.abs()).max(worst.abs());
                        best
                    })
                })
                .collect()
        };
        let sources = if sequential || free_dummies {
            // With dummy columns (cost 0) only the negative pairs count: the row's cheapest
            // target is its cheapest negative pair, else its dummy.
            for (p, best) in p_row.iter_mut().zip(row_minima(&mut max_abs)) {
                *p = match best {
                    Some(b) if !free_dummies || b < 0.0 => -b,
                    _ => 0.0,
                };
            }
            Sources::Sequential { next: 0 }
        } else if n1 > 0 && g.dense_row(0).is_some() {
            // Column minima over all rows (ties: the smallest row).
            let mut best = vec![f64::INFINITY; n2];
            let mut arg = vec![NONE; n2];
            for i in 0..n1 {
                let row = g.dense_row(i).unwrap_or(&[]);
                for (j, &c) in row.iter().enumerate() {
                    let c = sign * c;
                    max_abs = max_abs.max(c.abs());
                    if c < best[j] {
                        best[j] = c;
                        arg[j] = i as u32;
                    }
                }
            }
            p_s = best.iter().fold(f64::NEG_INFINITY, |a, &b| a.max(-b));
            Sources::Dense {
                best,
                arg,
                free: (0..n1 as u32).collect(),
            }
        } else {
            // Row reduction: p(i) = -min_j c_ij makes every reduced cost of row i
            // non-negative with a zero on its cheapest pair; p(s) = max_i p(i) keeps the
            // source arcs feasible.
            let mut keys = Vec::with_capacity(n1);
            for (i, best) in row_minima(&mut max_abs).into_iter().enumerate() {
                if let Some(best) = best {
                    p_row[i] = -best;
                    p_s = p_s.max(-best);
                    keys.push(Entry {
                        key: best,
                        node: i as u32,
                    });
                }
            }
            Sources::Lazy(BinaryHeap::from(keys))
        };
        if !p_s.is_finite() {
            p_s = 0.0;
        }
        Solver {
            g,
            sign,
            row_match: vec![NONE; n1],
            row_match_cost: vec![0.0; n1],
            col_match: vec![NONE; n2],
            p_row,
            p_col: vec![0.0; n2],
            p_s,
            sources,
            stamp: 0,
            col_stamp: vec![0; n2],
            col_done: vec![0; n2],
            col_dist: vec![0.0; n2],
            col_pred: vec![NONE; n2],
            col_pred_cost: vec![0.0; n2],
            heap: BinaryHeap::new(),
            settled_rows: Vec::new(),
            settled_cols: Vec::new(),
            popped_free: Vec::new(),
            n_searches: 0,
            max_abs,
            arcs_read: 0,
            free_dummies,
            dummy_row: NONE,
        }
    }

    fn degree_zero(&self, i: usize) -> bool {
        let mut any = false;
        self.g.for_each_in_row(i, |_, _| any = true);
        !any
    }

    /// Relaxes the unmatched pairs of row `i`, settled at reduced distance `d`.
    #[inline]
    fn scan_row(&mut self, i: usize, d: f64, best: &mut f64, best_col: &mut u32) {
        let base = d + self.p_row[i];
        let own = self.row_match[i];
        let stamp = self.stamp;
        let (g, sign) = (self.g, self.sign);
        let mut read = 0u64;
        g.for_each_in_row(i, |j, c| {
            read += 1;
            let c = sign * c;
            if j as u32 == own {
                return;
            }
            let nd = base + c - self.p_col[j];
            if nd >= *best || self.col_done[j] == stamp {
                return;
            }
            if self.col_stamp[j] == stamp && nd >= self.col_dist[j] {
                return;
            }
            self.col_stamp[j] = stamp;
            self.col_dist[j] = nd;
            self.col_pred[j] = i as u32;
            self.col_pred_cost[j] = c;
            if self.col_match[j] == NONE {
                *best = nd;
                *best_col = j as u32;
            } else {
                self.heap.push(Entry {
                    key: nd,
                    node: j as u32,
                });
            }
        });
        self.arcs_read += read;
    }

    /// One Dijkstra from the source (all free rows) to the nearest free column.
    ///
    /// Paths of reduced length `limit` or more are not searched (`Exhausted` then means: no
    /// free column nearer than `limit`).
    fn search(&mut self, limit: f64) -> Search {
        self.n_searches += 1;
        self.settled_rows.clear();
        self.settled_cols.clear();
        self.popped_free.clear();
        self.begin_sparse();
        let (mut best, mut best_col) = (limit, NONE);
        match &mut self.sources {
            Sources::Dense { .. } => self.scan_virtual_row(&mut best, &mut best_col),
            Sources::Sequential { next } => {
                // Rows are taken in order, skipping those the start matched; a matched row
                // cannot become free again.
                let mut i = *next;
                while i + 1 < self.row_match.len() && self.row_match[i] != NONE {
                    i += 1;
                }
                *next = i + 1;
                self.settled_rows.push((i as u32, 0.0));
                self.scan_row(i, 0.0, &mut best, &mut best_col);
            }
            Sources::Lazy(_) => {}
        }
        self.dijkstra(best, best_col)
    }

    /// Starts a search: new stamp, empty heap.
    fn begin_sparse(&mut self) {
        self.stamp = self.stamp.wrapping_add(1);
        if self.stamp == 0 {
            // Wrapped around: clear the stamps once every 2^32 searches.
            self.col_stamp.fill(0);
            self.col_done.fill(0);
            self.stamp = 1;
        }
        self.heap.clear();
    }

    /// The Dijkstra loop over columns, entering the lazy free rows as their keys come up.
    fn dijkstra(&mut self, mut best: f64, mut best_col: u32) -> Search {
        loop {
            let col_key = self.heap.peek().map_or(f64::INFINITY, |e| e.key);
            let row_key = match &self.sources {
                Sources::Lazy(h) => h.peek().map_or(f64::INFINITY, |e| self.p_s + e.key),
                _ => f64::INFINITY,
            };
            // Free rows first on ties: their pairs may end the search at once.
            if row_key <= col_key {
                if row_key >= best {
                    break;
                }
                let Sources::Lazy(h) = &mut self.sources else {
                    break;
                };
                let Some(e) = h.pop() else { break };
                let d = row_key.max(0.0);
                self.popped_free.push(e.node);
                self.settled_rows.push((e.node, d));
                self.scan_row(e.node as usize, d, &mut best, &mut best_col);
            } else {
                if col_key >= best {
                    break;
                }
                let Some(e) = self.heap.pop() else { break };
                let j = e.node as usize;
                if self.col_done[j] == self.stamp || e.key > self.col_dist[j] {
                    continue; // stale entry
                }
                self.col_done[j] = self.stamp;
                self.settled_cols.push(e.node);
                let r = self.col_match[j];
                self.settled_rows.push((r, e.key));
                self.scan_row(r as usize, e.key, &mut best, &mut best_col);
            }
        }
        if best_col == NONE {
            Search::Exhausted
        } else {
            Search::Found {
                col: best_col,
                dist: best,
            }
        }
    }

    /// Relaxes the virtual source row of a dense graph (settled at 0): through the free row
    /// `arg[j]`, column `j` lies at `p(s) + best[j] - p(j)`.
    fn scan_virtual_row(&mut self, best: &mut f64, best_col: &mut u32) {
        let Sources::Dense {
            best: cheapest,
            arg,
            ..
        } = &self.sources
        else {
            return;
        };
        for j in 0..cheapest.len() {
            let nd = self.p_s + cheapest[j] - self.p_col[j];
            if nd >= *best {
                continue;
            }
            self.col_stamp[j] = self.stamp;
            self.col_dist[j] = nd;
            self.col_pred[j] = arg[j];
            self.col_pred_cost[j] = cheapest[j];
            if self.col_match[j] == NONE {
                *best = nd;
                *best_col = j as u32;
            } else {
                self.heap.push(Entry {
                    key: nd,
                    node: j as u32,
                });
            }
        }
    }

    /// Moves every node settled below `cap` by `d - cap` (and the source by `-cap`).
    fn update_potentials(&mut self, cap: f64) {
        for &(r, d) in &self.settled_rows {
            if d < cap {
                self.p_row[r as usize] -= cap - d;
            }
        }
        for &j in &self.settled_cols {
            let d = self.col_dist[j as usize];
            if d < cap {
                self.p_col[j as usize] -= cap - d;
            }
        }
        self.p_s -= cap;
    }

    /// Puts the free rows this search popped back in their heap with their new keys.
    fn requeue_free_rows(&mut self) {
        if let Sources::Lazy(h) = &mut self.sources {
            for &i in &self.popped_free {
                if self.row_match[i as usize] == NONE {
                    h.push(Entry {
                        key: -self.p_row[i as usize],
                        node: i,
                    });
                }
            }
        }
    }

    /// Flips the path ending at free column `col` and returns its cost (the marginal cost).
    fn augment(&mut self, col: u32) -> f64 {
        let mut j = col;
        let mut delta = 0.0;
        loop {
            let i = self.col_pred[j as usize];
            let c = self.col_pred_cost[j as usize];
            let prev = self.row_match[i as usize];
            delta += c;
            self.col_match[j as usize] = i;
            self.row_match[i as usize] = j;
            if prev == NONE {
                // The path left the source through row i: its first pair is tight.
                self.row_match_cost[i as usize] = c;
                self.p_row[i as usize] = self.p_col[j as usize] - c;
                self.leave_sources(i);
                break;
            }
            delta -= self.row_match_cost[i as usize];
            self.row_match_cost[i as usize] = c;
            j = prev;
        }
        delta
    }

    /// Row `i` is matched now: the virtual source row of a dense graph forgets it.
    fn leave_sources(&mut self, i: u32) {
        let Sources::Dense { best, arg, free } = &mut self.sources else {
            return;
        };
        // `free` stays sorted, so ties go to the smallest row.
        if let Ok(pos) = free.binary_search(&i) {
            free.remove(pos);
        }
        let stale: Vec<usize> = (0..arg.len()).filter(|&j| arg[j] == i).collect();
        for &j in &stale {
            best[j] = f64::INFINITY;
            arg[j] = NONE;
        }
        for &r in free.iter() {
            let row = self.g.dense_row(r as usize).unwrap_or(&[]);
            for &j in &stale {
                let c = self.sign * row[j];
                if c < best[j] {
                    best[j] = c;
                    arg[j] = r;
                }
            }
        }
    }

    /// [`Self::scan_row`] for the free problem with private dummy columns: only the pairs of
    /// negative cost take part, and row `i`'s own dummy (cost 0, potential 0 while free: the
    /// row is matched to a real column or is the root of the search) is one more free column,
    /// at `d + p(i)`. On equal distances a dummy beats a real free column (it adds no pair), so
    /// while the best target is a real column, nodes at exactly its distance are still
    /// explored.
    #[inline]
    fn scan_row_free(&mut self, i: usize, d: f64, best: &mut f64, best_col: &mut u32) {
        let base = d + self.p_row[i];
        if base < *best || (base == *best && *best_col != DUMMY) {
            *best = base;
            *best_col = DUMMY;
            self.dummy_row = i as u32;
        }
        let own = self.row_match[i];
        let stamp = self.stamp;
        let (g, sign) = (self.g, self.sign);
        g.for_each_in_row(i, |j, c| {
            let c = sign * c;
            // Pairs of cost >= 0 are never in a least-cost matching with fewest pairs.
            if c >= 0.0 || j as u32 == own {
                return;
            }
            let nd = base + c - self.p_col[j];
            if nd > *best || (nd == *best && *best_col == DUMMY) || self.col_done[j] == stamp {
                return;
            }
            if self.col_stamp[j] == stamp && nd >= self.col_dist[j] {
                return;
            }
            self.col_stamp[j] = stamp;
            self.col_dist[j] = nd;
            self.col_pred[j] = i as u32;
            self.col_pred_cost[j] = c;
            if self.col_match[j] == NONE {
                if nd < *best {
                    *best = nd;
                    *best_col = j as u32;
                }
            } else {
                self.heap.push(Entry {
                    key: nd,
                    node: j as u32,
                });
            }
        });
    }

    /// One free-mode search from the unmatched row `root` alone: Dijkstra over the matched
    /// columns to the nearest free column, real or dummy. It always ends (the root's own
    /// dummy is a target); returns its distance and column (`DUMMY` for a dummy).
    fn search_free(&mut self, root: usize) -> (f64, u32) {
        self.n_searches += 1;
        self.settled_rows.clear();
        self.settled_cols.clear();
        self.begin_sparse();
        let (mut best, mut best_col) = (f64::INFINITY, NONE);
        self.settled_rows.push((root as u32, 0.0));
        self.scan_row_free(root, 0.0, &mut best, &mut best_col);
        while let Some(&e) = self.heap.peek() {
            if e.key > best || (e.key == best && best_col == DUMMY) {
                break;
            }
            self.heap.pop();
            let j = e.node as usize;
            if self.col_done[j] == self.stamp || e.key > self.col_dist[j] {
                continue; // stale entry
            }
            self.col_done[j] = self.stamp;
            self.settled_cols.push(e.node);
            let r = self.col_match[j];
            self.settled_rows.push((r, e.key));
            self.scan_row_free(r as usize, e.key, &mut best, &mut best_col);
        }
        (best, best_col)
    }

    /// The free problem, one row at a time (the classical method for row-complete problems):
    /// every row with a pair of negative cost gets a private dummy column of cost 0, the
    /// pairs of cost >= 0 are left out, and every such row is matched, to a real column or to
    /// its dummy (= unmatched). Augmenting paths are shortest in (cost, number of pairs), so
    /// the result is a least-cost matching with the fewest pairs, as with the curve.
    ///
    /// A row matched to its dummy is never reached again (its dummy has no other pair), and
    /// a real column once matched stays matched. Returns the number of pairs.
    fn run_free_dummies(&mut self) -> usize {
        let mut matched = 0;
        for root in 0..self.g.n_rows() {
            // Rows without a negative pair have p = 0 and stay unmatched; unprocessed rows
            // are never settled, so p still holds the initial value here (never NaN).
            if self.p_row[root] <= 0.0 {
                continue;
            }
            let (dist, col) = self.search_free(root);
            self.update_potentials(dist);
            if col == DUMMY {
                // The path ends by moving row r to its dummy: r leaves the matching (unless it
                // is the root, which then simply stays unmatched), the root enters.
                let r = self.dummy_row as usize;
                let j = self.row_match[r];
                self.p_row[r] = 0.0; // tight with its dummy, and never moved again
                if j != NONE {
                    self.row_match[r] = NONE;
                    self.augment(j);
                }
            } else {
                self.augment(col);
                matched += 1;
            }
        }
        matched
    }

    /// The start of a run that matches every row one at a time. On square problems the
    /// column potentials come from `warm` (column duals of an earlier solve, in the internal
    /// minimisation sign), or from the auction already `computed` (its `None`: it gave up),
    /// or else from an epsilon-scaling auction; exact bidding follows.
    /// With near-optimal potentials the searches that finish the run are few and short.
    /// Returns the number of rows matched.
    fn start_row_complete(
        &mut self,
        warm: Option<&[f64]>,
        computed: Option<Option<Vec<f64>>>,
    ) -> usize {
        let (n1, n2) = (self.g.n_rows(), self.g.n_cols());
        if n1 < AUCTION_MIN_ROWS && warm.is_none() {
            // Small problems: the rows one at a time from the row reduction, which is as
            // fast at that size and picks scipy's optimum among equal ones.
            return 0;
        }
        let prices = match (warm, computed) {
            _ if n1 != n2 => None,
            (Some(v), _) => Some(v.to_vec()),
            (None, Some(prices)) => prices,
            (None, None) => auction::prices(self.g, self.sign, AUCTION_WORK),
        };
        match prices {
            Some(v) => {
                self.start_from_prices(&v);
                self.augmenting_row_reduction(ARR_BIDS_AFTER_AUCTION)
            }
            None => self.augmenting_row_reduction(ARR_BIDS),
        }
    }

    /// Total cost of the matched pairs.
    fn matched_cost(&self) -> f64 {
        self.row_match
            .iter()
            .zip(&self.row_match_cost)
            .filter(|(&j, _)| j != NONE)
            .map(|(_, &c)| c)
            .sum()
    }

    fn n_matched(&self) -> usize {
        self.row_match.iter().filter(|&&j| j != NONE).count()
    }
}

/// Row-complete problems from this many rows start with exact bidding, square ones with
/// auction prices first; smaller ones take the rows one at a time from the start.
const AUCTION_MIN_ROWS: usize = 64;
/// The auction gives up (and the run starts from zero prices) after reading this many
/// pairs per support pair.
const AUCTION_WORK: f64 = 50.0;
/// Exact bids per free row and pass, from auction prices and from zero prices.
const ARR_BIDS_AFTER_AUCTION: usize = 20;
const ARR_BIDS: usize = 100;

/// Successive shortest paths for `k` pairs (without the curve) hand over to the hubs once
/// their searches have read this many pairs per support pair (and row): about the cost of
/// the maximum matching and the auction, which the hubs path spends whatever `k` is.
const HUB_SWITCH_READS: u64 = 8;
/// Smaller problems keep successive shortest paths all the way, even near the maximum:
/// faster up to a few hundred rows (0.1 against 0.6 ms at 90 pairs of 100 x 300; the 512
/// registration LPs of 100 x 300 at k = 90 took 0.06 s against 0.12 s with the hand-over).
const HUB_MIN_SIDE: usize = 500;

/// Exactly `k <= maximum` pairs (`maximum` = the size of a maximum matching) without the
/// curve: the fast path of `k = None` at the maximum; below it, an auction for the problem
/// with hubs (from the `warm` column duals, if any) and the exact placement of
/// [`Solver::place_k_with_hubs`]. `None` when the auction gives up (the caller then runs
/// successive shortest paths).
fn solve_k_near_maximum<G: CostGraph>(
    g: &G,
    sign: f64,
    k: usize,
    maximum: usize,
    warm: Option<&[f64]>,
) -> Result<Option<Assignment>> {
    let exact = Constraint::Exact(Some(k));
    if k == maximum {
        let a = solve_known(g, Constraint::Exact(None), sign, false, warm, Some(maximum))?;
        return Ok(Some(a));
    }
    let mut s = Solver::new(g, sign, false, false);
    check_magnitude(&s, g.n_rows() + g.n_cols())?;
    let Some((v, assigned)) = auction::prices_k(g, sign, k, AUCTION_WORK, warm) else {
        return Ok(None);
    };
    if !s.place_k_with_hubs(&v, &assigned, k) {
        return Err(infeasible_k(k, maximum));
    }
    Ok(Some(finish(s, exact, None)))
}

/// A maximum matching (its size and a row it leaves over) and, beside it on the other core,
/// the auction's prices for the row-complete path of a square problem; the auction stops as
/// soon as the matching leaves a row over, and its prices are then dropped (`None`).
/// The inner option is the auction's own (`None`: it gave up).
#[allow(clippy::type_complexity)]
fn matching_beside_prices<G: CostGraph>(
    g: &G,
    sign: f64,
) -> (usize, Option<usize>, Option<Option<Vec<f64>>>) {
    let stop = AtomicBool::new(false);
    let ((maximum, row), prices) = rayon::join(
        || {
            let found = maximum_matching(g);
            if found.1.is_some() {
                stop.store(true, Ordering::Relaxed);
            }
            found
        },
        || auction::prices_until(g, sign, AUCTION_WORK, &stop),
    );
    (maximum, row, row.is_none().then_some(prices))
}

/// [`crate::Error::InvalidInput`] (`cost`) when the costs are too large for the potentials of
/// a run of `size` pairs (or hub copies) to stay exact.
fn check_magnitude<G: CostGraph>(s: &Solver<'_, G>, size: usize) -> Result<()> {
    let limit = f64::MAX / (HEADROOM * (size as f64 + 1.0));
    if s.max_abs > limit {
        return Err(Error::invalid(
            "cost",
            format!(
                "values are too large for exact arithmetic: max |c| = {:e}, at most {:e} \
                 for this size; rescale the costs",
                s.max_abs, limit
            ),
        ));
    }
    Ok(())
}

/// Costs whose magnitude times this factor (times the number of pairs) could overflow the
/// potentials (or prices), which add up to about twice the cost of a matching.
pub(super) const HEADROOM: f64 = 8.0;

pub(super) fn solve<G: CostGraph>(
    g: &G,
    constraint: Constraint,
    sign: f64,
    want_curve: bool,
    warm: Option<&[f64]>,
) -> Result<Assignment> {
    solve_known(g, constraint, sign, want_curve, warm, None)
}

/// [`solve`] with the size of a maximum matching already known (`known_max`), or not.
fn solve_known<G: CostGraph>(
    g: &G,
    constraint: Constraint,
    sign: f64,
    want_curve: bool,
    warm: Option<&[f64]>,
    known_max: Option<usize>,
) -> Result<Assignment> {
    let (n1, n2) = (g.n_rows(), g.n_cols());
    let target = match constraint {
        Constraint::Exact(Some(k)) => {
            if k > n1.min(n2) {
                return Err(Error::invalid(
                    "k",
                    format!("must be at most min(p1, p2) = {}, got {k}", n1.min(n2)),
                ));
            }
            k
        }
        Constraint::Exact(None) | Constraint::Free => n1.min(n2),
        Constraint::Rows => {
            if n1 > n2 {
                return Err(Error::invalid(
                    "cost",
                    format!(
                        "has more rows than columns ({n1} > {n2}): every row cannot be matched"
                    ),
                ));
            }
            n1
        }
    };
    // Dense, every row (or every column) matched, no curve: Jonker-Volgenant (jv.rs).
    if !want_curve && warm.is_none() {
        if let Some(a) = super::jv::try_solve(g, constraint, sign)? {
            return Ok(a);
        }
    }
    // The size of a maximum matching, where it decides the path or a request may exceed it
    // (Hopcroft-Karp, O(m sqrt(n)): small beside the weighted work at that end).
    let dense = n1 > 0 && g.dense_row(0).is_some();
    // A warm start on a square problem assumes every row can still be matched and skips
    // the maximum matching; if the searches run out, the problem is solved again cold.
    let optimistic = warm.is_some()
        && n1 == n2
        && !want_curve
        && matches!(constraint, Constraint::Exact(None) | Constraint::Rows);
    // Auction prices computed beside the maximum matching ([`matching_beside_prices`]).
    let mut early_prices: Option<Option<Vec<f64>>> = None;
    let k_max = match constraint {
        _ if dense => Some(n1.min(n2)),
        _ if known_max.is_some() => known_max,
        _ if optimistic => Some(n1),
        Constraint::Exact(None) if !want_curve && n1 == n2 && n1 >= AUCTION_MIN_ROWS => {
            let (maximum, _, prices) = matching_beside_prices(g, sign);
            early_prices = prices;
            Some(maximum)
        }
        Constraint::Exact(None) if !want_curve => Some(maximum_matching_size(g)),
        // Near the top only: below, the searches stay local and cost less than the
        // matching (an infeasible k is then found when the searches run out).
        Constraint::Exact(Some(k))
            if k == n1 && n1 == n2 && n1 >= AUCTION_MIN_ROWS && !want_curve =>
        {
            // Every row: as k = None.
            let (maximum, _, prices) = matching_beside_prices(g, sign);
            early_prices = prices;
            Some(maximum)
        }
        Constraint::Exact(Some(k)) if 10 * k >= 9 * n1.min(n2) && k > 0 => {
            Some(maximum_matching_size(g))
        }
        _ => None,
    };
    if let (Constraint::Exact(Some(k)), Some(maximum)) = (constraint, k_max) {
        if k > maximum {
            return Err(infeasible_k(k, maximum));
        }
    }
    let target = match (constraint, k_max) {
        (Constraint::Exact(None), Some(maximum)) => maximum,
        _ => target,
    };
    // k pairs without the curve: near the maximum, straight to the hubs (hubs.rs); below it,
    // successive shortest paths while they stay local, then the hubs if they do not.
    let mut switch_after = None;
    if let Constraint::Exact(Some(k)) = constraint {
        if !dense && !want_curve && k > 0 && n1.min(n2) >= HUB_MIN_SIDE {
            match k_max {
                // k = n_rows = n_cols with the prices already computed: the path below.
                Some(_) if early_prices.is_some() => {}
                Some(maximum) => {
                    if let Some(a) = solve_k_near_maximum(g, sign, k, maximum, warm)? {
                        return Ok(a);
                    }
                }
                None => switch_after = Some(HUB_SWITCH_READS * (g.nnz() as u64 + n1 as u64)),
            }
        }
    }
    if constraint == Constraint::Exact(None) && !want_curve && !dense {
        if n1 > n2 && target == n2 {
            // Every column can be matched: the row-complete path on the transpose.
            return solve_transposed(g, n2, sign);
        }
        if target < n1.min(n2) {
            // Rows and columns left over: a row-complete and a column-complete part.
            return solve_deficient(g, sign);
        }
    }
    // Without a curve, a problem that matches every row can take the rows one at a time.
    let sequential = !want_curve && target == n1 && n1 <= n2 && constraint != Constraint::Free;
    // Free without a curve: one row at a time with private dummy columns.
    let free_dummies = !want_curve && constraint == Constraint::Free;
    let mut s = Solver::new(g, sign, sequential, free_dummies);
    check_magnitude(&s, target)?;
    if free_dummies {
        let matched = s.run_free_dummies();
        debug_assert_eq!(matched, s.n_matched());
        return Ok(finish(s, constraint, None));
    }
    if constraint == Constraint::Rows {
        if let Some(i) = (0..n1).find(|&i| s.degree_zero(i)) {
            return Err(Error::Infeasible {
                message: format!(
                    "the support cannot match every row: row {i} has no support pairs"
                ),
                maximum: maximum_matching_size(g),
            });
        }
        if !optimistic {
            let (maximum, row) = if n1 == n2 && n1 >= AUCTION_MIN_ROWS && !want_curve {
                let (maximum, row, prices) = matching_beside_prices(g, sign);
                early_prices = prices;
                (maximum, row)
            } else {
                maximum_matching(g)
            };
            if let Some(row) = row {
                return Err(rows_infeasible(maximum, n1, row));
            }
        }
    }
    let mut curve = Vec::with_capacity(if want_curve {
        target.min(1 << 20) + 1
    } else {
        1
    });
    curve.push(0.0);
    let mut total = 0.0;
    let mut matched = 0usize;
    if sequential {
        matched = s.start_row_complete(warm, early_prices);
        total = s.matched_cost();
    }
    // Free mode runs until a search fails to pay (or finds nothing): that last search is what
    // moves the certificate to lam = 0.
    while matched < target || constraint == Constraint::Free {
        // A path pays in free mode when its cost, dist - p(s), is negative: nothing at
        // reduced distance p(s) or more is worth searching.
        let limit = if constraint == Constraint::Free {
            s.p_s
        } else {
            f64::INFINITY
        };
        match s.search(limit) {
            Search::Found { col, dist } => {
                s.update_potentials(dist);
                total += s.augment(col);
                s.requeue_free_rows();
                matched += 1;
                if want_curve {
                    curve.push(total);
                }
                if let (Some(limit), Constraint::Exact(Some(k))) = (switch_after, constraint) {
                    if s.arcs_read > limit && matched < k {
                        // The searches stopped being local: the hubs from here.
                        let maximum = maximum_matching_size(g);
                        if k > maximum {
                            return Err(infeasible_k(k, maximum));
                        }
                        if let Some(a) = solve_k_near_maximum(g, sign, k, maximum, warm)? {
                            return Ok(a);
                        }
                        switch_after = None;
                    }
                }
            }
            Search::Exhausted => {
                if optimistic {
                    // The support lost its perfect matching: solve cold, on the right path.
                    return solve(g, constraint, sign, want_curve, None);
                }
                let maximum = if sequential {
                    maximum_matching_size(g)
                } else {
                    matched
                };
                match constraint {
                    Constraint::Exact(Some(k)) => return Err(infeasible_k(k, maximum)),
                    Constraint::Rows => {
                        let row = s.row_match.iter().position(|&j| j == NONE).unwrap_or(0);
                        return Err(rows_infeasible(maximum, n1, row));
                    }
                    // Settle for lam = 0: every node nearer than p(s) was settled.
                    Constraint::Free if s.p_s > 0.0 => s.update_potentials(s.p_s),
                    _ => {}
                }
                break;
            }
        }
    }
    debug_assert_eq!(matched, s.n_matched());
    if constraint == Constraint::Free && s.p_s < 0.0 {
        // Nothing matched: every pair costs more than zero; lam = 0 is feasible.
        s.p_s = 0.0;
    }
    Ok(finish(s, constraint, want_curve.then_some(curve)))
}

/// Reads the matching and the LP certificate off the final potentials.
fn finish<G: CostGraph>(
    s: Solver<'_, G>,
    constraint: Constraint,
    curve: Option<Vec<f64>>,
) -> Assignment {
    let mut row_ind = Vec::new();
    let mut col_ind = Vec::new();
    let mut cost = 0.0;
    for (i, &j) in s.row_match.iter().enumerate() {
        if j != NONE {
            row_ind.push(i);
            col_ind.push(j as usize);
            cost += s.row_match_cost[i];
        }
    }
    // u_i = p(s) - p(i) on matched rows (<= 0 by the residual arc i -> s), 0 on free rows;
    // v_j = p(j) (<= 0, and 0 on free columns); lam = -p(s), the last marginal cost.
    // A sequential run has no source: every row is matched, so any p(s) <= min_i p(i) gives
    // u <= 0 and the same u_i + lam; take the largest.
    //
    // Free with dummy columns: the run solved a row-complete problem on the negative pairs
    // plus a private dummy column (cost 0) per row, with duals u'_i = -p(i) (free sign) and
    // v'_j = p(j), u'_i + v'_j <= c_ij on those pairs, tight on the matched ones. A row matched
    // to a real column has its dummy free (v' = 0), so u'_i <= 0; a row matched to its dummy
    // gets u_i = 0 (it has u'_i >= 0, so v_j <= c_ij - u'_i <= c_ij on its pairs); rows
    // without negative pairs get u_i = 0. Pairs of cost >= 0 hold since u, v <= 0. Every
    // matched pair is tight and every other dual is 0, so sum(u) + sum(v) = cost. That is
    // u_i = min(p(s) - p(i), 0) on matched rows with p(s) = 0.
    let p_s = match s.sources {
        _ if s.free_dummies => 0.0,
        Sources::Sequential { .. } => s.p_row.iter().copied().reduce(f64::min).unwrap_or(0.0),
        _ => s.p_s,
    };
    let lam = -p_s;
    let row_dual: Vec<f64> = match constraint {
        Constraint::Rows => s.p_row.iter().map(|&p| -p + 0.0).collect(),
        _ => s
            .p_row
            .iter()
            .zip(&s.row_match)
            .map(|(&p, &j)| if j == NONE { 0.0 } else { (p_s - p).min(0.0) })
            .collect(),
    };
    let col_dual: Vec<f64> = s
        .p_col
        .iter()
        .zip(&s.col_match)
        .map(|(&p, &i)| if i == NONE { 0.0 } else { p.min(0.0) })
        .collect();
    let k_dual = match constraint {
        Constraint::Exact(_) => lam,
        Constraint::Rows | Constraint::Free => 0.0,
    };
    Assignment {
        row_ind,
        col_ind,
        cost,
        row_dual,
        col_dual,
        k_dual,
        curve,
        n_searches: s.n_searches,
    }
}

/// The least-cost maximum matching when it leaves rows and columns over, from the split of
/// [`deficiency_split`]: part `B` (rows outside `Z`) row-complete, part `A` (columns in `Z`)
/// column-complete, each on the row-complete path. The two certificates join into one of
/// `Exact(k_max)`: with `lam` at least every row dual of `B`, every column dual of `A` and
/// `u_i + v_j - c_ij` on the pairs between them (in no maximum matching), `B`'s rows and
/// `A`'s columns move by `-lam`; every pair stays feasible, the signs hold, and the duality
/// gap stays zero because exactly `|B rows| + |A cols|` = `k_max` pairs take `lam`.
fn solve_deficient<G: CostGraph>(g: &G, sign: f64) -> Result<Assignment> {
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
    let part_b = CsrCost::validated(
        b_rows.len(),
        b_cols.len(),
        Cow::Owned(b_ptr),
        Cow::Owned(b_idx),
        Cow::Owned(b_val),
    )
    .map_err(|e| Error::from_validated("maximum matching, row-complete part", e))?;
    let part_a = CsrCost::validated(
        a_cols.len(),
        a_rows.len(),
        Cow::Owned(a_count),
        Cow::Owned(a_idx),
        Cow::Owned(a_val),
    )
    .map_err(|e| Error::from_validated("maximum matching, column-complete part", e))?;
    let in_part = |e| Error::from_validated("maximum matching, parts", e);
    let b = solve(&part_b, Constraint::Rows, sign, false, None).map_err(in_part)?;
    let a = solve(&part_a, Constraint::Rows, sign, false, None).map_err(in_part)?;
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
    debug_assert_eq!(pairs.len(), split.size);
    let (row_ind, col_ind) = pairs.into_iter().unzip();
    Ok(Assignment {
        row_ind,
        col_ind,
        cost: b.cost + a.cost,
        row_dual,
        col_dual,
        k_dual: lam,
        curve: None,
        n_searches: b.n_searches + a.n_searches,
    })
}

fn infeasible_k(k: usize, maximum: usize) -> Error {
    Error::Infeasible {
        message: format!(
            "the support admits at most {maximum} disjoint pairs, {k} were asked for (`k`)"
        ),
        maximum,
    }
}

fn rows_infeasible(maximum: usize, n_rows: usize, row: usize) -> Error {
    Error::Infeasible {
        message: format!(
            "the support cannot match every row: at most {maximum} of the {n_rows} rows can \
             be matched at once (row {row} is left over)"
        ),
        maximum,
    }
}

/// Every one of the `n_cols` columns matched: solves the transpose (columns as rows) and
/// reads the answer back: pairs and duals swap, the cardinality dual stays.
fn solve_transposed<G: CostGraph>(g: &G, n_cols: usize, sign: f64) -> Result<Assignment> {
    let t = transpose(g)?;
    let exact = Constraint::Exact(Some(n_cols));
    let a = solve_known(&t, exact, sign, false, None, Some(n_cols))?;
    let mut pairs: Vec<(usize, usize)> = a
        .col_ind
        .iter()
        .copied()
        .zip(a.row_ind.iter().copied())
        .collect();
    pairs.sort_unstable();
    let (row_ind, col_ind) = pairs.into_iter().unzip();
    Ok(Assignment {
        row_ind,
        col_ind,
        cost: a.cost,
        row_dual: a.col_dual,
        col_dual: a.row_dual,
        k_dual: a.k_dual,
        curve: None,
        n_searches: a.n_searches,
    })
}
