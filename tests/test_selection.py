"""Choosing the matches on a scored support (globalmatch.images.selection): select_matches and
choose_k.

Oracles: brute-force enumeration of every partial matching (``_oracles.brute_force``) for
exact k, the full curve and the marginal and knee rules; hand-built curves for choose_k.
"""

from __future__ import annotations

import numpy as np
import pytest

from _oracles import brute_force, close, random_instance
from globalmatch import InfeasibleError
from globalmatch.images.selection import choose_k, select_matches

# --------------------------------------------------------------------------------------------
# select_matches on tiny instances: brute force


def _total(inst, rows, cols) -> float:
    lookup = dict(zip(zip(inst.rows.tolist(), inst.cols.tolist()), inst.values.tolist()))
    return sum(lookup[(i, j)] for i, j in zip(rows.tolist(), cols.tolist()))


@pytest.mark.parametrize("maximize", [True, False])
def test_exact_k_and_curve_match_brute_force(rng, maximize):
    for _ in range(30):
        inst = random_instance(rng, int(rng.integers(1, 7)), int(rng.integers(1, 7)), 0.6)
        if inst.nnz == 0:
            continue
        bf = brute_force(inst, maximize=maximize)
        full = select_matches(
            inst.values, inst.rows, inst.cols, inst.shape, k="max", maximize=maximize
        )
        assert full.k == bf.max_size
        np.testing.assert_allclose(full.curve, bf.best, atol=1e-9 * inst.scale)
        for k in range(bf.max_size + 1):
            sel = select_matches(
                inst.values, inst.rows, inst.cols, inst.shape, k=k, maximize=maximize
            )
            assert sel.k == k and sel.rule == "given"
            assert close(_total(inst, sel.row_ind, sel.col_ind), bf.best[k], inst.scale)
            # scores are the support values of the matched pairs
            assert close(float(sel.pair_scores.sum()), bf.best[k], inst.scale)
            assert np.all(np.diff(sel.row_ind) > 0)
            assert np.unique(sel.col_ind).size == sel.k


@pytest.mark.parametrize("maximize", [True, False])
def test_auto_rule_is_the_marginal_rule_on_the_brute_force_curve(rng, maximize):
    for _ in range(40):
        inst = random_instance(rng, int(rng.integers(1, 7)), int(rng.integers(1, 7)), 0.6)
        if inst.nnz == 0:
            continue
        threshold = float(rng.uniform(-3, 3))
        bf = brute_force(inst, maximize=maximize)
        sel = select_matches(
            inst.values,
            inst.rows,
            inst.cols,
            inst.shape,
            k="auto",
            threshold=threshold,
            maximize=maximize,
        )
        gains = np.diff(bf.best)
        tol = 1e-9 * inst.scale
        # k* pays: every increment up to k* passes the threshold, the next one does not
        # (ties at the threshold may go either way).
        if maximize:
            assert np.all(gains[: sel.k] >= threshold - tol)
            assert sel.k == bf.max_size or gains[sel.k] <= threshold + tol
        else:
            assert np.all(gains[: sel.k] <= threshold + tol)
            assert sel.k == bf.max_size or gains[sel.k] >= threshold - tol
        assert close(_total(inst, sel.row_ind, sel.col_ind), bf.best[sel.k], inst.scale)
        # the curve of the auto solve is in the original units
        np.testing.assert_allclose(sel.curve, bf.best[: sel.curve.size], atol=tol)
        # without the curve (the free problem one row at a time): the same size and total
        fast = select_matches(
            inst.values,
            inst.rows,
            inst.cols,
            inst.shape,
            k="auto",
            threshold=threshold,
            maximize=maximize,
            curve=False,
        )
        assert fast.curve is None and fast.assignment.curve is None and fast.rule == "auto"
        assert fast.k == sel.k
        assert close(_total(inst, fast.row_ind, fast.col_ind), bf.best[sel.k], inst.scale)
        assert close(float(fast.pair_scores.sum()), bf.best[sel.k], inst.scale)


@pytest.mark.parametrize("k", ["auto", "max", "knee", 2])
def test_select_matches_without_curve_same_matches(rng, k):
    # float scores: no ties, so the matches themselves are the same
    for _ in range(10):
        inst = random_instance(rng, 30, 30, 0.2, plant_rows=True)
        kw = {"k": k, "threshold": 2.0}
        sel = select_matches(inst.values, inst.rows, inst.cols, inst.shape, **kw)
        fast = select_matches(inst.values, inst.rows, inst.cols, inst.shape, curve=False, **kw)
        assert np.array_equal(fast.row_ind, sel.row_ind) and np.array_equal(
            fast.col_ind, sel.col_ind
        )
        assert fast.curve is None  # "knee" too: two free solves, no curve
    with pytest.raises(TypeError, match="`curve`"):
        select_matches([1.0], [0], [0], (1, 1), curve=1)


def test_knee_rule_solves_at_the_knee_of_the_full_curve(rng):
    inst = random_instance(rng, 7, 7, 0.7, low=0.0, high=1.0)
    bf = brute_force(inst, maximize=True)
    sel = select_matches(inst.values, inst.rows, inst.cols, inst.shape, k="knee")
    assert sel.k == choose_k(bf.best, rule="knee")
    assert close(float(sel.pair_scores.sum()), bf.best[sel.k], inst.scale)


def test_select_matches_errors():
    with pytest.raises(InfeasibleError, match="at most") as info:
        select_matches([1.0, 2.0], [0, 1], [0, 0], (2, 2), k=2)
    assert info.value.maximum == 1
    with pytest.raises(ValueError, match="`k` must be an int or one of"):
        select_matches([1.0], [0], [0], (1, 1), k="all")
    with pytest.raises(ValueError, match="`k` must be >= 0"):
        select_matches([1.0], [0], [0], (1, 1), k=-1)
    with pytest.raises(TypeError, match="`k` must be an int"):
        select_matches([1.0], [0], [0], (1, 1), k=1.5)
    with pytest.raises(ValueError, match="`threshold` must be finite"):
        select_matches([1.0], [0], [0], (1, 1), threshold=np.nan)


# --------------------------------------------------------------------------------------------
# choose_k


def test_choose_k_threshold_counts_paying_increments():
    curve = np.cumsum([0.0, 0.95, 0.9, 0.85, 0.5, 0.1])
    assert choose_k(curve, threshold=0.8) == 3
    assert choose_k(curve, threshold=0.0) == 5
    assert choose_k(curve, threshold=1.0) == 0
    # costs: increments must stay below the threshold
    assert choose_k(-curve, threshold=-0.8, maximize=False) == 3


def test_choose_k_knee_of_a_two_slope_curve():
    # slope 1 for 10 steps, then slope 0.1: the knee is at 10
    curve = np.concatenate([np.arange(11.0), 10 + 0.1 * np.arange(1, 31)])
    assert choose_k(curve, rule="knee") == 10
    assert choose_k(np.arange(5.0), rule="knee") == 0  # a straight line has no knee
    assert choose_k([0.0, -1.0, -2.0], rule="knee") == 0


def test_choose_k_errors():
    with pytest.raises(ValueError, match="`curve` must be a non-empty 1-D array"):
        choose_k([])
    with pytest.raises(ValueError, match="`curve` must be finite"):
        choose_k([0.0, np.nan])
    with pytest.raises(ValueError, match="`rule` must be"):
        choose_k([0.0, 1.0], rule="elbow")
