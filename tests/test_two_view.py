"""Two-view matching of images (globalmatch.images.two_view.match_images) on planted pairs:
correlation and descriptor paths, exact k, bad input; the result fields have one name each.

Oracles: image pairs built by shifting a textured image, so the true match of every feature is
known by construction; the rectified band against the equivalent fundamental matrix.
"""

from __future__ import annotations

import numpy as np
import pytest

from globalmatch import InfeasibleError
from globalmatch.images.selection import select_matches
from globalmatch.images.two_view import match_images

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


@pytest.mark.parametrize("descriptor", ["sift", "orb"])
def test_match_images_with_opencv_descriptors_recovers_the_shift(rng, descriptor):
    left = _textured(rng, 160, 200)  # room for ORB: it drops keypoints within 31 px of a border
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
