//! A small dense rectangular assignment solver (every row matched, `n_rows <= n_cols`) for the
//! many tiny inner problems of the Gilmore-Lawler bound: the O(n^2 m) shortest augmenting path
//! form of the Hungarian method (Kuhn-Munkres with potentials), `+inf` marking missing pairs.

/// Row access to a square matrix for [`Hungarian::solve_without`], which reads only the rows
/// its augmenting path visits (a matrix may build its rows on demand).
pub(crate) trait Rows {
    /// Row `i` (from 0).
    fn row(&mut self, i: usize) -> &[f64];
    /// Entry `(i, j)` (from 0), without building row `i`.
    fn entry(&mut self, i: usize, j: usize) -> f64;
}

/// A row-major matrix held in full (`n` columns).
pub(crate) struct Full<'a> {
    pub a: &'a [f64],
    pub n: usize,
}

impl Rows for Full<'_> {
    fn row(&mut self, i: usize) -> &[f64] {
        &self.a[i * self.n..(i + 1) * self.n]
    }
    fn entry(&mut self, i: usize, j: usize) -> f64 {
        self.a[i * self.n + j]
    }
}

/// Reusable buffers of [`Hungarian::solve`]. Rows and columns count from 1 inside (`p[j] = 0`:
/// column `j` unmatched).
#[derive(Debug, Default, Clone)]
pub(crate) struct Hungarian {
    u: Vec<f64>,
    v: Vec<f64>,
    p: Vec<usize>,
    /// Per column: the row its shortest path comes from.
    way: Vec<usize>,
    /// Per column: its shortest path length.
    minv: Vec<f64>,
    /// Per row reached: the matched column it was reached through.
    col_of: Vec<usize>,
    /// Columns not yet scanned, and columns scanned, by the current path search.
    todo: Vec<usize>,
    done: Vec<usize>,
}

/// One shortest augmenting path from the unmatched row `t` (Dijkstra on the reduced costs,
/// in the form of Crouse 2016 / scipy: one pass over the unscanned columns per step, the
/// potentials updated once at the end) over the columns of `todo`, to the nearest unmatched
/// one; then the matching is augmented along it. Keeps the potentials feasible and the
/// matched pairs tight. `false` when no unmatched column is reachable (nothing changed but
/// the scratch buffers).
fn augment<A: Rows + ?Sized>(h: &mut Hungarian, a: &mut A, t: usize) -> bool {
    let Hungarian {
        u,
        v,
        p,
        way,
        minv,
        col_of,
        todo,
        done,
    } = h;
    for &j in todo.iter() {
        minv[j] = f64::INFINITY;
    }
    done.clear();
    let mut dist = 0.0;
    let mut i = t;
    let sink = loop {
        let row = a.row(i - 1);
        let base = dist - u[i];
        let mut low = f64::INFINITY;
        let mut at = usize::MAX;
        for (k, &j) in todo.iter().enumerate() {
            let r = base + row[j - 1] - v[j];
            if r < minv[j] {
                minv[j] = r;
                way[j] = i;
            }
            let mj = minv[j];
            if mj < low || (mj == low && p[j] == 0) {
                low = mj;
                at = k;
            }
        }
        if !low.is_finite() {
            return false;
        }
        dist = low;
        let j = todo.swap_remove(at);
        done.push(j);
        if p[j] == 0 {
            break j;
        }
        i = p[j];
        col_of[i] = j;
    };
    // Potentials: the rows and columns scanned move by how much closer than the sink they are.
    u[t] += dist;
    for &j in &done[..done.len() - 1] {
        let d = dist - minv[j];
        u[p[j]] += d;
        v[j] -= d;
    }
    let mut j = sink;
    loop {
        let i = way[j];
        p[j] = i;
        if i == t {
            break;
        }
        j = col_of[i];
    }
    todo.extend_from_slice(done);
    true
}

impl Hungarian {
    fn reset(&mut self, nr: usize, nc: usize) {
        self.u.clear();
        self.u.resize(nr + 1, 0.0);
        self.v.clear();
        self.v.resize(nc + 1, 0.0);
        self.p.clear();
        self.p.resize(nc + 1, 0);
        self.way.clear();
        self.way.resize(nc + 1, 0);
        self.minv.clear();
        self.minv.resize(nc + 1, f64::INFINITY);
        self.col_of.clear();
        self.col_of.resize(nr + 1, 0);
    }

