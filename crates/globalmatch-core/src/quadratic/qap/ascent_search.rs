//! Depth-first branch-and-bound for the QAP on dual-ascent bounds ([`super::dual_ascent`]):
//! rounds of dual ascent and subgradient steps at each node, children inheriting the reduced
//! form, and the hand-over to the Gilmore-Lawler search ([`super::gl_search`]) below the
//! depth where dual ascent stops paying.

use super::branching::{branching_line, prunes, Child, NONE};
use super::dual_ascent::{ascent, mismatches, transfer, AscentWork, Sub};
use super::gl_search::GlSearch;
use super::qap_cost;
use crate::status::{Limits, Status, Stopper};

/// Subgradient steps without a gain before the step is halved, and the least step factor.
const SG_PATIENCE: usize = 10;
const SG_MIN_STEP: f64 = 0.005;

/// Depth-first search on dual-ascent bounds.
pub(super) struct AscentSearch<'a> {
    pub(super) n: usize,
    pub(super) a: &'a [f64],
    pub(super) b: &'a [f64],
    pub(super) pos: Vec<usize>,
    pub(super) incumbent: f64,
    pub(super) best_p: Vec<usize>,
    pub(super) integral: bool,
    pub(super) limits: Limits,
    pub(super) nodes: usize,
    pub(super) root_bound: f64,
    pub(super) stopped: Option<Status>,
    pub(super) work: AscentWork,
    /// Dual-ascent rounds at the root and at the other nodes.
    pub(super) root_rounds: usize,
    pub(super) node_rounds: usize,
    /// Subgradient steps at the root and (at most) at the other nodes, and the first step's
    /// Polyak factor.
    pub(super) root_subgradient: usize,
    pub(super) node_subgradient: usize,
    pub(super) sg_step: f64,
    /// Nodes this deep and deeper are searched with the (much cheaper) Gilmore-Lawler bound
    /// by `gl`.
    pub(super) ascent_depth: usize,
    /// Choose `ascent_depth` at the root (see [`QapOptions::ascent_depth`]).
    pub(super) adaptive: bool,
    /// Per location, the least location of its orbit under the automorphisms of `B` found
    /// (`None`: no symmetry found); used at the root only.
    pub(super) root_orbits: Option<Vec<usize>>,
    pub(super) gl: GlSearch<'a>,
}

