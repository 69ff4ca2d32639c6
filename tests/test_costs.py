"""Costs on a support (globalmatch.images.costs): squared distances, descriptor distances and
patch correlation.

Oracles: ``scipy.spatial.distance.cdist`` and the dense product ``x @ y.T`` on the full table,
read at the support pairs; ``numpy.corrcoef`` of the raw patches for the correlation of
normalised patches.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.distance import cdist

from globalmatch.images.costs import descriptor_distance, patch_correlation, squared_distance
from globalmatch.images.features import extract_patches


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
# patch_correlation


@pytest.mark.parametrize("chunk_size", [1, 5, 1 << 16])
def test_patch_correlation_matches_dense(rng, chunk_size):
    x = rng.standard_normal((12, 9))
    y = rng.standard_normal((15, 9))
    dense = x @ y.T
    mask = rng.random((12, 15)) < 0.3
    rows, cols = np.nonzero(mask)
    values = patch_correlation(x, y, rows, cols, chunk_size=chunk_size)
    assert values.dtype == np.float64 and values.shape == rows.shape
    np.testing.assert_allclose(values, dense[rows, cols], rtol=1e-12, atol=1e-12)
    # Any order of the pairs, repeated pairs included.
    perm = rng.permutation(np.r_[np.arange(rows.size), np.arange(3)])
    np.testing.assert_allclose(
        patch_correlation(x, y, rows[perm], cols[perm], chunk_size=chunk_size),
        dense[rows[perm], cols[perm]],
        rtol=1e-12,
        atol=1e-12,
    )


def test_patch_correlation_of_normalised_patches_is_ncc(rng):
    image1, image2 = rng.random((20, 20)), rng.random((20, 20))
    pts = np.array([[5.0, 5.0], [10.0, 12.0], [14.0, 6.0]])
    x, _ = extract_patches(image1, pts, 5)
    y, _ = extract_patches(image2, pts, 5)
    rows, cols = np.repeat(np.arange(3), 3), np.tile(np.arange(3), 3)
    values = patch_correlation(x, y, rows, cols)
    for v, i, j in zip(values, rows, cols):
        a = image1[pts[i, 1].astype(int) - 2 :, pts[i, 0].astype(int) - 2 :][:5, :5].ravel()
        b = image2[pts[j, 1].astype(int) - 2 :, pts[j, 0].astype(int) - 2 :][:5, :5].ravel()
        assert v == pytest.approx(np.corrcoef(a, b)[0, 1], abs=1e-12)
    # A patch correlates perfectly with itself.
    np.testing.assert_allclose(patch_correlation(x, x, [0, 1, 2], [0, 1, 2]), 1.0)


def test_patch_correlation_empty_and_errors():
    x, y = np.ones((3, 4)), np.ones((2, 4))
    out = patch_correlation(x, y, np.empty(0, np.int64), np.empty(0, np.int64))
    assert out.shape == (0,) and out.dtype == np.float64
    with pytest.raises(ValueError, match="same number of columns"):
        patch_correlation(x, np.ones((2, 5)), [0], [0])
    with pytest.raises(ValueError, match="`cols` must index the 2 rows of `patches2`"):
        patch_correlation(x, y, [0], [2])
    with pytest.raises(ValueError, match="`rows` must index"):
        patch_correlation(x, y, [-1], [0])
    with pytest.raises(ValueError, match="same length"):
        patch_correlation(x, y, [0, 1], [0])
    with pytest.raises(TypeError, match="`rows` must hold integers"):
        patch_correlation(x, y, [0.5], [0])
