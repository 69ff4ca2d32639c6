//! Exact best-first branch-and-bound with Gilmore-Lawler bounds.
//!
//! A node fixes some pairs to 1 (forced) and some to 0 (forbidden); its bound is the
//! Gilmore-Lawler bound ([`super::gilmore_lawler`]), a linear assignment on the same polytope.
//! Its LP duals give every free variable a reduced cost `r_v`, and `bound + r_v` bounds the
//! node with `v` forced, which prunes children before their own bound is computed. On a
//! single block whose remaining rows must all be matched, the children's bounds come all at
//! once from the parent's inner problems ([`super::child_bounds`]).
//!
//! Branching: the undecided row (of any block) with the fewest surviving children, each child
//! forcing one of its pairs, plus, when the row may stay unmatched, a child forbidding the
//! whole row. The children partition the node. Nodes are explored best bound first; the
//! incumbent comes from multi-start Frank-Wolfe with local search at the root and from the
//! bound's own vertex (then improved by local search) at every node. The search stops when the
//! best open bound reaches the incumbent (status optimal), or at a limit, reporting the
//! smallest open bound as the lower bound.

use crate::heap::min_first_order;
use std::collections::BinaryHeap;

use super::child_bounds::{child_bounds, InnerStates};
use super::frank_wolfe::{frank_wolfe, local_search, FwOptions, Stopper};
use super::gilmore_lawler::{gl_bound, Bound};
use super::problem::{QuadraticProblem, FORBIDDEN, FORCED, FREE};
use super::reform::reformulate;
use crate::error::{Error, Result};
pub use crate::status::{Limits, Status};

/// Options of [`branch_and_bound`].
#[derive(Debug, Clone)]
pub struct BnbOptions {
    /// Time and node limits (nodes whose bound is computed) and the optimality tolerance.
    pub limits: Limits,
    /// Options of the root heuristic.
    pub fw: FwOptions,
    /// Rounds of the dual reformulation of single full-permutation blocks before the search
    /// (Carraresi-Malucelli; 0 = off). It keeps the objective at every vertex and raises the
    /// Gilmore-Lawler bounds.
    pub reformulate: usize,
}

impl Default for BnbOptions {
    fn default() -> Self {
        BnbOptions {
            limits: Limits::default(),
            fw: FwOptions::default(),
            reformulate: 50,
        }
    }
}

/// The result of a quadratic solve.
#[derive(Debug, Clone, PartialEq)]
pub struct QuadraticSolution {
    /// Selected variables of the best vertex found, increasing.
    pub vars: Vec<usize>,
    /// `J` at that vertex.
    pub objective: f64,
    /// A proven lower bound on the global minimum (`-inf` when none is known).
    pub lower_bound: f64,
    /// How the solve ended.
    pub status: Status,
    /// Nodes whose bound was computed (vertices ranked, for the ranking method).
    pub nodes: usize,
    /// The bound at the root.
    pub root_bound: f64,
    /// Seconds spent.
    pub seconds: f64,
}

/// An open node: its bound and the branching decided when it was bounded.
struct Node {
    bound: f64,
    seq: u64,
    state: Vec<u8>,
    /// Children forcing one pair: (variable, bound + reduced cost).
    children: Vec<(usize, f64)>,
    /// The row whose pairs are all forbidden by the last child, if that child is allowed.
    unmatched: Option<Vec<usize>>,
    /// The vertex of the node's bound (a start for the local search when expanded).
    vertex: Vec<usize>,
    /// The node's solved inner problems, when kept (warm starts of its children).
    inner: Option<InnerStates>,
}

/// Largest number of expanded nodes skipped between two local searches that found nothing
/// (the gap doubles after each such search and closes after one that improves).
const LS_MAX_BACKOFF: usize = 63;

/// When to run the local search at an expanded node: every time while it improves, then
/// with a gap that doubles (up to [`LS_MAX_BACKOFF`]) while it finds nothing.
#[derive(Default)]
struct Backoff {
    skip: usize,
    gap: usize,
}

impl Backoff {
    /// Whether the search is due at this node (counts the skipped ones).
    fn due(&mut self) -> bool {
        if self.skip == 0 {
            return true;
        }
        self.skip -= 1;
        false
    }

