"""Independent oracles for the assignment tests.

Nothing in this module imports globalmatch at import time: the brute-force enumerator, the
explicit LP (HiGHS through scipy), the dense scipy solver and the certificate checker only look
at the input costs, so a bug in the library cannot hide in its own oracle.

Conventions: an :class:`Instance` is a sparse problem given by its support pairs (sorted by
row, then column, unique) and their costs. ``curve[t]`` is the optimal total with exactly
``t`` pairs. Tolerances are relative to ``scale = max(1, max |c|)``.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
import scipy.sparse as sp
from scipy.optimize import linear_sum_assignment, linprog

FAMILIES = ("k", "rows", "free")
REL = 1e-9


# --------------------------------------------------------------------------------------------
# instances


@dataclass(frozen=True)
class Instance:
    """A sparse cost: ``values[e]`` is the cost of the support pair ``(rows[e], cols[e])``."""

    shape: tuple[int, int]
    rows: np.ndarray
    cols: np.ndarray
    values: np.ndarray

    @property
    def p1(self) -> int:
        return self.shape[0]

    @property
    def p2(self) -> int:
        return self.shape[1]

    @property
    def nnz(self) -> int:
        return int(self.rows.size)

    @property
    def scale(self) -> float:
        return max(1.0, float(np.abs(self.values).max())) if self.nnz else 1.0

    @cached_property
    def keys(self) -> np.ndarray:
        """Sorted linear keys ``row * p2 + col`` of the support pairs."""
        return self.rows.astype(np.int64) * max(self.p2, 1) + self.cols.astype(np.int64)

    def mask(self) -> np.ndarray:
        m = np.zeros(self.shape, dtype=bool)
        m[self.rows, self.cols] = True
        return m

    def dense(self, fill: float = 0.0) -> np.ndarray:
        c = np.full(self.shape, fill, dtype=np.float64)
        c[self.rows, self.cols] = self.values
        return c

    def lookup(self, row_ind, col_ind) -> np.ndarray:
        """Positions of the pairs in the support; raises AssertionError for a pair outside it."""
        q = np.asarray(row_ind, dtype=np.int64) * max(self.p2, 1) + np.asarray(col_ind, np.int64)
        if self.nnz == 0:
            assert q.size == 0, "pairs on an empty support"
            return np.zeros(0, dtype=np.int64)
        pos = np.searchsorted(self.keys, q)
        ok = (pos < self.nnz) & (self.keys[np.minimum(pos, max(self.nnz - 1, 0))] == q)
        assert np.all(ok), f"pairs outside the support: {np.column_stack([row_ind, col_ind])[~ok]}"
        return pos

    def with_values(self, values) -> Instance:
        return Instance(self.shape, self.rows, self.cols, np.asarray(values, dtype=np.float64))

    def permuted(self, row_perm, col_perm) -> Instance:
        """The instance C'[i, j] = C[row_perm[i], col_perm[j]]."""
        inv_r = np.argsort(row_perm)
        inv_c = np.argsort(col_perm)
        return from_triples(self.shape, inv_r[self.rows], inv_c[self.cols], self.values)

    def transposed(self) -> Instance:
        return from_triples((self.p2, self.p1), self.cols, self.rows, self.values)


def from_triples(shape, rows, cols, values) -> Instance:
    rows = np.asarray(rows, dtype=np.int64)
    cols = np.asarray(cols, dtype=np.int64)
    values = np.asarray(values, dtype=np.float64)
    order = np.lexsort((cols, rows))
    return Instance((int(shape[0]), int(shape[1])), rows[order], cols[order], values[order])


def from_dense(cost, mask=None) -> Instance:
    cost = np.asarray(cost, dtype=np.float64)
    if mask is None:
        mask = np.ones(cost.shape, dtype=bool)
    r, c = np.nonzero(mask)
    return from_triples(cost.shape, r, c, cost[r, c])


def random_instance(
    rng: np.random.Generator,
    p1: int,
    p2: int,
    density: float,
    *,
    integer: bool = False,
    low: float = -10.0,
    high: float = 10.0,
    plant_rows: bool = False,
    zero_fraction: float = 0.0,
) -> Instance:
    """Random support of the given density, costs uniform in [low, high].

    ``integer`` draws integer costs (many ties); ``plant_rows`` adds a random injection
    rows -> cols to the support (needs p1 <= p2) so that every row can be matched;
    ``zero_fraction`` sets that fraction of the costs to exactly 0.0 (explicit zeros).
    """
    mask = rng.random((p1, p2)) < density
    if plant_rows:
        assert p1 <= p2
        mask[np.arange(p1), rng.permutation(p2)[:p1]] = True
    r, c = np.nonzero(mask)
    if integer:
        v = rng.integers(int(low), int(high) + 1, size=r.size).astype(np.float64)
    else:
        v = rng.uniform(low, high, size=r.size)
    if zero_fraction:
        v[rng.random(r.size) < zero_fraction] = 0.0
    return from_triples((p1, p2), r, c, v)


