//! Exact Koopmans-Beckmann QAP: `min_p sum_{i,k} A_ik B_{p(i) p(k)}` over the permutations
//! `p` of `0..n` (facility `i` at location `p(i)`), by depth-first branch-and-bound.
//!
//! * **Incumbent:** robust tabu search (Taillard 1991) from several seeded random starts,
//!   with the `O(1)` update of the swap gains, before the search; then the assignment of every
//!   node's bound, when it is better.
//! * **Bound (Gilmore-Lawler in Koopmans-Beckmann form):** at a node with facilities `F`
//!   placed and `U` free (`m = |U|` facilities and locations `L` left), the cost splits into
//!   the placed part (a constant), a part linear in the free pairs,
//!   `lin_ij = A_ii B_jj + sum_{k in F} (A_ik B_{j p(k)} + A_ki B_{p(k) j})` (kept
//!   incrementally, `O(m^2)` per placement), and `sum_{i in U} sum_{k in U \ i} A_ik B_{p(i) p(k)}`.
//!   With `p(i) = j` the inner sum is at least the minimal scalar product of row `i` of `A`
//!   on `U \ i` sorted ascending and row `j` of `B` on `L \ j` sorted descending (rows are
//!   sorted once; a node only filters them). A linear assignment on
//!   `lin_ij + msp_ij` (`O(m^3)`) gives the bound; it is exact for `m <= 2`.
//! * **Bound (dual ascent, the default at the root):** the cost is held as
//!   `k + sum lin_ab x_ab + sum r_abcd x_ab x_cd` (level-1 RLT form, `O(m^4)` memory), equal
//!   to the QAP cost at every permutation. A round (Hahn & Grant 1998 style) spreads the
//!   linear costs over the coupling rows, balances each coupling with its twin
//!   (`r_abcd`, `r_cdab` multiply the same product), moves each pair's coupling-matrix
//!   assignment value into `lin` and the outer assignment value into `k`, the bound
//!   (`O(m^5)` per round). Every step keeps the cost at every permutation, so every round's
//!   `k` is valid; children inherit the reduced form. Up to 100 rounds at the root (stopping
//!   after 20 without gain), up to 8 at other nodes, where only the pairs whose linear cost is
//!   below the gap get a coupling-matrix assignment (the others: row minima, `O(m^2)`). The
//!   coupling matrices are reduced in parallel (one task per facility, same result).
//! * **Subgradient steps (root):** the level-1 RLT relaxation with the twin equalities
//!   `y_abcd = y_cdab` dualised is a Lagrangian whose multipliers are the transfers between
//!   twins; its subgradient is `+1` on the couplings the last reduction selected whose twin it
//!   did not, `-1` on their twins. Up to 150 Polyak steps towards the incumbent (factor 0.5,
//!   halved after 10 steps without gain) follow the rounds; the best form is kept.
//! * **Which bound where:** the root gets both bounds. When dual ascent closes at least half
//!   of the gap Gilmore-Lawler leaves at the root (to the incumbent), every node uses dual
//!   ascent (tai20b, chr18a); otherwise the nodes below the root use Gilmore-Lawler, a few
//!   microseconds per node (nug, rou, tai-a). Measured on QAPLIB n = 15-20.
//! * **Pruning:** the duals `u, v` give each child `(i, j)` the estimate `bound + r_ij`
//!   (`r_ij >= 0` the reduced cost), which prunes it before its bound is computed. With
//!   integer `A` and `B` every objective is an integer and a node is pruned once its bound
//!   exceeds `incumbent - 1`.
//! * **Branching:** the free facility or the free location with the fewest children left by
//!   that test (ties: the larger sum of reduced costs), children in increasing estimate.
//!
//! * **Symmetry:** automorphisms of `B` (location permutations keeping `B`) are searched by a
//!   bounded backtracking. At the root and at nodes with at most 2 placements, when it leaves
//!   fewer children, a free facility is placed on one location per orbit of the
//!   automorphisms fixing the placed locations (equal-cost subtrees; esc, nug grids).
//!
//! At a time or node limit, the lower bound is the least estimate of the subtrees not
//! finished (on the depth-first stack).

use super::bnb::QuadraticSolution;
use super::lap::Hungarian;
use crate::error::{Error, Result};
use crate::status::{Limits, Rng, Status, Stopper};

/// Options of [`solve_qap`].
#[derive(Debug, Clone)]
pub struct QapOptions {
    /// Time and node limits (nodes whose bound is computed) and the optimality tolerance.
    pub limits: Limits,
    /// Seeds the tabu search's starts.
    pub seed: u64,
    /// Tabu search starts (0: none, the first bound's assignment is the first incumbent).
    pub tabu_starts: usize,
    /// Tabu iterations per start, per facility (`tabu_iters * n` in all).
    pub tabu_iters: usize,
    /// The bound of the search.
    pub bound: QapBound,
    /// Dual-ascent rounds at the root and (at most) at every other node.
    pub root_rounds: usize,
    /// See `root_rounds`.
    pub node_rounds: usize,
    /// With [`QapBound::DualAscent`]: the nodes of at least this depth (the root has depth 0)
    /// are bounded by Gilmore-Lawler, cheaper per node by far. `None` (the default) decides
    /// at the root: every depth when the dual-ascent root bound closes at least half the gap
    /// left by Gilmore-Lawler's root bound (to the incumbent), else the root only.
    pub ascent_depth: Option<usize>,
    /// With [`QapBound::DualAscent`]: subgradient steps on the level-1 RLT Lagrangian after
    /// the dual-ascent rounds, at the root and (at most) at every other node.
    pub root_subgradient: usize,
    /// See `root_subgradient`.
    pub node_subgradient: usize,
    /// The Polyak factor of the first subgradient step (`0 < sg_step <= 2`).
    pub sg_step: f64,
}

/// The bound of [`solve_qap`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum QapBound {
    /// Gilmore-Lawler in Koopmans-Beckmann form (`O(m^3)` per node).
    GilmoreLawler,
    /// Hahn-Grant style dual ascent on the level-1 RLT form (`O(m^5)` per round), for
    /// `n <= 40` (`n^4` memory); larger problems fall back to Gilmore-Lawler.
    DualAscent,
}

impl Default for QapOptions {
    fn default() -> Self {
        QapOptions {
            limits: Limits::default(),
            seed: 0,
            tabu_starts: 4,
            tabu_iters: 1000,
            bound: QapBound::DualAscent,
            root_rounds: 100,
            node_rounds: 8,
            ascent_depth: None,
            root_subgradient: 150,
            node_subgradient: 0,
            sg_step: 0.5,
        }
    }
}