impl AscentSearch<'_> {
    /// Searches the subtree of the current placement (`pos`) with the Gilmore-Lawler bound.
    fn hand_over(&mut self, stop: &Stopper<'_>) -> Option<f64> {
        let (n, a, b) = (self.n, self.a, self.b);
        let g = &mut self.gl;
        g.pos.copy_from_slice(&self.pos);
        g.occ.fill(NONE);
        let placed: Vec<usize> = (0..n).filter(|&i| self.pos[i] != NONE).collect();
        for &i in &placed {
            g.occ[self.pos[i]] = i;
        }
        let mut fixed = 0.0;
        for &i in &placed {
            for &k in &placed {
                fixed += a[i * n + k] * b[self.pos[i] * n + self.pos[k]];
            }
        }
        for i in (0..n).filter(|&i| self.pos[i] == NONE) {
            for j in (0..n).filter(|&j| g.occ[j] == NONE) {
                let mut v = a[i * n + i] * b[j * n + j];
                for &k in &placed {
                    let q = self.pos[k];
                    v += a[i * n + k] * b[j * n + q] + a[k * n + i] * b[q * n + j];
                }
                g.lin[i * n + j] = v;
            }
        }
        g.incumbent = self.incumbent;
        g.best_p.copy_from_slice(&self.best_p);
        g.nodes = self.nodes;
        g.stopped = None;
        let open = g.gl_dfs(0, fixed, stop);
        self.incumbent = g.incumbent;
        self.best_p.copy_from_slice(&g.best_p);
        self.nodes = g.nodes;
        self.stopped = g.stopped;
        open
    }

    fn pruned(&self, bound: f64) -> bool {
        prunes(
            bound,
            self.incumbent,
            self.limits.gap(self.incumbent),
            self.integral,
        )
    }

    fn consider(&mut self, s: &Sub) {
        let mut p = self.pos.clone();
        for (col, &row) in self.work.assign.iter().enumerate() {
            p[s.fac[row]] = s.loc[col];
        }
        let c = qap_cost(self.n, self.a, self.b, &p);
        if c < self.incumbent {
            self.incumbent = c;
            self.best_p.copy_from_slice(&p);
        }
    }

    /// Explores the node of the current placement, whose subproblem is `s`; `None` when
    /// finished, else the least estimate of what was left unexplored (a limit was reached).
    pub(super) fn ascent_dfs(
        &mut self,
        mut s: Sub,
        depth: usize,
        stop: &Stopper<'_>,
    ) -> Option<f64> {
        if self.stopped.is_none() {
            self.stopped = stop.stop_status().or_else(|| {
                self.limits
                    .nodes_reached(self.nodes)
                    .then_some(Status::NodeLimit)
            });
        }
        if self.stopped.is_some() {
            return Some(f64::NEG_INFINITY); // replaced by the caller's estimate
        }
        if depth > 0 && depth >= self.ascent_depth {
            return self.hand_over(stop);
        }
        self.nodes += 1;
        let bound = self.ascent_rounds(&mut s, depth, stop)?;
        let bound = self.subgradient_steps(&mut s, depth, bound, stop)?;
        if depth == 0 {
            self.root_bound = bound;
            if self.adaptive {
                self.choose_ascent_depth(bound);
            }
        }
        if s.fac.len() <= 1 {
            return None;
        }
        let children = self.children(&s, depth, bound)?;
        self.explore(&s, &children, depth, stop)
    }

    /// Records `bound` as the root's when the root is pruned by it; `None` (pruned) always.
    fn prune(&mut self, depth: usize, bound: f64) -> Option<f64> {
        if depth == 0 {
            self.root_bound = bound;
        }
        None
    }

    /// Rounds of dual ascent on `s`, left in the state of the best bound; that bound, or
    /// `None` when it prunes the node.
    fn ascent_rounds(&mut self, s: &mut Sub, depth: usize, stop: &Stopper<'_>) -> Option<f64> {
        let rounds = if depth == 0 {
            self.root_rounds
        } else {
            self.node_rounds
        };
        let mut bound = f64::NEG_INFINITY;
        // The rounds are not monotone: the state of the best bound is kept (`best`), and the
        // rounds stop after `patience` rounds without a gain.
        let mut best: Option<Sub> = None;
        let patience = if depth == 0 { 20 } else { 2 };
        let mut idle = 0;
        let mut last_best = true;
        for round in 0..rounds.max(1) {
            // Below the root only the pairs that might still be in a better completion.
            let limit = if depth == 0 {
                f64::INFINITY
            } else {
                self.incumbent - s.k
            };
            let value = ascent(s, round > 0 || depth > 0, &mut self.work, limit);
            self.consider(s);
            if value <= bound {
                last_best = false;
                idle += 1;
                if idle >= patience {
                    break;
                }
                continue;
            }
            let gain = value - bound;
            bound = value;
            last_best = true;
            idle = 0;
            if self.pruned(bound) {
                return self.prune(depth, bound);
            }
            if depth == 0 && stop.should_stop() {
                break;
            }
            if depth > 0 && gain < 0.002 * (self.incumbent - bound).abs() {
                break;
            }
            if round + 1 < rounds {
                best = Some(s.clone());
            }
        }
        if !last_best {
            if let Some(b) = best {
                *s = b;
            }
        }
        Some(bound)
    }

    /// Subgradient steps on the twin transfers (the level-1 RLT Lagrangian) from `s` and its
    /// `bound`: Polyak steps towards the incumbent, halved after [`SG_PATIENCE`] steps
    /// without a gain. `s` is left in the state of the best bound; that bound, or `None` when
    /// it prunes the node.
    fn subgradient_steps(
        &mut self,
        s: &mut Sub,
        depth: usize,
        mut bound: f64,
        stop: &Stopper<'_>,
    ) -> Option<f64> {
        let sg_rounds = if depth == 0 {
            self.root_subgradient
        } else {
            self.node_subgradient
        };
        if sg_rounds == 0 || s.fac.len() < 2 {
            return Some(bound);
        }
        let mut cur = s.clone();
        let mut value = ascent(&mut cur, false, &mut self.work, f64::INFINITY);
        let mut mu = self.sg_step;
        let (mut idle, mut local) = (0, value);
        for _ in 0..sg_rounds {
            let mis = mismatches(&cur, &self.work);
            let t = mu * (self.incumbent - value) / mis.len().max(1) as f64;
            if mis.is_empty() || t.is_nan() || t <= 0.0 {
                break;
            }
            transfer(&mut cur, &mis, t);
            value = ascent(&mut cur, false, &mut self.work, f64::INFINITY);
            self.consider(&cur);
            if value > bound {
                bound = value;
                s.clone_from(&cur);
                if self.pruned(bound) {
                    return self.prune(depth, bound);
                }
            }
            if value > local {
                local = value;
                idle = 0;
            } else {
                idle += 1;
                if idle >= SG_PATIENCE {
                    mu *= 0.5;
                    idle = 0;
                    if mu < SG_MIN_STEP {
                        break;
                    }
                }
            }
            if depth == 0 && stop.should_stop() {
                break;
            }
        }
        Some(bound)
    }

    /// At the root (`bound`: its dual-ascent bound): dual ascent below the root only where it
    /// beats Gilmore-Lawler's root bound by half the gap to the incumbent.
    fn choose_ascent_depth(&mut self, bound: f64) {
        let g = &mut self.gl;
        g.incumbent = self.incumbent;
        g.best_p.copy_from_slice(&self.best_p);
        let gl_root = match g.bound(0, 0.0) {
            Some((v, _)) => v,
            None => g.root_bound,
        };
        g.nodes -= 1;
        self.incumbent = g.incumbent;
        self.best_p.copy_from_slice(&g.best_p);
        let gain = (bound - gl_root) / (self.incumbent - gl_root).max(1e-300);
        self.ascent_depth = if gain >= 0.5 { usize::MAX } else { 1 };
    }

    /// The children of the node (`s`, its `bound`) that its reduced costs do not prune, in
    /// increasing estimate: the placements of the branching line, or at the root, with
    /// symmetries, one location per orbit; `None` when none is left.
    fn children(&self, s: &Sub, depth: usize, bound: f64) -> Option<Vec<Child>> {
        let m = s.fac.len();
        let red = |x: usize, y: usize| s.lin[x * m + y];
        let (by_row, x, count) = branching_line(m, red, |r| self.pruned(bound + r))?;
        if count == 0 {
            return None;
        }
        let mut children: Vec<Child> = match (&self.root_orbits, depth) {
            (Some(orbit), 0) => {
                // Locations in one orbit of B's automorphisms give subtrees of equal optimum:
                // place the facility on one location per orbit (the one of largest estimate).
                let mut best_x = (usize::MAX, 0);
                for xr in 0..m {
                    let mut keep = vec![f64::NEG_INFINITY; m];
                    for y in 0..m {
                        keep[orbit[y]] = keep[orbit[y]].max(bound + red(xr, y));
                    }
                    let c = keep
                        .iter()
                        .filter(|&&e| e > f64::NEG_INFINITY && !self.pruned(e))
                        .count();
                    if c < best_x.0 {
                        best_x = (c, xr);
                    }
                }
                let xr = best_x.1;
                let mut pick: Vec<Option<Child>> = vec![None; m];
                for y in 0..m {
                    let est = bound + red(xr, y);
                    if pick[orbit[y]].is_none_or(|c| est > c.2) {
                        pick[orbit[y]] = Some((xr, y, est));
                    }
                }
                pick.into_iter()
                    .flatten()
                    .filter(|c| !self.pruned(c.2))
                    .collect()
            }
            _ => (0..m)
                .filter_map(|y| {
                    let (xi, yj) = if by_row { (x, y) } else { (y, x) };
                    let est = bound + red(xi, yj);
                    (!self.pruned(est)).then_some((xi, yj, est))
                })
                .collect(),
        };
        children.sort_by(|p, q| p.2.total_cmp(&q.2).then(p.0.cmp(&q.0)).then(p.1.cmp(&q.1)));
        Some(children)
    }

    /// Searches the `children` (local indices of `s`) in order; `None` when all are
    /// finished, else the least estimate of what was left (a limit was reached).
    fn explore(
        &mut self,
        s: &Sub,
        children: &[Child],
        depth: usize,
        stop: &Stopper<'_>,
    ) -> Option<f64> {
        for (c, &(xi, yj, est)) in children.iter().enumerate() {
            if self.stopped.is_some() {
                return Some(est);
            }
            if self.pruned(est) {
                continue;
            }
            let child = s.child(xi, yj);
            self.pos[s.fac[xi]] = s.loc[yj];
            let open = self.ascent_dfs(child, depth + 1, stop);
            self.pos[s.fac[xi]] = NONE;
            if let Some(v) = open {
                let v = v.max(est); // est bounds the whole child subtree
                let rest = children[c + 1..]
                    .iter()
                    .map(|ch| ch.2)
                    .fold(f64::INFINITY, f64::min);
                return Some(v.min(rest));
            }
        }
        None
    }
}
