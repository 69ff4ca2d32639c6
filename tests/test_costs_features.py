"""Costs on a support (against scipy's dense cdist) and the new feature detectors.

Oracles: ``scipy.spatial.distance.cdist`` on the full table, read at the support pairs;
``skimage.color.rgb2gray``; planted shapes whose edges are known.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.distance import cdist

from globalmatch.evaluation import label_by_identity, label_homography_matches, summarize
from globalmatch.images.costs import descriptor_distance, squared_distance
from globalmatch.images.features import compute_descriptors, detect_edges, to_gray, to_uint8_gray


def _support(rng, n1, n2, m):
    return rng.integers(0, n1, m), rng.integers(0, n2, m)


@pytest.mark.parametrize("d", [1, 2, 3, 7])
def test_squared_distance_matches_cdist(rng, d):
    p, q = rng.normal(size=(20, d)), rng.normal(size=(15, d))
    r, c = _support(rng, 20, 15, 100)
    expected = cdist(p, q, "sqeuclidean")[r, c]
    np.testing.assert_allclose(squared_distance(p, q, r, c, chunk_size=7), expected, rtol=1e-12)


@pytest.mark.parametrize("metric", ["euclidean", "sqeuclidean", "cosine"])
def test_real_descriptor_distances_match_cdist(rng, metric):
    a, b = rng.normal(size=(30, 16)), rng.normal(size=(25, 16))
    r, c = _support(rng, 30, 25, 200)
    got = descriptor_distance(a, b, r, c, metric=metric, chunk_size=13)
    np.testing.assert_allclose(got, cdist(a, b, metric)[r, c], rtol=1e-10, atol=1e-12)


def test_hamming_distance_counts_bits_like_cdist(rng):
    a = rng.integers(0, 256, (20, 32), dtype=np.uint8)
    b = rng.integers(0, 256, (10, 32), dtype=np.uint8)
    r, c = _support(rng, 20, 10, 80)
    bits_a, bits_b = np.unpackbits(a, axis=1), np.unpackbits(b, axis=1)
    expected = cdist(bits_a, bits_b, "hamming")[r, c] * 256
    np.testing.assert_allclose(descriptor_distance(a, b, r, c, metric="hamming"), expected)


def test_cost_errors():
    with pytest.raises(ValueError, match="same dimension"):
        squared_distance(np.zeros((2, 2)), np.zeros((2, 3)), [0], [0])
    with pytest.raises(ValueError, match=r"`rows` must index the 2 rows of `points1`"):
        squared_distance(np.zeros((2, 2)), np.zeros((2, 2)), [2], [0])
    with pytest.raises(ValueError, match="`metric` must be one of"):
        descriptor_distance(np.zeros((1, 2)), np.zeros((1, 2)), [0], [0], metric="l1")
    with pytest.raises(TypeError, match="dtype uint8"):
        descriptor_distance(np.zeros((1, 2)), np.zeros((1, 2)), [0], [0], metric="hamming")
    with pytest.raises(ValueError, match="has a zero row"):
        descriptor_distance(np.zeros((1, 2)), np.ones((1, 2)), [0], [0], metric="cosine")
    with pytest.raises(ValueError, match="`descriptors1` must be finite"):
        descriptor_distance([[np.nan, 1.0]], [[1.0, 1.0]], [0], [0])
    with pytest.raises(ValueError, match="same number of columns"):
        descriptor_distance(np.ones((1, 2)), np.ones((1, 3)), [0], [0])


# --------------------------------------------------------------------------------------------
# features


def test_to_gray_matches_skimage(rng):
    from skimage.color import rgb2gray

    rgb = rng.integers(0, 256, (12, 9, 3), dtype=np.uint8)
    np.testing.assert_allclose(to_gray(rgb), rgb2gray(rgb), atol=1e-12)
    rgba = np.concatenate([rgb, np.full((12, 9, 1), 7, np.uint8)], axis=2)
    np.testing.assert_allclose(to_gray(rgba), rgb2gray(rgb), atol=1e-12)
    g = rng.random((5, 5))
    np.testing.assert_array_equal(to_gray(g), g)
    assert to_uint8_gray(g).dtype == np.uint8
    assert to_uint8_gray(g * 100 - 50).max() == 255  # other ranges are normalised
    with pytest.raises(ValueError, match=r"grayscale .* or colour"):
        to_gray(np.zeros((3, 3, 2)))
    with pytest.raises(TypeError, match="real numbers"):
        to_gray(np.zeros((3, 3), dtype=bool))
    with pytest.raises(ValueError, match="finite"):
        to_gray(np.full((3, 3), np.nan))


def test_detect_edges_lie_on_the_planted_edges():
    img = np.zeros((100, 120))
    img[30:70, 40:90] = 1.0
    pts = detect_edges(img, 200, sigma=1.0, min_distance=2, border=5)
    assert len(pts) > 30
    x, y = pts[:, 0], pts[:, 1]
    on_vertical = ((np.abs(x - 39.5) <= 1.5) | (np.abs(x - 89.5) <= 1.5)) & (y >= 28) & (y <= 71)
    on_horizontal = ((np.abs(y - 29.5) <= 1.5) | (np.abs(y - 69.5) <= 1.5)) & (x >= 38) & (x <= 91)
    assert np.all(on_vertical | on_horizontal)
    # thinning: no two points closer than min_distance (Chebyshev)
    gap = np.max(np.abs(pts[:, None] - pts[None]), axis=2) + np.eye(len(pts)) * 99
    assert gap.min() > 2
    assert detect_edges(np.zeros((50, 50)), 10).shape == (0, 2)
    assert detect_edges(img, 0).shape == (0, 2)
    with pytest.raises(ValueError, match="`sigma` must be a positive number"):
        detect_edges(img, sigma=0)


@pytest.mark.parametrize(
    ("kind", "width", "dtype"), [("sift", 128, np.float32), ("orb", 32, np.uint8)]
)
def test_compute_descriptors_are_repeatable_under_translation(rng, kind, width, dtype):
    from scipy import ndimage

    img = ndimage.gaussian_filter(rng.random((120, 140)), 1.0)
    shifted = np.roll(img, 5, axis=1)
    pts = np.column_stack([rng.uniform(40, 90, 30), rng.uniform(40, 80, 30)]).round()
    d1, k1 = compute_descriptors(img, pts, kind=kind)
    d2, k2 = compute_descriptors(shifted, pts + np.array([5.0, 0.0]), kind=kind)
    assert d1.shape[1] == width and d1.dtype == dtype and k1.dtype == np.int64
    np.testing.assert_array_equal(k1, k2)
    metric = "hamming" if kind == "orb" else "euclidean"
    same = descriptor_distance(d1, d2, np.arange(len(k1)), np.arange(len(k2)), metric=metric)
    other = descriptor_distance(
        d1, d2, np.arange(len(k1)), np.roll(np.arange(len(k2)), 1), metric=metric
    )
    assert np.median(same) < 0.2 * np.median(other)
    with pytest.raises(ValueError, match="`kind` must be"):
        compute_descriptors(img, pts, kind="surf")


# --------------------------------------------------------------------------------------------
# evaluation


def test_homography_labels_and_identity_labels():
    h = np.array([[2.0, 0, 1], [0, 2, -1], [0, 0, 1]])
    p1 = np.array([[0.0, 0.0], [1.0, 1.0]])
    p2 = np.array([[1.0, -1.0], [3.0, 1.0], [50.0, 50.0]])
    assert label_homography_matches(p1, p2, [0, 1, 1], [0, 1, 2], h, tol=0.5).tolist() == [
        True,
        True,
        False,
    ]
    with pytest.raises(ValueError, match="`homography` must be a finite 3 x 3"):
        label_homography_matches(p1, p2, [0], [0], np.eye(2))
    correct, unknown = label_by_identity([0, 1, 3, 4], [0, 3, 1, 9], [0, 1, 2], [0, 1, 2])
    assert correct.tolist() == [True, False, False, False]
    assert unknown.tolist() == [False, False, False, True]
    s = summarize(correct, unknown)
    assert (s["matches"], s["correct"], s["wrong"], s["unknown"]) == (4, 1, 2, 1)
    assert s["precision"] == pytest.approx(1 / 3)
    assert np.isnan(summarize([], [])["precision"])
