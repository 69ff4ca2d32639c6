"""Bad input: one test per message, each naming the argument; empty and huge shapes."""

from __future__ import annotations

import json
import re
import subprocess
import sys
import textwrap

import numpy as np
import pytest
import scipy.sparse as sp

import globalmatch as gm
from _oracles import (
    as_input,
    brute_force,
    check_certificate,
    from_dense,
    from_triples,
    lp_max_matching_size,
    random_instance,
    scipy_max_matching_size,
)
from globalmatch.errors import GlobalmatchError, InfeasibleError

COST = np.arange(12.0).reshape(3, 4)
DUPLICATE = r"`?cost`?.*(?i:duplicate|more than once|twice)"


def sparse_cost(shape, rows, cols, values=None):
    rows = np.asarray(rows)
    values = np.ones(len(rows)) if values is None else values
    return gm.SparseCost(shape, rows, np.asarray(cols), np.asarray(values))


# --------------------------------------------------------------------------------------------
# the error classes


def test_error_hierarchy():
    assert gm.InfeasibleError is InfeasibleError
    assert gm.GlobalmatchError is GlobalmatchError
    assert issubclass(InfeasibleError, GlobalmatchError)
    assert issubclass(InfeasibleError, ValueError)
    assert issubclass(GlobalmatchError, Exception)


# --------------------------------------------------------------------------------------------
# non-finite costs


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_nonfinite_dense_cost(bad):
    cost = COST.copy()
    cost[1, 2] = bad
    with pytest.raises(ValueError, match="cost"):
        gm.solve_assignment(cost)
    with pytest.raises(ValueError, match="cost"):
        gm.solve_assignment(cost, support=np.ones((3, 4), dtype=bool))


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_nonfinite_sparse_cost(bad):
    values = np.array([1.0, bad, 2.0])
    m = sp.coo_array((values, ([0, 1, 2], [0, 1, 2])), shape=(3, 3))
    for form in (m, m.tocsr(), m.tocsc(), sp.csr_matrix(m)):
        with pytest.raises(ValueError, match="cost"):
            gm.solve_assignment(form)
    with pytest.raises(ValueError, match=r"cost|values"):
        gm.solve_assignment(sparse_cost((3, 3), [0, 1, 2], [0, 1, 2], values))


def test_costs_whose_total_overflows():
    # every matching of 2 pairs totals +-2e308, which float64 cannot hold
    cost = np.array([[1e308, -1e308], [-1e308, 1e308]])
    with pytest.raises(ValueError, match="cost"):
        gm.solve_assignment(cost)


@pytest.mark.parametrize("scale", [1e300, 1e306, 1e307])
def test_huge_finite_costs_solved_exactly_or_refused(scale):
    # all totals are representable (|total| <= 1.7e308): the answer must be right, or a
    # ValueError naming `cost` must say the costs are too large to solve in float64
    cost = np.array([[8.0, 1.3], [-6.3, -8.4]]) * scale
    try:
        res = gm.solve_assignment(cost)
    except ValueError as e:
        assert "cost" in str(e)
        return
    assert res.pairs.tolist() == [[0, 1], [1, 0]], res.pairs.tolist()
    assert res.cost == pytest.approx(-5.0 * scale, rel=1e-12)
    check_certificate(res, from_dense(cost), constraint="k", maximize=False)


# --------------------------------------------------------------------------------------------
# types and shapes


@pytest.mark.parametrize(
    "cost",
    [
        np.ones((2, 2), dtype=bool),
        np.ones((2, 2), dtype=complex),
        np.array([["a", "b"], ["c", "d"]]),
        np.array([[1.0, 2.0], [3.0, 4.0]], dtype=object),
        [["1", "2"], ["3", "4"]],
        sp.csr_array(np.ones((2, 2), dtype=complex)),
    ],
    ids=["bool", "complex", "str", "object", "list-of-str", "sparse-complex"],
)
def test_cost_of_a_non_real_dtype(cost):
    with pytest.raises(TypeError, match="cost"):
        gm.solve_assignment(cost)


