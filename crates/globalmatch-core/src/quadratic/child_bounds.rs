//! Gilmore-Lawler bounds of all the children of a node at once, for a single block whose
//! remaining rows and columns must all be matched (QAPs, graph matching with every row matched
//! on a square block).
//!
//! The child forcing `f = (r, s)` has, for each of its free pairs `v`, the inner problem of the
//! parent with row `r` and column `s` removed, and `v`'s linear term gains `2 Q_vf`. So each
//! parent inner problem is solved once ([`Hungarian::solve`], `O(m^3)`) and every child's from
//! it by one augmenting path ([`Hungarian::solve_without`], `O(m^2)`). The bounds are those of
//! [`gl_bound`](super::gilmore_lawler::gl_bound) on each child's state (the tests compare them).

use super::gilmore_lawler::{Bound, NodeSets};
use super::lap::{Hungarian, Rows};
use super::problem::{LinearVertex, QuadraticProblem, FORBIDDEN, FORCED, FREE};
use crate::error::Result;

/// The solved inner problems of a node's free pairs, for its own children to start from
/// (saving the node's full solves when it is expanded).
pub(crate) struct InnerStates {
    /// Size of each inner problem.
    m: usize,
    /// Per variable, its slot in the arrays (`u32::MAX`: not free, or no completion).
    slot: Vec<u32>,
    u: Vec<f64>,
    v: Vec<f64>,
    p: Vec<u16>,
}

impl InnerStates {
    fn new(n: usize, m: usize) -> Self {
        InnerStates {
            m,
            slot: vec![u32::MAX; n],
            u: Vec::new(),
            v: Vec::new(),
            p: Vec::new(),
        }
    }

    /// Heap bytes held.
    pub(crate) fn bytes(&self) -> usize {
        self.slot.len() * 4 + self.u.len() * 8 + self.v.len() * 8 + self.p.len() * 2
    }
}

/// A child's bound and, when asked for, its inner states.
pub(crate) type ChildBound = (Bound, Option<InnerStates>);