def band_instance(rng: np.random.Generator, p1: int, p2: int, width: int) -> Instance:
    """A band support |i * p2 / p1 - j| <= width with random float costs (no scipy matcher!)."""
    i, j = np.meshgrid(np.arange(p1), np.arange(p2), indexing="ij")
    mask = np.abs(i * (p2 / max(p1, 1)) - j) <= width
    r, c = np.nonzero(mask)
    return from_triples((p1, p2), r, c, rng.normal(size=r.size))


# --------------------------------------------------------------------------------------------
# brute force


@dataclass
class BruteForce:
    """Every partial matching of a tiny instance, summarised per cardinality."""

    best: np.ndarray  # best[t] = optimal total with exactly t pairs, t = 0..max_size
    optimal: list  # optimal[t] = set of frozensets of (row, col) achieving best[t]
    maximize: bool

    @property
    def max_size(self) -> int:
        return len(self.best) - 1

    def free_size(self) -> int:
        """Smallest cardinality whose optimum is the overall optimum (a pair only if it helps)."""
        target = self.best.max() if self.maximize else self.best.min()
        tol = 1e-9 * max(1.0, float(np.abs(self.best).max()))
        return int(np.flatnonzero(np.abs(self.best - target) <= tol)[0])


def brute_force(inst: Instance, *, maximize: bool = False) -> BruteForce:
    """Enumerate all partial matchings (rows in order: skip, or take a free support column)."""
    assert inst.p1 <= 8 and inst.p2 <= 8, "brute force is for tiny instances"
    adj = [[] for _ in range(inst.p1)]
    for r, c, v in zip(inst.rows.tolist(), inst.cols.tolist(), inst.values.tolist()):
        adj[r].append((c, v))
    sign = -1.0 if maximize else 1.0
    best: dict[int, float] = {}
    optimal: dict[int, list] = {}
    tol = 1e-9 * inst.scale
    pairs: list = []

    def visit(i: int, used: int, total: float) -> None:
        if i == inst.p1:
            t = len(pairs)
            key = sign * total
            if t not in best or key < best[t] - tol:
                best[t] = key
                optimal[t] = [frozenset(pairs)]
            elif key <= best[t] + tol:
                optimal[t].append(frozenset(pairs))
            return
        visit(i + 1, used, total)
        for c, v in adj[i]:
            if not used >> c & 1:
                pairs.append((i, c))
                visit(i + 1, used | (1 << c), total + v)
                pairs.pop()

    visit(0, 0, 0.0)
    top = max(best)
    assert sorted(best) == list(range(top + 1))
    return BruteForce(
        best=np.array([sign * best[t] for t in range(top + 1)]),
        optimal=[set(optimal[t]) for t in range(top + 1)],
        maximize=maximize,
    )


# --------------------------------------------------------------------------------------------
# explicit LP (HiGHS) and dense scipy


def _incidence(inst: Instance):
    e = np.arange(inst.nnz)
    ones = np.ones(inst.nnz)
    a_rows = sp.csr_array((ones, (inst.rows, e)), shape=(inst.p1, inst.nnz))
    a_cols = sp.csr_array((ones, (inst.cols, e)), shape=(inst.p2, inst.nnz))
    return a_rows, a_cols


