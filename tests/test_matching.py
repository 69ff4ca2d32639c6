"""select_matches, choose_k and the image pipeline, against brute force and planted scenes.

Oracles: brute-force enumeration of every partial matching (``_oracles.brute_force``) for
exact k, the full curve and the marginal rule; planted image pairs whose true matches are known
by construction (a textured image and its shifted copy).
"""

from __future__ import annotations

import numpy as np
import pytest

from _oracles import brute_force, close, random_instance
from globalmatch import InfeasibleError
from globalmatch.images.selection import choose_k, select_matches
from globalmatch.images.sequence import match_sequence
from globalmatch.images.two_view import match_images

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


# --------------------------------------------------------------------------------------------
# match_images on planted pairs


def _textured(rng, h=90, w=120):
    from scipy import ndimage

    return ndimage.gaussian_filter(rng.random((h, w)), 1.0)


def test_match_images_rectified_recovers_a_planted_disparity(rng):
    left = _textured(rng)
    right = np.roll(left, -6, axis=1)  # x2 = x1 - 6: disparity 6
    res = match_images(
        left, right, rectified=True, band=0.5, min_disparity=0, max_disparity=10, n_points=150
    )
    assert res.k >= 0.9 * len(res.points1) and res.status == "optimal" and res.rule == "auto"
    m = res.matches
    inside = m[:, 0] >= 6 + 8  # away from the wrapped-around columns
    np.testing.assert_array_equal(m[inside, 0] - m[inside, 2], 6)
    np.testing.assert_array_equal(m[:, 1], m[:, 3])
    assert np.all(res.pair_scores > 0.8)
    assert set(res.stage_times) == {"features", "support", "costs", "solve"}


def test_match_images_with_a_fundamental_matrix_equals_the_rectified_band(rng):
    left = _textured(rng)
    right = np.roll(left, -4, axis=1)
    f_rect = np.array([[0.0, 0, 0], [0, 0, -1], [0, 1, 0]])
    a = match_images(left, right, rectified=True, band=1.0, n_points=120, k=40)
    b = match_images(left, right, fundamental=f_rect, band=1.0, n_points=120, k=40)
    assert a.n_support == b.n_support
    np.testing.assert_array_equal(a.row_ind, b.row_ind)
    np.testing.assert_array_equal(a.col_ind, b.col_ind)


def test_match_images_exact_k_and_errors(rng):
    left = _textured(rng)
    right = np.roll(left, -3, axis=1)
    res = match_images(left, right, rectified=True, band=0.5, n_points=80, k=10)
    assert res.k == 10 and res.rule == "given"
    with pytest.raises(InfeasibleError, match="at most"):
        match_images(left, right, rectified=True, band=0.5, n_points=80, k=10_000)
    with pytest.raises(ValueError, match="not both"):
        match_images(left, right, rectified=True, fundamental=np.eye(3))
    with pytest.raises(ValueError, match="same size"):
        match_images(left, right[:, :-1], rectified=True)
    with pytest.raises(ValueError, match="no candidate pair"):
        match_images(
            left, right, rectified=True, band=0.5, min_disparity=50, max_disparity=51, n_points=30
        )
    with pytest.raises(ValueError, match="`min_disparity` needs `rectified=True`"):
        match_images(left, right, min_disparity=0)
    with pytest.raises(ValueError, match="`band` must be"):
        match_images(left, right, rectified=True, band=-1)
    with pytest.raises(ValueError, match="`detector` must be"):
        match_images(left, right, detector="fast")
    with pytest.raises(ValueError, match="no usable feature in `image1`"):
        match_images(np.zeros((40, 40)), right, rectified=False, max_disparity=5)
    with pytest.raises(ValueError, match="`image1` must be a grayscale"):
        match_images(np.zeros((4, 4, 2)), right)


def test_match_images_is_deterministic(rng):
    left = _textured(rng)
    right = np.roll(left, -5, axis=1)
    a = match_images(left, right, max_disparity=8, n_points=100)
    b = match_images(left.copy(), right.copy(), max_disparity=8, n_points=100)
    np.testing.assert_array_equal(a.matches, b.matches)


def test_match_images_accepts_colour_and_given_points(rng):
    left = _textured(rng)
    right = np.roll(left, -5, axis=1)
    colour = np.repeat(left[..., None], 3, axis=2)
    pts = np.array([[40.0, 30.0], [60.0, 50.0], [80.0, 70.0]])
    res = match_images(
        colour, right, points1=pts, points2=pts - [5, 0], max_disparity=8, min_correlation=0.5
    )
    assert res.k == 3
    np.testing.assert_array_equal(res.row_ind, res.col_ind)


# --------------------------------------------------------------------------------------------
# match_sequence


