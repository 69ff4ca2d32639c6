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
//!
//! The files: [`tabu`] (the incumbent), [`gl_search`] (the search on Gilmore-Lawler bounds),
//! [`dual_ascent`] (the dual-ascent bound and its subgradient steps), [`ascent_search`] (the
//! search on dual-ascent bounds, handing over to the Gilmore-Lawler search below the depth
//! chosen at the root), [`branching`] (pruning and branching, shared by both searches) and
//! [`symmetry`] (location orbits).

mod ascent_search;
mod branching;
mod dual_ascent;
mod gl_search;
mod symmetry;
mod tabu;

use ascent_search::AscentSearch;
use branching::NONE;
use dual_ascent::{AscentWork, Sub};
use gl_search::GlSearch;
use symmetry::location_orbits;
use tabu::robust_tabu;

use super::bnb::QuadraticSolution;
use super::lap::Hungarian;
use crate::error::{Error, Result};
use crate::status::{Limits, Rng, Status, Stopper};

/// Largest `n` bounded by dual ascent (its form has `n^4` couplings).
const ASCENT_MAX_N: usize = 40;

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
    let gl = GlSearch {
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
        let open = s.ascent_dfs(Sub::root(n, a, b), 0, stop);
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
    let open = if n == 0 { None } else { s.gl_dfs(0, 0.0, stop) };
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
mod tests;