def lp_optimum(inst: Instance, constraint: str, k: int | None = None, *, maximize=False):
    """Optimal value of the LP relaxation (integral: the constraints are TU), or None if infeasible.

    Variables are the support pairs, x >= 0; row sums <= 1 (== 1 for "rows"), column sums <= 1,
    and sum(x) == k for "k" (no cardinality row for "rows" and "free").
    """
    a_rows, a_cols = _incidence(inst)
    c = -inst.values if maximize else inst.values
    kw: dict = {}
    if constraint == "k":
        kw["A_ub"] = sp.vstack([a_rows, a_cols]).tocsr()
        kw["b_ub"] = np.ones(inst.p1 + inst.p2)
        kw["A_eq"] = sp.csr_array(np.ones((1, inst.nnz)))
        kw["b_eq"] = np.array([float(k)])
    elif constraint == "rows":
        kw["A_ub"], kw["b_ub"] = a_cols, np.ones(inst.p2)
        kw["A_eq"], kw["b_eq"] = a_rows, np.ones(inst.p1)
    elif constraint == "free":
        kw["A_ub"] = sp.vstack([a_rows, a_cols]).tocsr()
        kw["b_ub"] = np.ones(inst.p1 + inst.p2)
    else:
        raise AssertionError(constraint)
    res = linprog(c, bounds=(0, None), method="highs", **kw)
    if res.status == 2:
        return None
    assert res.status == 0, res.message
    return -res.fun if maximize else res.fun


def lp_max_matching_size(inst: Instance) -> int:
    """Size of a maximum matching of the support, as the LP max sum(x) (TU, so integral)."""
    if inst.nnz == 0:
        return 0
    a_rows, a_cols = _incidence(inst)
    res = linprog(
        -np.ones(inst.nnz),
        A_ub=sp.vstack([a_rows, a_cols]).tocsr(),
        b_ub=np.ones(inst.p1 + inst.p2),
        bounds=(0, None),
        method="highs",
    )
    assert res.status == 0, res.message
    return round(-res.fun)


def dense_lsa(cost, *, maximize=False) -> float:
    r, c = linear_sum_assignment(cost, maximize=maximize)
    return float(np.asarray(cost)[r, c].sum())


def scipy_max_matching_size(inst: Instance) -> int:
    """Hopcroft-Karp from scipy. Small random supports only (it can stall on band supports)."""
    from scipy.sparse.csgraph import maximum_bipartite_matching

    g = sp.csr_array((np.ones(inst.nnz), (inst.rows, inst.cols)), shape=inst.shape)
    if inst.p1 == 0 or inst.p2 == 0:
        return 0
    m = maximum_bipartite_matching(g, perm_type="column")
    return int((m >= 0).sum())


# --------------------------------------------------------------------------------------------
# checks on a result


def close(a: float, b: float, scale: float, rel: float = REL) -> bool:
    return abs(float(a) - float(b)) <= rel * max(1.0, scale, abs(float(b)))


def check_matching(
    res, inst: Instance, *, constraint: str = "k", maximize: bool = False, k: int | None = None
) -> np.ndarray:
    """A valid partial matching on the support whose cost is the sum of its pairs' costs.

    Returns the positions of the matched pairs in ``inst``.
    """
    ri, ci = res.row_ind, res.col_ind
    pairs = res.pairs
    assert pairs.shape == (res.k, 2) and pairs.dtype == np.int64
    assert np.array_equal(pairs[:, 0], ri) and np.array_equal(pairs[:, 1], ci)
    for name, a in (("row_ind", ri), ("col_ind", ci)):
        assert isinstance(a, np.ndarray), name
        assert a.dtype == np.int64, (name, a.dtype)
        assert a.ndim == 1, name
    assert ri.shape == ci.shape
    assert isinstance(res.k, int) and not isinstance(res.k, bool)
    assert res.k == ri.size
    if k is not None:
        assert res.k == k
    if constraint == "rows":
        assert res.k == inst.p1
        assert np.array_equal(ri, np.arange(inst.p1))
    assert np.all(np.diff(ri) > 0), "row_ind must be strictly increasing"
    assert np.unique(ci).size == ci.size, "a column is matched twice"
    assert np.all((ri >= 0) & (ri < inst.p1)) and np.all((ci >= 0) & (ci < inst.p2))
    pos = inst.lookup(ri, ci)
    assert isinstance(res.cost, float)
    assert close(res.cost, inst.values[pos].sum(), inst.scale * max(1, res.k))
    assert res.status == "optimal" and res.success is True
    assert isinstance(res.message, str)
    assert isinstance(res.nit, int) and res.nit >= 0
    assert res.constraint == constraint
    assert res.maximize is maximize
    curve = res.curve
    if curve is None:  # solved with curve=False
        return pos
    assert isinstance(curve, np.ndarray) and curve.dtype == np.float64
    assert curve.shape == (res.k + 1,)
    assert curve[0] == 0.0
    assert close(curve[-1], res.cost, inst.scale * max(1, res.k))
    return pos


def pair_set(res) -> frozenset:
    return frozenset(zip(res.row_ind.tolist(), res.col_ind.tolist()))


