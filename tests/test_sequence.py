"""Sequences: chaining matches into tracks, the track matrix, rank-3 outlier rejection, the
Tomasi-Kanade factorization and match_sequence.

Oracles: hand-traced and brute-force-built tracks, synthetic orthographic cameras (scipy's
random rotations, known 3-D points), the metric constraints themselves, an independent
Procrustes fit (scipy.linalg.orthogonal_procrustes), the CMU Hotel landmarks (real data), and
frames cut from a textured image at a planted shift (match_sequence).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest
from scipy.linalg import orthogonal_procrustes
from scipy.spatial.transform import Rotation

import globalmatch as gm
from globalmatch.images.sequence import (
    Factorization,
    Tracks,
    chain_tracks,
    factorize,
    match_sequence,
    reject_outlier_tracks,
    track_matrix,
)

# --------------------------------------------------------------------------------------------
# helpers


def orthographic_sequence(rng, n_frames, n_points, noise=0.0):
    """Known points X (P, 3), rotations R (F, 3, 3), and W = [U; V] of unit orthographic
    cameras: u_fp = R_f[0] . X_p + a_f, v_fp = R_f[1] . X_p + b_f, plus Gaussian noise."""
    R = Rotation.random(n_frames, random_state=rng).as_matrix()
    X = rng.normal(size=(n_points, 3)) * [120.0, 90.0, 60.0]
    shift = rng.uniform(100.0, 400.0, size=(n_frames, 2))
    U = R[:, 0] @ X.T + shift[:, :1]
    V = R[:, 1] @ X.T + shift[:, 1:]
    W = np.vstack((U, V)) + noise * rng.normal(size=(2 * n_frames, n_points))
    return X, R, W


def data_root() -> Path:
    env = os.environ.get("GLOBALMATCH_DATA")
    if env:
        return Path(env)
    return Path(__file__).resolve().parents[1].parent / "shared" / "data"


HOTEL = data_root() / "cmu_hotel" / "labels"


def hotel_frame(k: int) -> np.ndarray:
    """The 30 landmarks of frame k (0-based) as 0-based (x, y): file hotel{k+1}.txt, 1-based."""
    return np.loadtxt(HOTEL / f"hotel{k + 1}.txt", dtype=np.float64) - 1.0


# --------------------------------------------------------------------------------------------
# chain_tracks


def test_chain_tracks_hand_traced():
    # frame sizes 3, 2, 3, 2. Traced by hand:
    #   track 0: f0#0 -> f1#1 -> f2#0 (ends: f2#0 unmatched to f3)
    #   track 1: f0#1 (unmatched)
    #   track 2: f0#2 -> f1#0 -> f2#2 -> f3#1 (complete)
    #   track 3: f2#1 (new in frame 2) -> f3#0
    matches = [([2, 0], [0, 1]), ([1, 0], [0, 2]), ([2, 1], [1, 0])]
    tr = chain_tracks([3, 2, 3, 2], matches)
    expected = [
        [0, 1, 2, -1],
        [1, -1, 0, -1],
        [0, -1, 2, 1],
        [-1, -1, 1, 0],
    ]
    assert tr.index.dtype == np.int64
    assert tr.index.tolist() == expected
    assert (tr.n_frames, tr.n_tracks) == (4, 4)
    assert tr.n_points == (3, 2, 3, 2)
    assert tr.lengths.tolist() == [3, 1, 4, 2]
    assert tr.first_frame.tolist() == [0, 0, 0, 2]
    assert tr.is_complete.tolist() == [False, False, True, False]
    assert tr.complete().index.tolist() == [[2], [0], [2], [1]]
    assert chain_tracks([3, 2, 3, 2], matches, min_length=2).index.tolist() == [
        [0, 2, -1],
        [1, 0, -1],
        [0, 2, 1],
        [-1, 1, 0],
    ]
    assert repr(tr) == "Tracks(n_frames=4, n_tracks=4, n_complete=1)"
    with pytest.raises(ValueError):
        tr.index[0, 0] = 5  # read-only


def test_chain_tracks_single_frame_and_empty_frames():
    tr = chain_tracks([3], [])
    assert tr.index.tolist() == [[0, 1, 2]]
    tr = chain_tracks([0, 2, 0], [([], []), ([], [])])
    assert tr.index.tolist() == [[-1, -1], [0, 1], [-1, -1]]
    assert tr.lengths.tolist() == [1, 1]


def test_chain_tracks_random_permutation_chain(rng):
    # Ground truth: 40 tracks with random contiguous lifetimes, each frame's features a random
    # permutation of its live tracks plus clutter (features on no track). The matches list the
    # true pairs in random order.
    n_frames, n_true = 7, 40
    start = rng.integers(0, n_frames, n_true)
    stop = np.minimum(n_frames, start + rng.integers(1, n_frames + 1, n_true))
    feature_of = []  # feature_of[f][t] = feature index of true track t in frame f, or -1
    n_points = []
    for f in range(n_frames):
        live = np.flatnonzero((start <= f) & (f < stop))
        n_f = len(live) + int(rng.integers(0, 4))
        perm = rng.permutation(n_f)
        idx = np.full(n_true, -1)
        idx[live] = perm[: len(live)]
        feature_of.append(idx)
        n_points.append(n_f)
    matches = []
    for f in range(n_frames - 1):
        both = np.flatnonzero((feature_of[f] >= 0) & (feature_of[f + 1] >= 0))
        order = rng.permutation(len(both))
        matches.append((feature_of[f][both][order], feature_of[f + 1][both][order]))

    # expected tracks: every true track, plus one singleton per clutter feature, sorted by
    # (first frame, feature index in it)
    expected = [
        [(f, int(feature_of[f][t])) for f in range(start[t], stop[t])] for t in range(n_true)
    ]
    for f in range(n_frames):
        on_track = set(feature_of[f][feature_of[f] >= 0].tolist())
        expected += [[(f, i)] for i in range(n_points[f]) if i not in on_track]
    expected.sort(key=lambda track: track[0])

    tr = chain_tracks(n_points, matches)
    got = [
        [(f, int(tr.index[f, t])) for f in range(n_frames) if tr.index[f, t] >= 0]
        for t in range(tr.n_tracks)
    ]
    assert got == expected
    # every feature of every frame lies on exactly one track
    for f in range(n_frames):
        assert sorted(tr.index[f][tr.index[f] >= 0].tolist()) == list(range(n_points[f]))


def test_chain_tracks_accepts_assignment_results(rng):
    # the matches straight from the solver: nearest points after a small shift
    pts = [rng.uniform(0, 100, (6, 2))]
    perm = rng.permutation(6)
    pts.append(pts[0][perm] + 0.5)  # frame-1 feature perm^-1[i] is frame-0 feature i
    cost = np.linalg.norm(pts[0][:, None] - pts[1][None], axis=2)
    res = gm.solve_assignment(cost, k=6)
    tr = chain_tracks([6, 6], [res])
    inverse = np.argsort(perm)
    assert tr.index.tolist() == [list(range(6)), inverse.tolist()]


def test_tracks_points_and_select():
    tr = chain_tracks([2, 2], [([1], [0])])  # tracks: f0#0 alone, f0#1 -> f1#0, f1#1 alone
    feats = [np.array([[1.0, 2.0], [3.0, 4.0]]), np.array([[5.0, 6.0], [7.0, 8.0]])]
    p = tr.points(feats)
    assert p.shape == (2, 3, 2)
    np.testing.assert_array_equal(p[0], [[1, 2], [3, 4], [np.nan, np.nan]])
    np.testing.assert_array_equal(p[1], [[np.nan, np.nan], [5, 6], [7, 8]])
    assert tr.select([2, 1]).index.tolist() == [[-1, 1], [1, 0]]
    assert tr.select(np.array([True, False, False])).index.tolist() == [[0], [-1]]


# --------------------------------------------------------------------------------------------
# track_matrix


def test_track_matrix_layout(rng):
    n_points = [5, 6, 4]
    feats = [rng.normal(size=(n, 2)) for n in n_points]
    matches = [([0, 1, 3], [2, 0, 5]), ([2, 0, 5, 1], [1, 3, 0, 2])]
    tr = chain_tracks(n_points, matches)
    W = track_matrix(tr, feats)
    # complete tracks, traced by hand: f0#0 -> f1#2 -> f2#1, f0#1 -> f1#0 -> f2#3,
    # f0#3 -> f1#5 -> f2#0 (in order of their frame-0 index)
    chains = [(0, 2, 1), (1, 0, 3), (3, 5, 0)]
    expected = np.array(
        [[feats[f][c[f], 0] for c in chains] for f in range(3)]
        + [[feats[f][c[f], 1] for c in chains] for f in range(3)]
    )
    np.testing.assert_array_equal(W, expected)
    full = track_matrix(tr, feats, complete=False)
    assert full.shape == (6, tr.n_tracks)
    np.testing.assert_array_equal(full[:, tr.is_complete], W)
    assert np.isnan(full[:, ~tr.is_complete]).any(axis=0).all()


# --------------------------------------------------------------------------------------------
# factorize


def test_factorize_recovers_shape_and_motion_without_noise(rng):
    X, R, W = orthographic_sequence(rng, n_frames=8, n_points=25)
    res = factorize(W)
    assert isinstance(res, Factorization)
    assert res.metric_ok
    assert res.residual_rms < 1e-9
    assert res.metric_residual < 1e-9
    assert res.motion.shape == (16, 3) and res.shape.shape == (25, 3)
    assert res.translation.shape == (16,) and res.singular_values.shape == (16,)
    assert res.singular_values[3] < 1e-9 * res.singular_values[0]
    np.testing.assert_allclose(res.reproject(), W, atol=1e-9)
    np.testing.assert_allclose(res.shape.mean(axis=0), 0.0, atol=1e-9)

    # metric constraints for the recovered motion: orthonormal axes in every frame
    i, j = res.motion[:8], res.motion[8:]
    np.testing.assert_allclose(np.sum(i * i, axis=1), 1.0, atol=1e-9)
    np.testing.assert_allclose(np.sum(j * j, axis=1), 1.0, atol=1e-9)
    np.testing.assert_allclose(np.sum(i * j, axis=1), 0.0, atol=1e-9)

    # shape up to a rotation/reflection (independent Procrustes fit), no scale: metric units
    centred = X - X.mean(axis=0)
    Rp, _ = orthogonal_procrustes(res.shape, centred)
    np.testing.assert_allclose(res.shape @ Rp, centred, atol=1e-8)

    # the documented gauge: world axes = frame 0's camera axes, up to the depth mirror
    in_cam0 = centred @ R[0].T
    sign = np.sign(np.dot(res.shape[:, 2], in_cam0[:, 2]))
    np.testing.assert_allclose(res.shape, in_cam0 * [1, 1, sign], atol=1e-8)
    true_motion = np.vstack((R[:, 0], R[:, 1])) @ R[0].T
    np.testing.assert_allclose(res.motion, true_motion * [1, 1, sign], atol=1e-9)


def test_factorize_with_noise_residual_matches_noise_level(rng):
    n_frames, n_points, sigma = 10, 200, 0.5
    X, _, W = orthographic_sequence(rng, n_frames, n_points, noise=sigma)
    res = factorize(W)
    # Noise left after centring and the rank-3 fit: (2F - 3)(P - 4) of the 2F P degrees of
    # freedom (the fit absorbs 3 column and 3 + 1 row directions).
    expected = sigma * np.sqrt((2 * n_frames - 3) * (n_points - 4) / (2 * n_frames * n_points))
    assert res.residual_rms == pytest.approx(expected, rel=0.1)
    assert res.metric_ok and res.metric_residual < 0.01
    centred = X - X.mean(axis=0)
    Rp, _ = orthogonal_procrustes(res.shape, centred)
    err = np.sqrt(np.mean(np.sum((res.shape @ Rp - centred) ** 2, axis=1)))
    assert err < 2 * sigma  # a 3-D error of the order of the image noise


def test_factorize_affine_only(rng):
    # 3 frames, 5 points, rank 3 after centring (integer factors, not a camera)
    W = rng.integers(-3, 4, (6, 3)) @ rng.integers(-3, 4, (3, 5)) + rng.integers(0, 9, (6, 1))
    W = W.astype(float)
    res = factorize(W, metric=False)
    assert not res.metric_ok and np.isnan(res.metric_residual)
    np.testing.assert_allclose(res.reproject(), W, atol=1e-12)
    s = res.singular_values
    # affine factors: M0 = U_3 diag(s_3)^(1/2), so the column norms of M0 are sqrt(s_k)
    np.testing.assert_allclose(np.linalg.norm(res.motion, axis=0), np.sqrt(s[:3]), rtol=1e-12)
    rms = np.sqrt(np.sum(s[3:] ** 2) / W.size)
    assert res.residual_rms == pytest.approx(rms, abs=1e-12)


def test_factorize_flags_a_metric_system_without_positive_definite_solution(rng):
    # Axes (i, j) per frame: ((1,0,0),(0,1,0)), ((2,0,1),(0,1,0)), ((2,0,-1),(0,1,0)). The 9
    # equations give exactly L = diag(1, 1, -3): indefinite, so no real Q exists.
    M = np.array([[1, 0, 0], [2, 0, 1], [2, 0, -1], [0, 1, 0], [0, 1, 0], [0, 1, 0]], dtype=float)
    S = rng.normal(size=(3, 12)) * 10
    S -= S.mean(axis=1, keepdims=True)
    W = M @ S + 50.0
    res = factorize(W)
    assert not res.metric_ok
    assert res.metric_residual > 0.1  # the constraints cannot all hold
    np.testing.assert_allclose(res.reproject(), W, atol=1e-6)
    assert res.residual_rms < 1e-6
    assert repr(res).startswith("Factorization(n_frames=3, n_points=12, residual_rms=")


# --------------------------------------------------------------------------------------------
# reject_outlier_tracks


def corrupt(rng, W, n_bad, min_offset):
    """Shift the points of n_bad random columns in 2 or more random frames by >= min_offset px
    (a track that jumped to wrong features)."""
    W = W.copy()
    n_frames = W.shape[0] // 2
    bad = rng.choice(W.shape[1], n_bad, replace=False)
    for p in bad:
        frames = rng.choice(n_frames, int(rng.integers(2, n_frames + 1)), replace=False)
        angle = rng.uniform(0, 2 * np.pi, len(frames))
        size = rng.uniform(min_offset, 3 * min_offset, len(frames))
        W[frames, p] += size * np.cos(angle)
        W[n_frames + frames, p] += size * np.sin(angle)
    truth = np.ones(W.shape[1], dtype=bool)
    truth[bad] = False
    return W, truth


def test_reject_outlier_tracks_keeps_everything_on_exact_data(rng):
    _, _, W = orthographic_sequence(rng, 6, 30)
    keep, r = reject_outlier_tracks(W)
    assert keep.all()
    assert r.shape == (30,) and r.max() < 1e-9


def test_reject_outlier_tracks_noisy_with_corrupted_tracks(rng):
    sigma = 0.5
    _, _, W = orthographic_sequence(rng, 8, 80, noise=sigma)
    W, truth = corrupt(rng, W, 12, min_offset=10.0)
    keep, r = reject_outlier_tracks(W)
    assert not keep[~truth].any()  # every corrupted track rejected
    assert np.count_nonzero(keep[truth]) >= 0.95 * np.count_nonzero(truth)  # the 3-MAD tail
    # inlier residuals are at the noise level (RMS over frames of a 2-D error: ~ sigma sqrt 2)
    assert np.median(r[truth]) < 2 * sigma
    # a fixed threshold of 5 sigma separates them exactly
    keep5, _ = reject_outlier_tracks(W, threshold=5 * sigma)
    np.testing.assert_array_equal(keep5, truth)
    # and the factorization of the kept tracks is back at the noise level
    assert factorize(W[:, keep]).residual_rms < sigma
    assert factorize(W).residual_rms > 2 * sigma


def test_reject_outlier_tracks_many_gross_outliers(rng):
    # 35% of the tracks jump by 50-150 px. They can tilt the SVD of all columns (starting
    # from it, n_samples=0, misses inliers or outliers for ~6% of seeds); the LMedS start
    # finds the inliers.
    _, _, W = orthographic_sequence(rng, 6, 40, noise=0.3)
    W, truth = corrupt(rng, W, 14, min_offset=50.0)
    keep, _ = reject_outlier_tracks(W, threshold=2.0)
    np.testing.assert_array_equal(keep, truth)
    keep, _ = reject_outlier_tracks(W)
    np.testing.assert_array_equal(keep, truth)


def test_reject_outlier_tracks_is_deterministic(rng):
    _, _, W = orthographic_sequence(rng, 5, 30, noise=0.5)
    W, _ = corrupt(rng, W, 5, min_offset=20.0)
    a = reject_outlier_tracks(W)
    b = reject_outlier_tracks(W)
    np.testing.assert_array_equal(a[0], b[0])
    np.testing.assert_array_equal(a[1], b[1])
    c = reject_outlier_tracks(W, rng=np.random.default_rng(7), n_samples=50)
    np.testing.assert_array_equal(a[0], c[0])


# --------------------------------------------------------------------------------------------
# real data: the CMU Hotel landmarks


@pytest.mark.skipif(not HOTEL.is_dir(), reason=f"CMU Hotel labels not found at {HOTEL}")
@pytest.mark.parametrize(
    ("frames", "bar"),
    [
        # Measured 2026-12-13: residual RMS 1.30 px (frames 0, 10, ..., 50) and 0.85 px
        # (frames 0..5). The labels are integer pixels (+-0.3 px) and the camera is not exactly
        # orthographic (perspective error about a pixel); the bars leave ~50 % margin.
        (list(range(0, 60, 10)), 2.0),
        (list(range(6)), 1.3),
    ],
    ids=["every-10th", "consecutive"],
)
def test_hotel_factorization(frames, bar):
    feats = [hotel_frame(k) for k in frames]
    identity = (np.arange(30), np.arange(30))  # landmark i is row i in every frame
    tr = chain_tracks([30] * len(frames), [identity] * (len(frames) - 1))
    assert tr.n_tracks == 30 and tr.is_complete.all()
    W = track_matrix(tr, feats)
    res = factorize(W)
    assert res.residual_rms < bar
    # the rank-3 model explains the data: the 4th singular value is tiny next to the first
    assert res.singular_values[3] < 0.02 * res.singular_values[0]
    if frames[-1] >= 50:
        # wide baseline: the metric upgrade is well posed and its constraints nearly hold
        assert res.metric_ok and res.metric_residual < 0.05
        # the building is a few hundred px wide and its depth relief is of the same order
        extent = np.ptp(res.shape, axis=0)
        assert 100 < extent[2] < 2 * max(extent[0], extent[1])
    keep, _ = reject_outlier_tracks(W)
    assert np.count_nonzero(keep) >= 27  # hand-labelled landmarks: at most a few off-model
    assert factorize(W[:, keep]).residual_rms <= res.residual_rms


# --------------------------------------------------------------------------------------------
# errors: one test per message


@pytest.mark.parametrize(
    ("n_points", "matches", "exc", "pattern"),
    [
        (3, [], TypeError, r"`n_points` must be a sequence of ints"),
        ([], [], ValueError, r"`n_points` must list at least one frame"),
        ([2, 2.5], [([], [])], TypeError, r"`n_points\[1\]` must be an int"),
        ([2, -1], [([], [])], ValueError, r"`n_points\[1\]` must be >= 0"),
        ([2, 2], 5, TypeError, r"`matches` must be a sequence of \(rows, cols\) pairs"),
        ([2, 2, 2], [([0], [0])], ValueError, r"`matches` must hold F - 1 = 2 pairs"),
        ([2, 2], [7], TypeError, r"`matches\[0\]` must be a pair \(rows, cols\), got int"),
        ([2, 2], [([0], [0], [0])], ValueError, r"`matches\[0\]` must be a pair .* 3 entries"),
        ([2, 2], [([0.5], [0])], TypeError, r"`matches\[0\] rows` must hold integers"),
        ([2, 2], [([0, 1], [0])], ValueError, r"`matches\[0\]` rows and cols must have equal"),
        ([2, 2], [([0], [2])], ValueError, r"`matches\[0\]` cols must lie in \[0, 2\).*got 2"),
        ([2, 2], [([-1], [0])], ValueError, r"`matches\[0\]` rows must lie in \[0, 2\)"),
        ([2, 2], [([0, 0], [0, 1])], ValueError, r"one-to-one, but rows index 0 is matched"),
        ([2, 2], [([0, 1], [1, 1])], ValueError, r"one-to-one, but cols index 1 is matched"),
    ],
)
def test_chain_tracks_bad_input(n_points, matches, exc, pattern):
    with pytest.raises(exc, match=pattern):
        chain_tracks(n_points, matches)


def test_chain_tracks_bad_min_length():
    with pytest.raises(ValueError, match=r"`min_length` must be >= 1, got 0"):
        chain_tracks([1], [], min_length=0)
    with pytest.raises(TypeError, match=r"`min_length` must be an int"):
        chain_tracks([1], [], min_length=1.5)


def test_track_matrix_bad_input():
    tr = chain_tracks([2, 1], [([1], [0])])
    good = [np.zeros((2, 2)), np.zeros((1, 2))]
    with pytest.raises(TypeError, match=r"`tracks` must be a Tracks"):
        track_matrix(np.zeros((2, 2), dtype=np.int64), good)
    with pytest.raises(ValueError, match=r"`features` must hold one point array per frame \(2\)"):
        track_matrix(tr, good[:1])
    with pytest.raises(TypeError, match=r"`features` must be a sequence"):
        track_matrix(tr, 3)
    with pytest.raises(ValueError, match=r"`features\[1\]` must have n_points\[1\] = 1 rows"):
        track_matrix(tr, [good[0], np.zeros((2, 2))])
    with pytest.raises(ValueError, match=r"`features\[0\]`"):
        track_matrix(tr, [np.full((2, 2), np.nan), good[1]])
    with pytest.raises(TypeError, match=r"`complete` must be a bool"):
        track_matrix(tr, good, complete=1)


def test_tracks_constructed_directly():
    tr = Tracks([[0, -1], [1, 0]], [1, 2])
    assert tr.index.dtype == np.int64 and not tr.index.flags.writeable
    assert tr.n_points == (1, 2) and tr.lengths.tolist() == [2, 1]
    with pytest.raises(ValueError, match=r"`index` must be a 2-D integer array with one row"):
        Tracks(np.zeros((3, 2), dtype=np.int64), [1, 1])
    with pytest.raises(ValueError, match=r"`index` entries must be -1 or a feature index"):
        Tracks([[1], [0]], [1, 1])


def test_tracks_select_bad_input():
    tr = chain_tracks([2, 1], [([1], [0])])
    with pytest.raises(ValueError, match=r"`tracks` mask must have shape \(2,\)"):
        tr.select(np.array([True]))
    with pytest.raises(ValueError, match=r"`tracks` indices must lie in \[0, 2\), got 2"):
        tr.select([2])
    assert isinstance(tr.select([]), Tracks)


GOOD_W = orthographic_sequence(np.random.default_rng(0), 4, 8)[2]


@pytest.mark.parametrize(
    ("W", "exc", "pattern"),
    [
        (np.where(np.eye(8, 8, dtype=bool), np.nan, GOOD_W), ValueError, r"`W` must be finite"),
        (GOOD_W.ravel(), ValueError, r"`W` must be 2-D, got shape \(64,\)"),
        (GOOD_W[:7], ValueError, r"`W` must have an even number of rows 2F"),
        (GOOD_W[[0, 1, 4, 5]], ValueError, r"`W` must hold at least 3 frames \(6 rows\)"),
        (GOOD_W[:, :3], ValueError, r"`W` must hold at least 4 points \(columns\)"),
        (GOOD_W.astype(complex), TypeError, r"`W` must hold real numbers"),
    ],
    ids=["nan", "1-D", "odd-rows", "two-frames", "three-points", "complex"],
)
def test_factorize_bad_input(W, exc, pattern):
    with pytest.raises(exc, match=pattern):
        factorize(W)


def test_factorize_bad_metric_flag():
    with pytest.raises(TypeError, match=r"`metric` must be a bool"):
        factorize(GOOD_W, metric="yes")


@pytest.mark.parametrize(
    ("kwargs", "exc", "pattern"),
    [
        ({"rank": 0}, ValueError, r"`rank` must satisfy 1 <= rank < 2F = 8, got 0"),
        ({"rank": 7}, ValueError, r"`W` must have at least rank \+ 2 = 9 columns"),
        ({"threshold": 0.0}, ValueError, r"`threshold` must be a finite number > 0"),
        ({"threshold": "1"}, TypeError, r"`threshold` must be a positive number"),
        ({"cutoff": np.inf}, ValueError, r"`cutoff` must be a finite number > 0"),
        ({"max_iter": 0}, ValueError, r"`max_iter` must be >= 1"),
        ({"n_samples": -1}, ValueError, r"`n_samples` must be >= 0"),
        ({"rng": "seed"}, TypeError, r"`rng` must be None, an int seed or a numpy Generator"),
        ({"rng": -3}, ValueError, r"`rng` seed must be non-negative"),
    ],
)
def test_reject_outlier_tracks_bad_input(kwargs, exc, pattern):
    with pytest.raises(exc, match=pattern):
        reject_outlier_tracks(GOOD_W, **kwargs)


def test_reject_outlier_tracks_bad_matrix():
    with pytest.raises(ValueError, match=r"`W` must be finite"):
        reject_outlier_tracks(np.full((6, 10), np.nan))


def test_lazy_submodule():
    assert gm.images.sequence.factorize is factorize
    assert "images" in dir(gm) and "io" in dir(gm)


def test_match_sequence_blocks_are_the_frame_pairs():
    """``blocks`` holds each frame pair's matches in its own indices; ``pairs`` is the
    block-diagonal problem's (frame ``f``'s rows offset by the sizes of frames before it)."""
    from globalmatch.images.sequence import match_sequence

    scene = np.random.default_rng(1).random((80, 140))
    frames = [scene[:, 3 * f : 3 * f + 100] for f in range(3)]
    res = match_sequence(frames, max_disparity=6, n_points=80)
    assert res.status == "optimal" and res.success
    assert len(res.blocks) == len(res.block_shapes) == 2
    n = [len(p) for p in res.points]
    assert res.block_shapes == ((n[0], n[1]), (n[1], n[2]))
    for b, m in zip(res.blocks, res.matches):
        np.testing.assert_array_equal(b, m.pairs)
    want = np.vstack([res.matches[0].pairs, res.matches[1].pairs + np.array([n[0], n[1]])])
    np.testing.assert_array_equal(res.pairs, want)
    assert res.pairs.dtype == np.int64
    # every frame shifts by 3 px: each match's disparity is 3 (planted)
    for f, b in enumerate(res.blocks):
        d = res.points[f][b[:, 0]] - res.points[f + 1][b[:, 1]]
        assert np.mean(np.all(np.isclose(d, [3.0, 0.0]), axis=1)) > 0.9
    assert res.objective == pytest.approx(sum(m.pair_scores.sum() for m in res.matches))
    with pytest.raises(AttributeError):
        res.times  # noqa: B018


# --------------------------------------------------------------------------------------------
# match_sequence


def _textured(rng, h=90, w=120):
    from scipy import ndimage

    return ndimage.gaussian_filter(rng.random((h, w)), 1.0)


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
