"""Quadratic solvers (bnb, ranking, frank_wolfe) and concavification against enumeration."""

from __future__ import annotations

import functools
import itertools

import numpy as np
import pytest
import scipy.sparse as sp

import globalmatch as gm


def block_vertices(blk: gm.Block):
    """Every matching of a block in its family, as lists of its variable indices."""
    pairs = list(zip(blk.rows.tolist(), blk.cols.tolist()))
    out = []
    for r in range(len(pairs) + 1):
        for sub in itertools.combinations(range(len(pairs)), r):
            rows = [pairs[e][0] for e in sub]
            cols = [pairs[e][1] for e in sub]
            if len(set(rows)) == r and len(set(cols)) == r:
                out.append(list(sub))
    size = max(len(v) for v in out)
    if blk.constraint == "k":
        want = size if blk.k is None else blk.k
        return [v for v in out if len(v) == want]
    if blk.constraint == "rows":
        return [v for v in out if len(v) == blk.shape[0]]
    return out


def enumerate_optimum(p: gm.QuadraticProblem):
    best = np.inf
    values = []
    for combo in itertools.product(*(block_vertices(b) for b in p.blocks)):
        x = np.zeros(p.n_vars)
        for off, vs in zip(p.offsets, combo):
            x[np.asarray(vs, dtype=np.int64) + off] = 1.0
        v = p.value(x)
        values.append((v, x))
        best = min(best, v)
    return best, values


def random_problem(rng, n_blocks, coupled=True, families=("k", "rows", "free")):
    blocks = []
    for _ in range(n_blocks):
        fam = families[int(rng.integers(len(families)))]
        n1 = int(rng.integers(1, 4))
        n2 = int(rng.integers(n1 if fam == "rows" else 1, 4))
        mask = rng.random((n1, n2)) < 0.7
        mask[np.arange(n1), rng.permutation(n2)[:n1] if n1 <= n2 else 0] = True
        r, c = np.nonzero(mask)
        k = None
        if fam == "k" and rng.random() < 0.5:
            k = int(rng.integers(0, 2))
        blocks.append(gm.Block((n1, n2), r, c, constraint=fam, k=k))
    n = sum(b.nnz for b in blocks)
    q = rng.integers(-5, 6, size=(n, n)) * (rng.random((n, n)) < 0.4)
    if not coupled:
        offs = np.concatenate([[0], np.cumsum([b.nnz for b in blocks])])
        keep = np.zeros((n, n), dtype=bool)
        for a, b in zip(offs[:-1], offs[1:]):
            keep[a:b, a:b] = True
        q = q * keep
    q = (q + q.T).astype(float)
    c = rng.integers(-5, 6, size=n).astype(float)
    return gm.QuadraticProblem(blocks, sp.coo_array(q), c)


@pytest.mark.parametrize("n_blocks", [1, 2, 3])
@pytest.mark.parametrize("coupled", [True, False])
def test_methods_against_enumeration(rng, n_blocks, coupled):
    for _ in range(12):
        p = random_problem(rng, n_blocks, coupled)
        best, _ = enumerate_optimum(p)
        bnb = gm.solve_quadratic(p, method="bnb", rng=rng)
        rank = gm.solve_quadratic(p, method="ranking", rng=rng)
        fw = gm.solve_quadratic(p, method="frank_wolfe", rng=rng)
        for res in (bnb, rank):
            assert res.status == "optimal" and res.success and res.gap == 0.0
            assert res.objective == pytest.approx(best, abs=1e-9)
        for res in (bnb, rank, fw):
            assert res.lower_bound <= best + 1e-9 <= res.objective + 2e-9
            assert p.value(res.x) == pytest.approx(res.objective, abs=1e-9)
            assert np.array_equal(p.indicator(res.blocks), res.x)
            assert res.root_bound <= best + 1e-9
        # Frank-Wolfe is proven optimal exactly when its root bound meets its objective.
        closed = fw.objective - fw.lower_bound <= 1e-9 * max(1.0, abs(fw.objective))
        assert fw.status == ("optimal" if closed else "heuristic")


def test_each_block_keeps_its_family(rng):
    for _ in range(10):
        p = random_problem(rng, 3)
        res = gm.solve_quadratic(p)
        assert len(res.blocks) == len(p.blocks)
        for blk, pairs in zip(p.blocks, res.blocks):
            assert len(set(pairs[:, 0])) == len(pairs) == len(set(pairs[:, 1]))
            if blk.constraint == "rows":
                assert len(pairs) == blk.shape[0]
            if blk.constraint == "k" and blk.k is not None:
                assert len(pairs) == blk.k