@pytest.mark.parametrize(
    "cost",
    [np.ones(3), np.ones((2, 2, 2)), np.float64(1.0), [[1.0], [2.0, 3.0]]],
    ids=["1-D", "3-D", "0-D", "ragged"],
)
def test_cost_not_2d(cost):
    with pytest.raises(ValueError, match="cost"):
        gm.solve_assignment(cost)


def test_support_shape_mismatch():
    with pytest.raises(ValueError, match="support"):
        gm.solve_assignment(COST, support=np.ones((4, 3), dtype=bool))
    with pytest.raises(ValueError, match="support"):
        gm.solve_assignment(COST, support=np.ones(12, dtype=bool))


@pytest.mark.parametrize(
    "support",
    [
        np.ones((3, 4), dtype=np.int64),
        np.ones((3, 4)),
        np.ones((3, 4)).tolist(),
        np.full((3, 4), "x"),
    ],
    ids=["int", "float", "list", "str"],
)
def test_support_not_boolean(support):
    with pytest.raises(TypeError, match="support"):
        gm.solve_assignment(COST, support=support)


@pytest.mark.parametrize("form", ["csr", "coo", "sparsecost"])
def test_support_with_a_sparse_cost(form):
    inst = from_triples((3, 4), [0, 1], [1, 2], [1.0, 2.0])
    cost, _ = as_input(inst, form)
    with pytest.raises(TypeError, match="support"):
        gm.solve_assignment(cost, support=np.ones((3, 4), dtype=bool))


@pytest.mark.parametrize(
    ("rows", "cols", "values"),
    [
        ([0, 1], [0, 1, 2], [1.0, 2.0, 3.0]),
        ([0, 1, 2], [0, 1], [1.0, 2.0, 3.0]),
        ([0, 1, 2], [0, 1, 2], [1.0, 2.0]),
    ],
    ids=["rows", "cols", "values"],
)
def test_sparse_cost_lengths_differ(rows, cols, values):
    with pytest.raises(ValueError, match=r"rows|cols|values"):
        gm.SparseCost((3, 3), np.array(rows), np.array(cols), np.array(values))


def test_sparse_cost_field_types_and_shapes():
    ok = (np.array([0, 1]), np.array([1, 0]), np.array([1.0, 2.0]))
    with pytest.raises(ValueError, match="rows"):
        gm.SparseCost((2, 2), ok[0].reshape(2, 1), ok[1], ok[2])
    with pytest.raises(ValueError, match="values"):
        gm.SparseCost((2, 2), ok[0], ok[1], np.ones((2, 1)))
    with pytest.raises(TypeError, match="rows"):
        gm.SparseCost((2, 2), np.array([0.5, 1.0]), ok[1], ok[2])
    with pytest.raises(TypeError, match="cols"):
        gm.SparseCost((2, 2), ok[0], np.array(["a", "b"]), ok[2])
    with pytest.raises(TypeError, match="values"):
        gm.SparseCost((2, 2), ok[0], ok[1], np.array([1j, 2j]))
    with pytest.raises(TypeError, match="values"):
        gm.SparseCost((2, 2), ok[0], ok[1], np.array(["a", "b"]))
    for shape in [(2, -1), (-2, 2), (2,), (2, 2, 2)]:
        with pytest.raises(ValueError, match="shape"):
            gm.SparseCost(shape, ok[0], ok[1], ok[2])
    for shape in [(2.5, 2), ("2", 2), None]:
        with pytest.raises((TypeError, ValueError), match="shape"):
            gm.SparseCost(shape, ok[0], ok[1], ok[2])


def test_sparse_cost_converts_dtypes():
    c = gm.SparseCost(
        (np.int32(3), 4),
        np.array([0, 2], dtype=np.int32),
        np.array([3, 1], dtype=np.uint8),
        np.array([1, 2], dtype=np.int16),
    )
    assert c.rows.dtype == np.int64 and c.cols.dtype == np.int64
    assert c.values.dtype == np.float64
    assert c.nnz == 2
    assert tuple(c.shape) == (3, 4)
    m = c.to_scipy()
    assert sp.issparse(m) and m.shape == (3, 4) and m.nnz == 2
    back = gm.SparseCost.from_scipy(m)
    assert np.array_equal(back.values, c.values)
    d = gm.SparseCost.from_dense(COST, support=COST > 5)
    assert d.nnz == 6 and np.all(d.values > 5)