    /// Least total of a matching of every row of the row-major `nr x nc` matrix `a`
    /// (`nr <= nc`, `+inf` = pair not allowed); `None` when no such matching exists.
    pub(crate) fn solve(&mut self, nr: usize, nc: usize, a: &[f64]) -> Option<f64> {
        if nr == 0 {
            return Some(0.0);
        }
        if nr > nc {
            return None;
        }
        self.reset(nr, nc);
        self.todo.clear();
        self.todo.extend(1..=nc);
        let mut m = Full { a, n: nc };
        for i in 1..=nr {
            if !augment(self, &mut m, i) {
                return None;
            }
        }
        let mut total = 0.0;
        for j in 1..=nc {
            if self.p[j] != 0 {
                total += a[(self.p[j] - 1) * nc + (j - 1)];
            }
        }
        Some(total)
    }

    /// [`Hungarian::solve`] for a square `n x n` matrix of finite entries, started from the
    /// row and column reductions and a greedy matching of the zeros they leave (cheaper when
    /// most rows find a free zero: the reduced coupling matrices of the dual ascent).
    pub(crate) fn solve_square(&mut self, n: usize, a: &[f64]) -> Option<f64> {
        if n == 0 {
            return Some(0.0);
        }
        self.reset(n, n);
        for i in 1..=n {
            let row = &a[(i - 1) * n..i * n];
            self.u[i] = row.iter().copied().fold(f64::INFINITY, f64::min);
        }
        for j in 1..=n {
            self.v[j] = (1..=n)
                .map(|i| a[(i - 1) * n + j - 1] - self.u[i])
                .fold(f64::INFINITY, f64::min);
        }
        if !self.u[1..]
            .iter()
            .chain(&self.v[1..])
            .all(|x| x.is_finite())
        {
            return self.solve(n, n, a);
        }
        let mut free_rows = Vec::new();
        for i in 1..=n {
            let row = &a[(i - 1) * n..i * n];
            let ui = self.u[i];
            match (1..=n).find(|&j| self.p[j] == 0 && row[j - 1] - ui - self.v[j] <= 0.0) {
                Some(j) => self.p[j] = i,
                None => free_rows.push(i),
            }
        }
        self.todo.clear();
        self.todo.extend(1..=n);
        let mut m = Full { a, n };
        for i in free_rows {
            if !augment(self, &mut m, i) {
                return None;
            }
        }
        let mut total = 0.0;
        for j in 1..=n {
            total += a[(self.p[j] - 1) * n + (j - 1)];
        }
        Some(total)
    }

    /// The least total of the square `n x n` problem `a` of the last [`Hungarian::solve`] with
    /// row `r_del` and column `c_del` removed, warm-started from its solution (one augmenting
    /// path instead of `n`: `O(n^2)`). Removing a row and a column keeps the potentials
    /// feasible and the remaining matched pairs tight, so one shortest augmenting path from the
    /// row that lost its column, to the column that lost its row, restores optimality. `work`
    /// receives the new solution (its potentials and matching); `self` is unchanged. `a` is
    /// only read along the path (its rows) and at the matched pairs.
    pub(crate) fn solve_without<A: Rows + ?Sized>(
        &self,
        n: usize,
        a: &mut A,
        r_del: usize,
        c_del: usize,
        work: &mut Hungarian,
    ) -> Option<f64> {
        debug_assert!(self.p.len() == n + 1 && r_del < n && c_del < n);
        let (r, s) = (r_del + 1, c_del + 1);
        work.u.clone_from(&self.u);
        work.v.clone_from(&self.v);
        work.p.clone_from(&self.p);
        let t = self.p[s];
        if t != r {
            let Some(cr) = (1..=n).find(|&j| self.p[j] == r) else {
                return None; // not a full matching: the last solve failed
            };
            work.p[cr] = 0;
            work.p[s] = 0;
            work.way.resize(n + 1, 0);
            work.minv.resize(n + 1, f64::INFINITY);
            work.col_of.resize(n + 1, 0);
            work.todo.clear();
            work.todo.extend((1..=n).filter(|&j| j != s));
            if !augment(work, a, t) {
                return None;
            }
        }
        let mut total = 0.0;
        for j in 1..=n {
            let i = work.p[j];
            if j != s && i != 0 && i != r {
                total += a.entry(i - 1, j - 1);
            }
        }
        Some(total)
    }