@pytest.mark.parametrize("method", ["diagonal", "eigen"])
def test_concavify(rng, method):
    for _ in range(10):
        p = random_problem(rng, 2)
        cp = gm.concavify(p, method=method)
        _, values = enumerate_optimum(p)
        for v, x in values:
            assert cp.value(x) == pytest.approx(v, abs=1e-9)
        h = cp.hessian().toarray()
        assert np.allclose(h, h.T)
        assert np.linalg.eigvalsh(h).max() < 0
        # Gradient against finite differences at an interior point.
        z = rng.random(p.n_vars)
        g = cp.gradient(z)
        e = np.eye(p.n_vars)[0] * 1e-6
        assert g[0] == pytest.approx((cp.value(z + e) - cp.value(z - e)) / 2e-6, rel=1e-5, abs=1e-5)


def test_eigen_is_uniform_and_not_larger(rng):
    p = random_problem(rng, 2)
    d = gm.concavify(p, method="diagonal")
    e = gm.concavify(p, method="eigen")
    assert np.ptp(e.eps) == 0
    assert e.eps[0] <= d.eps.max() + 1e-9
    assert repr(e).startswith("ConcaveProblem(method='eigen'")


def planted_qap(rng, n):
    pts = rng.random((n, 2))
    a = np.linalg.norm(pts[:, None] - pts[None], axis=2)
    perm = rng.permutation(n)
    inv = np.argsort(perm)
    b = a[np.ix_(inv, inv)] + 0.01 * rng.random((n, n))
    return gm.QuadraticProblem.from_qap(-a, b + b.T), perm


def test_qap_planted(rng):
    p, _ = planted_qap(rng, 7)
    exact = gm.solve_quadratic(p)
    assert exact.status == "optimal" and exact.success and exact.gap == 0


def hard_qap() -> gm.QuadraticProblem:
    """A random 7-point QAP whose root bound (without reformulation) leaves a gap: the exact
    search needs many nodes, so every limit below is provably reached first."""
    rng = np.random.default_rng(5)
    a = rng.integers(0, 10, size=(7, 7)).astype(float)
    b = rng.integers(0, 10, size=(7, 7)).astype(float)
    return gm.QuadraticProblem.from_qap(a, b)


@pytest.mark.parametrize(
    ("options", "status"),
    [
        ({"node_limit": 1}, "node_limit"),
        ({"time_limit": 1e-9}, "time_limit"),
        ({"method": "ranking", "node_limit": 2}, "node_limit"),
    ],
)
def test_limits_are_reached_and_reported(options, status):
    p = hard_qap()  # the general branch-and-bound (the dense QAP solver has its own test)
    kw = {"reformulate": False, "structured": False}
    exact = gm.solve_quadratic(p, method=options.get("method", "bnb"), **kw)
    searched = exact.nit if options.get("method") == "ranking" else exact.nodes
    assert exact.status == "optimal" and searched > 2  # the limits below cut it short
    limited = gm.solve_quadratic(p, n_starts=1, **kw, **options)
    assert limited.status == status and not limited.success and limited.gap > 0
    assert limited.lower_bound <= exact.objective + 1e-9 <= limited.objective + 2e-9
    assert "limit reached" in limited.message


def test_same_input_same_output(rng):
    p, _ = planted_qap(rng, 6)
    a = gm.solve_quadratic(p, method="frank_wolfe", rng=3)
    b = gm.solve_quadratic(p, method="frank_wolfe", rng=3)
    np.testing.assert_array_equal(a.x, b.x)
    assert repr(a).startswith("QuadraticResult(objective=")


def test_from_qap_objective(rng):
    a = rng.integers(0, 5, size=(4, 4)).astype(float)
    b = rng.integers(0, 5, size=(4, 4)).astype(float)
    p = gm.QuadraticProblem.from_qap(a, b)
    for perm in itertools.permutations(range(4)):
        x = p.indicator([np.column_stack([np.arange(4), perm])])
        assert p.value(x) == pytest.approx(np.sum(a * b[np.ix_(perm, perm)]))


def test_ctrl_c_interrupts_with_the_incumbent():
    import os
    import signal
    import threading

    # A random dense QAP of 30 facilities: no machine proves it optimal (the tree has 30!
    # leaves and Gilmore-Lawler bounds leave a wide gap), so the interrupt always comes first.
    rng = np.random.default_rng(7)
    a = rng.integers(0, 10, size=(30, 30)).astype(float)
    b = rng.integers(0, 10, size=(30, 30)).astype(float)
    p = gm.QuadraticProblem.from_qap(a + a.T, b + b.T)
    timer = threading.Timer(0.5, os.kill, (os.getpid(), signal.SIGINT))
    timer.start()
    try:
        res = gm.solve_quadratic(p)
    finally:
        timer.cancel()
    assert res.status == "interrupted" and not res.success
    perm = res.pairs[:, 1]
    assert sorted(perm.tolist()) == list(range(30))  # the incumbent: a full permutation
    assert res.objective == pytest.approx(float(np.sum((a + a.T) * (b + b.T)[np.ix_(perm, perm)])))
    assert res.lower_bound <= res.objective and res.time < 30


