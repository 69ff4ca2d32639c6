"""solve_assignment against independent oracles.

- brute force: every partial matching of tiny instances (p1, p2 <= 5), all three families,
  every k, integer (tied) and float costs, minimise and maximise;
- scipy ``linear_sum_assignment`` on dense full instances;
- HiGHS (``scipy.optimize.linprog``) on the explicit sparse LP, up to 60 x 80.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import scipy.sparse as sp

import globalmatch as gm
from _oracles import (
    ALL_FORMS,
    Instance,
    as_input,
    brute_force,
    check_matching,
    close,
    dense_lsa,
    from_dense,
    lp_max_matching_size,
    lp_optimum,
    pair_set,
    random_instance,
)


def tiny_instances(rng, count, *, integer, plant_rows=False):
    out = []
    while len(out) < count:
        p1 = int(rng.integers(1, 6))
        p2 = int(rng.integers(1, 6))
        if plant_rows and p1 > p2:
            p1, p2 = p2, p1
        density = float(rng.choice([0.25, 0.5, 0.8, 1.0]))
        inst = random_instance(
            rng, p1, p2, density, integer=integer, low=-5, high=5, plant_rows=plant_rows
        )
        out.append(inst)
    return out


def assert_curve(res, bf, scale):
    for t in range(res.k + 1):
        assert close(res.curve[t], bf.best[t], scale * max(t, 1)), (t, res.curve, bf.best)


# --------------------------------------------------------------------------------------------
# brute force


@pytest.mark.parametrize("maximize", [False, True])
@pytest.mark.parametrize("integer", [False, True])
@pytest.mark.parametrize("seed", range(6))
def test_brute_force_every_k(seed, integer, maximize):
    rng = np.random.default_rng([seed, integer, maximize])
    for inst in tiny_instances(rng, 8, integer=integer):
        bf = brute_force(inst, maximize=maximize)
        form = ALL_FORMS[int(rng.integers(len(ALL_FORMS)))]
        cost, kw = as_input(inst, form, rng)
        for k in range(bf.max_size + 1):
            res = gm.solve_assignment(cost, k=k, maximize=maximize, **kw)
            check_matching(res, inst, constraint="k", maximize=maximize, k=k)
            assert close(res.cost, bf.best[k], inst.scale * max(k, 1)), (form, k)
            assert pair_set(res) in bf.optimal[k]
            assert res.curve is None
            with_curve = gm.solve_assignment(cost, k=k, maximize=maximize, curve=True, **kw)
            assert with_curve.cost == pytest.approx(res.cost, rel=1e-12, abs=1e-12)
            assert_curve(with_curve, bf, inst.scale)
        # k=None: the largest number of pairs the support admits (Hopcroft-Karp first, then
        # the row-complete path when it fills a side)
        for curve in (False, True):
            res = gm.solve_assignment(cost, maximize=maximize, curve=curve, **kw)
            check_matching(res, inst, constraint="k", maximize=maximize, k=bf.max_size)
            assert close(res.cost, bf.best[-1], inst.scale * max(bf.max_size, 1))
            assert pair_set(res) in bf.optimal[bf.max_size]
            if curve:
                assert_curve(res, bf, inst.scale)


@pytest.mark.parametrize("maximize", [False, True])
@pytest.mark.parametrize("integer", [False, True])
@pytest.mark.parametrize("seed", range(4))
def test_brute_force_rows(seed, integer, maximize):
    rng = np.random.default_rng([seed, integer, maximize, 1])
    for inst in tiny_instances(rng, 8, integer=integer, plant_rows=True):
        bf = brute_force(inst, maximize=maximize)
        form = ALL_FORMS[int(rng.integers(len(ALL_FORMS)))]
        cost, kw = as_input(inst, form, rng)
        for curve in (False, True):
            res = gm.solve_assignment(cost, constraint="rows", maximize=maximize, curve=curve, **kw)
            check_matching(res, inst, constraint="rows", maximize=maximize)
            assert close(res.cost, bf.best[inst.p1], inst.scale * inst.p1)
            assert pair_set(res) in bf.optimal[inst.p1]
            if curve:
                assert_curve(res, bf, inst.scale)


@pytest.mark.parametrize("maximize", [False, True])
@pytest.mark.parametrize("integer", [False, True])
@pytest.mark.parametrize("seed", range(4))
def test_brute_force_free(seed, integer, maximize):
    rng = np.random.default_rng([seed, integer, maximize, 2])
    for inst in tiny_instances(rng, 10, integer=integer):
        bf = brute_force(inst, maximize=maximize)
        form = ALL_FORMS[int(rng.integers(len(ALL_FORMS)))]
        cost, kw = as_input(inst, form, rng)
        t = bf.free_size()
        for curve in (True, False):  # False: one row at a time with dummy columns
            res = gm.solve_assignment(cost, constraint="free", maximize=maximize, curve=curve, **kw)
            # a pair is added only if it strictly improves the total: the smallest optimal size
            check_matching(res, inst, constraint="free", maximize=maximize, k=t)
            assert close(res.cost, bf.best[t], inst.scale * max(t, 1))
            assert pair_set(res) in bf.optimal[t]
            if curve:
                assert_curve(res, bf, inst.scale)
            else:
                assert res.curve is None


def test_free_with_zero_gain_pairs_adds_nothing():
    # every pair costs exactly 0: no pair strictly lowers (or raises) the total
    for maximize in (False, True):
        res = gm.solve_assignment(
            np.zeros((3, 4)), constraint="free", maximize=maximize, curve=True
        )
        assert res.k == 0 and res.cost == 0.0
        assert np.array_equal(res.curve, [0.0])
        res = gm.solve_assignment(
            np.zeros((3, 4)), constraint="free", maximize=maximize, curve=False
        )
        assert res.k == 0 and res.cost == 0.0 and res.curve is None


def test_free_hand_example():
    cost = np.array([[-3.0, 1.0, 2.0], [-1.0, -2.0, 5.0], [4.0, 4.0, 4.0]])
    res = gm.solve_assignment(cost, constraint="free", curve=True)
    assert pair_set(res) == {(0, 0), (1, 1)}
    assert res.cost == -5.0
    np.testing.assert_array_equal(res.curve, [0.0, -3.0, -5.0])
    res = gm.solve_assignment(cost, constraint="free", maximize=True)
    # the 6 permutations total -1, 6, 4, 10, 5, 4; the best 2 pairs only 9
    assert res.cost == 10.0
    assert pair_set(res) == {(0, 1), (1, 2), (2, 0)}
    for maximize, pairs, total in ((False, {(0, 0), (1, 1)}, -5.0), (True, None, 10.0)):
        res = gm.solve_assignment(cost, constraint="free", maximize=maximize, curve=False)
        assert res.cost == total and res.curve is None
        assert pairs is None or pair_set(res) == pairs


def test_free_without_curve_prefers_fewer_pairs_on_ties():
    # {(1, 0)} and {(0, 0), (1, 1)} both total -2: the single pair (the second adds nothing);
    # row 1's search reaches column 1 and, through column 0, row 0's dummy at the same distance
    cost = np.array([[-1.0, np.nan], [-2.0, -1.0]])
    support = ~np.isnan(cost)
    for maximize in (False, True):
        s = -1.0 if maximize else 1.0
        for curve in (True, False):
            res = gm.solve_assignment(
                s * cost, support=support, constraint="free", maximize=maximize, curve=curve
            )
            assert pair_set(res) == {(1, 0)} and res.cost == s * -2.0


# --------------------------------------------------------------------------------------------
# scipy linear_sum_assignment, dense full instances


@pytest.mark.parametrize("maximize", [False, True])
@pytest.mark.parametrize("shape", [(1, 1), (7, 7), (30, 30), (12, 25), (25, 12), (1, 9), (9, 1)])
def test_dense_against_linear_sum_assignment(shape, maximize, rng):
    cost = rng.normal(size=shape) * 100
    inst = from_dense(cost)
    k = min(shape)
    ref = dense_lsa(cost, maximize=maximize)
    res = gm.solve_assignment(cost, k=k, maximize=maximize)
    check_matching(res, inst, maximize=maximize, k=k)
    assert close(res.cost, ref, inst.scale * k)
    res_default = gm.solve_assignment(cost, maximize=maximize)
    assert res_default.k == k
    assert close(res_default.cost, ref, inst.scale * k)
    if shape[0] <= shape[1]:
        res_rows = gm.solve_assignment(cost, constraint="rows", maximize=maximize)
        check_matching(res_rows, inst, constraint="rows", maximize=maximize)
        assert close(res_rows.cost, ref, inst.scale * k)


@pytest.mark.parametrize("maximize", [False, True])
def test_dense_integer_costs_against_linear_sum_assignment(maximize, rng):
    for _ in range(5):
        p1, p2 = (int(x) for x in rng.integers(2, 20, size=2))
        cost = rng.integers(-3, 4, size=(p1, p2))  # int64 input, heavy ties
        ref = dense_lsa(cost, maximize=maximize)
        res = gm.solve_assignment(cost, maximize=maximize)
        check_matching(res, from_dense(cost), maximize=maximize, k=min(p1, p2))
        assert res.cost == ref  # small integers: exact in float64


# --------------------------------------------------------------------------------------------
# HiGHS on the explicit sparse LP


LP_SIZES = [(10, 12), (25, 20), (40, 55), (60, 80), (80, 60)]


@pytest.mark.parametrize("maximize", [False, True])
@pytest.mark.parametrize("size", LP_SIZES)
def test_lp_k(size, maximize, rng):
    p1, p2 = size
    inst = random_instance(rng, p1, p2, float(rng.uniform(0.03, 0.2)), low=-50, high=30)
    top = lp_max_matching_size(inst)
    form = ALL_FORMS[int(rng.integers(len(ALL_FORMS)))]
    cost, kw = as_input(inst, form, rng)
    res_all = gm.solve_assignment(cost, maximize=maximize, curve=True, **kw)
    check_matching(res_all, inst, maximize=maximize, k=top)
    fast = gm.solve_assignment(cost, maximize=maximize, **kw)
    check_matching(fast, inst, maximize=maximize, k=top)
    assert close(fast.cost, res_all.cost, inst.scale * max(top, 1))
    for k in sorted({0, 1, top // 3, top // 2, top - 1, top} - {-1}):
        ref = lp_optimum(inst, "k", k, maximize=maximize)
        res = gm.solve_assignment(cost, k=k, maximize=maximize, **kw)
        check_matching(res, inst, maximize=maximize, k=k)
        assert close(res.cost, ref, inst.scale * max(k, 1)), (k, res.cost, ref)
        assert close(res_all.curve[k], ref, inst.scale * max(k, 1))
    if top < min(p1, p2):
        assert lp_optimum(inst, "k", top + 1) is None
        with pytest.raises(gm.InfeasibleError) as info:
            gm.solve_assignment(cost, k=top + 1, maximize=maximize, **kw)
        assert info.value.maximum == top


@pytest.mark.parametrize("maximize", [False, True])
@pytest.mark.parametrize("size", [(10, 12), (20, 20), (40, 55), (60, 80), (60, 61)])
def test_lp_rows(size, maximize, rng):
    p1, p2 = size
    inst = random_instance(
        rng, p1, p2, float(rng.uniform(0.02, 0.15)), low=-20, high=40, plant_rows=True
    )
    ref = lp_optimum(inst, "rows", maximize=maximize)
    form = ALL_FORMS[int(rng.integers(len(ALL_FORMS)))]
    cost, kw = as_input(inst, form, rng)
    fast = gm.solve_assignment(cost, constraint="rows", maximize=maximize, **kw)
    check_matching(fast, inst, constraint="rows", maximize=maximize)
    assert close(fast.cost, ref, inst.scale * p1), (fast.cost, ref)
    res = gm.solve_assignment(cost, constraint="rows", maximize=maximize, curve=True, **kw)
    check_matching(res, inst, constraint="rows", maximize=maximize)
    assert close(res.cost, ref, inst.scale * p1), (res.cost, ref)
    for t in (1, p1 // 2, p1 - 1):
        assert close(res.curve[t], lp_optimum(inst, "k", t, maximize=maximize), inst.scale * t)


@pytest.mark.parametrize("maximize", [False, True])
@pytest.mark.parametrize("size", LP_SIZES)
def test_lp_free(size, maximize, rng):
    p1, p2 = size
    # costs of both signs, so that the free optimum is neither empty nor maximal
    inst = random_instance(rng, p1, p2, float(rng.uniform(0.03, 0.2)), low=-10, high=10)
    ref = lp_optimum(inst, "free", maximize=maximize)
    form = ALL_FORMS[int(rng.integers(len(ALL_FORMS)))]
    cost, kw = as_input(inst, form, rng)
    res = gm.solve_assignment(cost, constraint="free", maximize=maximize, **kw)
    check_matching(res, inst, constraint="free", maximize=maximize)
    top = lp_max_matching_size(inst)
    assert 0 < res.k <= top
    assert close(res.cost, ref, inst.scale * max(res.k, 1)), (res.cost, ref)
    # every matched pair pulls its weight: the optimum with one pair fewer is strictly worse,
    # and one pair more does not help
    s = -1.0 if maximize else 1.0
    fewer = lp_optimum(inst, "k", res.k - 1, maximize=maximize)
    assert s * fewer > s * res.cost
    if res.k < top:
        more = lp_optimum(inst, "k", res.k + 1, maximize=maximize)
        assert s * more >= s * res.cost - 1e-9 * inst.scale * res.k


def test_lp_large_band():
    rng = np.random.default_rng(11)
    i, j = np.meshgrid(np.arange(60), np.arange(80), indexing="ij")
    mask = np.abs(i * 80 / 60 - j) <= 4
    inst = from_dense(rng.normal(size=(60, 80)), mask)
    for k in (20, 45, 60):
        cost, _ = as_input(inst, "sparsecost")
        res = gm.solve_assignment(cost, k=k)
        check_matching(res, inst, k=k)
        assert close(res.cost, lp_optimum(inst, "k", k), inst.scale * k)


def test_explicit_zeros_are_support_pairs():
    # the only pairs are stored zeros: a matcher that dropped them would find nothing
    rows, cols = np.array([0, 1, 2, 2]), np.array([2, 0, 1, 0])
    values = np.array([0.0, 0.0, 0.0, 5.0])
    m = sp.coo_array((values, (rows, cols)), shape=(3, 3))
    for form in (m, m.tocsr(), m.tocsc(), sp.csr_matrix(m), gm.SparseCost.from_scipy(m)):
        for constraint in ("k", "rows"):
            res = gm.solve_assignment(form, constraint=constraint)
            assert pair_set(res) == {(0, 2), (1, 0), (2, 1)}, type(form).__name__
            assert res.cost == 0.0
        res = gm.solve_assignment(form, constraint="free", maximize=True)
        assert pair_set(res) == {(2, 0)} and res.cost == 5.0


# --------------------------------------------------------------------------------------------
# the result object


def test_result_is_frozen_with_short_repr():
    rng = np.random.default_rng(5)
    res = gm.solve_assignment(rng.normal(size=(200, 300)), k=150)
    assert isinstance(res, gm.AssignmentResult)
    assert dataclasses.is_dataclass(res)
    with pytest.raises(dataclasses.FrozenInstanceError):
        res.cost = 0.0  # type: ignore[misc]
    text = repr(res)
    assert len(text) < 400, text
    assert "150" in text
    assert "\n" not in text and "array(" not in text, text
    assert isinstance(res.dual_objective, float)


def test_instance_helpers_are_consistent():
    # the oracle's own bookkeeping, checked once by hand
    inst = Instance((2, 3), np.array([0, 1, 1]), np.array([2, 0, 1]), np.array([1.0, 2.0, 3.0]))
    assert list(inst.lookup([1, 0], [1, 2])) == [2, 0]
    with pytest.raises(AssertionError):
        inst.lookup([0], [0])
    bf = brute_force(inst)
    np.testing.assert_array_equal(bf.best, [0.0, 1.0, 3.0])
    assert bf.optimal[2] == {frozenset({(0, 2), (1, 0)})}
    assert lp_optimum(inst, "k", 2) == pytest.approx(3.0)
    assert lp_optimum(inst, "rows") == pytest.approx(3.0)
    assert lp_max_matching_size(inst) == 2
