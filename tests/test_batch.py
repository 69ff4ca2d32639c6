"""solve_assignment_batch: identical to one-by-one solves, checked against brute force too."""

from __future__ import annotations

import numpy as np
import pytest

import globalmatch as gm
from _oracles import brute_force, from_triples, random_instance


def _fields(r):
    return (
        r.row_ind.tolist(),
        r.col_ind.tolist(),
        r.cost,
        r.k_dual,
        r.row_dual.tolist(),
        r.col_dual.tolist(),
        None if r.curve is None else r.curve.tolist(),
        r.nit,
    )


@pytest.mark.parametrize("constraint", ["k", "rows", "free"])
@pytest.mark.parametrize("maximize", [False, True])
def test_batch_equals_one_by_one_on_a_shared_sparse_support(rng, constraint, maximize):
    inst = random_instance(rng, 9, 12, 0.4, plant_rows=True, integer=True, low=-4, high=4)
    order = rng.permutation(inst.nnz)  # unsorted support: the batch sorts it
    rows, cols = inst.rows[order], inst.cols[order]
    costs = rng.integers(-4, 5, size=(20, inst.nnz)).astype(float)  # many ties
    k = 6 if constraint == "k" else None
    for n_threads in (1, 2, None):
        got = gm.solve_assignment_batch(
            costs,
            support=(rows, cols),
            shape=inst.shape,
            k=k,
            constraint=constraint,
            maximize=maximize,
            curve=True,
            n_threads=n_threads,
        )
        assert len(got) == 20
        for b, res in enumerate(got):
            one = gm.solve_assignment(
                gm.SparseCost(inst.shape, rows, cols, costs[b]),
                k=k,
                constraint=constraint,
                maximize=maximize,
                curve=True,
            )
            assert _fields(res) == _fields(one)


def test_batch_dense_and_masked_against_brute_force(rng):
    costs = rng.normal(size=(6, 4, 5))
    mask = rng.random((4, 5)) < 0.7
    mask[np.arange(4), np.arange(4)] = True
    for support in (None, mask):
        got = gm.solve_assignment_batch(costs, support=support, k=3)
        for b, res in enumerate(got):
            m = np.ones((4, 5), bool) if support is None else mask
            r, c = np.nonzero(m)
            bf = brute_force(from_triples((4, 5), r, c, costs[b][r, c]))
            assert res.k == 3
            assert np.isclose(res.cost, bf.best[3])
            assert frozenset(map(tuple, res.pairs.tolist())) in bf.optimal[3]
            # Cells outside the mask are never used.
            assert m[res.row_ind, res.col_ind].all()


def test_batch_ignores_cells_outside_the_mask():
    costs = np.array([[[0.0, np.nan], [np.inf, 0.0]]])
    res = gm.solve_assignment_batch(costs, support=np.eye(2, dtype=bool), k=2)[0]
    assert res.pairs.tolist() == [[0, 0], [1, 1]]


def test_batch_empty_batch_and_empty_shape():
    assert gm.solve_assignment_batch(np.zeros((0, 3, 3))) == []
    out = gm.solve_assignment_batch(np.zeros((2, 0, 3)))
    assert [r.k for r in out] == [0, 0]


def test_batch_error_nonfinite_names_the_problem():
    costs = np.zeros((3, 2, 2))
    costs[2, 1, 0] = np.nan
    with pytest.raises(ValueError, match=r"`cost` of problem 2 must be finite.*row 1, col 0"):
        gm.solve_assignment_batch(costs)


def test_batch_error_infeasible():
    mask = np.array([[True, False], [True, False]])
    with pytest.raises(gm.InfeasibleError) as info:
        gm.solve_assignment_batch(np.zeros((2, 2, 2)), support=mask, k=2)
    assert info.value.maximum == 1


@pytest.mark.parametrize(
    ("kwargs", "exc", "match"),
    [
        ({"costs": np.zeros(3)}, ValueError, r"`costs` must be 3-D .* got shape \(3,\)"),
        ({"costs": np.zeros((2, 3))}, TypeError, r"pass `support=\(rows, cols\)` and `shape"),
        ({"costs": np.zeros((1, 2, 2)), "shape": (2, 2)}, TypeError, r"`shape` is only used"),
        (
            {"costs": np.zeros((1, 2)), "shape": (2, 2), "support": np.ones((2, 2), bool)},
            TypeError,
            r"`support` must be a pair \(rows, cols\)",
        ),
        (
            {"costs": np.zeros((1, 2)), "shape": (2, 2), "support": ([0, 1], [0, 1], [0])},
            ValueError,
            r"`support` must be a pair \(rows, cols\), got 3",
        ),
        (
            {"costs": np.zeros((1, 2)), "shape": (2, 2), "support": ([0, 1], [0])},
            ValueError,
            r"rows and cols must have equal lengths",
        ),
        (
            {"costs": np.zeros((1, 3)), "shape": (2, 2), "support": ([0, 1], [0, 1])},
            ValueError,
            r"`costs` must have shape \(n_problems, 2\)",
        ),
        (
            {"costs": np.zeros((1, 2)), "shape": (2, 2), "support": ([0, 2], [0, 1])},
            ValueError,
            r"`support` row index 2 is out of range for 2 rows",
        ),
        (
            {"costs": np.zeros((1, 2)), "shape": (2, 2), "support": ([0, 0], [1, 1])},
            ValueError,
            r"pair \(row 0, col 1\) more than once",
        ),
        (
            {"costs": np.zeros((1, 2)), "shape": (2, 2), "support": ([0, 1], [0, 5])},
            ValueError,
            r"out of range for 2 columns",
        ),
        ({"costs": np.zeros((1, 2, 2), dtype=complex)}, TypeError, r"`costs` must hold real"),
        ({"costs": np.zeros((1, 2, 2)), "n_threads": 0}, ValueError, r"`n_threads` must be >= 1"),
        ({"costs": np.zeros((1, 2, 2)), "n_threads": 1.5}, TypeError, r"`n_threads` must be a"),
        ({"costs": np.zeros((1, 2, 2)), "k": 3}, ValueError, r"`k` must satisfy"),
        ({"costs": np.zeros((1, 3, 2)), "constraint": "rows"}, ValueError, r"n_rows <= n_cols"),
        (
            {"costs": np.zeros((1, 2, 2)), "support": np.ones((2, 3), bool)},
            ValueError,
            r"`support` must have the shape of `cost`",
        ),
    ],
)
def test_batch_errors(kwargs, exc, match):
    costs = kwargs.pop("costs")
    with pytest.raises(exc, match=match):
        gm.solve_assignment_batch(costs, **kwargs)


def test_each_result_reports_its_own_solve_time():
    """With one thread the problems run one after another inside the call: their own times
    add up to at most the call's wall time (a batch time per result would add up to B times
    it)."""
    import time

    costs = np.random.default_rng(3).random((6, 40, 40))
    tic = time.perf_counter()
    results = gm.solve_assignment_batch(costs, n_threads=1)
    wall = time.perf_counter() - tic
    times = [r.time for r in results]
    assert all(isinstance(t, float) and np.isfinite(t) and t > 0 for t in times)
    assert sum(times) <= wall
