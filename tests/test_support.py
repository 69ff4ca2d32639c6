"""Supports: epipolar band, rectified band, radius, box, intersections and unions.

Oracles: brute-force dense ``n1 x n2`` numpy on small sets (homogeneous matrix products, an
independent formula), pairs that sit exactly on a band edge in exact arithmetic, an
independently built ``F = K2^-T [t]x R K1^-1``, Python sets for intersections and unions, and the
ground-truth tracks of the Oxford VGG Merton College I data.
"""

from __future__ import annotations

import os
import tracemalloc
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from globalmatch import Support
from globalmatch.images.support import (
    box_support,
    epipolar_band,
    epipolar_distance,
    fundamental_from_projections,
    intersect_supports,
    radius_support,
    rectified_band,
    union_supports,
)

RECTIFIED_F = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])
SETTINGS = settings(
    max_examples=150,
    deadline=None,
    derandomize=True,
    database=None,
    suppress_health_check=[HealthCheck.too_slow],
)

# --------------------------------------------------------------------------------------------
# oracles and generators


def brute_epipolar(p1, p2, F, symmetric=False):
    """Dense (n1, n2) distances from homogeneous products (no shared code with the package)."""
    X1 = np.column_stack([p1, np.ones(len(p1))])
    X2 = np.column_stack([p2, np.ones(len(p2))])
    L = X1 @ np.asarray(F, float).T  # row i: the line F x1_i in image 2
    d = np.abs(L @ X2.T) / np.hypot(L[:, 0], L[:, 1])[:, None]
    if symmetric:
        M = X2 @ np.asarray(F, float)  # row j: the line F^T x2_j in image 1
        d = np.maximum(d, (np.abs(M @ X1.T) / np.hypot(M[:, 0], M[:, 1])[:, None]).T)
    return d


def as_mask(support, shape):
    rows, cols = (support.rows, support.cols) if isinstance(support, Support) else support
    mask = np.zeros(shape, dtype=bool)
    mask[rows, cols] = True
    return mask


def assert_support(support, shape):
    """A Support of this shape: int64, read-only, equal lengths, in range, sorted by row then
    column, unique."""
    assert isinstance(support, Support) and support.shape == tuple(shape)
    rows, cols = support.rows, support.cols
    assert not rows.flags.writeable and not cols.flags.writeable
    assert rows.dtype == np.int64 and cols.dtype == np.int64
    assert rows.shape == cols.shape and rows.ndim == 1
    if len(rows):
        assert rows.min() >= 0 and rows.max() < shape[0]
        assert cols.min() >= 0 and cols.max() < shape[1]
        keys = rows * shape[1] + cols
        assert np.all(np.diff(keys) > 0)


def assert_matches_oracle(support, dist, bound, rtol=1e-9):
    """``support`` equals {dist <= bound} except for pairs within rounding of the edge."""
    got = as_mask(support, dist.shape)
    want = dist <= bound
    edge = np.abs(dist - bound) <= rtol * (1.0 + bound)
    wrong = (got != want) & ~edge
    assert not wrong.any(), f"{int(wrong.sum())} pairs differ, e.g. {np.argwhere(wrong)[:3]}"


def rank2_f(rng, e2, e1):
    """A random rank-2 F with left null vector e2 (e2^T F = 0) and right null vector e1."""

    def complement(e):
        q, _ = np.linalg.qr(np.column_stack([np.asarray(e, float), rng.normal(size=(3, 2))]))
        return q[:, 1:]

    return complement(e2) @ rng.normal(size=(2, 2)) @ complement(e1).T


def epipole_case(kind, rng):
    """Homogeneous epipole e2 for the scenario ``kind`` (image about 100 x 100 px)."""
    return {
        "inside": [rng.uniform(20, 80), rng.uniform(20, 80), 1.0],
        "outside": [rng.uniform(-300, -150), rng.uniform(0, 100), 1.0],
        "far": [1e4 * rng.normal(), 1e4, 1.0],
        "very_far": [3e7, 1e7 * rng.normal(), 1.0],
        "infinity": [1.0, rng.normal(), 0.0],
    }[kind]


KINDS = ["inside", "outside", "far", "very_far", "infinity"]


def data_root() -> Path:
    env = os.environ.get("GLOBALMATCH_DATA")
    if env:
        return Path(env)
    return Path(__file__).resolve().parents[1].parent / "shared" / "data"


# --------------------------------------------------------------------------------------------
# epipolar_band against brute force


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("seed", range(12))
def test_epipolar_band_matches_brute_force(kind, seed):
    rng = np.random.default_rng([seed, KINDS.index(kind)])
    F = rank2_f(rng, epipole_case(kind, rng), [rng.uniform(0, 100), rng.uniform(0, 100), 1.0])
    n1, n2 = int(rng.integers(1, 50)), int(rng.integers(1, 70))
    p1 = rng.uniform(0, 100, (n1, 2))
    p2 = rng.uniform(0, 100, (n2, 2))
    delta = float(rng.choice([0.0, 0.3, 2.0, 15.0]))
    for symmetric in (False, True):
        support = epipolar_band(p1, p2, F, max_distance=delta, symmetric=symmetric)
        assert_support(support, (n1, n2))
        assert_matches_oracle(support, brute_epipolar(p1, p2, F, symmetric), delta)