    /// After a search: close the gap if it improved the incumbent, else widen it.
    fn record(&mut self, improved: bool) {
        self.gap = if improved {
            0
        } else {
            (2 * self.gap + 1).min(LS_MAX_BACKOFF)
        };
        self.skip = self.gap;
    }
}

/// The children of `node` still below `cutoff`: their states and parent-side bounds, and the
/// variables forced by the ones that force a pair (the warm-started path bounds those). The
/// child forbidding the whole branching row, if any, comes last.
fn open_children(node: &Node, cutoff: f64) -> (Vec<Vec<u8>>, Vec<f64>, Vec<usize>) {
    let mut kids: Vec<Vec<u8>> = Vec::new();
    let mut kid_bounds: Vec<f64> = Vec::new();
    let mut kid_vars: Vec<usize> = Vec::new();
    for &(v, cb) in &node.children {
        if cb >= cutoff {
            continue;
        }
        let mut st = node.state.clone();
        st[v] = FORCED;
        kids.push(st);
        kid_bounds.push(cb);
        kid_vars.push(v);
    }
    if let Some(row) = &node.unmatched {
        let mut st = node.state.clone();
        for &v in row {
            st[v] = FORBIDDEN;
        }
        kids.push(st);
        kid_bounds.push(node.bound);
    }
    (kids, kid_bounds, kid_vars)
}

/// Heap bytes of inner states kept in open nodes at most.
const STATES_BUDGET: usize = 64 << 20;

min_first_order!(Node, bound, seq);

/// The open nodes, best bound first (ties: first opened), and the bytes of inner states they
/// keep (at most [`STATES_BUDGET`]).
#[derive(Default)]
struct OpenNodes {
    heap: BinaryHeap<Node>,
    seq: u64,
    kept_bytes: usize,
}

impl OpenNodes {
    /// Opens a node; its inner states are kept only within the budget.
    fn push(
        &mut self,
        bound: f64,
        state: Vec<u8>,
        (children, unmatched): Branching,
        vertex: Vec<usize>,
        inner: Option<InnerStates>,
    ) {
        let inner = inner.filter(|x| self.kept_bytes + x.bytes() <= STATES_BUDGET);
        self.kept_bytes += inner.as_ref().map_or(0, InnerStates::bytes);
        self.heap.push(Node {
            bound,
            seq: self.seq,
            state,
            children,
            unmatched,
            vertex,
            inner,
        });
        self.seq += 1;
    }

    /// The node of least bound, and the inner states it kept (now released).
    fn pop(&mut self) -> Option<(Node, Option<InnerStates>)> {
        let mut node = self.heap.pop()?;
        let inner = node.inner.take();
        self.kept_bytes -= inner.as_ref().map_or(0, InnerStates::bytes);
        Some((node, inner))
    }
}

/// Children forcing one pair each (variable, bound) and the row to forbid in the last child.
type Branching = (Vec<(usize, f64)>, Option<Vec<usize>>);

