"""Feature detection and description (globalmatch.images.features): patches, corners, edges,
grayscale conversion and descriptors.

Oracles: direct numpy patch extraction, planted shapes whose corners and edges are known,
``skimage.color.rgb2gray``, and descriptors of a translated copy against those of other points.
"""

from __future__ import annotations

import numpy as np
import pytest

from globalmatch.images.costs import descriptor_distance
from globalmatch.images.features import (
    compute_descriptors,
    detect_corners,
    detect_edges,
    extract_patches,
    to_gray,
    to_uint8_gray,
)

# --------------------------------------------------------------------------------------------
# extract_patches


def _direct_patch(image: np.ndarray, x: float, y: float, size: int) -> np.ndarray:
    h = size // 2
    r, c = round(y), round(x)
    p = image[r - h : r + h + 1, c - h : c + h + 1].astype(float).ravel()
    p = p - p.mean()
    return p / np.linalg.norm(p)


@pytest.mark.parametrize("size", [3, 7, 9])
def test_extract_patches_matches_direct_computation(rng, size):
    image = rng.random((30, 40))
    h = size // 2
    pts = np.column_stack([rng.integers(h, 40 - h, 25), rng.integers(h, 30 - h, 25)]).astype(float)
    pts += rng.uniform(-0.4, 0.4, pts.shape)  # rounds back to the same pixel
    patches, kept = extract_patches(image, pts, size)
    assert kept.dtype == np.int64 and patches.dtype == np.float64
    assert kept.tolist() == list(range(25))
    assert patches.shape == (25, size * size)
    np.testing.assert_allclose(patches.mean(axis=1), 0.0, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(patches, axis=1), 1.0, rtol=1e-12)
    for t, (x, y) in enumerate(pts):
        np.testing.assert_allclose(patches[t], _direct_patch(image, x, y, size), rtol=1e-12)


def test_extract_patches_border_rule(rng):
    image = rng.random((20, 30))  # H = 20 rows, W = 30 columns
    size, h = 7, 3
    pts = np.array(
        [
            [h, h],  # 0: top-left-most allowed centre -> kept
            [h - 1, 10],  # 1: one column too close to the left border -> dropped
            [10, h - 1],  # 2: one row too close to the top -> dropped
            [29 - h, 19 - h],  # 3: bottom-right-most allowed centre -> kept
            [30 - h, 10],  # 4: one column too close to the right -> dropped
            [10, 20 - h],  # 5: one row too close to the bottom -> dropped
            [-50, 10],  # 6: outside the image -> dropped
            [h - 0.4, 10],  # 7: rounds to column h -> kept
            [h - 0.6, 10],  # 8: rounds to column h - 1 -> dropped
            [10, 100],  # 9: outside -> dropped
        ],
        dtype=float,
    )
    patches, kept = extract_patches(image, pts, size)
    assert kept.tolist() == [0, 3, 7]
    assert patches.shape == (3, 49)
    # Row/column order: the patch of the point (x, y) is centred at image[y, x].
    np.testing.assert_allclose(patches[1], _direct_patch(image, 29 - h, 19 - h, size))


def test_extract_patches_drops_flat_patches(rng):
    image = rng.random((20, 20))
    image[:10, :10] = 0.25  # constant block: patches fully inside it are flat
    image[12:, 12:] = 0.0  # zero block: raw patch norm 0 as well
    pts = np.array([[4, 4], [15, 15], [10, 10], [5, 15]], dtype=float)
    patches, kept = extract_patches(image, pts, 5)
    assert kept.tolist() == [2, 3]
    assert np.all(np.isfinite(patches))
    np.testing.assert_allclose(np.linalg.norm(patches, axis=1), 1.0)


