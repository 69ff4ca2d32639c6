//! Extreme-point ranking (Cabot & Francis 1970; the paper's Sec. 3) and the Frank-Wolfe
//! heuristic with a bound.
//!
//! The Gilmore-Lawler values of the root give a linear underestimator
//! `L(x) = J(empty) + sum_v l_v x_v <= J(x)` on every vertex `x` (see
//! [`super::gilmore_lawler`]). The vertices are enumerated in increasing order of `L` by
//! Murty's ranking ([`crate::assign::KBest`]), one ranking per block merged into a ranking of
//! their Cartesian product (`L` is separable by block); each ranked vertex is evaluated exactly and may
//! improve the incumbent. As soon as the next vertex's `L` reaches the incumbent, no vertex
//! not yet seen can be better: the incumbent is optimal. Single full-permutation blocks are
//! first reformulated as for branch-and-bound ([`super::bnb::BnbOptions::reformulate`]), which
//! raises the underestimator.

use crate::heap::min_first_order;
use std::collections::BinaryHeap;

use super::bnb::{incumbent, with_reformulation, BnbOptions, QuadraticSolution, Status};
use super::frank_wolfe::{frank_wolfe, FwOptions, Stopper};
use super::gilmore_lawler::gl_bound;
use super::problem::{QuadraticProblem, FREE};
use crate::assign::{Constraint, KBest, Options, RankedMatching};
use crate::error::{Error, Result};
use crate::graph::CsrCost;

/// A lazily extended, cached ranking of one block's matchings by `l`.
struct Stream {
    ranking: KBest,
    seen: Vec<RankedMatching>,
    done: bool,
}

impl Stream {
    fn get(&mut self, t: usize) -> Result<Option<&RankedMatching>> {
        while self.seen.len() <= t && !self.done {
            match self.ranking.next_matching()? {
                Some(m) => self.seen.push(m),
                None => self.done = true,
            }
        }
        Ok(self.seen.get(t))
    }
}

#[derive(Debug, Clone)]
struct Tuple {
    key: f64,
    seq: u64,
    index: Vec<usize>,
}

min_first_order!(Tuple, key, seq);

/// Exact solve by extreme-point ranking on the root Gilmore-Lawler underestimator.
///
/// `opts.limits.node_limit` bounds the number of vertices ranked.
///
/// # Errors
/// Only [`Error::Internal`] (a failed linear solve on the validated problem).
pub fn ranking(
    p: &QuadraticProblem,
    opts: &BnbOptions,
    stop: &Stopper<'_>,
) -> Result<QuadraticSolution> {
    with_reformulation(p, opts, stop, rank).map_err(|e| Error::from_validated("ranking", e))
}