def check_certificate(res, inst: Instance, *, constraint: str, maximize: bool) -> None:
    """LP duality, checked from the input costs only (the contract's certificate).

    Minimisation, "k": u_i + v_j + lam <= c_ij on every support pair, equality on matched
    pairs, u <= 0, v <= 0, zero duals on unmatched rows/cols, sum(u) + sum(v) + k lam = cost.
    "free": lam = 0. "rows": u free, lam = 0. Maximisation: negate everything and check the
    minimisation certificate of -C.
    """
    u, v, lam = res.row_dual, res.col_dual, res.k_dual
    for name, a, n in (("row_dual", u, inst.p1), ("col_dual", v, inst.p2)):
        assert isinstance(a, np.ndarray) and a.dtype == np.float64, name
        assert a.shape == (n,), (name, a.shape)
        assert np.all(np.isfinite(a)), name
    assert isinstance(lam, float) and np.isfinite(lam)
    s = -1.0 if maximize else 1.0
    c, u, v, lam, cost = s * inst.values, s * u, s * v, s * lam, s * res.cost
    scale = max(
        inst.scale, float(np.abs(u).max(initial=0)), float(np.abs(v).max(initial=0)), abs(lam)
    )
    tol = REL * scale
    pos = inst.lookup(res.row_ind, res.col_ind)
    slack = c - (u[inst.rows] + v[inst.cols] + lam)
    assert slack.min(initial=0.0) >= -tol, f"dual infeasible: min slack {slack.min()}"
    assert np.all(np.abs(slack[pos]) <= tol), "a matched pair is not tight"
    if constraint != "rows":
        assert u.max(initial=0.0) <= tol, "row dual has the wrong sign"
    assert v.max(initial=0.0) <= tol, "column dual has the wrong sign"
    unmatched_r = np.ones(inst.p1, dtype=bool)
    unmatched_r[res.row_ind] = False
    unmatched_c = np.ones(inst.p2, dtype=bool)
    unmatched_c[res.col_ind] = False
    assert np.all(np.abs(u[unmatched_r]) <= tol), "unmatched row with a non-zero dual"
    assert np.all(np.abs(v[unmatched_c]) <= tol), "unmatched column with a non-zero dual"
    if constraint in ("rows", "free"):
        assert abs(lam) <= tol, "k_dual must be 0 without a cardinality row"
    dual = u.sum() + v.sum() + res.k * lam
    gap_tol = REL * scale * max(1, inst.p1 + inst.p2)
    assert abs(dual - cost) <= gap_tol, f"duality gap {dual - cost}"
    assert abs(s * res.dual_objective - dual) <= gap_tol


# --------------------------------------------------------------------------------------------
# the input forms the API accepts

SPARSE_FORMS = ("csr", "csc", "coo", "csr_matrix", "coo_matrix")
ALL_FORMS = ("dense", "sparsecost", *SPARSE_FORMS)


def as_input(inst: Instance, form: str, rng: np.random.Generator | None = None):
    """(cost, extra keyword arguments) presenting ``inst`` to solve_assignment in ``form``.

    The dense form fills the cells outside the support with huge costs of both signs, so that a
    solver that looked outside the support would be caught by :func:`check_matching`.
    """
    data = (inst.values.copy(), (inst.rows.copy(), inst.cols.copy()))
    if form == "dense":
        rng = rng if rng is not None else np.random.default_rng(0)
        fill = np.where(rng.random(inst.shape) < 0.5, -1e4, 1e4) * inst.scale
        cost = fill
        cost[inst.rows, inst.cols] = inst.values
        return cost, {"support": inst.mask()}
    if form == "full":
        assert inst.nnz == inst.p1 * inst.p2
        return inst.dense(), {}
    if form == "sparsecost":
        import globalmatch

        return globalmatch.SparseCost(
            inst.shape, inst.rows.copy(), inst.cols.copy(), inst.values.copy()
        ), {}
    ctor = {
        "coo": sp.coo_array,
        "csr": lambda *a, **k: sp.coo_array(*a, **k).tocsr(),
        "csc": lambda *a, **k: sp.coo_array(*a, **k).tocsc(),
        "coo_matrix": sp.coo_matrix,
        "csr_matrix": sp.csr_matrix,
    }[form]
    m = ctor(data, shape=inst.shape)
    assert m.nnz == inst.nnz, "scipy dropped explicit zeros"
    return m, {}