# --------------------------------------------------------------------------------------------
# COO indices out of range or duplicated


@pytest.mark.parametrize(
    ("rows", "cols"),
    [
        ([0, -1], [0, 1]),
        ([0, 3], [0, 1]),
        ([0, 1], [-1, 1]),
        ([0, 1], [0, 4]),
        ([0, 2**40], [0, 1]),
    ],
    ids=["row<0", "row>=n", "col<0", "col>=n", "row-huge"],
)
def test_coo_index_out_of_range(rows, cols):
    with pytest.raises(ValueError, match=r"cost|support|rows|cols"):
        gm.solve_assignment(sparse_cost((3, 4), rows, cols))


def test_duplicated_pairs():
    with pytest.raises(ValueError, match=DUPLICATE):
        gm.solve_assignment(sparse_cost((3, 4), [0, 1, 0], [2, 1, 2]))
    coo = sp.coo_array(([1.0, 2.0, 3.0], ([0, 1, 0], [2, 1, 2])), shape=(3, 4))
    with pytest.raises(ValueError, match=DUPLICATE):
        gm.solve_assignment(coo)
    coo_m = sp.coo_matrix(([1.0, 2.0, 3.0], ([0, 1, 0], [2, 1, 2])), shape=(3, 4))
    with pytest.raises(ValueError, match=DUPLICATE):
        gm.solve_assignment(coo_m)
    # CSR whose row 0 lists column 2 twice (scipy keeps it as given)
    csr = sp.csr_array(
        (np.array([1.0, 3.0, 2.0]), np.array([2, 2, 1]), np.array([0, 2, 3, 3])), shape=(3, 4)
    )
    with pytest.raises(ValueError, match=DUPLICATE):
        gm.solve_assignment(csr)


# --------------------------------------------------------------------------------------------
# k


@pytest.mark.parametrize("k", [-1, 4, 10**30, -(10**30), np.int64(-2)])
def test_k_out_of_range(k):
    with pytest.raises(ValueError, match=r"\bk\b"):
        gm.solve_assignment(COST, k=k)


@pytest.mark.parametrize("k", [1.5, 2.0, "2", [2], np.array([2]), 1j])
def test_k_not_an_integer(k):
    with pytest.raises((TypeError, ValueError), match=r"\bk\b"):
        gm.solve_assignment(COST, k=k)


@pytest.mark.parametrize("k", [True, False, np.bool_(True)])
def test_k_bool(k):
    with pytest.raises(TypeError, match=r"\bk\b"):
        gm.solve_assignment(COST, k=k)


def test_k_numpy_integers_accepted():
    for k in (np.int64(2), np.int32(2), np.uint8(2), 2):
        res = gm.solve_assignment(COST, k=k)
        assert res.k == 2 and isinstance(res.k, int)


@pytest.mark.parametrize("constraint", ["rows", "free"])
def test_k_with_rows_or_free(constraint):
    with pytest.raises(ValueError, match=r"\bk\b"):
        gm.solve_assignment(COST, k=2, constraint=constraint)


@pytest.mark.parametrize("constraint", ["K", "row", "all", "", None, 3])
def test_unknown_constraint(constraint):
    with pytest.raises((ValueError, TypeError), match="constraint") as info:
        gm.solve_assignment(COST, constraint=constraint)
    if isinstance(constraint, str):
        assert info.type is ValueError
        msg = str(info.value)
        assert all(re.search(rf"\b{c}\b", msg) for c in ("k", "rows", "free")), msg


# --------------------------------------------------------------------------------------------
# infeasibility


def test_k_above_the_support_maximum_small_random(rng):
    seen = 0
    for _ in range(60):
        p1, p2 = (int(x) for x in rng.integers(2, 12, size=2))
        inst = random_instance(rng, p1, p2, 0.15)
        top = scipy_max_matching_size(inst)
        if top == min(p1, p2):
            continue
        seen += 1
        cost, kw = as_input(inst, ("dense", "sparsecost", "csr")[seen % 3], rng)
        for k in range(top + 1, min(p1, p2) + 1):
            with pytest.raises(InfeasibleError, match=rf"\b{top}\b") as info:
                gm.solve_assignment(cost, k=k, **kw)
            assert info.value.maximum == top
            assert isinstance(info.value, ValueError)
    assert seen >= 20