/// `sum_{i,k} A_ik B_{p(i) p(k)}`.
pub fn qap_cost(n: usize, a: &[f64], b: &[f64], p: &[usize]) -> f64 {
    let mut total = 0.0;
    for i in 0..n {
        let (ra, rb) = (&a[i * n..(i + 1) * n], &b[p[i] * n..(p[i] + 1) * n]);
        for k in 0..n {
            total += ra[k] * rb[p[k]];
        }
    }
    total
}

/// The change of the cost when facilities `r` and `s` swap locations (`O(n)`).
fn swap_delta(n: usize, a: &[f64], b: &[f64], p: &[usize], r: usize, s: usize) -> f64 {
    let (pr, ps) = (p[r], p[s]);
    let aa = |i: usize, k: usize| a[i * n + k];
    let bb = |i: usize, k: usize| b[i * n + k];
    let mut d = (aa(r, r) - aa(s, s)) * (bb(ps, ps) - bb(pr, pr))
        + (aa(r, s) - aa(s, r)) * (bb(ps, pr) - bb(pr, ps));
    for (k, &pk) in p.iter().enumerate() {
        if k != r && k != s {
            d += (aa(k, r) - aa(k, s)) * (bb(pk, ps) - bb(pk, pr))
                + (aa(r, k) - aa(s, k)) * (bb(ps, pk) - bb(pr, pk));
        }
    }
    d
}

/// Robust tabu search from `p` (improved in place); returns the best cost, left in `p`.
fn robust_tabu(
    n: usize,
    a: &[f64],
    b: &[f64],
    p: &mut [usize],
    iters: usize,
    rng: &mut Rng,
    stop: &Stopper<'_>,
) -> f64 {
    let mut cur = qap_cost(n, a, b, p);
    let mut best = cur;
    let mut best_p = p.to_vec();
    if n < 2 {
        return best;
    }
    let mut delta = vec![0.0; n * n];
    for r in 0..n {
        for s in r + 1..n {
            delta[r * n + s] = swap_delta(n, a, b, p, r, s);
        }
    }
    // last[i * n + loc]: the iteration when facility i last left location loc.
    let mut last = vec![-(n as i64) * (n as i64) * 10; n * n];
    let aspiration = (n * n * 5) as i64;
    let mut tenure = n as i64;
    let (aa, bb) = (
        |i: usize, k: usize| a[i * n + k],
        |i: usize, k: usize| b[i * n + k],
    );
    for it in 0..iters as i64 {
        if it % (2 * n as i64) == 0 {
            tenure = ((0.9 + 0.2 * rng.uniform()) * n as f64) as i64 + 1;
            if stop.should_stop() {
                break;
            }
        }
        let mut pick: Option<(usize, usize)> = None;
        let mut pick_d = f64::INFINITY;
        let mut already_aspired = false;
        for r in 0..n {
            for s in r + 1..n {
                let d = delta[r * n + s];
                let old_r = last[r * n + p[s]];
                let old_s = last[s * n + p[r]];
                let autorized = (old_r < it - tenure || old_s < it - tenure)
                    || cur + d < best - 1e-9 * best.abs().max(1.0);
                let aspired = old_r < it - aspiration && old_s < it - aspiration;
                let take = if aspired {
                    !already_aspired || d < pick_d
                } else {
                    !already_aspired && autorized && d < pick_d
                };
                if take {
                    pick = Some((r, s));
                    pick_d = d;
                    if aspired {
                        already_aspired = true;
                    }
                }
            }
        }
        let Some((u, v)) = pick else { continue };
        p.swap(u, v);
        cur += pick_d;
        last[u * n + p[v]] = it;
        last[v * n + p[u]] = it;
        if cur < best - 1e-9 * best.abs().max(1.0) {
            best = cur;
            best_p.copy_from_slice(p);
        }
        // Update the gains (Taillard's O(1) rule for pairs disjoint from {u, v}).
        for r in 0..n {
            for s in r + 1..n {
                if r != u && r != v && s != u && s != v {
                    let (pr, ps, pu, pv) = (p[r], p[s], p[u], p[v]);
                    delta[r * n + s] += (aa(u, r) - aa(u, s) + aa(v, s) - aa(v, r))
                        * (bb(pv, pr) - bb(pv, ps) + bb(pu, ps) - bb(pu, pr))
                        + (aa(r, u) - aa(s, u) + aa(s, v) - aa(r, v))
                            * (bb(pr, pv) - bb(ps, pv) + bb(ps, pu) - bb(pr, pu));
                } else {
                    delta[r * n + s] = swap_delta(n, a, b, p, r, s);
                }
            }
        }
    }
    p.copy_from_slice(&best_p);
    best
}

const NONE: usize = usize::MAX;

/// Largest `n` bounded by dual ascent (its form has `n^4` couplings).
const ASCENT_MAX_N: usize = 40;

/// From this many free facilities on, the coupling matrices are reduced in parallel.
const PARALLEL_M: usize = 10;

/// Subgradient steps without a gain before the step is halved, and the least step factor.
const SG_PATIENCE: usize = 10;
const SG_MIN_STEP: f64 = 0.005;

/// Up to how many placements the search looks for symmetries of `B`.
const SYMMETRY_DEPTH: usize = 2;

/// The depth-first search.
struct Search<'a> {
    n: usize,
    a: &'a [f64],
    b: &'a [f64],
    /// Per facility: the other facilities by increasing `A_ik`.
    a_order: Vec<usize>,
    /// Per location: the other locations by decreasing `B_jl`.
    b_order: Vec<usize>,
    pos: Vec<usize>,
    occ: Vec<usize>,
    /// `lin` of each depth (`n x n`, facility-major).
    lin: Vec<f64>,
    incumbent: f64,
    best_p: Vec<usize>,
    /// Every objective is an integer (exactly representable): bounds may be rounded up.
    integral: bool,
    /// `B` has symmetries (location orbits at the root): nodes with at most
    /// [`SYMMETRY_DEPTH`] placements branch on one location per orbit of the automorphisms
    /// of `B` that fix the placed locations.
    symmetric: bool,
    limits: Limits,
    nodes: usize,
    root_bound: f64,
    stopped: Option<Status>,
    hung: Hungarian,
    // Scratch.
    av: Vec<f64>,
    bv: Vec<f64>,
}

/// A child: facility, location, estimate.
type Child = (usize, usize, f64);

