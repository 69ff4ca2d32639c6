//! Starting states for runs that match every row one at a time: a partial matching with
//! potentials that keep every reduced cost non-negative and every matched pair tight, so
//! that the shortest augmenting path phase that follows is exact whatever the start.
//!
//! * [`Solver::start_from_prices`]: column potentials from near-optimal prices (an auction,
//!   or the duals of an earlier solve), each row on its cheapest column when that is free.
//! * [`Solver::augmenting_row_reduction`]: Jonker & Volgenant's exact bidding.

use super::{Solver, NONE};
use crate::graph::CostGraph;

impl<G: CostGraph> Solver<'_, G> {
    /// Seeds the run with column prices `v`, shifted so that the largest is 0 (the column
    /// duals of this family are `<= 0`). Each row gets the tight potential of its cheapest
    /// pair and takes that column when no earlier row has. Only for square problems: free
    /// columns must have potential 0 otherwise. Returns the number of rows matched.
    pub(super) fn start_from_prices(&mut self, v: &[f64]) -> usize {
        let top = v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let top = if top.is_finite() { top } else { 0.0 };
        for (p, &x) in self.p_col.iter_mut().zip(v) {
            *p = x - top;
        }
        let sign = self.sign;
        let mut matched = 0;
        for i in 0..self.g.n_rows() {
            let (mut best, mut arg, mut cost) = (f64::INFINITY, NONE, 0.0);
            let p_col = &self.p_col;
            self.g.for_each_in_row(i, |j, c| {
                let r = sign * c - p_col[j];
                if r < best {
                    (best, arg, cost) = (r, j as u32, sign * c);
                }
            });
            if arg == NONE {
                continue;
            }
            self.p_row[i] = -best;
            if self.col_match[arg as usize] == NONE {
                self.col_match[arg as usize] = i as u32;
                self.row_match[i] = arg;
                self.row_match_cost[i] = cost;
                matched += 1;
            }
        }
        matched
    }

    /// Augmenting row reduction (Jonker & Volgenant 1987, Sec. 3), an exact auction: a free
    /// row takes its column of least reduced cost `c_ij - v_j` (`v = p_col`) and lowers that
    /// column's potential by the gap to its second least, so that the new pair is tight and
    /// no pair of the row is cheaper; the row it displaces bids next. Only matched columns
    /// move and they stay matched, so free columns keep their potential, reduced costs stay
    /// non-negative and matched pairs tight. Rows with a single pair that is taken, and
    /// bidding beyond `bids_per_row` bids per free row and pass, are left to the searches.
    /// Returns the number of rows matched.
    pub(super) fn augmenting_row_reduction(&mut self, bids_per_row: usize) -> usize {
        let n1 = self.g.n_rows();
        let mut free: Vec<u32> = (0..n1 as u32)
            .filter(|&i| self.row_match[i as usize] == NONE && !self.degree_zero(i as usize))
            .collect();
        let mut matched = n1 - free.len() - (0..n1).filter(|&i| self.degree_zero(i)).count();
        for _pass in 0..2 {
            if free.is_empty() {
                break;
            }
            let mut budget = bids_per_row * free.len() + 16;
            let mut left = Vec::new();
            let mut queue = std::mem::take(&mut free).into_iter();
            let mut pending: Option<u32> = None;
            while let Some(i) = pending.take().or_else(|| queue.next()) {
                if budget == 0 {
                    left.push(i);
                    continue;
                }
                budget -= 1;
                match self.bid(i as usize) {
                    Bid::Placed => matched += 1,
                    Bid::Displaced { row, again } => {
                        if again {
                            pending = Some(row);
                        } else {
                            left.push(row);
                        }
                    }
                    Bid::Stuck => left.push(i),
                }
            }
            free = left;
        }
        matched
    }

    /// One exact bid of the free row `i` ([`Self::augmenting_row_reduction`]).
    fn bid(&mut self, i: usize) -> Bid {
        let sign = self.sign;
        let (mut u1, mut u2) = (f64::INFINITY, f64::INFINITY);
        let (mut j1, mut j2) = (NONE, NONE);
        let (mut c1, mut c2) = (0.0, 0.0);
        let p_col = &self.p_col;
        self.g.for_each_in_row(i, |j, c| {
            let c = sign * c;
            let r = c - p_col[j];
            let j = j as u32;
            if r < u1 || (r == u1 && j < j1) {
                (u2, j2, c2) = (u1, j1, c1);
                (u1, j1, c1) = (r, j, c);
            } else if r < u2 || (r == u2 && j < j2) {
                (u2, j2, c2) = (r, j, c);
            }
        });
        if j1 == NONE {
            return Bid::Stuck;
        }
        let (mut j, mut c) = (j1, c1);
        let mut owner = self.col_match[j1 as usize];
        let lowered = u1 < u2;
        if lowered {
            if u2.is_finite() {
                self.p_col[j1 as usize] -= u2 - u1;
            } else if owner != NONE {
                // A single pair, taken: no finite price makes its owner indifferent.
                return Bid::Stuck;
            }
        } else if owner != NONE {
            // A tie: the second column is as cheap; take it when the first is taken.
            (j, c) = (j2, c2);
            owner = self.col_match[j2 as usize];
        }
        let ju = j as usize;
        self.row_match[i] = j;
        self.col_match[ju] = i as u32;
        self.row_match_cost[i] = c;
        self.p_row[i] = self.p_col[ju] - c;
        if owner == NONE {
            return Bid::Placed;
        }
        // The owner's pairs all cost at least as much as before: its potential stays valid.
        self.row_match[owner as usize] = NONE;
        Bid::Displaced {
            row: owner,
            again: lowered,
        }
    }
}

/// What one bid did.
enum Bid {
    /// Took a free column.
    Placed,
    /// Took the column of `row`, now free; `again`: it should bid at once (a price fell).
    Displaced { row: u32, again: bool },
    /// Could not bid (no pair, or a single pair that is taken).
    Stuck,
}