def test_k_above_the_maximum_brute_force():
    # rows 0 and 1 only reach column 0, so at most 2 of the 3 rows can be matched
    support = np.array([[1, 0, 0], [1, 0, 0], [0, 1, 1]], dtype=bool)
    inst = from_triples((3, 3), *np.nonzero(support), np.ones(4))
    assert brute_force(inst).max_size == 2
    with pytest.raises(InfeasibleError, match=r"\b2\b") as info:
        gm.solve_assignment(np.ones((3, 3)), k=3, support=support)
    assert info.value.maximum == 2


def test_k_above_the_maximum_band():
    # a band: only the LP knows the maximum (scipy's matcher is not safe on bands)
    i, j = np.meshgrid(np.arange(50), np.arange(50), indexing="ij")
    mask = (np.abs(i - j) <= 2) & (j % 5 != 0)  # every fifth column is missing
    inst = from_triples((50, 50), *np.nonzero(mask), np.ones(int(mask.sum())))
    top = lp_max_matching_size(inst)
    assert top == 40
    with pytest.raises(InfeasibleError, match=r"\b40\b") as info:
        gm.solve_assignment(as_input(inst, "sparsecost")[0], k=41)
    assert info.value.maximum == 40


def test_rows_with_more_rows_than_columns():
    with pytest.raises(ValueError, match="rows"):
        gm.solve_assignment(COST.T, constraint="rows")
    with pytest.raises(ValueError, match="rows"):
        gm.solve_assignment(sp.csr_array(COST.T), constraint="rows")


def test_rows_with_an_isolated_row():
    support = np.ones((4, 5), dtype=bool)
    support[3] = False
    with pytest.raises(InfeasibleError, match=r"(?i)row\D{0,20}\b3\b") as info:
        gm.solve_assignment(np.ones((4, 5)), support=support, constraint="rows")
    assert info.value.maximum == 3


def test_rows_with_a_hall_violation():
    # rows 0 and 1 compete for column 0: one of them is named
    support = np.array([[1, 0, 0, 0], [1, 0, 0, 0], [0, 1, 1, 1]], dtype=bool)
    for form in ("dense", "sparsecost", "csc"):
        inst = from_triples((3, 4), *np.nonzero(support), np.arange(5.0))
        cost, kw = as_input(inst, form)
        with pytest.raises(InfeasibleError, match=r"(?i)row\D{0,20}\b[01]\b") as info:
            gm.solve_assignment(cost, constraint="rows", **kw)
        assert info.value.maximum == 2


# --------------------------------------------------------------------------------------------
# empty shapes


@pytest.mark.parametrize("shape", [(0, 4), (4, 0), (0, 0)])
@pytest.mark.parametrize("form", ["dense", "dense+support", "sparsecost", "csr", "coo"])
@pytest.mark.parametrize("constraint", ["k", "rows", "free"])
def test_empty_shapes(shape, form, constraint):
    if form == "dense":
        cost, kw = np.zeros(shape), {}
    elif form == "dense+support":
        cost, kw = np.zeros(shape), {"support": np.zeros(shape, dtype=bool)}
    elif form == "sparsecost":
        cost, kw = (
            gm.SparseCost(shape, np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros(0)),
            {},
        )
    else:
        cost, kw = getattr(sp, f"{form}_array")(shape), {}
    if constraint == "rows" and shape[0] > shape[1]:
        with pytest.raises(ValueError, match="rows"):
            gm.solve_assignment(cost, constraint=constraint, **kw)
        return
    for k in [None, 0] if constraint == "k" else [None]:
        res = gm.solve_assignment(cost, k=k, constraint=constraint, **kw)
        assert res.k == 0 and res.cost == 0.0 and res.status == "optimal"
        assert res.row_ind.shape == (0,) and res.row_ind.dtype == np.int64
        assert res.col_ind.shape == (0,) and res.col_ind.dtype == np.int64
        assert res.row_dual.shape == (shape[0],) and res.col_dual.shape == (shape[1],)
        assert res.curve is None
        res = gm.solve_assignment(cost, k=k, constraint=constraint, curve=True, **kw)
        assert np.array_equal(res.curve, [0.0]) and res.curve.dtype == np.float64
    if constraint == "k":
        with pytest.raises(ValueError, match=r"\bk\b"):
            gm.solve_assignment(cost, k=1, **kw)


