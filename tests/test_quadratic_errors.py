"""Bad input to the quadratic API: one test per message."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

import globalmatch as gm


def blk(**kw):
    return gm.Block.full(2, 2, constraint="rows", **kw)


def test_q_nan():
    q = np.zeros((4, 4))
    q[1, 2] = q[2, 1] = np.nan
    with pytest.raises(ValueError, match=r"`Q` must be finite, got nan at \(1, 2\)"):
        gm.QuadraticProblem([blk()], q)


def test_q_shape():
    with pytest.raises(ValueError, match=r"`Q` must have shape \(4, 4\) \(one row and column"):
        gm.QuadraticProblem([blk()], np.zeros((3, 3)))


def test_q_not_2d():
    with pytest.raises(ValueError, match="`Q` must be 2-D"):
        gm.QuadraticProblem([blk()], np.zeros(16))


def test_q_dtype():
    with pytest.raises(TypeError, match="`Q` must hold real numbers"):
        gm.QuadraticProblem([blk()], np.zeros((4, 4), dtype=complex))


def test_q_not_symmetric_and_the_convention():
    q = np.zeros((4, 4))
    q[0, 3] = 2.0
    with pytest.raises(ValueError, match=r"`Q` must be symmetric: Q\[0, 3\] = 2.0 but Q\[3, 0\]"):
        gm.QuadraticProblem([blk()], q)
    p = gm.QuadraticProblem([blk()], q, symmetrize=True)
    x = np.array([1.0, 0, 0, 1])
    assert p.value(x) == x @ q @ x == 2.0
    assert np.allclose(p.Q.toarray(), (q + q.T) / 2)


def test_c_length():
    with pytest.raises(ValueError, match=r"`c` must have one value per support pair"):
        gm.QuadraticProblem([blk()], sp.coo_array((4, 4)), c=np.zeros(3))


def test_c_nan():
    with pytest.raises(ValueError, match="`c` must be finite, got nan at entry 1"):
        gm.QuadraticProblem([blk()], sp.coo_array((4, 4)), c=[0, np.nan, 0, 0])


def test_infeasible_block():
    ok = blk()
    bad = gm.Block((2, 2), rows=[0, 1], cols=[0, 0], constraint="rows")
    with pytest.raises(gm.InfeasibleError, match=r"`blocks\[1\]`: the support cannot") as exc:
        gm.QuadraticProblem([ok, bad], sp.coo_array((6, 6)))
    assert exc.value.maximum == 1
    with pytest.raises(gm.InfeasibleError, match=r"`blocks\[0\]`"):
        gm.QuadraticProblem([gm.Block((2, 2), [0, 1], [0, 0], k=2)], sp.coo_array((2, 2)))


def test_blocks_type():
    with pytest.raises(TypeError, match="`blocks` must be a sequence of Block"):
        gm.QuadraticProblem(blk(), np.zeros((4, 4)))
    with pytest.raises(TypeError, match=r"`blocks\[0\]` must be a Block, got tuple"):
        gm.QuadraticProblem([((2, 2), [0], [0])], np.zeros((1, 1)))
    with pytest.raises(ValueError, match="`blocks` must hold at least one Block"):
        gm.QuadraticProblem([], np.zeros((0, 0)))


def test_block_duplicates_and_ranges():
    with pytest.raises(ValueError, match=r"must be unique pairs, got \(0, 1\) more than once"):
        gm.Block((2, 2), rows=[0, 0], cols=[1, 1])
    with pytest.raises(ValueError, match=r"`cols` must lie in \[0, 2\)"):
        gm.Block((2, 2), rows=[0], cols=[2])
    with pytest.raises(ValueError, match="`k` must satisfy 0 <= k <= min"):
        gm.Block((2, 2), rows=[0], cols=[1], k=3)
    with pytest.raises(ValueError, match="constraint='rows' matches every row"):
        gm.Block((3, 2), rows=[0], cols=[1], constraint="rows")


def test_solve_options():
    p = gm.QuadraticProblem([blk()], np.zeros((4, 4)))
    with pytest.raises(ValueError, match="`method` must be one of 'bnb', 'ranking', 'frank_wolfe'"):
        gm.solve_quadratic(p, method="simplex")
    with pytest.raises(ValueError, match="`time_limit` must be a finite number > 0"):
        gm.solve_quadratic(p, time_limit=-1)
    with pytest.raises(ValueError, match="`node_limit` must be >= 1"):
        gm.solve_quadratic(p, node_limit=0)
    with pytest.raises(ValueError, match="`n_starts` must be >= 1"):
        gm.solve_quadratic(p, n_starts=0)
    with pytest.raises(ValueError, match=r"`eps` must have one value per support pair"):
        gm.solve_quadratic(p, eps=np.ones(3))
    with pytest.raises(TypeError, match="`problem` must be a QuadraticProblem"):
        gm.solve_quadratic(np.zeros((4, 4)))
    with pytest.raises(TypeError, match="`local_search` must be a bool"):
        gm.solve_quadratic(p, local_search=1)


def test_concavify_method():
    p = gm.QuadraticProblem([blk()], np.zeros((4, 4)))
    with pytest.raises(ValueError, match="`method` must be one of 'diagonal', 'eigen'"):
        gm.concavify(p, method="gershgorin")
    with pytest.raises(TypeError, match="`problem` must be a QuadraticProblem"):
        gm.concavify(None)


def test_indicator_errors():
    p = gm.QuadraticProblem([gm.Block((2, 2), [0, 1], [0, 1])], np.zeros((2, 2)))
    with pytest.raises(ValueError, match=r"`matchings\[0\]` has the pair \(0, 1\), not in"):
        p.indicator([[[0, 1]]])
    with pytest.raises(ValueError, match="`matchings` must hold one matching per block"):
        p.indicator([])
    with pytest.raises(ValueError, match=r"`q` must have shape \(2,\)"):
        p.value([1.0])


def test_from_qap_shapes():
    with pytest.raises(ValueError, match="`A` and `B` must be square of the same size"):
        gm.QuadraticProblem.from_qap(np.zeros((2, 2)), np.zeros((3, 3)))


def test_limits_are_outcomes_not_errors():
    rng = np.random.default_rng(1)
    a = rng.integers(0, 9, size=(8, 8)).astype(float)
    b = rng.integers(0, 9, size=(8, 8)).astype(float)
    p = gm.QuadraticProblem.from_qap(a + a.T, b + b.T)
    exact = gm.solve_quadratic(p)
    assert exact.status == "optimal" and exact.nodes > 2  # two nodes cannot prove it
    res = gm.solve_quadratic(p, node_limit=2, n_starts=1, local_search=False)
    assert res.status == "node_limit" and not res.success and res.gap > 0
    assert np.isfinite(res.lower_bound) and res.lower_bound <= exact.objective + 1e-9
    assert exact.objective <= res.objective + 1e-9
    assert "lower bound" in res.message
