"""globalmatch.compat against the originals (scipy, lap) on random instances, and the edges
their own suites (test_compat_scipy.py, test_compat_lap.py) do not reach."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.optimize

from globalmatch import compat

lap = pytest.importorskip("lap")


def _random_costs(rng, shape, forbid=0.0):
    cost = rng.random(shape)
    if forbid:
        cost[rng.random(shape) < forbid] = np.inf
    return cost


# --------------------------------------------------------------------------------------------
# linear_sum_assignment


@pytest.mark.parametrize("shape", [(1, 1), (7, 7), (5, 9), (9, 5), (30, 30), (40, 25)])
@pytest.mark.parametrize("maximize", [False, True])
def test_lsa_equals_scipy_on_random_costs(rng, shape, maximize):
    # Random real costs have one optimum, so the indices must agree, not only the cost.
    for _ in range(5):
        cost = _random_costs(rng, shape)
        if maximize:
            cost = -cost
        ours = compat.linear_sum_assignment(cost, maximize=maximize)
        theirs = scipy.optimize.linear_sum_assignment(cost, maximize=maximize)
        np.testing.assert_array_equal(ours[0], theirs[0])
        np.testing.assert_array_equal(ours[1], theirs[1])
        assert ours[0].dtype == ours[1].dtype == np.int64


@pytest.mark.parametrize("shape", [(12, 12), (8, 15), (15, 8)])
def test_lsa_forbidden_pairs_equal_scipy(rng, shape):
    for maximize in (False, True):
        for _ in range(10):
            cost = _random_costs(rng, shape, forbid=0.4)
            if maximize:
                cost = -cost
            try:
                theirs = scipy.optimize.linear_sum_assignment(cost, maximize=maximize)
            except ValueError as exc:
                with pytest.raises(ValueError, match=str(exc)):
                    compat.linear_sum_assignment(cost, maximize=maximize)
                continue
            ours = compat.linear_sum_assignment(cost, maximize=maximize)
            np.testing.assert_array_equal(ours[1], theirs[1])
            np.testing.assert_array_equal(ours[0], theirs[0])


def test_lsa_wrong_infinity_when_maximising():
    cost = np.ones((3, 3))
    cost[1, 2] = np.inf
    with pytest.raises(ValueError, match=r"^matrix contains invalid numeric entries$"):
        compat.linear_sum_assignment(cost, maximize=True)


def test_lsa_infeasible_tall_matrix():
    cost = np.full((4, 2), np.inf)
    cost[0, 0] = 1.0
    with pytest.raises(ValueError, match=r"^cost matrix is infeasible$") as info:
        compat.linear_sum_assignment(cost)
    assert type(info.value) is ValueError  # scipy's type exactly; the cause says more
    assert info.value.__cause__.maximum == 1


def test_lsa_non_2d_message():
    with pytest.raises(ValueError, match=r"^expected a matrix \(2-D array\), got a 3 array$"):
        compat.linear_sum_assignment(np.zeros((2, 2, 2)))


def test_lsa_complex_refused_like_scipy():
    with pytest.raises(TypeError, match="Cannot cast array data from dtype"):
        compat.linear_sum_assignment(np.ones((2, 2), dtype=complex))


def test_lsa_does_not_modify_its_input():
    cost = np.array([[1.0, np.inf], [2.0, 3.0]])
    before = cost.copy()
    compat.linear_sum_assignment(cost)
    np.testing.assert_array_equal(cost, before)


@pytest.mark.parametrize("shape", [(0, 0), (0, 4), (3, 0)])
def test_lsa_empty(shape):
    rows, cols = compat.linear_sum_assignment(np.zeros(shape))
    assert rows.shape == cols.shape == (0,)
    assert rows.dtype == cols.dtype == np.int64


# --------------------------------------------------------------------------------------------
# lapjv


def _assert_same_lap(ours, theirs):
    assert len(ours) == len(theirs)
    if len(ours) == 3:
        assert ours[0] == pytest.approx(theirs[0], rel=1e-12)
    np.testing.assert_array_equal(ours[-2], theirs[-2])
    np.testing.assert_array_equal(ours[-1], theirs[-1])
    assert ours[-2].dtype == ours[-1].dtype == np.int32


@pytest.mark.parametrize("n", [1, 2, 10, 65, 120])
def test_lapjv_square_equals_lap(rng, n):
    for _ in range(3):
        cost = _random_costs(rng, (n, n))
        _assert_same_lap(compat.lapjv(cost), lap.lapjv(cost))
        _assert_same_lap(compat.lapjv(cost, return_cost=False), lap.lapjv(cost, return_cost=False))


@pytest.mark.parametrize("shape", [(6, 11), (11, 6), (50, 80), (80, 50)])
def test_lapjv_extend_cost_equals_lap(rng, shape):
    for _ in range(3):
        cost = _random_costs(rng, shape)
        _assert_same_lap(compat.lapjv(cost, extend_cost=True), lap.lapjv(cost, extend_cost=True))


@pytest.mark.parametrize("shape", [(9, 9), (20, 35), (35, 20), (200, 200)])
@pytest.mark.parametrize("limit", [0.05, 0.3, 0.9])
def test_lapjv_cost_limit_equals_lap(rng, shape, limit):
    # The gated association of trackers: lapjv(cost, extend_cost=True, cost_limit=t).
    cost = _random_costs(rng, shape)
    cost[rng.random(shape) < 0.5] = np.inf  # gated out
    ours = compat.lapjv(cost, extend_cost=True, cost_limit=limit)
    theirs = lap.lapjv(cost, extend_cost=True, cost_limit=limit)
    _assert_same_lap(ours, theirs)
    matched = ours[1] >= 0
    assert np.all(cost[matched, ours[1][matched]] < limit)


def test_lapjv_cost_limit_is_the_free_problem_shifted(rng):
    import globalmatch as gm

    cost = rng.random((30, 40))
    opt, x, _ = compat.lapjv(cost, extend_cost=True, cost_limit=0.4)
    res = gm.solve_assignment(cost - 0.4, constraint="free", curve=False)
    assert opt == pytest.approx(res.cost + 0.4 * res.k)
    np.testing.assert_array_equal(np.flatnonzero(x >= 0), res.row_ind)


def test_lapjv_pair_at_the_limit_is_not_taken():
    # lap's padded matrix makes it a tie; the facade leaves the pair out (documented).
    opt, x, y = compat.lapjv(np.array([[1.0, 2.0], [3.0, 4.0]]), cost_limit=1.0)
    assert opt == 0.0
    assert x.tolist() == [-1, -1]
    assert y.tolist() == [-1, -1]


def test_lapjv_non_square_message():
    with pytest.raises(ValueError, match=r"^Square cost array expected\. If cost is intentionally"):
        compat.lapjv(np.zeros((2, 3)), cost_limit=1.0)


@pytest.mark.parametrize("bad", [np.nan, -np.inf])
def test_lapjv_refuses_nan_and_minus_inf(bad):
    cost = np.ones((3, 3))
    cost[0, 1] = bad
    with pytest.raises(ValueError, match="NaN"):
        compat.lapjv(cost)


@pytest.mark.parametrize("limit", [0.5, 2.0])  # the sparse and the dense gated path
def test_lapjv_cost_limit_refuses_nan(limit):
    cost = np.full((4, 4), 0.9)
    cost[2, 1] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        compat.lapjv(cost, cost_limit=limit)


@pytest.mark.parametrize("limit", [0.5, 2.0])
def test_lapjv_cost_limit_dense_and_sparse_paths_equal_lap(rng, limit):
    cost = rng.random((40, 30))
    cost[rng.random(cost.shape) < 0.2] = np.inf
    _assert_same_lap(
        compat.lapjv(cost, extend_cost=True, cost_limit=limit),
        lap.lapjv(cost, extend_cost=True, cost_limit=limit),
    )


def test_lapjv_infeasible_is_infinite_like_lap():
    cost = np.full((3, 3), np.inf)
    cost[0, :] = [1.0, 2.0, 3.0]
    cost[1, 0] = 1.0
    opt, x, y = compat.lapjv(cost)
    assert opt == lap.lapjv(cost)[0] == np.inf
    assert sorted(x.tolist()) == [0, 1, 2]
    np.testing.assert_array_equal(y[x], np.arange(3))


@pytest.mark.parametrize(("shape", "kwargs"), [((0, 0), {}), ((0, 3), {"extend_cost": True})])
def test_lapjv_empty(shape, kwargs):
    opt, x, y = compat.lapjv(np.zeros(shape), **kwargs)
    assert opt == 0.0
    assert x.shape == (shape[0],)
    assert y.tolist() == [-1] * shape[1]


# --------------------------------------------------------------------------------------------
# lapmod


def _random_csr(rng, n, per_row):
    perm = rng.permutation(n)  # a perfect matching exists
    cols = [np.unique(np.r_[perm[i], rng.choice(n, per_row - 1)]) for i in range(n)]
    indptr = np.r_[0, np.cumsum([len(c) for c in cols])]
    indices = np.concatenate(cols)
    values = rng.random(indices.shape[0])
    return indptr, indices, values


@pytest.mark.parametrize("n", [5, 40, 300])
def test_lapmod_equals_lap(rng, n):
    indptr, indices, values = _random_csr(rng, n, per_row=min(n, 6))
    ours = compat.lapmod(n, values, indptr, indices)
    theirs = lap.lapmod(n, values, indptr, indices)
    _assert_same_lap(ours, theirs)


def test_lapmod_takes_costs_lap_refuses(rng):
    n = 30
    indptr, indices, values = _random_csr(rng, n, per_row=5)
    shifted = values * 3e6 - 1e6  # negative and >= lap's LARGE
    opt, x, _ = compat.lapmod(n, shifted, indptr, indices)
    dense = np.full((n, n), np.inf)
    dense[np.repeat(np.arange(n), np.diff(indptr)), indices] = shifted
    rows, cols = scipy.optimize.linear_sum_assignment(dense)
    assert opt == pytest.approx(dense[rows, cols].sum())
    np.testing.assert_array_equal(x, cols)


def test_lapmod_stays_sparse():
    # 300,000 rows: a dense matrix would need 720 GB.
    n = 300_000
    rng = np.random.default_rng(0)
    indptr = np.arange(0, 2 * n + 1, 2)
    indices = np.stack([np.arange(n), (np.arange(n) + 1) % n], axis=1).ravel()
    values = rng.random(2 * n)
    opt, x, y = compat.lapmod(n, values, indptr, indices)
    assert np.array_equal(y[x], np.arange(n))
    assert np.isfinite(opt)


def test_lapmod_infeasible_is_infinite():
    # Rows 1 and 2 share their only column.
    indptr = np.array([0, 2, 3, 4])
    indices = np.array([0, 1, 2, 2])
    opt, x, _ = compat.lapmod(3, np.array([1.0, 1.0, 1.0, 1.0]), indptr, indices)
    assert opt == np.inf
    assert sorted(x.tolist()) == [0, 1, 2]


@pytest.mark.parametrize(
    ("n", "cc", "ii", "kk", "message"),
    [
        (0, [], [0], [], "^Cost matrix has zero rows.$"),
        (2, [], [0, 0, 0], [], "^Cost matrix has zero columns.$"),
        (1, [np.inf], [0, 1], [0], "^Cost matrix values must be less than 1000000$"),
        (1, [np.nan], [0, 1], [0], "NaN"),
        (2, [1.0, 2.0], [0, 2], [0, 1], "row starts"),
        (2, [1.0, 2.0], [0, 1, 3], [0, 1], "must start at 0 and end at len"),
    ],
)
def test_lapmod_errors(n, cc, ii, kk, message):
    with pytest.raises(ValueError, match=message):
        compat.lapmod(n, np.array(cc, dtype=float), np.array(ii), np.array(kk))