    /// Appends the square solution held (size `n`) with row `r_del` and column `c_del` taken
    /// out (as [`Hungarian::solve_without`] leaves it in `work`) to `u`, `v` and `p` (the row
    /// of each column), in the coordinates of the smaller problem, from 0.
    pub(crate) fn export_without(
        &self,
        n: usize,
        r_del: usize,
        c_del: usize,
        u: &mut Vec<f64>,
        v: &mut Vec<f64>,
        p: &mut Vec<u16>,
    ) {
        let (r, s) = (r_del + 1, c_del + 1);
        u.extend((1..=n).filter(|&i| i != r).map(|i| self.u[i]));
        for j in (1..=n).filter(|&j| j != s) {
            v.push(self.v[j]);
            let i = self.p[j];
            debug_assert!(i != 0 && i != r);
            p.push((if i > r { i - 2 } else { i - 1 }) as u16);
        }
    }

    /// Loads a solution of an `n x n` problem (potentials and the row of each column, from 0)
    /// as if [`Hungarian::solve`] had found it.
    pub(crate) fn load(&mut self, u: &[f64], v: &[f64], p: &[u16]) {
        self.u.clear();
        self.u.push(0.0);
        self.u.extend_from_slice(u);
        self.v.clear();
        self.v.push(0.0);
        self.v.extend_from_slice(v);
        self.p.clear();
        self.p.push(0);
        self.p.extend(p.iter().map(|&i| usize::from(i) + 1));
    }

    /// The row matched to each column by the last [`Hungarian::solve`] (from 1; 0 = none).
    pub(crate) fn row_of_cols(&self) -> &[usize] {
        &self.p[1..]
    }

    /// Row and column potentials of the last [`Hungarian::solve`]: `a_ij - u_i - v_j >= 0` on
    /// every pair, with equality on the matched pairs (indices from 0).
    pub(crate) fn duals(&self) -> (&[f64], &[f64]) {
        (&self.u[1..], &self.v[1..])
    }
}

#[cfg(test)]
mod tests {
    use super::{Full, Hungarian};

