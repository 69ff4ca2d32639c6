//! Depth-first branch-and-bound for the QAP on the Gilmore-Lawler bound in Koopmans-Beckmann
//! form: the linear part of the free pairs kept incrementally per depth, the minimal scalar
//! products of the sorted rows of `A` and `B`, one linear assignment per node, its duals
//! for the children's estimates, and one location per orbit of `B`'s automorphisms near the
//! root.

use super::branching::{branching_line, prunes, Child, NONE};
use super::qap_cost;
use super::symmetry::location_orbits;
use crate::quadratic::lap::Hungarian;
use crate::status::{Limits, Status, Stopper};

/// Up to how many placements the search looks for symmetries of `B`.
const SYMMETRY_DEPTH: usize = 2;

/// The depth-first search.
pub(super) struct GlSearch<'a> {
    pub(super) n: usize,
    pub(super) a: &'a [f64],
    pub(super) b: &'a [f64],
    /// Per facility: the other facilities by increasing `A_ik`.
    pub(super) a_order: Vec<usize>,
    /// Per location: the other locations by decreasing `B_jl`.
    pub(super) b_order: Vec<usize>,
    pub(super) pos: Vec<usize>,
    pub(super) occ: Vec<usize>,
    /// `lin` of each depth (`n x n`, facility-major).
    pub(super) lin: Vec<f64>,
    pub(super) incumbent: f64,
    pub(super) best_p: Vec<usize>,
    /// Every objective is an integer (exactly representable): bounds may be rounded up.
    pub(super) integral: bool,
    /// `B` has symmetries (location orbits at the root): nodes with at most
    /// [`SYMMETRY_DEPTH`] placements branch on one location per orbit of the automorphisms
    /// of `B` that fix the placed locations.
    pub(super) symmetric: bool,
    pub(super) limits: Limits,
    pub(super) nodes: usize,
    pub(super) root_bound: f64,
    pub(super) stopped: Option<Status>,
    pub(super) hung: Hungarian,
    // Scratch.
    pub(super) av: Vec<f64>,
    pub(super) bv: Vec<f64>,
}