/// The bound of each child of `state` that forces one of `kids` (`None`: the child is empty),
/// or `None` when the fast path does not apply (then the caller bounds each child alone).
/// `cached`: the node's own inner states (from its parent's expansion), else they are solved
/// here; `keep`: also return each child's inner states.
pub(crate) fn child_bounds(
    p: &QuadraticProblem,
    state: &[u8],
    kids: &[usize],
    cached: Option<&InnerStates>,
    keep: bool,
) -> Result<Option<Vec<Option<ChildBound>>>> {
    if p.n_blocks() != 1 || kids.is_empty() {
        return Ok(None);
    }
    let blk = &p.blocks[0];
    let n = p.n_vars();
    let Some(node) = NodeSets::new(p, state) else {
        return Ok(None);
    };
    let (row_used, col_used) = (&node.row_used[0], &node.col_used[0]);
    let rows: Vec<usize> = (0..blk.n_rows).filter(|&i| !row_used[i]).collect();
    let cols: Vec<usize> = (0..blk.n_cols).filter(|&j| !col_used[j]).collect();
    let m0 = rows.len();
    let n_forced = node.forced.len();
    let applies = blk.k.is_some_and(|k| k >= n_forced && k - n_forced == m0)
        && cols.len() == m0
        && m0 >= 2
        && m0 * m0 <= 1 << 16;
    let in_v = &node.in_v;
    if !applies || kids.iter().any(|&f| !in_v[f]) {
        return Ok(None);
    }
    let mut row_pos = vec![usize::MAX; blk.n_rows];
    let mut col_pos = vec![usize::MAX; blk.n_cols];
    for (t, &i) in rows.iter().enumerate() {
        row_pos[i] = t;
    }
    for (t, &j) in cols.iter().enumerate() {
        col_pos[j] = t;
    }
    let forced = &node.forced;
    // The node's grid: the free variable at each (free row, free column), u32::MAX if none.
    let mut grid = vec![u32::MAX; m0 * m0];
    for v in (0..n).filter(|&v| in_v[v]) {
        let (i, j) = p.pair(v);
        grid[row_pos[i] * m0 + col_pos[j]] = v as u32;
    }
    // Per child: its forced pair's position and the l of its free pairs.
    let kid_pos: Vec<(usize, usize)> = kids
        .iter()
        .map(|&f| {
            let (i, j) = p.pair(f);
            (row_pos[i], col_pos[j])
        })
        .collect();
    let mut kid_l = vec![vec![f64::INFINITY; n]; kids.len()];
    let cached = cached.filter(|c| c.m + 1 == m0 && c.slot.len() == n);
    let mut kid_states: Vec<Option<InnerStates>> = (0..kids.len())
        .map(|_| (keep && m0 >= 3).then(|| InnerStates::new(n, m0 - 2)))
        .collect();
    let mut lin_of = vec![0.0; n];
    let m = m0 - 1;
    let mut data = vec![0.0; m * m];
    let mut built = vec![false; m];
    let mut w = vec![0.0; n];
    let mut parent = Hungarian::default();
    let mut work = Hungarian::default();
    let shift = |t: usize, skip: usize| if t > skip { t - 1 } else { t };
    for v in 0..n {
        if !in_v[v] {
            continue;
        }
        let (vi, vj) = p.pair(v);
        let (skip_r, skip_c) = (row_pos[vi], col_pos[vj]);
        // v's row of Q, dense in w (only its free pairs' entries are read as couplings).
        let (idx, val) = p.q_row(v);
        for (&j, &q) in idx.iter().zip(val) {
            w[j] = q;
        }
        let lin = p.c[v] + w[v] + 2.0 * forced.iter().map(|&f| w[f]).sum::<f64>();
        lin_of[v] = lin;
        // The parent's inner matrix of v (the grid without v's row and column, Q_vj on
        // free pairs), its rows built when an augmenting path first visits them.
        built.fill(false);
        let mut sub = LazySub {
            m,
            m0,
            skip_r,
            skip_c,
            grid: &grid,
            w: &w,
            data: &mut data,
            built: &mut built,
        };
        if parent_inner(&mut parent, cached, v, &mut sub) {
            for (t, &f) in kids.iter().enumerate() {
                let (fr, fc) = kid_pos[t];
                if fr == skip_r || fc == skip_c {
                    continue; // v is not free in that child
                }
                let (r, c) = (shift(fr, skip_r), shift(fc, skip_c));
                let inner = if m == 1 {
                    Some(0.0) // the child leaves v alone in its rows and columns
                } else {
                    parent.solve_without(m, &mut sub, r, c, &mut work)
                };
                if let Some(x) = inner {
                    kid_l[t][v] = lin + 2.0 * w[f] + x;
                    if let Some(ks) = kid_states[t].as_mut() {
                        ks.slot[v] = (ks.u.len() / ks.m.max(1)) as u32;
                        let src = if m == 1 { &parent } else { &work };
                        src.export_without(m, r, c, &mut ks.u, &mut ks.v, &mut ks.p);
                    }
                }
            }
        }
        for &j in idx {
            w[j] = 0.0;
        }
    }
    // Outer problems: min sum l_v x_v over each child's vertices.
    let constant = node.forced_value(p);
    let mut out = Vec::with_capacity(kids.len());
    for (t, &f) in kids.iter().enumerate() {
        let l = std::mem::take(&mut kid_l[t]);
        let vertex = child_vertex(p, &node, f, &l)?;
        let states = kid_states[t].take();
        out.push(vertex.map(|vertex| {
            let b = Bound {
                value: constant + lin_of[f] + vertex.value,
                vertex,
                l,
            };
            (b, states)
        }));
    }
    Ok(Some(out))
}

/// Solves the parent's inner problem of `v` into `parent`, or loads it from the node's
/// `cached` states; false when it has no solution.
fn parent_inner(
    parent: &mut Hungarian,
    cached: Option<&InnerStates>,
    v: usize,
    sub: &mut LazySub<'_>,
) -> bool {
    let m = sub.m;
    let Some(st) = cached else {
        return parent.solve(m, m, sub.full()).is_some();
    };
    let t = st.slot[v];
    if t != u32::MAX {
        let r = t as usize * m..(t as usize + 1) * m;
        parent.load(&st.u[r.clone()], &st.v[r.clone()], &st.p[r]);
    }
    t != u32::MAX
}

