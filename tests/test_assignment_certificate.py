"""The LP certificate of every result, checked from the input costs alone.

A feasible dual whose objective equals the primal cost proves optimality by weak duality, so
these tests are an oracle of their own: they need no reference solver.
"""

from __future__ import annotations

import numpy as np
import pytest

import globalmatch as gm
from _oracles import (
    ALL_FORMS,
    as_input,
    check_certificate,
    check_matching,
    from_dense,
    from_triples,
    lp_optimum,
    random_instance,
)

SHAPES = [(6, 9), (15, 20), (35, 28)]


def make(rng, shape, constraint):
    p1, p2 = shape
    if constraint == "rows" and p1 > p2:
        p1, p2 = p2, p1
    # costs of both signs and explicit zeros, on a sparse random support
    return random_instance(
        rng, p1, p2, 0.3, low=-5, high=9, plant_rows=constraint == "rows", zero_fraction=0.15
    )


@pytest.mark.parametrize("form", ALL_FORMS)
@pytest.mark.parametrize("maximize", [False, True])
@pytest.mark.parametrize("constraint", ["k", "rows", "free"])
@pytest.mark.parametrize("shape", SHAPES)
def test_certificate(shape, constraint, maximize, form, rng):
    inst = make(rng, shape, constraint)
    cost, kw = as_input(inst, form, rng)
    res = gm.solve_assignment(cost, constraint=constraint, maximize=maximize, **kw)
    check_matching(res, inst, constraint=constraint, maximize=maximize)
    check_certificate(res, inst, constraint=constraint, maximize=maximize)
    if constraint == "free":
        # without the curve: one row at a time with dummy columns, its own certificate
        fast = gm.solve_assignment(cost, constraint="free", maximize=maximize, curve=False, **kw)
        check_matching(fast, inst, constraint="free", maximize=maximize, k=res.k)
        check_certificate(fast, inst, constraint="free", maximize=maximize)
        assert fast.curve is None and fast.cost == pytest.approx(res.cost, rel=1e-12, abs=1e-12)
    if constraint == "k":
        assert res.k >= 2
        for k in sorted({0, 1, res.k // 2, res.k - 1}):
            res_k = gm.solve_assignment(cost, k=k, maximize=maximize, **kw)
            check_matching(res_k, inst, maximize=maximize, k=k)
            check_certificate(res_k, inst, constraint="k", maximize=maximize)


@pytest.mark.parametrize("maximize", [False, True])
@pytest.mark.parametrize("constraint", ["k", "rows", "free"])
def test_certificate_dense_full(constraint, maximize, rng):
    for shape in [(1, 1), (5, 5), (8, 13), (13, 8), (40, 40)]:
        if constraint == "rows" and shape[0] > shape[1]:
            continue
        cost = rng.normal(size=shape)
        inst = from_dense(cost)
        for k in [None, min(shape) // 2] if constraint == "k" else [None]:
            for curve in (True, False):
                res = gm.solve_assignment(
                    cost, k=k, constraint=constraint, maximize=maximize, curve=curve
                )
                check_matching(res, inst, constraint=constraint, maximize=maximize, k=k)
                check_certificate(res, inst, constraint=constraint, maximize=maximize)


@pytest.mark.parametrize("maximize", [False, True])
def test_certificate_integer_ties(maximize, rng):
    # many equal costs: degenerate LPs, many optimal duals; any of them must be a certificate
    for _ in range(10):
        inst = random_instance(rng, 12, 12, 0.4, integer=True, low=0, high=2, plant_rows=True)
        for constraint in ("k", "rows", "free"):
            cost, kw = as_input(inst, "sparsecost")
            sizes = set()
            for curve in (True, False):
                res = gm.solve_assignment(
                    cost, constraint=constraint, maximize=maximize, curve=curve, **kw
                )
                check_matching(res, inst, constraint=constraint, maximize=maximize)
                check_certificate(res, inst, constraint=constraint, maximize=maximize)
                sizes.add(res.k)
            assert len(sizes) == 1  # exact ties: the fewest pairs either way


@pytest.mark.parametrize("maximize", [False, True])
def test_certificate_every_k(maximize, rng):
    inst = random_instance(rng, 20, 25, 0.2, low=-3, high=3)
    top = gm.solve_assignment(as_input(inst, "sparsecost")[0]).k
    for k in range(top + 1):
        res = gm.solve_assignment(as_input(inst, "csr")[0], k=k, maximize=maximize)
        check_certificate(res, inst, constraint="k", maximize=maximize)


@pytest.mark.parametrize("scale", [1e-6, 1e6])
def test_certificate_badly_scaled(scale, rng):
    inst = random_instance(rng, 30, 30, 0.25, low=-scale, high=scale, plant_rows=True)
    for constraint in ("k", "rows", "free"):
        for curve in (True, False):
            res = gm.solve_assignment(as_input(inst, "coo")[0], constraint=constraint, curve=curve)
            check_certificate(res, inst, constraint=constraint, maximize=False)


def test_certificate_checker_rejects_a_wrong_dual():
    # the checker itself must be able to fail: perturb a correct certificate
    import dataclasses

    rng = np.random.default_rng(3)
    inst = random_instance(rng, 8, 8, 0.6, plant_rows=True)
    res = gm.solve_assignment(as_input(inst, "sparsecost")[0], k=4)
    check_certificate(res, inst, constraint="k", maximize=False)
    bad = [
        dataclasses.replace(res, k_dual=res.k_dual + 1e-3),
        dataclasses.replace(res, row_dual=res.row_dual - 1e-3),
        dataclasses.replace(res, col_dual=np.where(res.col_dual == 0, 1e-3, res.col_dual)),
        dataclasses.replace(res, objective=res.objective - 1e-3),
    ]
    for r in bad:
        with pytest.raises(AssertionError):
            check_certificate(r, inst, constraint="k", maximize=False)


@pytest.mark.parametrize("maximize", [False, True])
@pytest.mark.parametrize("form", ["dense", "csr", "sparsecost"])
def test_without_curve_every_row_matched(form, maximize, rng):
    # curve=False lets row-complete problems take the rows one at a time (another search
    # order): same optimum as scipy and as the curve run, with a valid certificate, no curve.
    from scipy.optimize import linear_sum_assignment

    for shape in [(1, 1), (7, 7), (12, 30), (60, 60)]:
        cost = rng.normal(size=shape)
        inst = from_dense(cost)
        given, kw = as_input(inst, form, rng)
        reference = cost[linear_sum_assignment(cost, maximize=maximize)].sum()
        for constraint, k in [("rows", None), ("k", shape[0])]:
            res = gm.solve_assignment(
                given, k=k, constraint=constraint, maximize=maximize, curve=False, **kw
            )
            assert res.curve is None
            check_matching(res, inst, constraint=constraint, maximize=maximize, k=k)
            check_certificate(res, inst, constraint=constraint, maximize=maximize)
            assert np.isclose(res.cost, reference, rtol=1e-12, atol=1e-12)
            with_curve = gm.solve_assignment(
                given, k=k, constraint=constraint, maximize=maximize, **kw
            )
            assert np.isclose(with_curve.cost, res.cost, rtol=1e-12, atol=1e-12)


def test_without_curve_infeasible_rows_states_the_maximum():
    # row 2 can only take column 0, which rows 0 and 1 also need: at most 2 of 3 rows match
    import scipy.sparse

    cost = scipy.sparse.csr_array((np.ones(5), ([0, 0, 1, 1, 2], [0, 1, 0, 1, 0])), shape=(3, 4))
    for curve in (True, False):
        with pytest.raises(gm.InfeasibleError, match="at most 2 of the 3 rows") as info:
            gm.solve_assignment(cost, constraint="rows", curve=curve)
        assert info.value.maximum == 2


def _free_both_ways(inst, form, maximize, rng):
    """The free problem without and with the curve: same cost and size, both certified."""
    cost, kw = as_input(inst, form, rng)
    fast = gm.solve_assignment(cost, constraint="free", maximize=maximize, curve=False, **kw)
    slow = gm.solve_assignment(cost, constraint="free", maximize=maximize, **kw)
    assert fast.curve is None
    for res in (fast, slow):
        check_matching(res, inst, constraint="free", maximize=maximize)
        check_certificate(res, inst, constraint="free", maximize=maximize)
    assert fast.k == slow.k
    assert fast.cost == pytest.approx(slow.cost, rel=1e-12, abs=1e-12)
    return fast


@pytest.mark.parametrize("maximize", [False, True])
@pytest.mark.parametrize("form", ["dense", "sparsecost", "csr", "coo"])
def test_free_without_curve_edge_cases(form, maximize, rng):
    s = -1.0 if maximize else 1.0  # the costs that help are s * (negative)
    # empty support on a non-empty shape
    inst = from_triples((4, 3), [], [], [])
    assert _free_both_ways(inst, form, maximize, rng).k == 0
    # rows whose pairs all cost >= 0 (explicit zeros included) stay unmatched
    inst = from_triples(
        (4, 4),
        [0, 0, 1, 1, 2, 2, 3, 3],
        [0, 1, 0, 2, 1, 3, 2, 3],
        s * np.array([0.0, 2.0, -3.0, 0.0, 1.0, 0.0, -1.0, 5.0]),
    )
    res = _free_both_ways(inst, form, maximize, rng)
    assert set(res.row_ind.tolist()) == {1, 3} and res.cost == s * -4.0
    # only zeros: nothing helps
    inst = from_dense(np.zeros((3, 5)))
    assert _free_both_ways(inst, form, maximize, rng).k == 0
    # every pair helps on a wide and on a tall dense matrix: as many pairs as fit
    for shape in ((3, 7), (7, 3)):
        inst = from_dense(s * -rng.uniform(1, 2, size=shape))
        assert _free_both_ways(inst, form, maximize, rng).k == 3


@pytest.mark.parametrize("maximize", [False, True])
@pytest.mark.parametrize("size", [(30, 40), (80, 60), (120, 120)])
def test_free_without_curve_against_highs(size, maximize, rng):
    # sparse supports with costs of both signs (explicit zeros too) and a band support
    inst = random_instance(rng, *size, 0.08, low=-10, high=6, zero_fraction=0.1)
    res = _free_both_ways(inst, "csr", maximize, rng)
    assert res.cost == pytest.approx(lp_optimum(inst, "free", maximize=maximize), rel=1e-9)
    p1, p2 = size
    i, j = np.meshgrid(np.arange(p1), np.arange(p2), indexing="ij")
    mask = np.abs(i * p2 / p1 - j) <= 3
    inst = from_dense(rng.normal(size=size) - 0.3, mask)
    res = _free_both_ways(inst, "dense", maximize, rng)
    assert res.cost == pytest.approx(lp_optimum(inst, "free", maximize=maximize), rel=1e-9)