impl Search<'_> {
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
    fn bound(&mut self, depth: usize, fixed: f64) -> Option<(f64, Vec<Child>)> {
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
    fn dfs(&mut self, depth: usize, fixed: f64, stop: &Stopper<'_>) -> Option<f64> {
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
            let open = self.dfs(depth + 1, fixed + add, stop);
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

/// Orbits of the locations under automorphisms of `b` (permutations `s` with
/// `b[s(u)][s(v)] = b[u][v]` for all `u, v`), as found by a bounded backtracking search: two
/// locations share an orbit only when an automorphism mapping one to the other was found.
/// Per location the least member of its orbit; `None` when every orbit is a single location.
/// Whether a subtree whose bound is `bound` cannot hold anything better than `incumbent`
/// (within the `slack` the gap limit allows). With integer data every objective is an
/// integer, so a bound above `incumbent - 1` (up to rounding) prunes too.
fn prunes(bound: f64, incumbent: f64, slack: f64, integral: bool) -> bool {
    (integral && bound > incumbent - 1.0 + 1e-9 * incumbent.abs().max(1.0))
        || bound >= incumbent - slack
}

/// The line to branch on: the facility (`by_row`) or location `x` of the `m x m` reduced
/// costs `red` whose placements leave the fewest children that `pruned` keeps (ties: the
/// largest sum of reduced costs), with that count; `None` when `m == 0`.
fn branching_line(
    m: usize,
    red: impl Fn(usize, usize) -> f64,
    pruned: impl Fn(f64) -> bool,
) -> Option<(bool, usize, usize)> {
    let mut best: Option<(bool, usize, usize, f64)> = None;
    for by_row in [true, false] {
        for x in 0..m {
            let (mut count, mut sum) = (0usize, 0.0);
            for y in 0..m {
                let r = if by_row { red(x, y) } else { red(y, x) };
                sum += r;
                if !pruned(r) {
                    count += 1;
                }
            }
            if best.is_none_or(|(_, _, c, su)| count < c || (count == c && sum > su)) {
                best = Some((by_row, x, count, sum));
            }
        }
    }
    best.map(|(by_row, x, count, _)| (by_row, x, count))
}

fn location_orbits(n: usize, b: &[f64], fixed: &[usize]) -> Option<Vec<usize>> {
    if n < 2 {
        return None;
    }
    // Row signatures: the diagonal entry and the sorted off-diagonal rows and columns.
    let sig = |u: usize| {
        let mut r: Vec<f64> = (0..n).filter(|&v| v != u).map(|v| b[u * n + v]).collect();
        let mut c: Vec<f64> = (0..n).filter(|&v| v != u).map(|v| b[v * n + u]).collect();
        r.sort_by(f64::total_cmp);
        c.sort_by(f64::total_cmp);
        (b[u * n + u], r, c)
    };
    let sigs: Vec<_> = (0..n).map(sig).collect();
    let mut orbit: Vec<usize> = (0..n).collect();
    let find = |o: &[usize], mut u: usize| {
        while o[u] != u {
            u = o[u];
        }
        u
    };
    let mut budget = 200_000usize;
    for t in (1..n).filter(|t| !fixed.contains(t)) {
        if find(&orbit, t) != t {
            continue;
        }
        for r in (0..t).filter(|r| !fixed.contains(r)) {
            if find(&orbit, r) != r || sigs[r] != sigs[t] {
                continue;
            }
            // Search an automorphism with s(r) = t.
            let mut img = vec![NONE; n];
            let mut used = vec![false; n];
            for &f in fixed {
                img[f] = f;
                used[f] = true;
            }
            img[r] = t;
            used[t] = true;
            let order: Vec<usize> = fixed
                .iter()
                .copied()
                .chain(std::iter::once(r))
                .chain((0..n).filter(|&u| u != r && !fixed.contains(&u)))
                .collect();
            let start = fixed.len() + 1;
            // The fixed points and r -> t must agree with each other first.
            let ok = order[..start].iter().all(|&u| {
                order[..start]
                    .iter()
                    .all(|&v| b[u * n + v] == b[img[u] * n + img[v]])
            });
            if ok && extend(n, b, &sigs, &order, start, &mut img, &mut used, &mut budget) {
                let (a, c) = (find(&orbit, r), find(&orbit, t));
                let (lo, hi) = (a.min(c), a.max(c));
                orbit[hi] = lo;
                break;
            }
        }
    }
    let out: Vec<usize> = (0..n).map(|u| find(&orbit, u)).collect();
    (out.iter().enumerate().any(|(u, &o)| o != u)).then_some(out)
}

/// Extends the partial automorphism `img` along `order` from position `k`.
#[allow(clippy::too_many_arguments)]
fn extend<S: PartialEq>(
    n: usize,
    b: &[f64],
    sigs: &[S],
    order: &[usize],
    k: usize,
    img: &mut [usize],
    used: &mut [bool],
    budget: &mut usize,
) -> bool {
    if k == n {
        return true;
    }
    let u = order[k];
    for w in 0..n {
        if used[w] || sigs[u] != sigs[w] {
            continue;
        }
        if *budget == 0 {
            return false;
        }
        *budget -= 1;
        let fits = order[..k]
            .iter()
            .all(|&v| b[u * n + v] == b[w * n + img[v]] && b[v * n + u] == b[img[v] * n + w]);
        if fits {
            img[u] = w;
            used[w] = true;
            if extend(n, b, sigs, order, k + 1, img, used, budget) {
                return true;
            }
            img[u] = NONE;
            used[w] = false;
        }
    }
    false
}

/// A node's subproblem in the dual-ascent form: for the permutations `x` of its `m` free
/// facilities (`fac`) onto its free locations (`loc`), the cost is
/// `k + sum_ab lin_ab x_ab + sum_{ab, cd; a != c, b != d} r_abcd x_ab x_cd`,
/// equal to the QAP cost of the completion at every permutation. Every step below keeps that
/// equality, so the bound read off it is valid whatever the steps did before.
#[derive(Clone)]
struct Sub {
    fac: Vec<usize>,
    loc: Vec<usize>,
    k: f64,
    lin: Vec<f64>,
    r: Vec<f64>,
}

impl Sub {
    fn root(n: usize, a: &[f64], b: &[f64]) -> Sub {
        let mut r = vec![0.0; n * n * n * n];
        let mut lin = vec![0.0; n * n];
        for i in 0..n {
            for j in 0..n {
                lin[i * n + j] = a[i * n + i] * b[j * n + j];
                let base = (i * n + j) * n * n;
                for k in (0..n).filter(|&k| k != i) {
                    let aik = a[i * n + k];
                    if aik == 0.0 {
                        continue;
                    }
                    for l in (0..n).filter(|&l| l != j) {
                        r[base + k * n + l] = aik * b[j * n + l];
                    }
                }
            }
        }
        Sub {
            fac: (0..n).collect(),
            loc: (0..n).collect(),
            k: 0.0,
            lin,
            r,
        }
    }

    /// The subproblem with free facility `x` placed at free location `y` (local indices).
    fn child(&self, x: usize, y: usize) -> Sub {
        let m = self.fac.len();
        let m1 = m - 1;
        let keep = |skip: usize| (0..m).filter(move |&u| u != skip).enumerate();
        let mut lin = vec![0.0; m1 * m1];
        let mut r = vec![0.0; m1 * m1 * m1 * m1];
        for (a1, a) in keep(x) {
            for (b1, b) in keep(y) {
                let ab = a * m + b;
                lin[a1 * m1 + b1] = self.lin[ab]
                    + self.r[(x * m + y) * m * m + ab]
                    + self.r[ab * m * m + x * m + y];
                let src = &self.r[ab * m * m..(ab + 1) * m * m];
                let dst = &mut r[(a1 * m1 + b1) * m1 * m1..(a1 * m1 + b1 + 1) * m1 * m1];
                for (c1, c) in keep(x) {
                    for (d1, d) in keep(y) {
                        dst[c1 * m1 + d1] = src[c * m + d];
                    }
                }
            }
        }
        let drop = |v: &[usize], s: usize| {
            v.iter()
                .enumerate()
                .filter(|&(t, _)| t != s)
                .map(|(_, &u)| u)
                .collect()
        };
        Sub {
            fac: drop(&self.fac, x),
            loc: drop(&self.loc, y),
            k: self.k + self.lin[x * m + y],
            lin,
            r,
        }
    }
}

/// Scratch of [`ascent`].
#[derive(Default)]
struct AscentWork {
    hung: Hungarian,
    sub: Vec<f64>,
    /// Row of each column of the last outer assignment (local, from 0).
    assign: Vec<usize>,
    /// Per pair `ab` and facility `c != a`: the location of `c` in the last assignment of
    /// the coupling matrix of `ab` (`m x m x m`, local).
    sigma: Vec<usize>,
    /// Location of each facility in the last outer assignment (local).
    pi: Vec<usize>,
    /// The pairs taking part in the last round.
    active: Vec<bool>,
}

/// Spreads the linear costs evenly over the rows of each pair's coupling matrix and balances
/// every coupling with its twin (`r_abcd`, `r_cdab` multiply the same product): the Hahn-Grant
/// transfer. Keeps the cost at every permutation.
fn balance(s: &mut Sub) {
    let m = s.fac.len();
    let mm = m * m;
    if m < 2 {
        return;
    }
    let share = 1.0 / (m - 1) as f64;
    for a in 0..m {
        for b in 0..m {
            let ab = a * m + b;
            let delta = s.lin[ab] * share;
            s.lin[ab] = 0.0;
            if delta == 0.0 {
                continue;
            }
            let blk = &mut s.r[ab * mm..(ab + 1) * mm];
            for c in (0..m).filter(|&c| c != a) {
                for d in (0..m).filter(|&d| d != b) {
                    blk[c * m + d] += delta;
                }
            }
        }
    }
    for ab in 0..mm {
        for cd in ab + 1..mm {
            let (x, y) = (ab * mm + cd, cd * mm + ab);
            let h = 0.5 * (s.r[x] + s.r[y]);
            s.r[x] = h;
            s.r[y] = h;
        }
    }
}

/// Moves each pair's coupling-matrix assignment value into `lin` (leaving reduced couplings
/// `>= 0`) and the outer assignment's value into `k` (leaving reduced `lin >= 0`); records
/// both assignments in `w`. Returns the bound `k`.
fn reduce(s: &mut Sub, w: &mut AscentWork, active: &[bool]) -> f64 {
    let parallel = s.fac.len() >= PARALLEL_M;
    reduce_with(s, w, active, parallel)
}

/// [`reduce`], on the pairs in parallel or not (same result).
fn reduce_with(s: &mut Sub, w: &mut AscentWork, active: &[bool], parallel: bool) -> f64 {
    let m = s.fac.len();
    let mm = m * m;
    w.sigma.clear();
    w.sigma.resize(mm * m, NONE);
    if m >= 2 {
        // The pairs of one facility are one task (their couplings are one contiguous slice):
        // each task writes only its own rows, so the result does not depend on the threads.
        let task = |a: usize,
                    r: &mut [f64],
                    lin: &mut [f64],
                    sigma: &mut [usize],
                    (hung, sub): &mut (Hungarian, Vec<f64>)| {
            let m1 = m - 1;
            let skip = |t: usize, o: usize| if t >= o { t + 1 } else { t };
            for b in 0..m {
                let blk = &mut r[b * mm..(b + 1) * mm];
                if !active[a * m + b] {
                    // Row minima only (a lower bound on the assignment value, O(m^2)).
                    let mut g = 0.0;
                    for c in (0..m).filter(|&c| c != a) {
                        let row = &mut blk[c * m..(c + 1) * m];
                        let lo = (0..m)
                            .filter(|&d| d != b)
                            .map(|d| row[d])
                            .fold(f64::INFINITY, f64::min);
                        for (d, x) in row.iter_mut().enumerate() {
                            if d != b {
                                *x -= lo;
                            }
                        }
                        g += lo;
                    }
                    lin[b] += g;
                    continue;
                }
                sub.clear();
                for c in (0..m).filter(|&c| c != a) {
                    let row = &blk[c * m..(c + 1) * m];
                    sub.extend_from_slice(&row[..b]);
                    sub.extend_from_slice(&row[b + 1..]);
                }
                let Some(g) = hung.solve_square(m1, sub) else {
                    continue;
                };
                let (u, v) = hung.duals();
                for (c1, c) in (0..m).filter(|&c| c != a).enumerate() {
                    let row = &mut blk[c * m..(c + 1) * m];
                    let uc = u[c1];
                    for (x, &vd) in row[..b].iter_mut().zip(&v[..b]) {
                        *x -= uc + vd;
                    }
                    for (x, &vd) in row[b + 1..].iter_mut().zip(&v[b..]) {
                        *x -= uc + vd;
                    }
                }
                for (d1, &c1) in hung.row_of_cols().iter().enumerate() {
                    sigma[b * m + skip(c1 - 1, a)] = skip(d1, b);
                }
                lin[b] += g;
            }
        };
        if parallel {
            use rayon::prelude::*;
            s.r.par_chunks_mut(m * mm)
                .zip(s.lin.par_chunks_mut(m))
                .zip(w.sigma.par_chunks_mut(m * m))
                .enumerate()
                .for_each_init(
                    || (Hungarian::default(), Vec::new()),
                    |scratch, (a, ((r, lin), sigma))| task(a, r, lin, sigma, scratch),
                );
        } else {
            let mut scratch = (std::mem::take(&mut w.hung), std::mem::take(&mut w.sub));
            for (a, ((r, lin), sigma)) in
                s.r.chunks_mut(m * mm)
                    .zip(s.lin.chunks_mut(m))
                    .zip(w.sigma.chunks_mut(m * m))
                    .enumerate()
            {
                task(a, r, lin, sigma, &mut scratch);
            }
            (w.hung, w.sub) = scratch;
        }
    }
    let h = w.hung.solve(m, m, &s.lin).unwrap_or(f64::INFINITY);
    let (u, v) = w.hung.duals();
    for (row, &ua) in s.lin.chunks_mut(m.max(1)).zip(u) {
        for (x, &vb) in row.iter_mut().zip(v) {
            *x -= ua + vb;
        }
    }
    w.assign.clear();
    w.assign.extend(w.hung.row_of_cols().iter().map(|&r| r - 1));
    w.pi.clear();
    w.pi.resize(m, NONE);
    for (col, &row) in w.assign.iter().enumerate() {
        w.pi[row] = col;
    }
    s.k += h;
    s.k
}

/// One round of Hahn-Grant dual ascent on `s`: optionally [`balance`], then [`reduce`].
/// Only the pairs whose linear cost is below `limit` take part (the others keep their
/// couplings and linear cost: a pair that costs at least the gap cannot be in a better
/// completion, its child is pruned without them).
fn ascent(s: &mut Sub, spread: bool, w: &mut AscentWork, limit: f64) -> f64 {
    let mut active = std::mem::take(&mut w.active);
    active.clear();
    active.extend(s.lin.iter().map(|&l| l < limit));
    if spread {
        balance(s);
    }
    let k = reduce(s, w, &active);
    w.active = active;
    k
}

/// The couplings the last [`reduce`] selected (`r_abcd` with `pi(a) = b`, `sigma_ab(c) = d`)
/// whose twin `r_cdab` it did not select: the subgradient of the level-1 RLT Lagrangian
/// (the twin equalities dualised) at the current transfers is `+1` on these and `-1` on
/// their twins.
fn mismatches(s: &Sub, w: &AscentWork) -> Vec<(usize, usize)> {
    let m = s.fac.len();
    let mut out = Vec::new();
    if w.pi.len() != m || w.sigma.len() != m * m * m {
        return out;
    }
    for a in 0..m {
        let b = w.pi[a];
        if b == NONE {
            continue;
        }
        let ab = a * m + b;
        for c in (0..m).filter(|&c| c != a) {
            let d = w.sigma[ab * m + c];
            if d == NONE {
                continue;
            }
            let cd = c * m + d;
            if w.pi[c] != d || w.sigma[cd * m + a] != b {
                out.push((ab, cd));
            }
        }
    }
    out
}

/// A subgradient step of size `t` on the twin transfers: each coupling in `mis` gains `t`,
/// its twin loses `t` (the cost at every permutation is kept: twins multiply the same
/// product).
fn transfer(s: &mut Sub, mis: &[(usize, usize)], t: f64) {
    let mm = s.fac.len() * s.fac.len();
    for &(ab, cd) in mis {
        s.r[ab * mm + cd] += t;
        s.r[cd * mm + ab] -= t;
    }
}

/// Depth-first search on dual-ascent bounds.
struct AscentSearch<'a> {
    n: usize,
    a: &'a [f64],
    b: &'a [f64],
    pos: Vec<usize>,
    incumbent: f64,
    best_p: Vec<usize>,
    integral: bool,
    limits: Limits,
    nodes: usize,
    root_bound: f64,
    stopped: Option<Status>,
    work: AscentWork,
    /// Dual-ascent rounds at the root and at the other nodes.
    root_rounds: usize,
    node_rounds: usize,
    /// Subgradient steps at the root and (at most) at the other nodes, and the first step's
    /// Polyak factor.
    root_subgradient: usize,
    node_subgradient: usize,
    sg_step: f64,
    /// Nodes this deep and deeper are searched with the (much cheaper) Gilmore-Lawler bound
    /// by `gl`.
    ascent_depth: usize,
    /// Choose `ascent_depth` at the root (see [`QapOptions::ascent_depth`]).
    adaptive: bool,
    /// Per location, the least location of its orbit under the automorphisms of `B` found
    /// (`None`: no symmetry found); used at the root only.
    root_orbits: Option<Vec<usize>>,
    gl: Search<'a>,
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
        let open = g.dfs(0, fixed, stop);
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

    fn dfs(&mut self, mut s: Sub, depth: usize, stop: &Stopper<'_>) -> Option<f64> {
        if self.stopped.is_none() {
            self.stopped = stop.stop_status().or_else(|| {
                self.limits
                    .nodes_reached(self.nodes)
                    .then_some(Status::NodeLimit)
            });
        }
        if self.stopped.is_some() {
            return Some(f64::NEG_INFINITY);
        }
        let m = s.fac.len();
        if depth > 0 && depth >= self.ascent_depth {
            return self.hand_over(stop);
        }
        self.nodes += 1;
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
            let value = ascent(&mut s, round > 0 || depth > 0, &mut self.work, limit);
            self.consider(&s);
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
                if depth == 0 {
                    self.root_bound = bound;
                }
                return None;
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
                s = b;
            }
        }
        // Subgradient steps on the twin transfers (the level-1 RLT Lagrangian), from the best
        // state so far: Polyak steps towards the incumbent, halved after `SG_PATIENCE` steps
        // without a gain.
        let sg_rounds = if depth == 0 {
            self.root_subgradient
        } else {
            self.node_subgradient
        };
        if sg_rounds > 0 && m >= 2 {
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
                        if depth == 0 {
                            self.root_bound = bound;
                        }
                        return None;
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
        }
        if depth == 0 {
            self.root_bound = bound;
            if self.adaptive {
                // Dual ascent below the root only where it beats Gilmore-Lawler by half the gap.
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
        }
        if m <= 1 {
            return None;
        }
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
        for (c, &(xi, yj, est)) in children.iter().enumerate() {
            if self.stopped.is_some() {
                return Some(est);
            }
            if self.pruned(est) {
                continue;
            }
            let child = s.child(xi, yj);
            self.pos[s.fac[xi]] = s.loc[yj];
            let open = self.dfs(child, depth + 1, stop);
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

/// Solves the Koopmans-Beckmann QAP of the row-major `n x n` matrices `a` and `b`. The result
/// selects the variables `i * n + p(i)` (the numbering of `QuadraticProblem.from_qap`).
///
/// `sum A_ik B_p(i)p(k) = sum B_jl A_q(j)q(l)` with `q` the inverse of `p`: when only `A` has
/// symmetries the roles are swapped, so that they are the locations' symmetries.
pub fn solve_qap(
    n: usize,
    a: &[f64],
    b: &[f64],
    opts: &QapOptions,
    stop: &Stopper<'_>,
) -> Result<QuadraticSolution> {
    if a.len() == n * n
        && b.len() == n * n
        && a.iter().chain(b).all(|x| x.is_finite())
        && location_orbits(n, b, &[]).is_none()
        && location_orbits(n, a, &[]).is_some()
    {
        let mut s = solve_oriented(n, b, a, opts, stop)?;
        let mut p = vec![0; n];
        for v in &s.vars {
            let (j, q) = (v / n, v % n); // q(j) = facility q at location j
            p[q] = j;
        }
        s.vars = (0..n).map(|i| i * n + p[i]).collect();
        return Ok(s);
    }
    solve_oriented(n, a, b, opts, stop)
}

fn solve_oriented(
    n: usize,
    a: &[f64],
    b: &[f64],
    opts: &QapOptions,
    stop: &Stopper<'_>,
) -> Result<QuadraticSolution> {
    let nn = n
        .checked_mul(n)
        .ok_or_else(|| Error::invalid("A", format!("size {n} is too large")))?;
    if a.len() != nn || b.len() != nn {
        return Err(Error::invalid(
            "A",
            format!(
                "A and B must be {n} x {n}, got {} and {} entries",
                a.len(),
                b.len()
            ),
        ));
    }
    if a.iter().chain(b).any(|x| !x.is_finite()) {
        return Err(Error::invalid("A", "A and B must be finite"));
    }
    let amax = a.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    let bmax = b.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    let integral = a.iter().chain(b).all(|x| x.fract() == 0.0)
        && amax * bmax * (nn as f64) * 4.0 < 2f64.powi(52);
    let mut rng = Rng::new(opts.seed);
    // Incumbent: tabu search from random starts.
    let mut best_p: Vec<usize> = (0..n).collect();
    let mut incumbent = qap_cost(n, a, b, &best_p);
    for _ in 0..opts.tabu_starts {
        if stop.should_stop() {
            break;
        }
        let mut p: Vec<usize> = (0..n).collect();
        for t in (1..n).rev() {
            let s = (rng.next_u64() % (t as u64 + 1)) as usize;
            p.swap(t, s);
        }
        let c = robust_tabu(n, a, b, &mut p, opts.tabu_iters * n, &mut rng, stop);
        if c < incumbent {
            incumbent = c;
            best_p = p;
        }
    }
    let order = |m: &[f64], desc: bool| -> Vec<usize> {
        let mut out = Vec::with_capacity(n * n.saturating_sub(1));
        for i in 0..n {
            let mut ks: Vec<usize> = (0..n).filter(|&k| k != i).collect();
            ks.sort_by(|&s, &t| {
                let o = m[i * n + s].total_cmp(&m[i * n + t]);
                if desc { o.reverse() } else { o }.then(s.cmp(&t))
            });
            out.extend(ks);
        }
        out
    };
    let mut lin = vec![0.0; nn * (n + 1)];
    for i in 0..n {
        for j in 0..n {
            lin[i * n + j] = a[i * n + i] * b[j * n + j];
        }
    }
    let gl = Search {
        n,
        a,
        b,
        a_order: order(a, false),
        b_order: order(b, true),
        pos: vec![NONE; n],
        occ: vec![NONE; n],
        lin,
        incumbent,
        best_p: best_p.clone(),
        integral,
        symmetric: location_orbits(n, b, &[]).is_some(),
        limits: opts.limits,
        nodes: 0,
        root_bound: f64::NEG_INFINITY,
        stopped: None,
        hung: Hungarian::default(),
        av: Vec::new(),
        bv: Vec::new(),
    };
    // The dual-ascent form holds n^4 couplings per level: beyond ASCENT_MAX_N facilities
    // (20 MB at the root) only Gilmore-Lawler runs.
    if opts.bound == QapBound::DualAscent && n > 0 && n <= ASCENT_MAX_N {
        let mut s = AscentSearch {
            ascent_depth: opts.ascent_depth.unwrap_or(1),
            adaptive: opts.ascent_depth.is_none(),
            root_orbits: location_orbits(n, b, &[]),
            gl,
            n,
            a,
            b,
            pos: vec![NONE; n],
            incumbent,
            best_p,
            integral,
            limits: opts.limits,
            nodes: 0,
            root_bound: f64::NEG_INFINITY,
            stopped: None,
            work: AscentWork::default(),
            root_rounds: opts.root_rounds,
            node_rounds: opts.node_rounds,
            root_subgradient: opts.root_subgradient,
            node_subgradient: opts.node_subgradient,
            sg_step: opts.sg_step,
        };
        let open = s.dfs(Sub::root(n, a, b), 0, stop);
        let vars = (0..n).map(|i| i * n + s.best_p[i]).collect();
        let (status, lower_bound) = match (open, s.stopped) {
            (Some(x), Some(st)) => (st, x.min(s.incumbent)),
            _ => (Status::Optimal, s.incumbent),
        };
        return Ok(QuadraticSolution {
            vars,
            objective: s.incumbent,
            lower_bound,
            status,
            nodes: s.nodes,
            root_bound: if s.root_bound == f64::NEG_INFINITY {
                lower_bound
            } else {
                s.root_bound
            },
            seconds: stop.elapsed(),
        });
    }
    let mut s = gl;
    let open = if n == 0 { None } else { s.dfs(0, 0.0, stop) };
    let (status, lower_bound) = match (open, s.stopped) {
        (Some(x), Some(st)) => (st, x.min(s.incumbent)),
        _ => (Status::Optimal, s.incumbent),
    };
    let root_bound = if n == 0 {
        0.0
    } else if s.root_bound == f64::NEG_INFINITY {
        lower_bound
    } else {
        s.root_bound
    };
    let vars = (0..n).map(|i| i * n + s.best_p[i]).collect();
    Ok(QuadraticSolution {
        vars,
        objective: s.incumbent,
        lower_bound: if status == Status::Optimal {
            s.incumbent
        } else {
            lower_bound
        },
        status,
        nodes: s.nodes,
        root_bound,
        seconds: stop.elapsed(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn no_interrupt() -> bool {
        false
    }

    /// A random instance with about a third zeros, asymmetric unless `sym`.
    fn random(n: usize, rng: &mut Rng, sym: bool, integer: bool) -> (Vec<f64>, Vec<f64>) {
        let gen = |rng: &mut Rng| {
            let mut m = vec![0.0; n * n];
            for i in 0..n {
                for k in 0..n {
                    if rng.uniform() > 0.35 {
                        let x = rng.uniform() * 10.0 - 2.0;
                        m[i * n + k] = if integer { x.round() } else { x };
                    }
                }
            }
            if sym {
                for i in 0..n {
                    for k in 0..i {
                        m[i * n + k] = m[k * n + i];
                    }
                }
            }
            m
        };
        let a = gen(rng);
        let b = gen(rng);
        (a, b)
    }

    fn brute(n: usize, a: &[f64], b: &[f64]) -> f64 {
        fn rec(n: usize, a: &[f64], b: &[f64], p: &mut Vec<usize>, used: &mut [bool]) -> f64 {
            if p.len() == n {
                return qap_cost(n, a, b, p);
            }
            let mut best = f64::INFINITY;
            for j in 0..n {
                if !used[j] {
                    used[j] = true;
                    p.push(j);
                    best = best.min(rec(n, a, b, p, used));
                    p.pop();
                    used[j] = false;
                }
            }
            best
        }
        rec(n, a, b, &mut Vec::new(), &mut vec![false; n])
    }

    #[test]
    fn swap_gains_match_recomputation() {
        let mut rng = Rng::new(3);
        for n in 2..8 {
            let (a, b) = random(n, &mut rng, false, false);
            let p: Vec<usize> = (0..n).rev().collect();
            let base = qap_cost(n, &a, &b, &p);
            for r in 0..n {
                for s in r + 1..n {
                    let mut q = p.clone();
                    q.swap(r, s);
                    let d = swap_delta(n, &a, &b, &p, r, s);
                    assert!((base + d - qap_cost(n, &a, &b, &q)).abs() < 1e-9);
                }
            }
            // The tabu search's incremental gains keep its reported cost exact.
            let stop = Stopper::new(None, &no_interrupt);
            let mut q = p.clone();
            let c = robust_tabu(n, &a, &b, &mut q, 200, &mut rng, &stop);
            assert!((c - qap_cost(n, &a, &b, &q)).abs() < 1e-9);
        }
    }

    #[test]
    fn bounds_and_optima_against_brute_force() {
        let mut rng = Rng::new(11);
        let stop = Stopper::new(None, &no_interrupt);
        for case in 0..60 {
            let n = 1 + case % 8;
            let (a, b) = random(n, &mut rng, case % 3 == 0, case % 2 == 0);
            let opt = brute(n, &a, &b);
            let tol = 1e-9 * opt.abs().max(1.0);
            for (tabu_starts, bound, ascent_depth, root_subgradient, node_subgradient) in [
                (0, QapBound::GilmoreLawler, None, 0, 0),
                (2, QapBound::GilmoreLawler, None, 0, 0),
                (0, QapBound::DualAscent, None, 150, 0),
                (2, QapBound::DualAscent, None, 0, 0),
                (0, QapBound::DualAscent, Some(usize::MAX), 150, 0),
                (0, QapBound::DualAscent, Some(usize::MAX), 300, 5),
                (0, QapBound::DualAscent, Some(1), 150, 0),
            ] {
                let opts = QapOptions {
                    tabu_starts,
                    tabu_iters: 20,
                    bound,
                    ascent_depth,
                    root_subgradient,
                    node_subgradient,
                    ..QapOptions::default()
                };
                let s = solve_qap(n, &a, &b, &opts, &stop).unwrap();
                assert_eq!(s.status, Status::Optimal);
                assert!(s.root_bound <= opt + tol, "root bound above the optimum");
                assert!((s.objective - opt).abs() <= tol, "{} vs {opt}", s.objective);
                let p: Vec<usize> = s.vars.iter().enumerate().map(|(i, v)| v - i * n).collect();
                assert!((qap_cost(n, &a, &b, &p) - s.objective).abs() <= tol);
                // A node limit leaves a valid bound.
                let lim = QapOptions {
                    tabu_starts: 0,
                    bound,
                    ascent_depth,
                    root_subgradient,
                    node_subgradient,
                    limits: Limits {
                        node_limit: Some(2),
                        ..Limits::default()
                    },
                    ..QapOptions::default()
                };
                let s = solve_qap(n, &a, &b, &lim, &stop).unwrap();
                assert!(s.lower_bound <= opt + tol && s.objective >= opt - tol);
                if s.status == Status::Optimal {
                    assert!((s.objective - opt).abs() <= tol);
                } else {
                    assert_eq!(s.status, Status::NodeLimit);
                }
            }
        }
    }

    /// `k + sum lin x + sum r x x` of the form `s` at the permutation `p` of its facilities.
    fn form_cost(s: &Sub, p: &[usize]) -> f64 {
        let m = s.fac.len();
        let mut c = s.k;
        for a in 0..m {
            c += s.lin[a * m + p[a]];
            for (cc, &d) in p.iter().enumerate() {
                if cc != a {
                    c += s.r[(a * m + p[a]) * m * m + cc * m + d];
                }
            }
        }
        c
    }

    fn permutations(n: usize) -> Vec<Vec<usize>> {
        fn rec(n: usize, p: &mut Vec<usize>, out: &mut Vec<Vec<usize>>) {
            if p.len() == n {
                out.push(p.clone());
                return;
            }
            for j in 0..n {
                if !p.contains(&j) {
                    p.push(j);
                    rec(n, p, out);
                    p.pop();
                }
            }
        }
        let mut out = Vec::new();
        rec(n, &mut Vec::new(), &mut out);
        out
    }

    #[test]
    fn ascent_and_subgradient_keep_the_cost_and_bound_it() {
        // Every step (Hahn-Grant rounds, subgradient transfers, reductions on some pairs
        // only, a child) keeps k + lin + couplings equal to the QAP cost at every
        // permutation, and k (after a reduction) at most the optimum: zeros, asymmetric,
        // integer and real data.
        let mut rng = Rng::new(21);
        for case in 0..24 {
            let n = 2 + case % 5;
            let (a, b) = if case % 8 == 7 {
                (vec![0.0; n * n], vec![0.0; n * n])
            } else {
                random(n, &mut rng, case % 3 == 0, case % 2 == 0)
            };
            let perms = permutations(n);
            let opt = brute(n, &a, &b);
            let tol = 1e-8 * opt.abs().max(1.0);
            let mut s = Sub::root(n, &a, &b);
            let mut w = AscentWork::default();
            let check = |s: &Sub| {
                for p in &perms {
                    assert!((form_cost(s, p) - qap_cost(n, &a, &b, p)).abs() <= tol);
                }
            };
            let mut best = f64::NEG_INFINITY;
            for round in 0..6 {
                let k = ascent(&mut s, round > 0, &mut w, f64::INFINITY);
                check(&s);
                assert!(k <= opt + tol, "dual ascent {k} above the optimum {opt}");
                best = best.max(k);
            }
            for step in 0..20 {
                let mis = mismatches(&s, &w);
                let t = 0.5 * (opt + 1.0 - s.k).max(0.0) / mis.len().max(1) as f64;
                transfer(&mut s, &mis, t);
                check(&s);
                // Some rounds reduce only the pairs cheaper than a limit.
                let limit = if step % 3 == 2 { 1.0 } else { f64::INFINITY };
                let k = ascent(&mut s, step % 4 == 3, &mut w, limit);
                check(&s);
                assert!(k <= opt + tol, "subgradient {k} above the optimum {opt}");
                best = best.max(k);
            }
            assert!(best <= opt + tol);
            if n >= 3 {
                let c = s.child(1, 2);
                for q in &permutations(n - 1) {
                    // Facility 1 at location 2 (the root's numbering), the rest by q.
                    let mut full = vec![0; n];
                    full[1] = 2;
                    for (x, &y) in q.iter().enumerate() {
                        full[c.fac[x]] = c.loc[y];
                    }
                    assert!((form_cost(&c, q) - qap_cost(n, &a, &b, &full)).abs() <= tol);
                }
            }
        }
    }

    #[test]
    fn parallel_reduction_matches_sequential() {
        let mut rng = Rng::new(8);
        let n = 11;
        let (a, b) = random(n, &mut rng, false, false);
        let mut s1 = Sub::root(n, &a, &b);
        let mut w1 = AscentWork::default();
        let all = vec![true; n * n];
        reduce_with(&mut s1, &mut w1, &all, false);
        balance(&mut s1);
        let mut s2 = s1.clone();
        let mut w2 = AscentWork::default();
        let some: Vec<bool> = (0..n * n).map(|ab| ab % 3 != 1).collect();
        let k1 = reduce_with(&mut s1, &mut w1, &some, false);
        let k2 = reduce_with(&mut s2, &mut w2, &some, true);
        assert_eq!(k1.to_bits(), k2.to_bits());
        assert!(s1
            .r
            .iter()
            .zip(&s2.r)
            .all(|(x, y)| x.to_bits() == y.to_bits()));
        assert!(s1
            .lin
            .iter()
            .zip(&s2.lin)
            .all(|(x, y)| x.to_bits() == y.to_bits()));
        assert_eq!(w1.sigma, w2.sigma);
        // Same input, same output: the whole solve, twice, on a size reduced in parallel.
        let stop = Stopper::new(None, &no_interrupt);
        let o = QapOptions {
            ascent_depth: Some(usize::MAX),
            limits: Limits {
                node_limit: Some(40),
                ..Limits::default()
            },
            ..QapOptions::default()
        };
        let x = solve_qap(n, &a, &b, &o, &stop).unwrap();
        let y = solve_qap(n, &a, &b, &o, &stop).unwrap();
        assert_eq!(x.vars, y.vars);
        assert_eq!(x.lower_bound.to_bits(), y.lower_bound.to_bits());
        assert_eq!(x.root_bound.to_bits(), y.root_bound.to_bits());
        assert_eq!(x.nodes, y.nodes);
    }

    #[test]
    fn symmetric_locations_against_brute_force() {
        // B: distances on a cycle (dihedral symmetry) or a 2 x 3 grid; A random, asymmetric.
        let mut rng = Rng::new(5);
        let stop = Stopper::new(None, &no_interrupt);
        for case in 0..12 {
            let n = 5 + case % 3;
            let (a, _) = random(n, &mut rng, false, case % 2 == 0);
            let mut b = vec![0.0; n * n];
            for u in 0..n {
                for v in 0..n {
                    b[u * n + v] = if n == 6 && case % 2 == 1 {
                        ((u / 3).abs_diff(v / 3) + (u % 3).abs_diff(v % 3)) as f64
                    } else {
                        u.abs_diff(v).min(n - u.abs_diff(v)) as f64
                    };
                }
            }
            let orbits = location_orbits(n, &b, &[]).expect("symmetric");
            assert!(orbits.iter().enumerate().all(|(u, &o)| o <= u));
            let opt = brute(n, &a, &b);
            let s = solve_qap(n, &a, &b, &QapOptions::default(), &stop).unwrap();
            assert_eq!(s.status, Status::Optimal);
            assert!((s.objective - opt).abs() <= 1e-9 * opt.abs().max(1.0));
            for bound in [QapBound::DualAscent, QapBound::GilmoreLawler] {
                let opts = QapOptions {
                    tabu_starts: 0,
                    bound,
                    ..QapOptions::default()
                };
                let s = solve_qap(n, &a, &b, &opts, &stop).unwrap();
                assert_eq!(s.status, Status::Optimal);
                assert!((s.objective - opt).abs() <= 1e-9 * opt.abs().max(1.0));
            }
        }
        // Symmetry in A only: the roles are swapped; the permutation is still p.
        for case in 0..4 {
            let n = 6;
            let (_, b) = random(n, &mut rng, false, case % 2 == 0);
            let mut a = vec![0.0; n * n];
            for u in 0..n {
                for v in 0..n {
                    a[u * n + v] = u.abs_diff(v).min(n - u.abs_diff(v)) as f64;
                }
            }
            let opt = brute(n, &a, &b);
            let s = solve_qap(n, &a, &b, &QapOptions::default(), &stop).unwrap();
            assert_eq!(s.status, Status::Optimal);
            let p: Vec<usize> = s.vars.iter().enumerate().map(|(i, v)| v - i * n).collect();
            assert!((qap_cost(n, &a, &b, &p) - opt).abs() <= 1e-9 * opt.abs().max(1.0));
            assert!((s.objective - opt).abs() <= 1e-9 * opt.abs().max(1.0));
        }
        // No symmetry: a generic matrix.
        let (_, b) = random(7, &mut rng, false, false);
        assert!(location_orbits(7, &b, &[]).is_none());
    }

    #[test]
    fn bad_input() {
        let stop = Stopper::new(None, &no_interrupt);
        let o = QapOptions::default();
        assert!(solve_qap(2, &[0.0; 4], &[0.0; 3], &o, &stop).is_err());
        assert!(solve_qap(1, &[f64::NAN], &[1.0], &o, &stop).is_err());
        let s = solve_qap(0, &[], &[], &o, &stop).unwrap();
        assert_eq!((s.objective, s.status), (0.0, Status::Optimal));
    }
}