def test_extract_patches_empty_and_errors():
    image = np.zeros((10, 10))
    patches, kept = extract_patches(image, np.empty((0, 2)), 5)
    assert patches.shape == (0, 25) and kept.shape == (0,) and kept.dtype == np.int64
    with pytest.raises(ValueError, match="`size` must be odd"):
        extract_patches(image, [[5, 5]], 4)
    with pytest.raises(ValueError, match="`size` must be >= 3"):
        extract_patches(image, [[5, 5]], 1)
    with pytest.raises(ValueError, match="`image` must be 2-D"):
        extract_patches(np.zeros((10, 10, 3)), [[5, 5]], 3)
    with pytest.raises(ValueError, match=r"`points` must have shape \(N, 2\)"):
        extract_patches(image, [1.0, 2.0], 3)
    with pytest.raises(ValueError, match="`points` must be finite"):
        extract_patches(image, [[np.nan, 2.0]], 3)
    with pytest.raises(TypeError, match="`image` must hold real numbers"):
        extract_patches(np.zeros((4, 4), dtype=bool), [[2, 2]], 3)


# --------------------------------------------------------------------------------------------
# detect_corners


def test_detect_corners_xy_order_and_border():
    # A bright rectangle in a wide image: rows 10..29, columns 20..69.
    image = np.zeros((40, 90))
    image[10:30, 20:70] = 1.0
    pts = detect_corners(image, 10, border=3)
    assert pts.dtype == np.float64 and pts.shape == (4, 2)
    # x = column, y = row: every corner is within 2 px of a rectangle corner (x, y).
    expected = np.array([[20, 10], [69, 10], [20, 29], [69, 29]], dtype=float)
    dist = np.abs(pts[:, None, :] - expected[None, :, :]).max(axis=2)
    assert np.all(dist.min(axis=1) <= 2)
    assert np.all(dist.min(axis=0) <= 2)
    # Raster order (row, then column).
    assert np.all(np.diff(pts[:, 1] * 1000 + pts[:, 0]) > 0)
    # A border larger than the distance of the rectangle to the edge removes every corner.
    assert detect_corners(image, 10, border=21).shape == (0, 2)


def test_detect_corners_spacing_border_and_count(rng):
    image = rng.random((120, 160))
    pts = detect_corners(image, 60, min_distance=6, border=10)
    assert 0 < len(pts) <= 60
    assert np.all((pts[:, 0] >= 10) & (pts[:, 0] < 150) & (pts[:, 1] >= 10) & (pts[:, 1] < 110))
    cheb = np.abs(pts[:, None, :] - pts[None, :, :]).max(axis=2)
    np.fill_diagonal(cheb, np.inf)
    assert cheb.min() >= 6
    np.testing.assert_array_equal(pts, detect_corners(image, 60, min_distance=6, border=10))


def test_detect_corners_bucketing_spreads_points():
    # Strong corners on the left half, weak (10x lower contrast) ones on the right half.
    image = np.zeros((64, 128))
    for r in range(8, 56, 12):
        for c in range(8, 120, 12):
            image[r : r + 6, c : c + 6] = 1.0 if c < 64 else 0.1
    # Strongest-first would take every pick from the left half; round-robin over a 1 x 2
    # grid alternates between the halves.
    pts = detect_corners(image, 16, border=4, grid=(1, 2), threshold_rel=0.0)
    assert len(pts) == 16
    assert np.sum(pts[:, 0] < 64) == 8 and np.sum(pts[:, 0] >= 64) == 8
    one_cell = detect_corners(image, 16, border=4, grid=(1, 1), threshold_rel=0.0)
    assert np.all(one_cell[:, 0] < 64)


def test_detect_corners_degenerate_inputs():
    assert detect_corners(np.zeros((50, 50)), 10).shape == (0, 2)
    assert detect_corners(np.eye(50), 0).shape == (0, 2)
    assert detect_corners(np.eye(10), 5, border=5).shape == (0, 2)
    with pytest.raises(ValueError, match="`method`"):
        detect_corners(np.eye(20), 5, method="fast")
    with pytest.raises(ValueError, match="`n_points` must be >= 0"):
        detect_corners(np.eye(20), -1)
    with pytest.raises(ValueError, match="`image` must be 2-D"):
        detect_corners(np.zeros((20, 20, 3)))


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