fn rank(
    p: &QuadraticProblem,
    opts: &BnbOptions,
    stop: &Stopper<'_>,
    start: Option<Vec<usize>>,
) -> Result<QuadraticSolution> {
    let n = p.n_vars();
    let (mut inc_vars, mut inc) = incumbent(p, opts, stop, start)?;
    let tol_abs = |inc: f64| opts.limits.gap(inc);
    let root_state = vec![FREE; n];
    let Some(root) = gl_bound(p, &root_state)? else {
        return Ok(QuadraticSolution {
            vars: inc_vars,
            objective: inc,
            lower_bound: inc,
            status: Status::Optimal,
            nodes: 0,
            root_bound: f64::INFINITY,
            seconds: stop.elapsed(),
        });
    };
    let constant = root.value - root.vertex.value;
    // One ranking per block by l (pairs with l = inf cannot be in any vertex).
    let mut streams = Vec::with_capacity(p.n_blocks());
    for b in 0..p.n_blocks() {
        let blk = &p.blocks[b];
        let off = p.offsets[b];
        let triplets: Vec<(usize, usize, f64)> = p
            .block_vars(b)
            .filter(|&v| root.l[v].is_finite())
            .map(|v| (blk.rows[v - off], blk.cols[v - off], root.l[v]))
            .collect();
        let g = CsrCost::from_triplets(blk.n_rows, blk.n_cols, &triplets)?;
        let constraint = match blk.k {
            Some(k) => Constraint::Exact(Some(k)),
            None => Constraint::Free,
        };
        let o = Options {
            constraint,
            maximize: false,
            curve: false,
        };
        streams.push(Stream {
            ranking: KBest::new(&g, &o)?,
            seen: Vec::new(),
            done: false,
        });
    }
    let nb = streams.len();
    let key_of = |streams: &mut Vec<Stream>, index: &[usize]| -> Result<Option<f64>> {
        let mut total = constant;
        for (b, &t) in index.iter().enumerate() {
            match streams[b].get(t)? {
                Some(m) => total += m.cost,
                None => return Ok(None),
            }
        }
        Ok(Some(total))
    };
    let mut heap = BinaryHeap::new();
    let mut seq = 0u64;
    let zero = vec![0usize; nb];
    if let Some(key) = key_of(&mut streams, &zero)? {
        heap.push(Tuple {
            key,
            seq,
            index: zero,
        });
        seq += 1;
    }
    let mut nodes = 0usize;
    let mut status = Status::Optimal;
    let mut floor = f64::INFINITY;
    while let Some(top) = heap.pop() {
        if top.key >= inc - tol_abs(inc) {
            floor = top.key;
            heap.clear();
            break;
        }
        let limit = if opts.limits.nodes_reached(nodes) {
            Some(Status::NodeLimit)
        } else {
            stop.stop_status()
        };
        if let Some(st) = limit {
            status = st;
            floor = top.key;
            break;
        }
        nodes += 1;
        // The vertex: the t-th matching of every block, mapped back to variables.
        let mut vars = Vec::new();
        for (b, &t) in top.index.iter().enumerate() {
            if let Some(m) = streams[b].get(t)? {
                let blk = &p.blocks[b];
                for (&i, &j) in m.row_ind.iter().zip(&m.col_ind) {
                    if let Some(&e) = blk.index.get(&(i, j)) {
                        vars.push(p.offsets[b] + e);
                    }
                }
            }
        }
        vars.sort_unstable();
        let value = p.vertex_value(&vars);
        if value < inc {
            inc = value;
            inc_vars = vars;
        }
        // Successors: increment a coordinate at or after the last non-zero one, so that each
        // tuple has exactly one parent (and a key no smaller than its parent's).
        let last = top.index.iter().rposition(|&t| t > 0).unwrap_or(0);
        for b in last..nb {
            let mut index = top.index.clone();
            index[b] += 1;
            if let Some(key) = key_of(&mut streams, &index)? {
                heap.push(Tuple { key, seq, index });
                seq += 1;
            }
        }
    }
    let lower_bound = floor.min(inc);
    if status != Status::Optimal && inc - lower_bound <= tol_abs(inc) {
        status = Status::Optimal;
    }
    Ok(QuadraticSolution {
        vars: inc_vars,
        objective: inc,
        lower_bound,
        status,
        nodes,
        root_bound: root.value,
        seconds: stop.elapsed(),
    })
}

/// Multi-start Frank-Wolfe with the root Gilmore-Lawler bound as its certificate: status
/// [`Status::Optimal`] when the bound meets the objective, [`Status::Heuristic`] otherwise.
///
/// # Errors
/// Only internal errors of the linear solver.
pub fn heuristic(
    p: &QuadraticProblem,
    opts: &FwOptions,
    stop: &Stopper<'_>,
) -> Result<QuadraticSolution> {
    let fw = frank_wolfe(p, opts, stop)?;
    let root = gl_bound(p, &vec![FREE; p.n_vars()])?;
    let bound = root.as_ref().map_or(fw.value, |b| b.value).min(fw.value);
    let tol = 1e-9 * fw.value.abs().max(1.0);
    let status = if stop.interrupted.get() {
        Status::Interrupted
    } else if fw.value - bound <= tol {
        Status::Optimal
    } else {
        Status::Heuristic
    };
    Ok(QuadraticSolution {
        vars: fw.vars,
        objective: fw.value,
        lower_bound: bound,
        status,
        nodes: fw.n_linear,
        root_bound: bound,
        seconds: stop.elapsed(),
    })
}