/// Chooses the row to branch on (fewest children surviving `cutoff`); `None` for a leaf.
fn branching(p: &QuadraticProblem, state: &[u8], bound: &Bound, cutoff: f64) -> Option<Branching> {
    let mut best: Option<(usize, f64, Branching)> = None;
    for b in 0..p.n_blocks() {
        let blk = &p.blocks[b];
        let range = p.block_vars(b);
        let mut row_fixed = vec![false; blk.n_rows];
        let mut col_fixed = vec![false; blk.n_cols];
        let mut n_forced = 0;
        for v in range.clone() {
            if state[v] == FORCED {
                let (i, j) = p.pair(v);
                row_fixed[i] = true;
                col_fixed[j] = true;
                n_forced += 1;
            }
        }
        if blk.k.is_some_and(|k| k == n_forced) {
            continue; // the block is complete
        }
        // Every row must be matched when k = n_rows, every column when k = n_cols: then the
        // pairs of one column also partition the node.
        let every_row = blk.k == Some(blk.n_rows);
        let every_col = blk.k == Some(blk.n_cols);
        let mut per_row: Vec<Vec<usize>> = vec![Vec::new(); blk.n_rows];
        let mut per_col: Vec<Vec<usize>> = vec![Vec::new(); if every_col { blk.n_cols } else { 0 }];
        for v in range {
            let (i, j) = p.pair(v);
            if state[v] == FREE && bound.l[v].is_finite() && !row_fixed[i] && !col_fixed[j] {
                per_row[i].push(v);
                if every_col {
                    per_col[j].push(v);
                }
            }
        }
        let lines = per_row
            .into_iter()
            .map(|vars| (vars, !every_row))
            .chain(per_col.into_iter().map(|vars| (vars, false)));
        for (vars, may_stay_empty) in lines {
            if vars.is_empty() {
                continue;
            }
            let mut kids = Vec::with_capacity(vars.len());
            let mut spread = 0.0;
            for &v in &vars {
                let rc = p.reduced_cost(v, &bound.l, &bound.vertex.duals).max(0.0);
                let child_bound = bound.value + rc;
                spread += rc.min(1e300);
                if child_bound < cutoff {
                    kids.push((v, child_bound));
                }
            }
            let unmatched = may_stay_empty.then(|| vars.clone());
            let count = kids.len() + usize::from(unmatched.is_some());
            let better = match &best {
                None => true,
                Some((c, s, _)) => count < *c || (count == *c && spread > *s),
            };
            if better {
                best = Some((count, spread, (kids, unmatched)));
            }
        }
    }
    best.map(|(_, _, branching)| branching)
}

/// Solves the problem to proven optimality (or to a limit) by best-first branch-and-bound.
///
/// # Errors
/// Only [`Error::Internal`] (a failed linear solve on the validated problem).
pub fn branch_and_bound(
    p: &QuadraticProblem,
    opts: &BnbOptions,
    stop: &Stopper<'_>,
) -> Result<QuadraticSolution> {
    with_reformulation(p, opts, stop, search)
        .map_err(|e| Error::from_validated("branch_and_bound", e))
}

/// An exact search: problem, options, stop flag, optional starting incumbent.
pub(crate) type ExactMethod = fn(
    &QuadraticProblem,
    &BnbOptions,
    &Stopper<'_>,
    Option<Vec<usize>>,
) -> Result<QuadraticSolution>;

/// An exact method (`inner`) on the dual reformulation of `p` when it applies, else on `p`.
///
/// Frank-Wolfe runs on the original form: the forms agree at the vertices but not between
/// them, and the original one descends to better incumbents. The answer is re-evaluated with
/// the original objective (the forms agree up to rounding).
pub(crate) fn with_reformulation(
    p: &QuadraticProblem,
    opts: &BnbOptions,
    stop: &Stopper<'_>,
    inner: ExactMethod,
) -> Result<QuadraticSolution> {
    // The incumbent first: the rounds of the reformulation stop once its bound is close.
    let fw = frank_wolfe(p, &opts.fw, stop)?;
    let close = opts.limits.gap(fw.value);
    match reformulate(p, opts.reformulate, stop, Some((fw.value, close)))? {
        Some((q, _)) => {
            let mut s = inner(&q, opts, stop, Some(fw.vars))?;
            s.objective = p.vertex_value(&s.vars);
            s.lower_bound = s.lower_bound.min(s.objective);
            Ok(s)
        }
        None => inner(p, opts, stop, Some(fw.vars)),
    }
}

/// The starting incumbent: the caller's vertex, else a Frank-Wolfe run.
pub(crate) fn incumbent(
    p: &QuadraticProblem,
    opts: &BnbOptions,
    stop: &Stopper<'_>,
    start: Option<Vec<usize>>,
) -> Result<(Vec<usize>, f64)> {
    Ok(match start {
        Some(v) => {
            let value = p.vertex_value(&v);
            (v, value)
        }
        None => {
            let fw = frank_wolfe(p, &opts.fw, stop)?;
            (fw.vars, fw.value)
        }
    })
}