impl GlSearch<'_> {
    /// Whether a subtree whose bound is `bound` cannot hold anything better than the incumbent.
    fn pruned(&self, bound: f64) -> bool {
        prunes(
            bound,
            self.incumbent,
            self.limits.gap(self.incumbent),
            self.integral,
        )
    }

    fn consider(&mut self, p: &[usize]) {
        let c = qap_cost(self.n, self.a, self.b, p);
        if c < self.incumbent {
            self.incumbent = c;
            self.best_p.copy_from_slice(p);
        }
    }

    /// Bounds the node at `depth` (`fixed` = cost of the placed part); returns the bound and
    /// the children that survive, or `None` when the node is pruned. Also updates the
    /// incumbent from the bound's assignment.
    pub(super) fn bound(&mut self, depth: usize, fixed: f64) -> Option<(f64, Vec<Child>)> {
        let n = self.n;
        self.nodes += 1;
        let us: Vec<usize> = (0..n).filter(|&i| self.pos[i] == NONE).collect();
        let ls: Vec<usize> = (0..n).filter(|&j| self.occ[j] == NONE).collect();
        let m = us.len();
        let w = m.saturating_sub(1);
        // Sorted rows, restricted to the free facilities / locations.
        self.av.clear();
        for &i in &us {
            for &k in &self.a_order[i * (n - 1)..(i + 1) * (n - 1)] {
                if self.pos[k] == NONE {
                    self.av.push(self.a[i * n + k]);
                }
            }
        }
        self.bv.clear();
        for &j in &ls {
            for &l in &self.b_order[j * (n - 1)..(j + 1) * (n - 1)] {
                if self.occ[l] == NONE {
                    self.bv.push(self.b[j * n + l]);
                }
            }
        }
        let lin = &self.lin[depth * n * n..(depth + 1) * n * n];
        let mut cost = vec![0.0; m * m];
        for (x, &i) in us.iter().enumerate() {
            let ai = &self.av[x * w..(x + 1) * w];
            for (y, &j) in ls.iter().enumerate() {
                let bj = &self.bv[y * w..(y + 1) * w];
                let msp: f64 = ai.iter().zip(bj).map(|(s, t)| s * t).sum();
                cost[x * m + y] = lin[i * n + j] + msp;
            }
        }
        let value = fixed + self.hung.solve(m, m, &cost)?;
        if depth == 0 {
            self.root_bound = value;
        }
        // The bound's assignment, completed by the placed part.
        let mut p = self.pos.clone();
        for (y, &r) in self.hung.row_of_cols().iter().enumerate() {
            p[us[r - 1]] = ls[y];
        }
        self.consider(&p);
        if self.pruned(value) {
            return None;
        }
        let (u, v) = self.hung.duals();
        let red = |x: usize, y: usize| (cost[x * m + y] - u[x] - v[y]).max(0.0);
        let (by_row, x, count) = branching_line(m, red, |r| self.pruned(value + r))?;
        if count == 0 {
            return None;
        }
        let placed: Vec<usize> = (0..n).filter(|&j| self.occ[j] != NONE).collect();
        let orbits = if self.symmetric && placed.len() <= SYMMETRY_DEPTH {
            location_orbits(n, self.b, &placed)
        } else {
            None
        };
        let mut best_x = (usize::MAX, 0);
        if let Some(orbit) = &orbits {
            for xr in 0..m {
                let mut keep = vec![f64::NEG_INFINITY; n];
                for (y, &l) in ls.iter().enumerate() {
                    keep[orbit[l]] = keep[orbit[l]].max(value + red(xr, y));
                }
                let c = keep
                    .iter()
                    .filter(|&&e| e > f64::NEG_INFINITY && !self.pruned(e))
                    .count();
                if c < best_x.0 {
                    best_x = (c, xr);
                }
            }
        }
        let mut children: Vec<Child> = if let Some(orbit) = orbits.filter(|_| best_x.0 < count) {
            // As at the root of the dual-ascent search: one location per orbit of the
            // automorphisms of B that fix the placed locations (when that leaves fewer
            // children than the best line).
            let xr = best_x.1;
            let mut pick: Vec<Option<Child>> = vec![None; n];
            for (y, &l) in ls.iter().enumerate() {
                let est = value + red(xr, y);
                if pick[orbit[l]].is_none_or(|c| est > c.2) {
                    pick[orbit[l]] = Some((us[xr], l, est));
                }
            }
            pick.into_iter()
                .flatten()
                .filter(|c| !self.pruned(c.2))
                .collect()
        } else {
            (0..m)
                .filter_map(|y| {
                    let (xi, yj) = if by_row { (x, y) } else { (y, x) };
                    let est = value + red(xi, yj);
                    (!self.pruned(est)).then_some((us[xi], ls[yj], est))
                })
                .collect()
        };
        children.sort_by(|s, t| s.2.total_cmp(&t.2).then(s.0.cmp(&t.0)).then(s.1.cmp(&t.1)));
        Some((value, children))
    }

    /// Places facility `i` at location `j` below `depth`: fills `lin` of `depth + 1`.
    fn place(&mut self, depth: usize, i: usize, j: usize) {
        let n = self.n;
        let (lo, hi) = self.lin.split_at_mut((depth + 1) * n * n);
        let old = &lo[depth * n * n..];
        let new = &mut hi[..n * n];
        new.copy_from_slice(old);
        self.pos[i] = j;
        self.occ[j] = i;
        for k in (0..n).filter(|&k| self.pos[k] == NONE) {
            let (aki, aik) = (self.a[k * n + i], self.a[i * n + k]);
            if aki == 0.0 && aik == 0.0 {
                continue;
            }
            for l in (0..n).filter(|&l| self.occ[l] == NONE) {
                new[k * n + l] += aki * self.b[l * n + j] + aik * self.b[j * n + l];
            }
        }
    }

    fn unplace(&mut self, i: usize, j: usize) {
        self.pos[i] = NONE;
        self.occ[j] = NONE;
    }

    /// Explores the node at `depth`; `None` when finished, else the least estimate of what
    /// was left unexplored (a limit was reached).
    pub(super) fn gl_dfs(&mut self, depth: usize, fixed: f64, stop: &Stopper<'_>) -> Option<f64> {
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
        let (_, children) = self.bound(depth, fixed)?;
        for (c, &(i, j, est)) in children.iter().enumerate() {
            if self.stopped.is_some() {
                return Some(est);
            }
            if self.pruned(est) {
                continue;
            }
            let add = self.lin[depth * self.n * self.n + i * self.n + j];
            self.place(depth, i, j);
            let open = self.gl_dfs(depth + 1, fixed + add, stop);
            self.unplace(i, j);
            if let Some(x) = open {
                let x = x.max(est); // est bounds the whole child subtree
                let rest = children[c + 1..]
                    .iter()
                    .map(|ch| ch.2)
                    .fold(f64::INFINITY, f64::min);
                return Some(x.min(rest));
            }
        }
        None
    }
}