def test_no_support_pairs():
    res = gm.solve_assignment(np.ones((3, 3)), support=np.zeros((3, 3), dtype=bool), curve=True)
    assert res.k == 0 and res.cost == 0.0 and np.array_equal(res.curve, [0.0])
    with pytest.raises(InfeasibleError) as info:
        gm.solve_assignment(np.ones((3, 3)), support=np.zeros((3, 3), dtype=bool), k=1)
    assert info.value.maximum == 0


# --------------------------------------------------------------------------------------------
# a huge sparse problem must stay sparse (run in a child so that max RSS is its own)

HUGE = textwrap.dedent(
    """
    import json, resource, sys, time
    import numpy as np
    import globalmatch as gm

    rng = np.random.default_rng(7)
    n = 10**6
    rows = rng.choice(n, 10, replace=False)
    cols = rng.choice(n, 10, replace=False)
    # ten pairs on 4 distinct rows and 5 distinct columns, so that they compete
    rows = np.repeat(rows[:4], [3, 3, 2, 2])
    cols = np.array([cols[i] for i in (0, 1, 2, 1, 2, 3, 3, 4, 0, 4)])
    values = rng.normal(size=10)
    before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    t0 = time.perf_counter()
    out = {}
    for mode in ("k", "free"):
        res = gm.solve_assignment(gm.SparseCost((n, n), rows, cols, values), constraint=mode)
        out[mode] = [res.row_ind.tolist(), res.col_ind.tolist(), res.cost]
    res = gm.solve_assignment(gm.SparseCost((n, n), rows, cols, values).to_scipy(), k=2)
    out["k2"] = [res.row_ind.tolist(), res.col_ind.tolist(), res.cost]
    elapsed = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    json.dump({"growth_kb": after - before, "elapsed": elapsed, "rows": rows.tolist(),
               "cols": cols.tolist(), "values": values.tolist(), "out": out}, sys.stdout)
    """
)


def test_huge_sparse_problem_stays_sparse():
    proc = subprocess.run([sys.executable, "-c", HUGE], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    data = json.loads(proc.stdout)
    assert data["growth_kb"] < 200 * 1024, data["growth_kb"]
    assert data["elapsed"] < 20.0
    # compress the ten pairs to a tiny instance and brute-force it
    ur, ri = np.unique(data["rows"], return_inverse=True)
    uc, ci = np.unique(data["cols"], return_inverse=True)
    inst = from_triples((ur.size, uc.size), ri, ci, data["values"])
    bf = brute_force(inst)
    for mode, t in (("k", bf.max_size), ("free", bf.free_size()), ("k2", 2)):
        r, c, cost = data["out"][mode]
        assert len(r) == t
        assert cost == pytest.approx(bf.best[t], rel=1e-12, abs=1e-12)
        got = frozenset(zip(np.searchsorted(ur, r).tolist(), np.searchsorted(uc, c).tolist()))
        assert got in bf.optimal[t]
        assert r == sorted(r)


HUGE_SHAPE = textwrap.dedent(
    """
    import sys
    import numpy as np
    import globalmatch as gm

    shape = (int(sys.argv[1]), int(sys.argv[2]))
    try:
        c = gm.SparseCost(shape, np.array([0, 1]), np.array([1, 0]), np.array([1.0, 2.0]))
        gm.solve_assignment(c)
    except (ValueError, TypeError, MemoryError) as e:
        print(type(e).__name__, e)
    else:
        print("solved")
    """
)


@pytest.mark.parametrize("shape", [(2**62, 3), (3, 2**62), (2**70, 3), (2**40, 2**40)])
def test_absurd_shape_does_not_crash(shape):
    # the duals alone would need exabytes: a Python error (or a solve), never an abort
    proc = subprocess.run(
        [sys.executable, "-c", HUGE_SHAPE, str(shape[0]), str(shape[1])],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 0, (proc.returncode, proc.stderr[-2000:])
    assert "PanicException" not in proc.stderr
