"""Correlation baselines against dense, independent re-implementations and planted geometry.

Oracles: dense numpy argmin/argmax tables for mutual nearest neighbours and best-per-row; the
definition of greedy (a maximal matching whose every pair beats all pairs it blocked) and
scipy's optimum as an upper bound; a synthetic two-view scene with a known fundamental matrix
for the robust filters.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import linear_sum_assignment

from globalmatch.baselines.correlation import (
    Matches,
    best_per_row,
    fundamental_filter,
    global_lmeds,
    greedy_matching,
    mnn_ratio_ransac,
    mutual_nearest_neighbors,
    opencv_matching,
    torr_matching,
)


def _random_support(rng, n1, n2, density):
    mask = rng.random((n1, n2)) < density
    r, c = np.nonzero(mask)
    return r.astype(np.int64), c.astype(np.int64), rng.random(r.size), mask


def test_best_per_row_matches_a_dense_argmax(rng):
    for _ in range(20):
        r, c, s, mask = _random_support(rng, 12, 9, 0.4)
        dense = np.full(mask.shape, -np.inf)
        dense[r, c] = s
        m = best_per_row(s, r, c)
        rows_with = np.flatnonzero(mask.any(axis=1))
        np.testing.assert_array_equal(m.row_ind, rows_with)
        np.testing.assert_array_equal(m.col_ind, np.argmax(dense[rows_with], axis=1))
        low = best_per_row(s, r, c, maximize=False)
        dense[~mask] = np.inf
        np.testing.assert_array_equal(low.col_ind, np.argmin(dense[rows_with], axis=1))


def test_greedy_is_maximal_and_blocked_pairs_are_worse(rng):
    for _ in range(30):
        r, c, s, mask = _random_support(rng, 10, 10, 0.4)
        m = greedy_matching(s, r, c)
        assert np.unique(m.row_ind).size == len(m) and np.unique(m.col_ind).size == len(m)
        taken_rows = dict(zip(m.row_ind.tolist(), m.pair_scores.tolist()))
        taken_cols = dict(zip(m.col_ind.tolist(), m.pair_scores.tolist()))
        for i, j, v in zip(r.tolist(), c.tolist(), s.tolist()):
            # maximal: no support pair has both ends free
            assert i in taken_rows or j in taken_cols
            # a pair was blocked only by a pair taken before it, i.e. at least as good
            blockers = [taken_rows.get(i, -np.inf), taken_cols.get(j, -np.inf)]
            assert max(blockers) >= v
        # never better than the free optimum over the same support: scores are positive, so
        # a dense 0 outside the support is "leave unmatched" for scipy
        dense = np.zeros(mask.shape)
        dense[r, c] = s
        ri, ci = linear_sum_assignment(dense, maximize=True)
        opt = dense[ri, ci].sum()
        assert m.pair_scores.sum() <= opt + 1e-12


def test_greedy_k_and_threshold(rng):
    r, c, s, _ = _random_support(rng, 10, 10, 0.5)
    full = greedy_matching(s, r, c)
    top3 = greedy_matching(s, r, c, k=3)
    assert len(top3) == 3
    assert set(zip(top3.row_ind.tolist(), top3.col_ind.tolist())) <= set(
        zip(full.row_ind.tolist(), full.col_ind.tolist())
    )
    high = greedy_matching(s, r, c, threshold=0.5)
    assert np.all(high.pair_scores > 0.5)
    with pytest.raises(ValueError, match="`k` must be >= 0"):
        greedy_matching(s, r, c, k=-1)


def test_mutual_nearest_neighbors_matches_a_dense_table(rng):
    for _ in range(30):
        r, c, d, mask = _random_support(rng, 9, 11, 0.5)
        dense = np.full(mask.shape, np.inf)
        dense[r, c] = d
        expected = set()
        for i in range(mask.shape[0]):
            if not mask[i].any():
                continue
            j = int(np.argmin(dense[i]))
            if int(np.argmin(dense[:, j])) == i:
                row = np.sort(dense[i][mask[i]])
                second = row[1] if row.size > 1 else np.inf
                if d[(r == i) & (c == j)][0] < 0.7 * second:
                    expected.add((i, j))
        m = mutual_nearest_neighbors(d, r, c, ratio=0.7)
        assert set(zip(m.row_ind.tolist(), m.col_ind.tolist())) == expected


def test_scored_support_errors():
    with pytest.raises(ValueError, match="same length"):
        greedy_matching([1.0], [0, 1], [0, 1])
    with pytest.raises(ValueError, match="`scores` must be finite"):
        greedy_matching([np.nan], [0], [0])
    with pytest.raises(TypeError, match="`rows` must hold integers"):
        greedy_matching([1.0], [0.5], [0])
    with pytest.raises(ValueError, match="`cols` must be >= 0"):
        greedy_matching([1.0], [0], [-1])
    with pytest.raises(ValueError, match="`distances` must be >= 0"):
        mutual_nearest_neighbors([-1.0], [0], [0])
    with pytest.raises(ValueError, match="`ratio` must be in"):
        mutual_nearest_neighbors([1.0], [0], [0], ratio=1.5)


# --------------------------------------------------------------------------------------------
# robust F filters on a planted two-view scene


def _two_views(rng, n_in=60, n_out=30):
    """Points of a 3-D scene seen by two cameras with a known F, plus random outliers."""
    x = np.column_stack(
        [rng.uniform(-1, 1, n_in), rng.uniform(-1, 1, n_in), rng.uniform(4, 8, n_in)]
    )
    k = np.array([[500.0, 0, 320], [0, 500, 240], [0, 0, 1]])
    ang = 0.1
    rot = np.array([[np.cos(ang), 0, np.sin(ang)], [0, 1, 0], [-np.sin(ang), 0, np.cos(ang)]])
    t = np.array([1.0, 0.1, 0.0])
    p1 = (k @ x.T).T
    p1 = p1[:, :2] / p1[:, 2:]
    p2 = (k @ (rot @ x.T + t[:, None])).T
    p2 = p2[:, :2] / p2[:, 2:]
    tx = np.array([[0, -t[2], t[1]], [t[2], 0, -t[0]], [-t[1], t[0], 0]])
    kinv = np.linalg.inv(k)
    f_true = kinv.T @ tx @ rot @ kinv
    q1 = np.vstack([p1, rng.uniform(0, 640, (n_out, 2))])
    q2 = np.vstack([p2, rng.uniform(0, 640, (n_out, 2))])
    idx = np.arange(n_in + n_out)
    cols = idx.copy()
    cols[n_in:] = rng.permutation(idx[n_in:])  # outliers matched at random
    return q1, q2, Matches(idx, cols, np.ones(idx.size)), f_true, n_in


@pytest.mark.parametrize("method", ["lmeds", "ransac"])
def test_fundamental_filter_keeps_the_inliers(rng, method):
    p1, p2, putative, f_true, n_in = _two_views(rng)
    kept = fundamental_filter(p1, p2, putative, method=method, threshold=1.0)
    assert kept.fundamental is not None and kept.info["n_putative"] == putative.row_ind.size
    inliers = kept.row_ind < n_in
    assert inliers.sum() >= 0.95 * n_in
    assert (~inliers).sum() <= 2
    # the estimate explains the true correspondences (Sampson-free check: algebraic residual
    # of the true F and of the estimate, both normalised, is tiny on the inliers)
    h1 = np.column_stack([p1[:n_in], np.ones(n_in)])
    h2 = np.column_stack([p2[:n_in], np.ones(n_in)])
    for f, bar in ((f_true, 1e-6), (kept.fundamental, 0.5)):  # the oracle, then the estimate
        line = h1 @ f.T
        dist = np.abs(np.sum(h2 * line, axis=1)) / np.hypot(line[:, 0], line[:, 1])
        assert np.median(dist) < bar
    again = fundamental_filter(p1, p2, putative, method=method, threshold=1.0)
    np.testing.assert_array_equal(kept.row_ind, again.row_ind)  # deterministic


def test_fundamental_filter_too_few_matches_and_errors(rng):
    p1, p2, putative, _, _ = _two_views(rng, 10, 0)
    few = Matches(putative.row_ind[:7], putative.col_ind[:7], putative.pair_scores[:7])
    out = fundamental_filter(p1, p2, few)
    assert len(out) == 0 and out.fundamental is None and "at least 8" in out.info["reason"]
    with pytest.raises(ValueError, match="`method` must be"):
        fundamental_filter(p1, p2, putative, method="magsac")
    with pytest.raises(ValueError, match="`threshold` must be a positive number"):
        fundamental_filter(p1, p2, putative, threshold=0)
    with pytest.raises(ValueError, match="`confidence` must be in"):
        fundamental_filter(p1, p2, putative, confidence=1.0)
    bad = Matches(np.array([50]), np.array([0]), np.ones(1))
    with pytest.raises(ValueError, match="`matches` index points outside"):
        fundamental_filter(p1, p2, bad)


def test_torr_and_mnn_pipelines_on_the_planted_scene(rng):
    p1, p2, _, _, n_in = _two_views(rng)
    # scores: the truth scores 1, every other pair of the same row a random lower score
    rows = np.repeat(np.arange(len(p1)), 3)
    cols = np.concatenate([[i, (i + 7) % len(p2), (i + 13) % len(p2)] for i in range(len(p1))])
    scores = np.where(cols == rows, 1.0, rng.uniform(0, 0.5, rows.size))
    scores[(rows >= n_in) & (cols == rows)] = 0.2  # outliers' "true" pair is not special
    t = torr_matching(p1, p2, scores, rows, cols)
    assert (
        np.mean(t.row_ind == t.col_ind) > 0.9
        and np.sum((t.row_ind == t.col_ind) & (t.row_ind < n_in)) >= 55
    )
    g = global_lmeds(p1, p2, scores, rows, cols, threshold=0.6)
    assert np.sum((g.row_ind == g.col_ind) & (g.row_ind < n_in)) >= 55 and g.fundamental is not None
    m = mnn_ratio_ransac(p1, p2, 1.0 - scores, rows, cols, ratio=0.9)
    assert np.sum((m.row_ind == m.col_ind) & (m.row_ind < n_in)) >= 50


def test_opencv_matching_on_a_shifted_image(rng):
    from scipy import ndimage

    img = ndimage.gaussian_filter(rng.random((200, 260)), 1.5)
    img = (img - img.min()) / (img.max() - img.min())
    shifted = np.roll(img, (3, -7), axis=(0, 1))
    p1, p2, m = opencv_matching(img, shifted, detector="sift", ransac=False)
    assert len(m) > 20
    d = p2[m.col_ind] - p1[m.row_ind]
    inside = (p1[m.row_ind, 0] > 12) & (p1[m.row_ind, 1] < 190)
    assert np.mean(np.all(np.abs(d[inside] - [-7, 3]) < 1.0, axis=1)) > 0.9
    with pytest.raises(ValueError, match="`detector` must be"):
        opencv_matching(img, shifted, detector="surf")