/// The outer problem of the child that forces `f`: `min sum l_v x_v` over its vertices.
fn child_vertex(
    p: &QuadraticProblem,
    node: &NodeSets,
    f: usize,
    l: &[f64],
) -> Result<Option<LinearVertex>> {
    let n = p.n_vars();
    let mut outer_state = vec![FORBIDDEN; n];
    let mut lw = vec![0.0; n];
    for v in 0..n {
        if node.is_forced[v] || v == f {
            outer_state[v] = FORCED;
        } else if node.in_v[v] && l[v].is_finite() {
            lw[v] = l[v];
            outer_state[v] = FREE;
        }
    }
    p.linear_vertex(&lw, Some(&outer_state))
}

/// The inner matrix of one free pair `v` of a node: the node's grid without `v`'s row
/// `skip_r` and column `skip_c`, `Q_vj` (from the dense row `w`) on free pairs and `+inf`
/// elsewhere. Rows are built on first use: an augmenting path visits few of them.
struct LazySub<'a> {
    m: usize,
    m0: usize,
    skip_r: usize,
    skip_c: usize,
    grid: &'a [u32],
    w: &'a [f64],
    data: &'a mut [f64],
    built: &'a mut [bool],
}

impl LazySub<'_> {
    fn build(&mut self, i: usize) {
        let (m, m0, sc, w) = (self.m, self.m0, self.skip_c, self.w);
        let cell = |g: u32| {
            if g == u32::MAX {
                f64::INFINITY
            } else {
                w[g as usize]
            }
        };
        let r = i + usize::from(i >= self.skip_r);
        let g = &self.grid[r * m0..(r + 1) * m0];
        let row = &mut self.data[i * m..(i + 1) * m];
        for (o, &x) in row[..sc].iter_mut().zip(&g[..sc]) {
            *o = cell(x);
        }
        for (o, &x) in row[sc..].iter_mut().zip(&g[sc + 1..]) {
            *o = cell(x);
        }
        self.built[i] = true;
    }

    /// The whole matrix, row-major.
    fn full(&mut self) -> &[f64] {
        for i in 0..self.m {
            if !self.built[i] {
                self.build(i);
            }
        }
        self.data
    }
}