def test_match_sequence_tracks_a_pan(rng):
    scene = _textured(rng, 90, 170)
    frames = [scene[:, 4 * f : 4 * f + 120] for f in range(5)]
    seq = match_sequence(frames, max_disparity=7, n_points=120)
    complete = seq.tracks.complete()
    assert complete.n_tracks > 30
    pts = complete.points(seq.points)  # (F, T, 2)
    steps = np.diff(pts[..., 0], axis=0)
    # the scene moves 4 px left per frame: every complete track must follow it exactly
    np.testing.assert_array_equal(steps, -4.0)
    np.testing.assert_array_equal(np.diff(pts[..., 1], axis=0), 0.0)


def test_match_sequence_errors(rng):
    frame = _textured(rng)
    with pytest.raises(ValueError, match="at least 2 images"):
        match_sequence([frame])
    with pytest.raises(ValueError, match="same size"):
        match_sequence([frame, frame[:-2]])
    with pytest.raises(ValueError, match="one array per frame"):
        match_sequence([frame, frame], points=[np.zeros((1, 2))])
    with pytest.raises(ValueError, match="`max_disparity` must be"):
        match_sequence([frame, frame], max_disparity=-1)


@pytest.mark.parametrize("descriptor", ["sift", "orb"])
def test_match_images_with_opencv_descriptors_recovers_the_shift(rng, descriptor):
    left = _textured(rng, 120, 160)
    right = np.roll(left, -5, axis=1)
    res = match_images(
        left, right, rectified=True, band=0.5, min_disparity=0, max_disparity=9, n_points=150,
        descriptor=descriptor, k=30,
    )  # fmt: skip
    assert res.k == 30 and not res.maximize
    d = res.matches[:, 0] - res.matches[:, 2]
    assert np.mean(d == 5) > 0.9
    assert res.full_curve()[30] == pytest.approx(res.pair_scores.sum())


def test_match_images_with_given_descriptors(rng):
    left = _textured(rng)
    right = np.roll(left, -5, axis=1)
    pts = np.array([[40.0, 30.0], [60.0, 50.0], [80.0, 70.0]])
    desc = rng.normal(size=(3, 8))
    res = match_images(left, right, points1=pts, points2=pts[::-1] - [5, 0],
                       descriptors1=desc, descriptors2=desc[::-1], max_disparity=60,
                       max_distance=1.0)  # fmt: skip
    assert res.k == 3 and res.row_ind.tolist() == [0, 1, 2] and res.col_ind.tolist() == [2, 1, 0]
    np.testing.assert_allclose(res.pair_scores, 0.0)
    with pytest.raises(ValueError, match="`max_distance` is needed"):
        match_images(left, right, points1=pts, points2=pts, descriptors1=desc,
                     descriptors2=desc, max_disparity=60)  # fmt: skip
    with pytest.raises(ValueError, match="give both"):
        match_images(left, right, points1=pts, points2=pts, descriptors1=desc)
    with pytest.raises(ValueError, match="need the `points1`"):
        match_images(left, right, descriptors1=desc, descriptors2=desc)
    with pytest.raises(ValueError, match="one row per point"):
        match_images(left, right, points1=pts, points2=pts, descriptors1=desc[:2],
                     descriptors2=desc, max_distance=1.0)  # fmt: skip
    with pytest.raises(ValueError, match="`descriptor` must be"):
        match_images(left, right, descriptor="surf")


def test_old_names_are_gone():
    """The result fields have one name each: the old aliases raise AttributeError."""
    from globalmatch import Support
    from globalmatch.baselines.correlation import greedy_matching

    sel = select_matches([0.9, 0.85, 0.3, 0.95], Support((2, 2), [0, 0, 1, 1], [0, 1, 0, 1]))
    rng = np.random.default_rng(0)
    left = rng.random((60, 80))
    res = match_images(left, np.roll(left, -5, axis=1), rectified=True, band=0.5,
                       min_disparity=0, max_disparity=8, n_points=60)  # fmt: skip
    base = greedy_matching([0.9, 0.85, 0.3, 0.95], [0, 0, 1, 1], [0, 1, 0, 1])
    for obj, names in ((sel, ("rows", "cols")), (res, ("rows", "cols", "times")),
                       (base, ("rows", "cols"))):  # fmt: skip
        for name in names:
            with pytest.raises(AttributeError):
                getattr(obj, name)
    assert sel.objective == pytest.approx(sel.pair_scores.sum()) == pytest.approx(1.85)
    assert res.objective == pytest.approx(res.pair_scores.sum())
    assert not base.success and base.status == "heuristic"
    with pytest.raises(ImportError):
        from globalmatch.images.two_view import choose_k  # noqa: F401
