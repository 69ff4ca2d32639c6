"""Metamorphic properties: transformations of the input with a known effect on the answer."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

import globalmatch as gm
from _oracles import (
    ALL_FORMS,
    as_input,
    brute_force,
    check_matching,
    close,
    from_dense,
    pair_set,
    random_instance,
    scipy_max_matching_size,
)

FAMILIES = ["k", "rows", "free"]


def instance_for(rng, constraint, p1=25, p2=30, density=0.2, **kw):
    return random_instance(rng, p1, p2, density, plant_rows=constraint == "rows", **kw)


def solve(inst, form="sparsecost", rng=None, **kw):
    """Solve with the curve unless told otherwise (most properties here are the curve's)."""
    cost, extra = as_input(inst, form, rng)
    kw.setdefault("curve", True)
    return gm.solve_assignment(cost, **extra, **kw)


# --------------------------------------------------------------------------------------------
# permutations, transposition, negation, shifts and scalings


@pytest.mark.parametrize("maximize", [False, True])
@pytest.mark.parametrize("constraint", FAMILIES)
@pytest.mark.parametrize("form", ["dense", "sparsecost", "csr"])
def test_permuting_rows_and_cols_permutes_the_answer(form, constraint, maximize, rng):
    inst = instance_for(rng, constraint)  # distinct random float costs: a unique optimum
    base = solve(inst, form, rng, constraint=constraint, maximize=maximize)
    for _ in range(3):
        pr, pc = rng.permutation(inst.p1), rng.permutation(inst.p2)
        perm = inst.permuted(pr, pc)
        res = solve(perm, form, rng, constraint=constraint, maximize=maximize)
        check_matching(res, perm, constraint=constraint, maximize=maximize, k=base.k)
        assert close(res.cost, base.cost, inst.scale * base.k)
        mapped = {(int(pr[i]), int(pc[j])) for i, j in pair_set(res)}
        assert mapped == set(pair_set(base))
        np.testing.assert_allclose(res.curve, base.curve, rtol=1e-9, atol=1e-9 * inst.scale)


@pytest.mark.parametrize("maximize", [False, True])
@pytest.mark.parametrize("constraint", ["k", "free"])
def test_transposing_swaps_the_pairs(constraint, maximize, rng):
    inst = instance_for(rng, constraint, 20, 33)
    base = solve(inst, constraint=constraint, maximize=maximize)
    res = solve(inst.transposed(), constraint=constraint, maximize=maximize)
    assert {(j, i) for i, j in pair_set(res)} == set(pair_set(base))
    assert close(res.cost, base.cost, inst.scale * base.k)


@pytest.mark.parametrize("constraint", FAMILIES)
def test_maximize_equals_minimize_negated(constraint, rng):
    for form in ALL_FORMS:
        inst = instance_for(rng, constraint)
        neg = inst.with_values(-inst.values)
        mx = solve(inst, form, rng, constraint=constraint, maximize=True)
        mn = solve(neg, form, rng, constraint=constraint, maximize=False)
        assert pair_set(mx) == pair_set(mn), form
        assert close(mx.cost, -mn.cost, inst.scale * mx.k)
        np.testing.assert_allclose(mx.curve, -mn.curve, rtol=1e-9, atol=1e-9 * inst.scale)


@pytest.mark.parametrize("maximize", [False, True])
@pytest.mark.parametrize("constraint", ["k", "rows"])
def test_adding_a_constant_shifts_by_k_times_it(constraint, maximize, rng):
    inst = instance_for(rng, constraint)
    k = None if constraint == "rows" else 12
    base = solve(inst, k=k, constraint=constraint, maximize=maximize)
    for c in (-7.0, 0.5, 1000.0):
        res = solve(
            inst.with_values(inst.values + c), k=k, constraint=constraint, maximize=maximize
        )
        assert res.k == base.k
        tol_scale = inst.scale + abs(c)
        assert close(res.cost, base.cost + base.k * c, tol_scale * base.k)
        t = np.arange(base.k + 1)
        np.testing.assert_allclose(
            res.curve, base.curve + t * c, rtol=1e-9, atol=1e-9 * tol_scale * base.k
        )
        assert pair_set(res) == pair_set(base)  # distinct costs: the same unique optimum


@pytest.mark.parametrize("constraint", FAMILIES)
def test_positive_scaling_keeps_the_pairs(constraint, rng):
    inst = instance_for(rng, constraint)
    base = solve(inst, constraint=constraint)
    for a in (1e-3, 3.0, 1e5):
        res = solve(inst.with_values(inst.values * a), constraint=constraint)
        assert pair_set(res) == pair_set(base)
        assert close(res.cost, a * base.cost, a * inst.scale * base.k)


# --------------------------------------------------------------------------------------------
# the cost curve


@pytest.mark.parametrize("maximize", [False, True])
@pytest.mark.parametrize("integer", [False, True])
def test_curve_is_convex_or_concave(integer, maximize, rng):
    for shape, density in [((40, 50), 0.1), ((50, 40), 0.3), ((30, 30), 1.0)]:
        inst = random_instance(rng, *shape, density, integer=integer)
        res = solve(inst, maximize=maximize)
        curve = res.curve
        assert curve[0] == 0.0
        d2 = np.diff(curve, 2)
        tol = 1e-9 * inst.scale * max(res.k, 1)
        if maximize:
            assert d2.max(initial=0.0) <= tol, d2
        else:
            assert d2.min(initial=0.0) >= -tol, d2


@pytest.mark.parametrize("maximize", [False, True])
def test_curve_entries_equal_separate_solves(maximize, rng):
    inst = random_instance(rng, 35, 45, 0.12)
    res = solve(inst, maximize=maximize)
    ks = sorted({0, 1, 2, res.k // 3, res.k // 2, res.k - 1, res.k})
    for k in ks:
        sep = solve(inst, "csc", k=k, maximize=maximize)
        assert close(res.curve[k], sep.cost, inst.scale * max(k, 1)), k
        np.testing.assert_allclose(
            sep.curve, res.curve[: k + 1], rtol=1e-9, atol=1e-9 * inst.scale * max(k, 1)
        )


def test_rows_and_free_curves_agree_with_the_k_curve(rng):
    inst = instance_for(rng, "rows", 20, 26)
    full = solve(inst)
    for constraint in ("rows", "free"):
        res = solve(inst, constraint=constraint)
        n = min(res.k, full.k) + 1
        np.testing.assert_allclose(
            res.curve[:n], full.curve[:n], rtol=1e-9, atol=1e-9 * inst.scale * n
        )


# --------------------------------------------------------------------------------------------
# default k, the free family


def test_default_k_is_the_maximum_matching_size(rng):
    for _ in range(40):
        p1, p2 = (int(x) for x in rng.integers(1, 30, size=2))
        inst = random_instance(rng, p1, p2, float(rng.uniform(0.01, 0.3)))
        if inst.nnz == 0:
            continue
        top = scipy_max_matching_size(inst)
        res = solve(inst, ALL_FORMS[int(rng.integers(len(ALL_FORMS)))], rng)
        check_matching(res, inst, k=top)


@pytest.mark.parametrize("maximize", [False, True])
def test_free_is_the_best_point_of_the_curve(maximize, rng):
    for integer in (False, True):
        inst = random_instance(rng, 40, 35, 0.15, integer=integer, low=-6, high=6)
        curve = solve(inst, maximize=maximize).curve
        res = solve(inst, constraint="free", maximize=maximize)
        check_matching(res, inst, constraint="free", maximize=maximize)
        tol = 1e-9 * inst.scale * len(curve)
        if maximize:
            assert np.all(res.cost >= curve - tol)
            best = curve.max()
        else:
            assert np.all(res.cost <= curve + tol)
            best = curve.min()
        assert close(res.cost, best, inst.scale * len(curve))
        if integer:  # exact: the smallest number of pairs that reaches the optimum
            assert res.k == int(np.flatnonzero(curve == best)[0])
        fast = solve(inst, constraint="free", maximize=maximize, curve=False)
        assert close(fast.cost, best, inst.scale * len(curve))
        if integer:
            assert fast.k == res.k


@pytest.mark.parametrize("maximize", [False, True])
def test_free_pairs_are_the_brute_force_ones(maximize, rng):
    for _ in range(30):
        p1, p2 = (int(x) for x in rng.integers(1, 6, size=2))
        inst = random_instance(rng, p1, p2, 0.7, low=-4, high=4)  # distinct: unique optimum
        bf = brute_force(inst, maximize=maximize)
        t = bf.free_size()
        assert len(bf.optimal[t]) == 1
        for curve in (True, False):
            res = solve(inst, "dense", rng, constraint="free", maximize=maximize, curve=curve)
            assert pair_set(res) == next(iter(bf.optimal[t]))


# --------------------------------------------------------------------------------------------
# determinism, input forms, no mutation


def assert_identical(a, b):
    for name in ("row_ind", "col_ind", "row_dual", "col_dual", "curve"):
        x, y = getattr(a, name), getattr(b, name)
        if x is None or y is None:
            assert x is None and y is None, name
            continue
        assert x.dtype == y.dtype and np.array_equal(x, y), name
    assert a.cost == b.cost and a.k_dual == b.k_dual and a.k == b.k and a.nit == b.nit


@pytest.mark.parametrize("constraint", FAMILIES)
def test_determinism_with_many_ties(constraint, rng):
    for integer, high in ((True, 1), (True, 0), (False, 1)):
        inst = random_instance(rng, 30, 30, 0.3, integer=integer, low=0, high=high, plant_rows=True)
        for form in ("dense", "sparsecost", "csr"):
            cost, kw = as_input(inst, form, np.random.default_rng(0))
            a = gm.solve_assignment(cost, constraint=constraint, **kw)
            b = gm.solve_assignment(cost, constraint=constraint, **kw)
            cost2, kw2 = as_input(inst, form, np.random.default_rng(0))  # a fresh copy
            c = gm.solve_assignment(cost2, constraint=constraint, **kw2)
            assert_identical(a, b)
            assert_identical(a, c)


@pytest.mark.parametrize("maximize", [False, True])
def test_free_without_curve_is_deterministic_with_many_ties(maximize, rng):
    for low, high in ((-1, 1), (-1, 0), (0, 1)):
        inst = random_instance(rng, 30, 30, 0.3, integer=True, low=low, high=high)
        for form in ("dense", "sparsecost", "csr"):
            runs = []
            for _ in range(2):
                cost, kw = as_input(inst, form, np.random.default_rng(0))  # a fresh copy
                runs.append(
                    gm.solve_assignment(
                        cost, constraint="free", maximize=maximize, curve=False, **kw
                    )
                )
            assert_identical(*runs)


@pytest.mark.parametrize("constraint", FAMILIES)
def test_every_input_form_gives_the_same_answer(constraint, rng):
    inst = instance_for(rng, constraint)
    values = inst.values.copy()
    values[rng.integers(inst.nnz)] = 0.0  # one explicit zero (more would make ties)
    inst = inst.with_values(values)
    ref = solve(inst, "sparsecost", constraint=constraint)
    for form in ALL_FORMS:
        res = solve(inst, form, rng, constraint=constraint)
        assert pair_set(res) == pair_set(ref), form
        assert close(res.cost, ref.cost, inst.scale * ref.k), form
    m = sp.coo_array((inst.values, (inst.rows, inst.cols)), shape=inst.shape)
    for other in (m.tolil(), m.todok(), m.tobsr(), sp.lil_matrix(m), sp.dia_array(m)):
        if other.nnz != inst.nnz:  # a format that cannot keep explicit zeros
            continue
        res = gm.solve_assignment(other, constraint=constraint)
        assert pair_set(res) == pair_set(ref), type(other).__name__


def test_dense_memory_layouts_and_dtypes(rng):
    cost = rng.normal(size=(17, 23))
    ref = gm.solve_assignment(cost)
    big = np.zeros((40, 60))
    big[::2, ::2][:17, :23] = cost
    readonly = cost.copy()
    readonly.flags.writeable = False
    variants = [
        np.asfortranarray(cost),
        big[::2, ::2][:17, :23],
        cost.astype(">f8"),
        readonly,
        cost.tolist(),
    ]
    for v in variants:
        res = gm.solve_assignment(v)
        assert pair_set(res) == pair_set(ref)
        assert res.cost == ref.cost
    for dtype in (np.float32, np.int8, np.int32, np.uint16, np.int64, np.uint64):
        c = (np.abs(cost) * 10).astype(dtype)
        res = gm.solve_assignment(c)
        check_matching(res, from_dense(c.astype(np.float64)), k=17)
        assert res.cost == gm.solve_assignment(c.astype(np.float64)).cost


def test_inputs_are_not_mutated(rng):
    inst = random_instance(rng, 15, 18, 0.3, plant_rows=True)
    for form in ALL_FORMS:
        cost, kw = as_input(inst, form, rng)
        if form == "dense":
            before = (cost.copy(), kw["support"].copy())
            gm.solve_assignment(cost, maximize=True, **kw)
            assert np.array_equal(cost, before[0]) and np.array_equal(kw["support"], before[1])
        elif form == "sparsecost":
            before = (cost.rows.copy(), cost.cols.copy(), cost.values.copy())
            gm.solve_assignment(cost, constraint="rows")
            after = (cost.rows, cost.cols, cost.values)
            assert all(np.array_equal(x, y) for x, y in zip(before, after))
        else:
            before = sparse_parts(cost)
            gm.solve_assignment(cost, constraint="free", maximize=True)
            after = sparse_parts(cost)
            assert before.keys() == after.keys()
            for name in before:
                assert np.array_equal(before[name], after[name]), (form, name)


def sparse_parts(m) -> dict:
    """Copies of every array and flag a scipy sparse object is made of."""
    names = ("data", "indices", "indptr", "row", "col")
    out = {n: np.array(getattr(m, n), copy=True) for n in names if hasattr(m, n)}
    out["format"] = np.array(m.format)
    out["shape"] = np.array(m.shape)
    return out