impl Rows for LazySub<'_> {
    fn row(&mut self, i: usize) -> &[f64] {
        if !self.built[i] {
            self.build(i);
        }
        &self.data[i * self.m..(i + 1) * self.m]
    }

    fn entry(&mut self, i: usize, j: usize) -> f64 {
        if self.built[i] {
            self.data[i * self.m + j]
        } else {
            let r = i + usize::from(i >= self.skip_r);
            let c = j + usize::from(j >= self.skip_c);
            match self.grid[r * self.m0 + c] {
                u32::MAX => f64::INFINITY,
                g => self.w[g as usize],
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::child_bounds;
    use crate::assign::Constraint;
    use crate::quadratic::gilmore_lawler::gl_bound;
    use crate::quadratic::problem::{Block, QuadraticProblem, FORCED, FREE};
    use crate::quadratic::Rng;

    /// Every permutation of 0..n.
    fn permutations(n: usize) -> Vec<Vec<usize>> {
        if n == 0 {
            return vec![Vec::new()];
        }
        let mut out = Vec::new();
        for p in permutations(n - 1) {
            for pos in 0..n {
                let mut q = p.clone();
                q.insert(pos, n - 1);
                out.push(q);
            }
        }
        out
    }

    /// A square block on a random support (the identity always in it) with random couplings.
    fn problem(n: usize, rng: &mut Rng, density: f64) -> QuadraticProblem {
        let (mut rows, mut cols) = (Vec::new(), Vec::new());
        for i in 0..n {
            for j in 0..n {
                if i == j || rng.uniform() < 0.8 {
                    rows.push(i);
                    cols.push(j);
                }
            }
        }
        let nv = rows.len();
        let c: Vec<f64> = (0..nv)
            .map(|_| (rng.uniform() * 10.0 - 5.0).round())
            .collect();
        let mut q = Vec::new();
        for a in 0..nv {
            for b in a..nv {
                if rng.uniform() < density {
                    let x = (rng.uniform() * 20.0 - 8.0).round();
                    q.push((a, b, x));
                    if a != b {
                        q.push((b, a, x));
                    }
                }
            }
        }
        let blk = Block {
            n_rows: n,
            n_cols: n,
            rows,
            cols,
            constraint: Constraint::Rows,
        };
        QuadraticProblem::new(vec![blk], c, &q).unwrap()
    }

    #[test]
    fn child_bounds_agree_with_gl_bound_and_enumeration() {
        let mut rng = Rng::new(3);
        let mut checked = 0;
        for trial in 0..60 {
            let n = 3 + trial % 3;
            let density = [0.3, 0.7, 1.0][trial % 3];
            let p = problem(n, &mut rng, density);
            let nv = p.n_vars();
            let perms: Vec<Vec<usize>> = permutations(n)
                .into_iter()
                .filter_map(|perm| {
                    (0..n)
                        .map(|i| p.blocks[0].index.get(&(i, perm[i])).copied())
                        .collect::<Option<Vec<usize>>>()
                })
                .collect();
            // A node: nothing or one pair forced.
            let mut state = vec![FREE; nv];
            if trial % 2 == 1 {
                state[(rng.uniform() * nv as f64) as usize] = FORCED;
            }
            let forced: Vec<usize> = (0..nv).filter(|&v| state[v] == FORCED).collect();
            let clash = |v: usize| {
                forced.iter().any(|&f| {
                    let (a, b) = (p.pair(f), p.pair(v));
                    f == v || a.0 == b.0 || a.1 == b.1
                })
            };
            let kids: Vec<usize> = (0..nv).filter(|&v| !clash(v)).collect();
            let Some(batch) = child_bounds(&p, &state, &kids, None, false).unwrap() else {
                assert!(n - forced.len() < 2, "the fast path should apply");
                continue;
            };
            for (&f, got) in kids.iter().zip(batch) {
                let mut st = state.clone();
                st[f] = FORCED;
                let want = gl_bound(&p, &st).unwrap();
                let best = perms
                    .iter()
                    .filter(|vars| (0..nv).all(|v| st[v] != FORCED || vars.contains(&v)))
                    .map(|vars| p.vertex_value(vars))
                    .fold(f64::INFINITY, f64::min);
                match (got, want) {
                    (None, _) => assert!(best.is_infinite(), "empty child has {best}"),
                    (Some((g, _)), w) => {
                        assert!(g.value <= best + 1e-9, "bound {} > optimum {best}", g.value);
                        let w = w.expect("gl_bound finds the child empty");
                        assert!(g.value >= w.value - 1e-9, "{} < {}", g.value, w.value);
                        if density == 1.0 {
                            assert!((g.value - w.value).abs() < 1e-9);
                        }
                        assert!(g.vertex.vars.contains(&f));
                        checked += 1;
                    }
                }
            }
        }
        assert!(checked > 100, "{checked}");
    }

    #[test]
    fn kept_inner_states_give_the_same_grandchildren_bounds() {
        let mut rng = Rng::new(5);
        let mut compared = 0;
        for trial in 0..30 {
            let p = problem(5 + trial % 2, &mut rng, [0.5, 1.0][trial % 2]);
            let nv = p.n_vars();
            let root = vec![FREE; nv];
            let kids: Vec<usize> = (0..nv).collect();
            let batch = child_bounds(&p, &root, &kids, None, true).unwrap().unwrap();
            for (&f, kid) in kids.iter().zip(batch) {
                let Some((_, Some(states))) = kid else {
                    continue;
                };
                let mut st = root.clone();
                st[f] = FORCED;
                let (fi, fj) = p.pair(f);
                let grand: Vec<usize> = (0..nv)
                    .filter(|&v| p.pair(v).0 != fi && p.pair(v).1 != fj)
                    .collect();
                let warm = child_bounds(&p, &st, &grand, Some(&states), false).unwrap();
                let cold = child_bounds(&p, &st, &grand, None, false).unwrap();
                for (a, b) in warm.unwrap().into_iter().zip(cold.unwrap()) {
                    match (a, b) {
                        (None, None) => {}
                        (Some((a, _)), Some((b, _))) => {
                            assert!((a.value - b.value).abs() < 1e-9, "{} {}", a.value, b.value);
                            compared += 1;
                        }
                        _ => panic!("kept and fresh states disagree on an empty child"),
                    }
                }
            }
        }
        assert!(compared > 500, "{compared}");
    }
}