    #[test]
    fn square_warm_start_matches_cold() {
        let mut seed = 7u64;
        let mut next = || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 33) as f64 / (1u64 << 31) as f64
        };
        let (mut cold, mut warm) = (Hungarian::default(), Hungarian::default());
        for case in 0..300 {
            let n = 1 + case % 9;
            // Many ties and zeros (as in reduced matrices), sometimes negative entries.
            let a: Vec<f64> = (0..n * n)
                .map(|_| {
                    let x = next();
                    if x < 0.4 {
                        0.0
                    } else if case % 3 == 0 {
                        (x * 10.0).round() - 3.0
                    } else {
                        x * 5.0
                    }
                })
                .collect();
            let c = cold.solve(n, n, &a).unwrap();
            let w = warm.solve_square(n, &a).unwrap();
            assert!((c - w).abs() <= 1e-9 * c.abs().max(1.0), "{c} vs {w}");
            let (u, v) = warm.duals();
            for i in 0..n {
                for j in 0..n {
                    assert!(a[i * n + j] - u[i] - v[j] >= -1e-9);
                }
            }
            let mut seen = vec![false; n];
            for (j, &r) in warm.row_of_cols().iter().enumerate() {
                assert!(r >= 1 && !seen[r - 1]);
                seen[r - 1] = true;
                assert!((a[(r - 1) * n + j] - u[r - 1] - v[j]).abs() <= 1e-9);
            }
        }
    }

    #[test]
    fn small_cases() {
        let mut h = Hungarian::default();
        assert_eq!(h.solve(2, 2, &[1.0, 2.0, 3.0, 5.0]), Some(5.0));
        assert_eq!(h.solve(2, 3, &[1.0, 2.0, 0.0, 3.0, 5.0, 0.0]), Some(1.0));
        let inf = f64::INFINITY;
        assert_eq!(h.solve(2, 2, &[1.0, inf, 3.0, inf]), None);
        assert_eq!(h.solve(2, 2, &[inf, 1.0, 3.0, inf]), Some(4.0));
        assert_eq!(h.solve(0, 2, &[]), Some(0.0));
    }

    /// A tiny deterministic generator for the tests.
    fn lcg(state: &mut u64) -> f64 {
        *state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((*state >> 33) % 1000) as f64 / 10.0
    }

    /// The least total over every injective map of the rows into the columns (brute force).
    fn brute(nr: usize, nc: usize, a: &[f64], row: usize, used: &mut Vec<bool>) -> f64 {
        if row == nr {
            return 0.0;
        }
        let mut best = f64::INFINITY;
        for j in 0..nc {
            if !used[j] && a[row * nc + j].is_finite() {
                used[j] = true;
                best = best.min(a[row * nc + j] + brute(nr, nc, a, row + 1, used));
                used[j] = false;
            }
        }
        best
    }

    #[test]
    fn solve_matches_enumeration_and_its_duals_certify_it() {
        let inf = f64::INFINITY;
        let mut seed = 11u64;
        let mut h = Hungarian::default();
        for nr in 1..=5 {
            for nc in nr..=6 {
                for _ in 0..30 {
                    let a: Vec<f64> = (0..nr * nc)
                        .map(|_| {
                            let x = lcg(&mut seed);
                            if x < 15.0 {
                                inf
                            } else {
                                x.floor() - 40.0
                            }
                        })
                        .collect();
                    let want = brute(nr, nc, &a, 0, &mut vec![false; nc]);
                    let got = h.solve(nr, nc, &a);
                    if want.is_infinite() {
                        assert_eq!(got, None, "{nr}x{nc} {a:?}");
                        continue;
                    }
                    assert_eq!(got, Some(want), "{nr}x{nc} {a:?}");
                    // Dual feasibility on every allowed pair.
                    let (u, v) = h.duals();
                    for i in 0..nr {
                        for j in 0..nc {
                            if a[i * nc + j].is_finite() {
                                assert!(a[i * nc + j] - u[i] - v[j] >= -1e-9);
                            }
                        }
                    }
                }
            }
        }
    }

    #[test]
    fn solve_without_matches_a_fresh_solve() {
        let inf = f64::INFINITY;
        let mut seed = 7u64;
        let (mut h, mut work, mut fresh) = (
            Hungarian::default(),
            Hungarian::default(),
            Hungarian::default(),
        );
        for n in 2..=7 {
            for _ in 0..40 {
                let a: Vec<f64> = (0..n * n)
                    .map(|_| {
                        let x = lcg(&mut seed);
                        if x < 10.0 {
                            inf
                        } else {
                            x.floor()
                        }
                    })
                    .collect();
                if h.solve(n, n, &a).is_none() {
                    continue;
                }
                for r in 0..n {
                    for c in 0..n {
                        let sub: Vec<f64> = (0..n)
                            .filter(|&i| i != r)
                            .flat_map(|i| (0..n).filter(|&j| j != c).map(move |j| (i, j)))
                            .map(|(i, j)| a[i * n + j])
                            .collect();
                        let want = fresh.solve(n - 1, n - 1, &sub);
                        let got = h.solve_without(n, &mut Full { a: &a, n }, r, c, &mut work);
                        assert_eq!(got, want, "n {n} r {r} c {c} a {a:?}");
                        if got.is_none() || n < 3 {
                            continue;
                        }
                        // The exported solution, loaded again, starts the next removal.
                        let (mut u, mut v, mut p) = (Vec::new(), Vec::new(), Vec::new());
                        work.export_without(n, r, c, &mut u, &mut v, &mut p);
                        let mut loaded = Hungarian::default();
                        loaded.load(&u, &v, &p);
                        let m = n - 1;
                        let sub2: Vec<f64> = (1..m)
                            .flat_map(|i| (1..m).map(move |j| (i, j)))
                            .map(|(i, j)| sub[i * m + j])
                            .collect();
                        let want2 = fresh.solve(m - 1, m - 1, &sub2);
                        let mut full = Full { a: &sub, n: m };
                        assert_eq!(loaded.solve_without(m, &mut full, 0, 0, &mut work), want2);
                    }
                }
            }
        }
    }
}