@pytest.mark.parametrize("kind", KINDS)
def test_epipolar_band_is_exactly_the_distance_test(kind, rng):
    """The band is {epipolar_distance <= max_distance}, bit for bit, for any chunk size."""
    F = rank2_f(rng, epipole_case(kind, rng), [50.0, 50.0, 1.0])
    p1 = rng.uniform(0, 100, (40, 2))
    p2 = rng.uniform(0, 100, (60, 2))
    rows, cols = np.meshgrid(np.arange(40), np.arange(60), indexing="ij")
    rows, cols = rows.ravel(), cols.ravel()
    for symmetric in (False, True):
        d = epipolar_distance(p1, p2, F, rows, cols, symmetric=symmetric)
        keep = d <= 2.0
        for chunk_size in (1, 5, 97, 1 << 20):
            supp = epipolar_band(
                p1, p2, F, max_distance=2.0, symmetric=symmetric, chunk_size=chunk_size
            )
            r, c = supp.rows, supp.cols
            np.testing.assert_array_equal(r, rows[keep])
            np.testing.assert_array_equal(c, cols[keep])


def test_epipolar_distance_matches_brute_force(rng):
    F = rank2_f(rng, [30.0, 70.0, 1.0], [60.0, 20.0, 1.0])
    p1, p2 = rng.uniform(0, 100, (20, 2)), rng.uniform(0, 100, (30, 2))
    rows, cols = rng.integers(0, 20, 50), rng.integers(0, 30, 50)
    for symmetric in (False, True):
        d = epipolar_distance(p1, p2, F, rows, cols, symmetric=symmetric)
        assert d.dtype == np.float64 and d.shape == (50,)
        np.testing.assert_allclose(
            d, brute_epipolar(p1, p2, F, symmetric)[rows, cols], rtol=1e-9, atol=1e-9
        )
    assert epipolar_distance(p1, p2, F, [], []).shape == (0,)


def test_epipolar_band_scale_and_sign_of_f_do_not_matter(rng):
    F = rank2_f(rng, [50.0, 40.0, 1.0], [10.0, 90.0, 1.0])
    p1, p2 = rng.uniform(0, 100, (30, 2)), rng.uniform(0, 100, (40, 2))
    ref = as_mask(epipolar_band(p1, p2, F, max_distance=3.0), (30, 40))
    d = brute_epipolar(p1, p2, F)
    edge = np.abs(d - 3.0) <= 1e-9
    for scale in (-1.0, 1e-6, 1e6):
        got = as_mask(epipolar_band(p1, p2, scale * F, max_distance=3.0), (30, 40))
        assert not ((got != ref) & ~edge).any()


def test_points_near_the_epipole(rng):
    """Points of image 2 clustered at e2 (all lines pass near them), points of image 1 at e1."""
    e1, e2 = np.array([40.0, 60.0]), np.array([55.0, 45.0])
    F = rank2_f(rng, [*e2, 1.0], [*e1, 1.0])
    p1 = np.vstack([e1 + rng.normal(scale=1e-3, size=(10, 2)), rng.uniform(0, 100, (20, 2))])
    p2 = np.vstack([e2 + rng.normal(scale=0.5, size=(30, 2)), rng.uniform(0, 100, (30, 2))])
    for delta in (0.0, 0.2, 1.0, 4.0):
        support = epipolar_band(p1, p2, F, max_distance=delta)
        assert_support(support, (30, 60))
        assert_matches_oracle(support, brute_epipolar(p1, p2, F), delta)


