"""k_best_assignments against full enumeration of the partial matchings."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
import scipy.sparse as sp

import globalmatch as gm
from _oracles import random_instance


def all_matchings(inst):
    """Every partial matching of a tiny instance as (cost, frozenset of pairs)."""
    adj = [[] for _ in range(inst.p1)]
    for r, c, v in zip(inst.rows.tolist(), inst.cols.tolist(), inst.values.tolist()):
        adj[r].append((c, v))
    out = []

    def visit(i, used, pairs, total):
        if i == inst.p1:
            out.append((total, frozenset(pairs)))
            return
        visit(i + 1, used, pairs, total)
        for c, v in adj[i]:
            if c not in used:
                visit(i + 1, used | {c}, [*pairs, (i, c)], total + v)

    visit(0, frozenset(), [], 0.0)
    return out


def feasible(matchings, constraint, k, p1):
    size = max(len(m) for _, m in matchings)
    if constraint == "k":
        want = size if k is None else k
        return [m for m in matchings if len(m[1]) == want]
    if constraint == "rows":
        return [m for m in matchings if len(m[1]) == p1]
    return matchings


@pytest.mark.parametrize("constraint", ["k", "rows", "free"])
@pytest.mark.parametrize("maximize", [False, True])
def test_against_enumeration(rng, constraint, maximize):
    for trial in range(25):
        p1 = int(rng.integers(1, 5))
        p2 = int(rng.integers(p1 if constraint == "rows" else 1, 5))
        inst = random_instance(
            rng, p1, p2, 0.7, integer=bool(trial % 2), plant_rows=constraint == "rows"
        )
        k = None if constraint != "k" or trial % 3 == 0 else int(rng.integers(0, min(p1, p2) + 1))
        want = feasible(all_matchings(inst), constraint, k, p1)
        if constraint == "k" and k is not None and not want:
            continue
        costs = sorted((c for c, _ in want), reverse=maximize)
        cost = sp.coo_array((inst.values, (inst.rows, inst.cols)), shape=inst.shape)
        res = gm.k_best_assignments(
            cost, len(want) + 2, k=k, constraint=constraint, maximize=maximize
        )
        assert res.complete and len(res) == len(want)
        np.testing.assert_allclose(res.objectives, costs, atol=1e-9)
        assert res.objective == res.objectives[0]
        np.testing.assert_array_equal(res.pairs, res.solutions[0])
        seen = set()
        dense = inst.dense()
        for t in range(len(res)):
            pairs = frozenset(map(tuple, res.solutions[t].tolist()))
            assert pairs not in seen
            seen.add(pairs)
            assert pairs in {m for _, m in want}
            assert np.isclose(sum(dense[i, j] for i, j in pairs), res.objectives[t])
            assert np.all(np.diff(res.solutions[t][:, 0]) > 0)


def test_first_equals_solve_assignment(rng):
    cost = rng.normal(size=(6, 8))
    support = rng.random((6, 8)) < 0.6
    support[np.arange(6), np.arange(6)] = True
    for constraint, k in (("k", 4), ("rows", None), ("free", None)):
        best = gm.solve_assignment(cost, support=support, k=k, constraint=constraint)
        res = gm.k_best_assignments(cost, 5, support=support, k=k, constraint=constraint)
        assert np.isclose(res.objective, best.objective)
        assert np.all(np.diff(res.objectives) >= -1e-12)
        assert len(res) == 5 and not res.complete


def test_inputs_agree(rng):
    cost = rng.integers(0, 9, size=(4, 5)).astype(float)
    a = gm.k_best_assignments(cost, 10, k=3)
    b = gm.k_best_assignments(sp.csr_array(cost), 10, k=3)
    c = gm.k_best_assignments(gm.SparseCost.from_dense(cost), 10, k=3)
    np.testing.assert_array_equal(a.objectives, b.objectives)
    np.testing.assert_array_equal(a.objectives, c.objectives)
    for t in range(10):
        np.testing.assert_array_equal(a.solutions[t], c.solutions[t])


def test_deterministic(rng):
    cost = rng.integers(0, 3, size=(5, 5)).astype(float)  # many ties
    a = gm.k_best_assignments(cost, 30, constraint="rows")
    b = gm.k_best_assignments(cost.copy(), 30, constraint="rows")
    for t in range(30):
        np.testing.assert_array_equal(a.solutions[t], b.solutions[t])


def test_repr():
    res = gm.k_best_assignments(np.ones((2, 2)), 1)
    assert repr(res) == (
        "KBestResult(n_solutions=1, objective=2.0, status='optimal', constraint='k', "
        "maximize=False, complete=False)"
    )


def test_full_permutations_count():
    # A 4 x 4 problem has 4! = 24 permutations.
    res = gm.k_best_assignments(np.arange(16.0).reshape(4, 4), 100, constraint="rows")
    assert len(res) == 24 and res.complete
    assert len({tuple(res.solutions[t][:, 1]) for t in range(24)}) == len(
        list(itertools.permutations(range(4)))
    )


def test_errors():
    with pytest.raises(ValueError, match="`n_solutions` must be >= 1"):
        gm.k_best_assignments(np.ones((2, 2)), 0)
    with pytest.raises(TypeError, match="`n_solutions` must be an int"):
        gm.k_best_assignments(np.ones((2, 2)), 1.5)
    with pytest.raises(gm.InfeasibleError) as exc:
        support = np.array([[True, False], [True, False]])
        gm.k_best_assignments(np.ones((2, 2)), 3, support=support, k=2)
    assert exc.value.maximum == 1
    with pytest.raises(TypeError, match="`support` is only accepted with a dense `cost`"):
        gm.k_best_assignments(sp.csr_array(np.ones((2, 2))), 1, support=np.ones((2, 2), bool))
    with pytest.raises(ValueError, match="constraint='rows' matches every row"):
        gm.k_best_assignments(np.ones((3, 2)), 1, constraint="rows")