fn search(
    p: &QuadraticProblem,
    opts: &BnbOptions,
    stop: &Stopper<'_>,
    start: Option<Vec<usize>>,
) -> Result<QuadraticSolution> {
    let n = p.n_vars();
    let (mut inc_vars, mut inc) = incumbent(p, opts, stop, start)?;
    let ls_tol = 1e-12 * p.scale * (1.0 + n as f64);
    let tol_abs = |inc: f64| opts.limits.gap(inc);
    let mut nodes = 0usize;
    let mut open = OpenNodes::default();
    let mut floor = f64::INFINITY; // bound of a node left half-expanded at a limit
    let mut status = Status::Optimal;

    let root_state = vec![FREE; n];
    let root = gl_bound(p, &root_state)?;
    nodes += 1;
    let root_bound = root.as_ref().map_or(f64::INFINITY, |b| b.value);

    let consider = |vars: &[usize], inc: &mut f64, inc_vars: &mut Vec<usize>| {
        let value = p.vertex_value(vars);
        let (ls, lv) = local_search(p, vars, ls_tol, stop);
        let (v, val) = if lv < value {
            (ls, lv)
        } else {
            (vars.to_vec(), value)
        };
        if val < *inc {
            *inc = val;
            *inc_vars = v;
        }
    };

    if let Some(b) = root {
        consider(&b.vertex.vars, &mut inc, &mut inc_vars);
        if b.value < inc - tol_abs(inc) {
            if let Some(children) = branching(p, &root_state, &b, inc - tol_abs(inc)) {
                open.push(b.value, root_state, children, Vec::new(), None);
            }
        }
    }

    let mut backoff = Backoff::default();
    'search: while let Some((node, cached)) = open.pop() {
        if node.bound >= inc - tol_abs(inc) {
            open.heap.clear();
            break;
        }
        if let Some(st) = stop.stop_status() {
            floor = floor.min(node.bound);
            status = st;
            break;
        }
        // The local search from the node's bound vertex, backing off while it finds nothing
        // (its vertex value was already compared with the incumbent when it was bounded).
        if !node.vertex.is_empty() && backoff.due() {
            let before = inc;
            consider(&node.vertex, &mut inc, &mut inc_vars);
            backoff.record(inc < before);
            if node.bound >= inc - tol_abs(inc) {
                continue;
            }
        }
        let (kids, kid_bounds, kid_vars) = open_children(&node, inc - tol_abs(inc));
        // All the children's bounds at once when the warm-started path applies.
        let mut batch = match node.unmatched {
            None => {
                let keep = open.kept_bytes < STATES_BUDGET;
                child_bounds(p, &node.state, &kid_vars, cached.as_ref(), keep)?
                    .map(|b| b.into_iter())
            }
            Some(_) => None,
        };
        for (st, pb) in kids.into_iter().zip(kid_bounds) {
            let limit = if opts.limits.nodes_reached(nodes) {
                Some(Status::NodeLimit)
            } else {
                stop.stop_status()
            };
            if let Some(st) = limit {
                floor = floor.min(node.bound);
                status = st;
                break 'search;
            }
            nodes += 1;
            let bound = match batch.as_mut() {
                Some(it) => it.next().flatten(),
                None => gl_bound(p, &st)?.map(|b| (b, None)),
            };
            let Some((b, inner)) = bound else {
                continue;
            };
            let value = b.value.max(pb).max(node.bound);
            let vv = p.vertex_value(&b.vertex.vars);
            if vv < inc {
                inc = vv;
                inc_vars = b.vertex.vars.clone();
            }
            if value >= inc - tol_abs(inc) {
                continue;
            }
            // A leaf (no branching) has its vertex determined, and it was considered above.
            if let Some(children) = branching(p, &st, &b, inc - tol_abs(inc)) {
                open.push(value, st, children, b.vertex.vars, inner);
            }
        }
    }
    let lower_bound = open
        .heap
        .iter()
        .map(|n| n.bound)
        .fold(floor, f64::min)
        .min(inc);
    if status != Status::Optimal && inc - lower_bound <= tol_abs(inc) {
        status = Status::Optimal;
    }
    Ok(QuadraticSolution {
        vars: inc_vars,
        objective: inc,
        lower_bound,
        status,
        nodes,
        root_bound,
        seconds: stop.elapsed(),
    })
}