def test_band_edge_is_inclusive_in_exact_arithmetic():
    # Pencil through the origin: F x1 = (-y1, x1, 0), the line through 0 and x1.
    F = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
    p1 = [[3.0, 4.0]]
    # Distance |3 y - 4 x| / 5: 3, 3, 3 + 2**-40 (outside), 0.
    p2 = [[0.0, 5.0], [-3.0, 0.0], [0.0, 5.0 + 2.0**-38], [6.0, 8.0]]
    supp = epipolar_band(p1, p2, F, max_distance=3.0)
    rows, cols = supp.rows, supp.cols
    assert cols.tolist() == [0, 1, 3]
    # Vertical lines x2 = x1 (epipole at infinity): |x2 - x1| <= 2 exactly.
    G = np.array([[0.0, 0.0, -1.0], [0.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    q1 = [[10.0, 0.0], [50.0, 7.0]]
    q2 = [[12.0, 99.0], [8.0, -5.0], [12.0 + 2.0**-40, 1.0], [48.0, 3.0], [52.5, 0.0]]
    supp = epipolar_band(q1, q2, G, max_distance=2.0)
    rows, cols = supp.rows, supp.cols
    assert list(zip(rows.tolist(), cols.tolist())) == [(0, 0), (0, 1), (1, 3)]


@pytest.mark.parametrize("tiny", [1e-190, 1e-12, 0.0])
def test_epipole_numerically_at_infinity(rng, tiny):
    """e2 = (1, 0.3, tiny): finite but astronomically far, or exactly at infinity."""
    F = rank2_f(rng, [1.0, 0.3, tiny], [50.0, 50.0, 1.0])
    p1, p2 = rng.uniform(0, 100, (40, 2)), rng.uniform(0, 100, (50, 2))
    for delta in (0.0, 2.0):
        support = epipolar_band(p1, p2, F, max_distance=delta, chunk_size=100)
        assert_support(support, (40, 50))
        assert_matches_oracle(support, brute_epipolar(p1, p2, F), delta)


def test_rectified_f_equals_rectified_band(rng):
    # Integer rows, so many pairs sit exactly on the edge |y2 - y1| = max_dy.
    p1 = np.column_stack([rng.uniform(0, 200, 300), rng.integers(0, 60, 300)]).astype(float)
    p2 = np.column_stack([rng.uniform(0, 200, 400), rng.integers(0, 60, 400)]).astype(float)
    p2[:100, 1] += rng.uniform(-1, 1, 100)
    for delta in (0.0, 1.0, 2.5):
        band = epipolar_band(p1, p2, RECTIFIED_F, max_distance=delta, chunk_size=333)
        ref = rectified_band(p1, p2, max_dy=delta)
        np.testing.assert_array_equal(band.rows, ref.rows)
        np.testing.assert_array_equal(band.cols, ref.cols)
        sym = epipolar_band(p1, p2, RECTIFIED_F, max_distance=delta, symmetric=True)
        np.testing.assert_array_equal(sym.rows, ref.rows)
        np.testing.assert_array_equal(sym.cols, ref.cols)


def test_rectified_band_with_disparity_is_an_intersection(rng):
    """Disparity bounds = the rectified band intersected with a box on x (the docs' claim)."""
    p1, p2 = rng.uniform(0, 100, (80, 2)), rng.uniform(0, 100, (90, 2))
    ref = rectified_band(p1, p2, max_dy=2.0, min_disparity=0.0, max_disparity=20.0)
    # 0 <= x1 - x2 <= 20  <=>  |x2 - (x1 - 10)| <= 10
    box = box_support(p1[:, :1] - 10.0, p2[:, :1], 10.0)
    band = epipolar_band(p1, p2, RECTIFIED_F, max_distance=2.0)
    got = intersect_supports(band, box, shape=(80, 90))
    disparity = p1[:, None, 0] - p2[None, :, 0]
    edge = (np.abs(disparity) < 1e-9) | (np.abs(disparity - 20) < 1e-9)
    assert not ((as_mask(got, (80, 90)) != as_mask(ref, (80, 90))) & ~edge).any()


def test_degenerate_line_at_the_epipole():
    """x1 = e1 exactly (F x1 = 0 in floating point): its pairs are the points near e2."""
    # F = u v^T + w z^T with integer vectors: e1 = v x z ~ (100, 50, 1), e2 = u x w ~ (300, 200, 1)
    v, z = np.array([1.0, 0.0, -100.0]), np.array([0.0, 1.0, -50.0])
    u, w = np.array([1.0, 0.0, -300.0]), np.array([0.0, 1.0, -200.0])
    F = np.outer(u, v) + np.outer(w, z)
    assert not np.any(F @ [100.0, 50.0, 1.0])
    p1 = np.array([[100.0, 50.0], [10.0, 20.0], [130.0, 70.0]])
    p2 = np.array([[300.5, 200.0], [299.0, 201.5], [310.0, 200.0], [0.0, 0.0], [20.0, 30.0]])
    supp = epipolar_band(p1, p2, F, max_distance=2.0)
    rows, cols = supp.rows, supp.cols
    assert cols[rows == 0].tolist() == [0, 1]  # |x2 - e2| = 0.5 and 2.5**0.5
    d = epipolar_distance(p1, p2, F, [0] * 5, range(5))
    np.testing.assert_allclose(d, np.hypot(p2[:, 0] - 300, p2[:, 1] - 200), rtol=1e-9)
    # The other rows follow the ordinary lines.
    d_all = brute_epipolar(p1[1:], p2, F)
    mask = as_mask((rows, cols), (3, 5))[1:]
    np.testing.assert_array_equal(mask, d_all <= 2.0)  # no pair is near the edge here
    # Symmetric: the points of image 2 are not degenerate; the reverse distance is also applied.
    sym = epipolar_band(p1, p2, F, max_distance=2.0, symmetric=True)
    np.testing.assert_array_equal(
        as_mask(sym, (3, 5)),
        epipolar_distance(p1, p2, F, *np.indices((3, 5)).reshape(2, -1), symmetric=True).reshape(
            3, 5
        )
        <= 2.0,
    )


def test_degenerate_line_with_epipole_at_infinity_has_no_pairs():
    v, z = np.array([1.0, 0.0, -100.0]), np.array([0.0, 1.0, -50.0])
    u, w = np.array([0.0, 1.0, 0.0]), np.array([0.0, 0.0, 1.0])  # e2 = u x w = (1, 0, 0)
    F = np.outer(u, v) + np.outer(w, z)
    p1 = np.array([[100.0, 50.0], [10.0, 20.0]])
    p2 = np.array([[100.0, 50.0], [0.0, 0.0], [5.0, 22.0], [1e6, 20.0]])
    supp = epipolar_band(p1, p2, F, max_distance=3.0)
    rows, cols = supp.rows, supp.cols
    assert 0 not in rows.tolist()
    assert np.isinf(epipolar_distance(p1, p2, F, [0, 0], [0, 1])).all()
    assert_matches_oracle((rows[rows > 0] - 1, cols[rows > 0]), brute_epipolar(p1[1:], p2, F), 3.0)


def test_line_at_infinity_has_no_pairs():
    # Rank 3: F x1 = (0, 0, 1) for x1 = (0, 0): the line at infinity.
    F = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
    rows = epipolar_band([[0.0, 0.0], [3.0, 4.0]], [[0.0, 0.0], [1.0, 1.0]], F).rows
    assert 0 not in rows.tolist()
    assert np.isinf(epipolar_distance([[0.0, 0.0]], [[1.0, 1.0]], F, [0], [0])[0])


@pytest.mark.parametrize("seed", range(6))
def test_rank3_matrix_is_still_exact(seed):
    rng = np.random.default_rng(seed)
    F = rng.normal(size=(3, 3))
    F[2, :2] *= 0.01  # the points live at ~100 px: keep the lines within the image
    p1, p2 = rng.uniform(0, 100, (40, 2)), rng.uniform(0, 100, (50, 2))
    support = epipolar_band(p1, p2, F, max_distance=4.0, chunk_size=64)
    assert_support(support, (40, 50))
    assert_matches_oracle(support, brute_epipolar(p1, p2, F), 4.0)


arrays_2d = st.integers(0, 12).flatmap(
    lambda n: hnp.arrays(np.float64, (n, 2), elements=st.floats(-50, 150, width=32))
)


@SETTINGS
@given(
    p1=arrays_2d,
    p2=arrays_2d,
    F=hnp.arrays(np.float64, (3, 3), elements=st.floats(-4, 4, width=16)),
    delta=st.sampled_from([0.0, 0.5, 3.0, 40.0]),
    symmetric=st.booleans(),
)
def test_property_band_matches_brute_force(p1, p2, F, delta, symmetric):
    """Any 3 x 3 matrix (rank 1, 2 or 3, integers on the half grid), any small point sets."""
    if not np.any(F):
        return
    support = epipolar_band(p1, p2, F, max_distance=delta, symmetric=symmetric, chunk_size=7)
    assert_support(support, (len(p1), len(p2)))
    if not (len(p1) and len(p2)):
        assert support.nnz == 0
        return
    rows, cols = np.indices((len(p1), len(p2))).reshape(2, -1)
    d = epipolar_distance(p1, p2, F, rows, cols, symmetric=symmetric).reshape(len(p1), len(p2))
    np.testing.assert_array_equal(as_mask(support, d.shape), d <= delta)
    with np.errstate(divide="ignore", invalid="ignore"):
        oracle = brute_epipolar(p1, p2, F, symmetric)
    regular = np.isfinite(oracle)  # the oracle has no notion of degenerate lines
    assert_matches_oracle(
        (
            rows[(d <= delta).ravel() & regular.ravel()],
            cols[(d <= delta).ravel() & regular.ravel()],
        ),
        np.where(regular, oracle, np.inf),
        delta,
        rtol=1e-7,
    )


def test_inputs_are_not_modified_and_output_is_deterministic(rng):
    F = rank2_f(rng, [50.0, 50.0, 1.0], [20.0, 20.0, 1.0])
    p1, p2 = rng.uniform(0, 100, (30, 2)), rng.uniform(0, 100, (30, 2))
    copies = p1.copy(), p2.copy(), F.copy()
    a = epipolar_band(p1, p2, F, symmetric=True)
    b = epipolar_band(p1, p2, F, symmetric=True)
    assert a == b
    for x, y in zip((p1, p2, F), copies):
        np.testing.assert_array_equal(x, y)


def test_empty_inputs():
    F = RECTIFIED_F
    for p1, p2 in (([], [[1.0, 2.0]]), ([[1.0, 2.0]], []), ([], [])):
        p1, p2 = np.reshape(p1, (-1, 2)), np.reshape(p2, (-1, 2))
        for support in (
            epipolar_band(p1, p2, F),
            radius_support(p1, p2, 1.0),
            box_support(p1, p2, 1.0),
        ):
            assert_support(support, (len(p1), len(p2)))
            assert support.nnz == 0


def test_large_narrow_band_never_allocates_n1_n2():
    """20,000 x 20,000 points, a 0.5 px band, a general F: memory O(n + m), exact rows."""
    rng = np.random.default_rng(20000)
    n = 20_000
    F = rank2_f(rng, [400.0, 300.0, 1.0], [600.0, 350.0, 1.0])
    p1, p2 = rng.uniform(0, 1000, (n, 2)), rng.uniform(0, 1000, (n, 2))
    tracemalloc.start()
    try:
        supp = epipolar_band(p1, p2, F, max_distance=0.5)
        rows, cols = supp.rows, supp.cols
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 0.02 * n * n * 8  # 64 MB, against 3.2 GB for one dense float64 array
    assert_support(supp, (n, n))
    assert 0 < len(rows) < 0.005 * n * n
    # Oracle on sampled rows: brute force against all 20,000 points of image 2.
    sample = rng.choice(n, 25, replace=False)
    d = brute_epipolar(p1[sample], p2, F)
    for t, i in enumerate(sample):
        got = np.zeros(n, dtype=bool)
        got[cols[rows == i]] = True
        edge = np.abs(d[t] - 0.5) <= 1e-9
        assert not ((got != (d[t] <= 0.5)) & ~edge).any()


# --------------------------------------------------------------------------------------------
# fundamental_from_projections


def rotation(rng):
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    q = q * np.sign(np.diag(r))
    return q if np.linalg.det(q) > 0 else -q


def test_fundamental_from_projections_against_calibrated_formula(rng):
    for _ in range(5):
        K1 = np.array([[800.0, 2.0, 320.0], [0.0, 780.0, 240.0], [0.0, 0.0, 1.0]])
        K2 = np.array([[650.0, 0.0, 300.0], [0.0, 660.0, 250.0], [0.0, 0.0, 1.0]])
        R, t = rotation(rng), rng.normal(size=3)
        P1 = K1 @ np.column_stack([np.eye(3), np.zeros(3)])
        P2 = K2 @ np.column_stack([R, t])
        tx = np.array([[0, -t[2], t[1]], [t[2], 0, -t[0]], [-t[1], t[0], 0]])
        ref = np.linalg.inv(K2).T @ tx @ R @ np.linalg.inv(K1)
        ref /= np.linalg.norm(ref)
        # A general P1 (not [K | 0]): transform the world by a random similarity.
        H = np.vstack([np.column_stack([rotation(rng), rng.normal(size=3)]), [0, 0, 0, 1]])
        F = fundamental_from_projections(5.0 * P1 @ H, -2.0 * P2 @ H)
        assert F.shape == (3, 3) and F.dtype == np.float64
        assert np.isclose(np.linalg.norm(F), 1.0)
        assert np.linalg.svd(F, compute_uv=False)[2] < 1e-12
        sign = np.sign(np.sum(F * ref))
        np.testing.assert_allclose(F, sign * ref, atol=1e-10)
        flat = F.ravel()
        assert flat[np.argmax(np.abs(flat))] > 0
        # Projections of scene points satisfy x2^T F x1 = 0.
        X = np.column_stack([rng.normal(size=(10, 3)) + np.array([0, 0, 8]), np.ones(10)])
        x1, x2 = (P1 @ X.T).T, (P2 @ X.T).T
        x1, x2 = x1[:, :2] / x1[:, 2:], x2[:, :2] / x2[:, 2:]
        d = epipolar_distance(x1, x2, F, range(10), range(10), symmetric=True)
        assert d.max() < 1e-6


def merton():
    root = data_root() / "vgg_merton_college1" / "2D"
    if not root.is_dir():
        pytest.skip(f"Merton College I data not found at {root}")
    P = [np.loadtxt(root / f"00{v}.P") for v in (1, 2, 3)]
    corners = [np.loadtxt(root / f"00{v}.corners") for v in (1, 2, 3)]
    tokens = [line.split() for line in (root / "nview-corners").read_text().splitlines()]
    tracks = np.array([[-1 if t == "*" else int(t) for t in row] for row in tokens])
    return P, corners, tracks


@pytest.mark.parametrize("views", [(0, 1), (1, 2), (0, 2)])
def test_merton_ground_truth_lies_in_the_band(views):
    P, corners, tracks = merton()
    a, b = views
    F = fundamental_from_projections(P[a], P[b])
    seen = (tracks[:, a] >= 0) & (tracks[:, b] >= 0)
    gt_rows, gt_cols = tracks[seen, a], tracks[seen, b]
    assert len(gt_rows) >= 241
    n1, n2 = len(corners[a]), len(corners[b])
    # Reprojection errors are <= 0.41 px (SOURCE.md), so 1 px holds every true match.
    d = epipolar_distance(corners[a], corners[b], F, gt_rows, gt_cols, symmetric=True)
    assert np.median(d) < 0.3 and d.max() < 1.0
    band = epipolar_band(corners[a], corners[b], F, max_distance=1.0, symmetric=True)
    assert_support(band, (n1, n2))
    assert as_mask(band, (n1, n2))[gt_rows, gt_cols].all()
    assert len(band.rows) < 0.01 * n1 * n2  # the band prunes > 99 % of the pairs
    assert_matches_oracle(band, brute_epipolar(corners[a], corners[b], F, True), 1.0)


# --------------------------------------------------------------------------------------------
# radius_support and box_support


@pytest.mark.parametrize("dim", [1, 2, 3])
def test_radius_support_matches_brute_force(rng, dim):
    for _ in range(5):
        p1 = rng.uniform(0, 10, (int(rng.integers(1, 60)), dim))
        p2 = rng.uniform(0, 10, (int(rng.integers(1, 60)), dim))
        radius = float(rng.uniform(0, 3))
        support = radius_support(p1, p2, radius)
        assert_support(support, (len(p1), len(p2)))
        dist = np.linalg.norm(p1[:, None, :] - p2[None, :, :], axis=2)
        assert_matches_oracle(support, dist, radius)


def test_radius_support_edge_is_inclusive():
    p1 = [[0, 0, 0], [1, 1, 1]]
    p2 = [[3, 4, 0], [0, 0, 5], [3, 4, 1e-6], [1, 1, 1]]
    supp = radius_support(p1, p2, 5)
    rows, cols = supp.rows, supp.cols
    assert list(zip(rows.tolist(), cols.tolist())) == [(0, 0), (0, 1), (0, 3)] + [
        (1, j) for j in range(4)
    ]
    supp = radius_support(p1, p2, 0)
    rows, cols = supp.rows, supp.cols
    assert list(zip(rows.tolist(), cols.tolist())) == [(1, 3)]


def test_box_support_matches_brute_force(rng):
    for widths in ([1.0, 0.5, 2.0], [0.0, 1.0, 1.0], 0.7, [0.0, 0.0, 0.0]):
        p1 = rng.integers(0, 8, (50, 3)).astype(float)
        p2 = rng.integers(0, 8, (60, 3)).astype(float)
        p2[::2] += rng.uniform(-0.5, 0.5, (30, 3))
        support = box_support(p1, p2, widths)
        assert_support(support, (50, 60))
        w = np.broadcast_to(widths, (3,))
        want = np.all(np.abs(p2[None, :, :] - p1[:, None, :]) <= w, axis=2)
        np.testing.assert_array_equal(as_mask(support, (50, 60)), want)  # edges are exact


# --------------------------------------------------------------------------------------------
# intersect_supports and union_supports


def random_support(rng, shape, m):
    return rng.integers(0, shape[0], m), rng.integers(0, shape[1], m)


def test_intersect_and_union_match_python_sets(rng):
    shape = (7, 9)
    for _ in range(20):
        supports = [random_support(rng, shape, int(rng.integers(0, 40))) for _ in range(3)]
        sets = [set(zip(r.tolist(), c.tolist())) for r, c in supports]
        for k in (1, 2, 3):
            inter = intersect_supports(*supports[:k], shape=shape)
            union = union_supports(*supports[:k], shape=shape)
            assert_support(inter, shape)
            assert_support(union, shape)
            assert list(map(tuple, inter.pairs.tolist())) == sorted(set.intersection(*sets[:k]))
            assert list(map(tuple, union.pairs.tolist())) == sorted(set.union(*sets[:k]))


def test_intersect_and_union_of_built_supports(rng):
    p1, p2 = rng.uniform(0, 50, (40, 2)), rng.uniform(0, 50, (45, 2))
    F = rank2_f(rng, [20.0, 30.0, 1.0], [25.0, 25.0, 1.0])
    band = epipolar_band(p1, p2, F, max_distance=3.0)
    near = radius_support(p1, p2, 15.0)
    inter = as_mask(intersect_supports(band, near, shape=(40, 45)), (40, 45))
    union = as_mask(union_supports(band, near, shape=(40, 45)), (40, 45))
    a, b = as_mask(band, (40, 45)), as_mask(near, (40, 45))
    np.testing.assert_array_equal(inter, a & b)
    np.testing.assert_array_equal(union, a | b)
    empty = intersect_supports(band, ([], []), shape=(40, 45))
    assert_support(empty, (40, 45))
    assert len(empty.rows) == 0


# --------------------------------------------------------------------------------------------
# bad input: one test per message

P_GOOD = np.column_stack([np.eye(3), np.zeros(3)])


@pytest.mark.parametrize("bad", [np.eye(2), np.ones((3, 4)), np.ones(9), np.ones((1, 3, 3))])
def test_fundamental_wrong_shape(bad):
    with pytest.raises(ValueError, match=r"`fundamental` must have shape \(3, 3\), got shape"):
        epipolar_band([[0, 0]], [[0, 0]], bad)


@pytest.mark.parametrize("bad", [np.nan, np.inf])
def test_fundamental_not_finite(bad):
    F = RECTIFIED_F.copy()
    F[1, 2] = bad
    with pytest.raises(ValueError, match=r"`fundamental` must be finite"):
        epipolar_band([[0, 0]], [[0, 0]], F)
    with pytest.raises(ValueError, match=r"`fundamental` must be finite"):
        epipolar_distance([[0, 0]], [[0, 0]], F, [0], [0])


def test_fundamental_all_zero():
    with pytest.raises(ValueError, match=r"`fundamental` must not be all zero"):
        epipolar_band([[0, 0]], [[0, 0]], np.zeros((3, 3)))


@pytest.mark.parametrize("bad", [RECTIFIED_F + 1j, RECTIFIED_F.astype(bool), [["a"] * 3] * 3])
def test_fundamental_not_real(bad):
    with pytest.raises(TypeError, match=r"`fundamental` must hold real numbers"):
        epipolar_band([[0, 0]], [[0, 0]], bad)


@pytest.mark.parametrize("bad", [-1.0, np.nan, np.inf])
def test_max_distance_bad_value(bad):
    with pytest.raises(ValueError, match=r"`max_distance` must be a finite number >= 0"):
        epipolar_band([[0, 0]], [[0, 0]], RECTIFIED_F, max_distance=bad)


@pytest.mark.parametrize("bad", [True, "2", None, [2.0]])
def test_max_distance_bad_type(bad):
    with pytest.raises(TypeError, match=r"`max_distance` must be a real number"):
        epipolar_band([[0, 0]], [[0, 0]], RECTIFIED_F, max_distance=bad)


def test_symmetric_not_bool():
    with pytest.raises(TypeError, match=r"`symmetric` must be a bool"):
        epipolar_band([[0, 0]], [[0, 0]], RECTIFIED_F, symmetric=1)


def test_chunk_size_bad():
    with pytest.raises(ValueError, match=r"`chunk_size` must be >= 1, got 0"):
        epipolar_band([[0, 0]], [[0, 0]], RECTIFIED_F, chunk_size=0)
    with pytest.raises(TypeError, match=r"`chunk_size` must be an int, got float"):
        epipolar_band([[0, 0]], [[0, 0]], RECTIFIED_F, chunk_size=1.5)


def test_epipolar_points_wrong_shape():
    with pytest.raises(ValueError, match=r"`points2` must have shape \(N, 2\)"):
        epipolar_band([[0, 0]], [[0, 0, 0]], RECTIFIED_F)
    with pytest.raises(ValueError, match=r"`points1` must be finite"):
        epipolar_band([[0, np.nan]], [[0, 0]], RECTIFIED_F)


def test_epipolar_distance_pairs_of_different_lengths():
    with pytest.raises(ValueError, match=r"`rows` and `cols` must have the same length"):
        epipolar_distance([[0, 0]], [[0, 0]], RECTIFIED_F, [0, 0], [0])


def test_epipolar_distance_index_out_of_range():
    with pytest.raises(ValueError, match=r"`cols` must lie in \[0, 1\) for shape \(1, 1\), got 1"):
        epipolar_distance([[0, 0]], [[0, 0]], RECTIFIED_F, [0], [1])
    with pytest.raises(ValueError, match=r"`rows` must lie in \[0, 1\).*got -1"):
        epipolar_distance([[0, 0]], [[0, 0]], RECTIFIED_F, [-1], [0])


def test_epipolar_distance_indices_not_integers():
    with pytest.raises(TypeError, match=r"`rows` must hold integers"):
        epipolar_distance([[0, 0]], [[0, 0]], RECTIFIED_F, [0.5], [0])


def test_camera_wrong_shape():
    with pytest.raises(ValueError, match=r"`P2` must have shape \(3, 4\), got shape \(3, 3\)"):
        fundamental_from_projections(P_GOOD, np.eye(3))


def test_camera_not_finite():
    bad = P_GOOD.copy()
    bad[0, 3] = np.nan
    with pytest.raises(ValueError, match=r"`P1` must be finite"):
        fundamental_from_projections(bad, P_GOOD)


def test_camera_rank_deficient():
    bad = P_GOOD.copy()
    bad[2] = bad[1]
    with pytest.raises(ValueError, match=r"`P1` must have rank 3"):
        fundamental_from_projections(bad, P_GOOD)


def test_cameras_with_one_centre():
    R = rotation(np.random.default_rng(3))
    with pytest.raises(ValueError, match=r"`P1` and `P2` must have different centres"):
        fundamental_from_projections(P_GOOD, np.column_stack([R, np.zeros(3)]))


def test_radius_bad():
    with pytest.raises(ValueError, match=r"`radius` must be a finite number >= 0, got -1"):
        radius_support([[0, 0]], [[0, 0]], -1)
    with pytest.raises(TypeError, match=r"`radius` must be a real number, got str"):
        radius_support([[0, 0]], [[0, 0]], "1")


def test_point_dimensions_differ():
    with pytest.raises(ValueError, match=r"`points2` must have the dimension of `points1` \(3\)"):
        radius_support([[0, 0, 0]], [[0, 0]], 1.0)
    with pytest.raises(ValueError, match=r"`points2` must have the dimension of `points1` \(2\)"):
        box_support([[0, 0]], [[0, 0, 0]], 1.0)


def test_point_set_not_2d():
    with pytest.raises(ValueError, match=r"`points1` must have shape \(N, d\)"):
        radius_support([0.0, 1.0], [[0.0]], 1.0)


def test_half_widths_wrong_length():
    with pytest.raises(ValueError, match=r"`half_widths` must be a number or have one entry"):
        box_support([[0, 0]], [[0, 0]], [1.0, 1.0, 1.0])


def test_half_widths_bad_values():
    with pytest.raises(ValueError, match=r"`half_widths` must be finite and >= 0"):
        box_support([[0, 0]], [[0, 0]], [1.0, -1.0])
    with pytest.raises(ValueError, match=r"`half_widths` must be a finite number >= 0"):
        box_support([[0, 0]], [[0, 0]], np.nan)


def test_combine_without_supports():
    with pytest.raises(ValueError, match=r"`supports` must hold at least one support"):
        intersect_supports(shape=(2, 2))
    with pytest.raises(ValueError, match=r"`supports` must hold at least one support"):
        union_supports(shape=(2, 2))


def test_combine_shape_too_large():
    with pytest.raises(ValueError, match=r"`shape` must have n1 \* n2 < 2\*\*63"):
        union_supports(([0], [0]), shape=(2**32, 2**32))


def test_combine_bad_shape():
    with pytest.raises(ValueError, match=r"`shape` must be a pair"):
        union_supports(([0], [0]), shape=(2, 2, 2))


def test_combine_support_not_a_pair():
    with pytest.raises(
        TypeError, match=r"`supports\[1\]` must be a Support or a pair \(rows, cols\)"
    ):
        intersect_supports(([0], [0]), np.array([[0], [0]]), shape=(2, 2))
    with pytest.raises(ValueError, match=r"`supports\[0\]` must be a pair \(rows, cols\), got 3"):
        intersect_supports(([0], [0], [0]), shape=(2, 2))


def test_combine_support_out_of_range():
    with pytest.raises(ValueError, match=r"`supports\[0\] cols` must lie in \[0, 2\)"):
        union_supports(([0], [2]), shape=(2, 2))


def test_combine_support_lengths_differ():
    with pytest.raises(
        ValueError, match=r"`supports\[0\] rows` and `supports\[0\] cols` must have the same"
    ):
        union_supports(([0, 1], [0]), shape=(2, 2))


# --------------------------------------------------------------------------------------------
# the Support type


def test_support_is_canonical_read_only_and_frozen():
    s = Support((3, 4), rows=[2, 0, 0, 2], cols=[1, 3, 3, 0])
    assert s.pairs.tolist() == [[0, 3], [2, 0], [2, 1]]  # sorted, duplicate merged
    assert s.nnz == 3 and s.shape == (3, 4)
    assert s.rows.dtype == np.int64 and not s.rows.flags.writeable
    with pytest.raises(ValueError):
        s.rows[0] = 1
    with pytest.raises(AttributeError):
        s.shape = (5, 5)  # type: ignore[misc]


def test_support_set_operations_match_python_sets(rng):
    shape = (6, 7)
    for _ in range(20):
        a, b = (Support(shape, *random_support(rng, shape, int(rng.integers(0, 30)))) for _ in "ab")
        sa, sb = set(map(tuple, a.pairs.tolist())), set(map(tuple, b.pairs.tolist()))
        assert list(map(tuple, (a | b).pairs.tolist())) == sorted(sa | sb)
        assert list(map(tuple, (a & b).pairs.tolist())) == sorted(sa & sb)
        assert list(map(tuple, (a - b).pairs.tolist())) == sorted(sa - sb)
        assert a.union(b) == a | b and a.intersection(b) == a & b and a.difference(b) == a - b


def test_support_mask_round_trip(rng):
    mask = rng.random((5, 8)) < 0.4
    s = Support.from_mask(mask)
    np.testing.assert_array_equal(s.to_mask(), mask)
    assert Support.full((2, 3)).nnz == 6


def test_support_does_not_unpack():
    s = Support((2, 2), [0, 1], [1, 0])
    with pytest.raises(TypeError):
        _rows, _cols = s  # type: ignore[misc]
    assert s.rows.tolist() == [0, 1] and s.cols.tolist() == [1, 0]


def test_support_errors_name_the_argument():
    with pytest.raises(ValueError, match=r"`rows` must lie in \[0, 2\)"):
        Support((2, 2), [2], [0])
    with pytest.raises(ValueError, match="`rows` and `cols` must have the same length"):
        Support((2, 2), [0, 1], [0])
    with pytest.raises(TypeError, match="`union` takes Support arguments"):
        Support((2, 2), [0], [0]).union(([0], [0]))  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="`intersection` needs supports of one shape"):
        Support((2, 2), [0], [0]) & Support((2, 3), [0], [0])


def test_epipolar_distance_of_a_support_is_at_most_the_band(rng):
    """Every pair of the band is within it; the distances of a Support equal those of its
    index arrays (the brute-force oracle of the band is checked above)."""
    F = rank2_f(rng, [20.0, 30.0, 1.0], [25.0, 25.0, 1.0])
    p1, p2 = rng.uniform(0, 50, (40, 2)), rng.uniform(0, 50, (45, 2))
    band = epipolar_band(p1, p2, F, max_distance=3.0)
    d = epipolar_distance(p1, p2, F, band)
    assert d.shape == (band.nnz,) and np.all(d <= 3.0)
    np.testing.assert_allclose(d, brute_epipolar(p1, p2, F)[band.rows, band.cols], atol=1e-9)
    with pytest.raises(TypeError, match="`cols` must be None when `rows` is a Support"):
        epipolar_distance(p1, p2, F, band, band.cols)
    with pytest.raises(TypeError, match="`cols` is required unless `rows` is a Support"):
        epipolar_distance(p1, p2, F, band.rows)


# --------------------------------------------------------------------------------------------
# rectified_band


def _band_brute_force(p1, p2, max_dy, dmin, dmax):
    """Dense n1 x n2 construction of the same support (the oracle)."""
    dy = np.abs(p2[None, :, 1] - p1[:, None, 1])
    disp = p1[:, None, 0] - p2[None, :, 0]
    ok = dy <= max_dy
    if dmin is not None:
        ok &= disp >= dmin
    if dmax is not None:
        ok &= disp <= dmax
    return np.nonzero(ok)  # row-major: sorted by row then column


@pytest.mark.parametrize("integer_coords", [False, True])
@pytest.mark.parametrize(
    ("max_dy", "dmin", "dmax"),
    [(1.0, None, None), (1.0, 0.0, 20.0), (0.0, None, 10.0), (2.5, -5.0, None), (3.0, 4.0, 4.0)],
)
@pytest.mark.parametrize("chunk_size", [1, 7, 1 << 20])
def test_rectified_band_matches_brute_force(rng, integer_coords, max_dy, dmin, dmax, chunk_size):
    for n1, n2 in [(0, 5), (5, 0), (1, 1), (30, 40), (60, 25)]:
        if integer_coords:  # many exact ties on the band edges
            p1 = rng.integers(0, 30, (n1, 2)).astype(float)
            p2 = rng.integers(0, 30, (n2, 2)).astype(float)
        else:
            p1 = rng.uniform(0, 30, (n1, 2))
            p2 = rng.uniform(0, 30, (n2, 2))
        supp = rectified_band(
            p1, p2, max_dy=max_dy, min_disparity=dmin, max_disparity=dmax, chunk_size=chunk_size
        )
        rows, cols = supp.rows, supp.cols
        want_r, want_c = _band_brute_force(p1, p2, max_dy, dmin, dmax)
        assert rows.dtype == np.int64 and cols.dtype == np.int64
        np.testing.assert_array_equal(rows, want_r)
        np.testing.assert_array_equal(cols, want_c)


def test_rectified_band_disparity_sign_convention():
    # d = x1 - x2: a right point 5 px to the LEFT of the left point has disparity +5.
    left = np.array([[50.0, 10.0]])
    right = np.array([[45.0, 10.0], [55.0, 10.0]])
    supp = rectified_band(left, right, min_disparity=0.0)
    rows, cols = supp.rows, supp.cols
    assert rows.tolist() == [0] and cols.tolist() == [0]
    supp = rectified_band(left, right, max_disparity=0.0)
    rows, cols = supp.rows, supp.cols
    assert cols.tolist() == [1]


def test_rectified_band_errors():
    p = np.zeros((3, 2))
    with pytest.raises(ValueError, match="`max_dy`"):
        rectified_band(p, p, max_dy=-1.0)
    with pytest.raises(ValueError, match="`min_disparity` must be <= `max_disparity`"):
        rectified_band(p, p, min_disparity=5, max_disparity=1)
    with pytest.raises(ValueError, match="`points2` must have shape"):
        rectified_band(p, np.zeros((3, 3)))
    with pytest.raises(ValueError, match="`points1` must be finite"):
        rectified_band(np.full((1, 2), np.inf), p)
    with pytest.raises(TypeError, match="`max_disparity`"):
        rectified_band(p, p, max_disparity="far")
    with pytest.raises(ValueError, match="`chunk_size`"):
        rectified_band(p, p, chunk_size=0)