def test_minimize_c2_on_a_quadratic_matches_enumeration(rng):
    for _ in range(8):
        p = random_problem(rng, 2)
        best, _ = enumerate_optimum(p)
        q = p.Q.toarray()
        lin = np.asarray(p.c)

        def fun(x, q=q, c=lin):
            return float(x @ q @ x + c @ x), 2 * q @ x + c

        bound = 2 * max(0.0, float(np.linalg.eigvalsh(q).max()))
        seed = int(rng.integers(1 << 31))
        run = functools.partial(gm.minimize_c2, fun, p.blocks, hessian_bound=bound, n_starts=30)
        res = run(rng=seed)
        assert res.objective >= best - 1e-9
        assert p.value(res.x) == pytest.approx(res.objective, abs=1e-9)
        assert res.status == "heuristic" and res.lower_bound == -np.inf
        # The same search with a bound it meets is proven; with one below the optimum, not.
        met = run(rng=seed, lower_bound=res.objective)
        assert met.status == "optimal" and met.objective == res.objective
        below = run(rng=seed, lower_bound=best - 1.0)
        assert below.status == "heuristic" and below.lower_bound == best - 1.0


def test_minimize_c2_non_quadratic(rng):
    # A robust (concave) cost on matched coordinates: log(1 + d_v q_v) summed, plus a coupling.
    a, b = rng.random(4), rng.random(4)
    blk = gm.Block.full(4, 4, constraint="rows")
    d = (a[blk.rows] - b[blk.cols]) ** 2

    def fun(q):
        return float(np.sum(np.log1p(d * q))), d / (1 + d * q)

    res = gm.minimize_c2(fun, [blk], hessian_bound=0.0, n_starts=20)
    values = [
        np.sum(np.log1p(d[np.arange(4) * 4 + np.asarray(perm)]))
        for perm in itertools.permutations(range(4))
    ]
    assert res.objective >= min(values) - 1e-12
    assert res.pairs.shape == (4, 2) and res.blocks[0].shape == (4, 2)


def test_minimize_c2_errors():
    blk = gm.Block.full(2, 2, constraint="rows")
    with pytest.raises(TypeError, match="`fun` must be callable"):
        gm.minimize_c2(3, [blk], hessian_bound=1.0)
    with pytest.raises(ValueError, match="`hessian_bound` must be a finite number >= 0"):
        gm.minimize_c2(lambda q: (0.0, q), [blk], hessian_bound=-1.0)
    with pytest.raises(ValueError, match="`fun` must return a gradient of length 4, got 3"):
        gm.minimize_c2(lambda q: (0.0, np.zeros(3)), [blk], hessian_bound=1.0)
    with pytest.raises(ValueError, match="`fun` must return a finite value"):
        gm.minimize_c2(lambda q: (np.nan, q), [blk], hessian_bound=1.0)
    with pytest.raises(ValueError, match="`lower_bound` must be finite, got nan"):
        gm.minimize_c2(lambda q: (0.0, q), [blk], hessian_bound=1.0, lower_bound=np.nan)
    with pytest.raises(TypeError, match="`lower_bound` must be a real number, got str"):
        gm.minimize_c2(lambda q: (0.0, q), [blk], hessian_bound=1.0, lower_bound="0")

    def boom(q):
        raise ZeroDivisionError("inside fun")

    with pytest.raises(ZeroDivisionError, match="inside fun"):
        gm.minimize_c2(boom, [blk], hessian_bound=1.0)


def test_save_and_load_round_trip(rng, tmp_path):
    p = random_problem(rng, 3)
    path = tmp_path / "p.npz"
    p.save(path)
    q = gm.QuadraticProblem.load(path)
    assert [b.shape for b in q.blocks] == [b.shape for b in p.blocks]
    assert [(b.constraint, b.k) for b in q.blocks] == [(b.constraint, b.k) for b in p.blocks]
    np.testing.assert_array_equal(q.Q.toarray(), p.Q.toarray())
    np.testing.assert_array_equal(q.c, p.c)
    assert gm.solve_quadratic(q).objective == gm.solve_quadratic(p).objective


def test_load_errors(tmp_path):
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"not a zip")
    with pytest.raises(ValueError, match="is not a globalmatch problem file"):
        gm.QuadraticProblem.load(bad)
    other = tmp_path / "other.npz"
    np.savez(other, x=np.zeros(2))
    with pytest.raises(ValueError, match="is not a globalmatch problem file of format 1"):
        gm.QuadraticProblem.load(other)
