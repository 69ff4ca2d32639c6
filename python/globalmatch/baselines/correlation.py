"""Local correlation matchers and robust fundamental-matrix filters, the global matcher's baselines.

Maciel & Costeira (2003, Sec. 4.1.2) compare their global matcher with **Torr's method**: a
local, greedy correlation matcher whose outliers are then removed by a robust estimate of the
fundamental matrix with the least median of squared epipolar distances (LMedS, random
sampling). Today's common practice is **mutual nearest neighbours + Lowe's ratio test + RANSAC**.
Both are here, on the same scored support as the global matcher
(:func:`globalmatch.images.selection.select_matches`), so that every method sees the same candidates and
the same scores:

- :func:`best_per_row`: every left point takes its best candidate (right points may be taken
  twice);
- :func:`greedy_matching`: best-first greedy one-to-one matching, the local approximation of
  the global problem (take the best pair of the whole support, remove its row and column,
  repeat);
- :func:`mutual_nearest_neighbors`: pairs that are each other's best candidate, optionally with
  the ratio test;
- :func:`fundamental_filter`: fit ``F`` to putative matches with LMedS or RANSAC (OpenCV's
  ``cv2.findFundamentalMat``) and keep the matches it explains;
- :func:`torr_matching`: greedy + LMedS (Torr's method); :func:`global_lmeds`: the paper's
  variant, the global matcher + LMedS; :func:`mnn_ratio_ransac`: mutual NN + ratio + RANSAC;
- :func:`opencv_matching`: the complete OpenCV practice (SIFT or ORB keypoints and descriptors,
  brute-force k-NN, ratio test, mutual check, RANSAC), for end-to-end comparisons.

A scored support is ``(scores, rows, cols)``: pair ``t`` joins left point ``rows[t]`` to right
point ``cols[t]`` with score ``scores[t]``. ``maximize=True`` means larger is better
(correlations); ``maximize=False`` means smaller is better (distances). Ties are broken by
``(row, col)``, so every function here is deterministic. OpenCV is needed only by the
functions that estimate ``F`` and by :func:`opencv_matching`
(``pip install opencv-python-headless``, part of ``globalmatch[images]``).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from globalmatch import _validation as _v
from globalmatch.solvers.outcome import Matching, Status, Succeeds

__all__ = [
    "Matches",
    "best_per_row",
    "fundamental_filter",
    "global_lmeds",
    "greedy_matching",
    "mnn_ratio_ransac",
    "mutual_nearest_neighbors",
    "opencv_matching",
    "torr_matching",
]

IntArray = NDArray[np.int64]
FloatArray = NDArray[np.float64]


@dataclass(frozen=True, repr=False)
class Matches(Matching, Succeeds):
    """Matches of a baseline: ``row_ind[t] -> col_ind[t]`` with score ``pair_scores[t]``, sorted by
    row (``pairs`` gives them as ``(k, 2)``); ``objective`` is the total score.

    ``fundamental`` is the ``F`` a robust filter estimated (``x2^T F x1 = 0``), or None.
    A baseline proves nothing: ``status`` is ``"heuristic"`` and ``success`` False.
    """

    row_ind: IntArray
    col_ind: IntArray
    pair_scores: FloatArray
    fundamental: FloatArray | None = None
    info: dict[str, Any] = field(default_factory=dict)
    status: Status = "heuristic"

    @property
    def objective(self) -> float:
        """The total score of the matches."""
        return float(np.sum(self.pair_scores))

    def __len__(self) -> int:
        return int(self.row_ind.size)

    def __repr__(self) -> str:
        f = "yes" if self.fundamental is not None else "no"
        return f"Matches(n={len(self)}, fundamental={f})"


def _scored_support(scores, rows, cols) -> tuple[FloatArray, IntArray, IntArray]:
    s = np.asarray(scores)
    r = np.asarray(rows)
    c = np.asarray(cols)
    for arr, name in ((s, "scores"), (r, "rows"), (c, "cols")):
        if arr.ndim != 1:
            raise ValueError(f"`{name}` must be 1-D, got shape {arr.shape}")
    if not (s.size == r.size == c.size):
        raise ValueError(
            f"`scores`, `rows` and `cols` must have the same length, got {s.size}, {r.size}, "
            f"{c.size}"
        )
    if s.size and (s.dtype == bool or not np.issubdtype(s.dtype, np.number)):
        raise TypeError(f"`scores` must hold real numbers, got dtype {s.dtype}")
    for arr, name in ((r, "rows"), (c, "cols")):
        if arr.size and (arr.dtype == bool or not np.issubdtype(arr.dtype, np.integer)):
            raise TypeError(f"`{name}` must hold integers, got dtype {arr.dtype}")
        if arr.size and arr.min() < 0:
            raise ValueError(f"`{name}` must be >= 0, got {arr.min()}")
    s = s.astype(np.float64, copy=False)
    if not np.all(np.isfinite(s)):
        raise ValueError("`scores` must be finite (no NaN or inf)")
    return s, r.astype(np.int64, copy=False), c.astype(np.int64, copy=False)


def _by_row(r: IntArray, c: IntArray, s: FloatArray, sel: IntArray) -> Matches:
    sel = sel[np.lexsort((c[sel], r[sel]))]
    return Matches(r[sel].copy(), c[sel].copy(), s[sel].copy())


def best_per_row(scores, rows, cols, *, maximize: bool = True) -> Matches:
    """For every left point (row) of the support, its best candidate.

    Two left points may take the same right point: this is the purely local matcher.

    Examples
    --------
    >>> m = best_per_row([0.9, 0.5, 0.8], [0, 0, 1], [0, 1, 0])
    >>> m.row_ind.tolist(), m.col_ind.tolist()
    ([0, 1], [0, 0])
    """
    maximize = _v.check_bool(maximize, "maximize")
    s, r, c = _scored_support(scores, rows, cols)
    key = -s if maximize else s
    order = np.lexsort((c, key, r))
    first = np.ones(order.size, dtype=bool)
    first[1:] = r[order][1:] != r[order][:-1]
    return _by_row(r, c, s, order[first])


def greedy_matching(
    scores,
    rows,
    cols,
    *,
    maximize: bool = True,
    k: int | None = None,
    threshold: float | None = None,
) -> Matches:
    """Best-first greedy one-to-one matching.

    Repeatedly take the best remaining pair of the whole support (ties by ``(row, col)``) whose
    row and column are both still free, until ``k`` pairs are taken, no pair is left, or the
    next pair's score is not better than ``threshold`` (strictly greater when maximising,
    strictly smaller when minimising). It is the local approximation of the global problem that
    :func:`globalmatch.solve_assignment` solves exactly; the two agree when no two good pairs
    compete for a point.

    Examples
    --------
    >>> # greedy takes (0, 0) = 0.9 first and is left with (1, 1) = 0.1; the optimum is 0.8 + 0.8
    >>> m = greedy_matching([0.9, 0.8, 0.8, 0.1], [0, 0, 1, 1], [0, 1, 0, 1])
    >>> m.row_ind.tolist(), m.col_ind.tolist(), m.pair_scores.tolist()
    ([0, 1], [0, 1], [0.9, 0.1])
    """
    maximize = _v.check_bool(maximize, "maximize")
    s, r, c = _scored_support(scores, rows, cols)
    if k is not None:
        k = _v.check_int(k, "k", 0)
    order = np.lexsort((c, r, -s if maximize else s))
    if threshold is not None:
        t = float(threshold)
        good = s[order] > t if maximize else s[order] < t
        order = order[good]
    row_used: dict[int, bool] = {}
    col_used: dict[int, bool] = {}
    taken: list[int] = []
    limit = np.inf if k is None else k
    for t_idx in order.tolist():
        if len(taken) >= limit:
            break
        i, j = int(r[t_idx]), int(c[t_idx])
        if i in row_used or j in col_used:
            continue
        row_used[i] = True
        col_used[j] = True
        taken.append(t_idx)
    return _by_row(r, c, s, np.asarray(taken, dtype=np.int64))


def mutual_nearest_neighbors(distances, rows, cols, *, ratio: float | None = None) -> Matches:
    """Pairs that are each other's nearest candidate, optionally passing Lowe's ratio test.

    Pair ``(i, j)`` is kept when ``j`` is the candidate of smallest distance of row ``i`` and
    ``i`` the candidate of smallest distance of column ``j``. With ``ratio``, row ``i`` must
    also satisfy ``d_1 < ratio * d_2`` (best over second-best distance among its candidates;
    a row with a single candidate passes). Scores are distances (smaller is better); for
    normalised patches pass ``sqrt(2 - 2 NCC)``, the Euclidean distance of the patches.

    Examples
    --------
    >>> # row 1 prefers column 0, which prefers row 0: only (0, 0) is mutual
    >>> m = mutual_nearest_neighbors([0.1, 0.2, 0.3], [0, 1, 1], [0, 0, 1])
    >>> m.row_ind.tolist(), m.col_ind.tolist()
    ([0], [0])
    """
    d, r, c = _scored_support(distances, rows, cols)
    if d.size and d.min() < 0:
        raise ValueError(f"`distances` must be >= 0, got {d.min()}")
    if ratio is not None and not (0 < float(ratio) <= 1):
        raise ValueError(f"`ratio` must be in (0, 1], got {ratio!r}")
    if d.size == 0:
        return _by_row(r, c, d, np.empty(0, dtype=np.int64))
    row_order = np.lexsort((c, d, r))
    rs = r[row_order]
    first = np.ones(rs.size, dtype=bool)
    first[1:] = rs[1:] != rs[:-1]
    best_of_row = row_order[first]
    col_order = np.lexsort((r, d, c))
    cs = c[col_order]
    cfirst = np.ones(cs.size, dtype=bool)
    cfirst[1:] = cs[1:] != cs[:-1]
    best_of_col = col_order[cfirst]
    mutual = np.intersect1d(best_of_row, best_of_col)
    if ratio is not None and mutual.size:
        # second-best distance of each row: the element after the first in row order, if any
        pos = np.flatnonzero(first)
        nxt = pos + 1
        has_second = np.zeros(pos.size, dtype=bool)
        has_second[nxt < rs.size] = ~first[nxt[nxt < rs.size]]
        second = np.full(pos.size, np.inf)
        second[has_second] = d[row_order[nxt[has_second]]]
        passes = d[best_of_row] < float(ratio) * second
        mutual = np.intersect1d(mutual, best_of_row[passes])
    return _by_row(r, c, d, mutual)


def fundamental_filter(
    points1,
    points2,
    matches: Matches,
    *,
    method: Literal["lmeds", "ransac"] = "lmeds",
    threshold: float = 1.0,
    confidence: float = 0.99,
    max_iter: int = 2000,
) -> Matches:
    r"""Fit a fundamental matrix to putative matches robustly; keep the matches it explains.

    ``method="lmeds"`` is the least median of squares of Torr's method (random minimal samples;
    the model minimising the median squared epipolar distance; inliers are the matches within
    OpenCV's robust threshold ``2.5 * 1.4826 (1 + 5 / (n - 7)) sqrt(median)``);
    ``method="ransac"`` keeps the model with most matches within ``threshold`` px of their
    epipolar line. Both are ``cv2.findFundamentalMat``, whose random sampling starts from a fixed
    seed, so the result is deterministic. With fewer than 8 matches no ``F`` can be estimated:
    the result is empty and ``fundamental`` is None (``info["reason"]`` says why).

    Parameters
    ----------
    points1, points2 : (n1, 2), (n2, 2) array_like
        Points ``(x, y)`` of the two images; ``matches`` index them.
    matches : Matches
        Putative matches (e.g. from :func:`greedy_matching`).
    method : {"lmeds", "ransac"}, default "lmeds"
    threshold : float, default 1.0
        RANSAC inlier distance in px (ignored by LMedS).
    confidence : float, default 0.99
        Probability that at least one sample is outlier-free.
    max_iter : int, default 2000
        Largest number of samples.

    Returns
    -------
    Matches
        The retained matches, with ``fundamental`` set and ``info["n_putative"]``.
    """
    import cv2

    p1 = _v.as_points(points1, "points1")
    p2 = _v.as_points(points2, "points2")
    if method not in ("lmeds", "ransac"):
        raise ValueError(f"`method` must be 'lmeds' or 'ransac', got {method!r}")
    if not (np.isfinite(threshold) and threshold > 0):
        raise ValueError(f"`threshold` must be a positive number, got {threshold!r}")
    if not (0 < confidence < 1):
        raise ValueError(f"`confidence` must be in (0, 1), got {confidence!r}")
    r, c = matches.row_ind, matches.col_ind
    if r.size and (r.max() >= len(p1) or c.max() >= len(p2)):
        raise ValueError("`matches` index points outside `points1` / `points2`")
    info: dict[str, Any] = {"n_putative": int(r.size), "method": method}
    if r.size < 8:
        info["reason"] = f"{r.size} putative matches; at least 8 are needed to estimate F"
        empty = np.empty(0, dtype=np.int64)
        return Matches(empty, empty.copy(), np.empty(0), None, info)
    flag = cv2.FM_LMEDS if method == "lmeds" else cv2.FM_RANSAC
    f, mask = cv2.findFundamentalMat(
        p1[r].astype(np.float64),
        p2[c].astype(np.float64),
        flag,
        float(threshold),
        float(confidence),
        int(max_iter),
    )
    if f is None or mask is None or f.shape != (3, 3):
        info["reason"] = "OpenCV found no fundamental matrix (degenerate configuration)"
        empty = np.empty(0, dtype=np.int64)
        return Matches(empty, empty.copy(), np.empty(0), None, info)
    keep = mask.ravel().astype(bool)
    return Matches(
        r[keep], c[keep], matches.pair_scores[keep], np.asarray(f, dtype=np.float64), info
    )


def torr_matching(points1, points2, scores, rows, cols, *, maximize: bool = True) -> Matches:
    """Torr's method: greedy one-to-one correlation matching, then LMedS on ``F``.

    :func:`greedy_matching` on the scored support, then :func:`fundamental_filter` with
    ``method="lmeds"`` (Maciel & Costeira 2003, Sec. 4.1.2, the method they compare with).
    """
    putative = greedy_matching(scores, rows, cols, maximize=maximize)
    return fundamental_filter(points1, points2, putative, method="lmeds")


def global_lmeds(
    points1,
    points2,
    scores,
    rows,
    cols,
    *,
    k: int | str = "auto",
    threshold: float = 0.8,
    maximize: bool = True,
) -> Matches:
    """The paper's variant of Torr's method: the global matcher, then LMedS on ``F``.

    :func:`globalmatch.images.selection.select_matches` (``k``, ``threshold``) in place of the greedy
    stage, followed by the same :func:`fundamental_filter` with ``method="lmeds"``.
    """
    from globalmatch.images.selection import select_matches

    p1 = _v.as_points(points1, "points1")
    p2 = _v.as_points(points2, "points2")
    sel = select_matches(
        scores,
        rows,
        cols,
        (len(p1), len(p2)),
        k=k,  # type: ignore[arg-type]
        threshold=threshold,
        maximize=maximize,
    )
    putative = Matches(sel.row_ind, sel.col_ind, sel.pair_scores)
    return fundamental_filter(p1, p2, putative, method="lmeds")


def mnn_ratio_ransac(
    points1,
    points2,
    distances,
    rows,
    cols,
    *,
    ratio: float = 0.8,
    threshold: float = 1.0,
) -> Matches:
    """Common practice: mutual nearest neighbours + ratio test, then RANSAC on ``F``."""
    putative = mutual_nearest_neighbors(distances, rows, cols, ratio=ratio)
    return fundamental_filter(points1, points2, putative, method="ransac", threshold=threshold)


def opencv_matching(
    image1,
    image2,
    *,
    detector: Literal["sift", "orb"] = "sift",
    n_features: int = 2000,
    ratio: float = 0.8,
    threshold: float = 1.0,
    ransac: bool = True,
) -> tuple[FloatArray, FloatArray, Matches]:
    """The OpenCV pipeline end to end: keypoints, descriptors, k-NN + ratio + mutual, RANSAC.

    SIFT (L2) or ORB (Hamming) keypoints and descriptors (``n_features`` per image), brute-force
    2-nearest-neighbour search both ways (``cv2.BFMatcher``), Lowe's ratio test on the forward
    search, the mutual check, and, with ``ransac``, :func:`fundamental_filter` with RANSAC.

    Returns
    -------
    points1, points2 : (n1, 2), (n2, 2) float64 ndarrays
        The keypoints ``(x, y)``.
    matches : Matches
        Scores are descriptor distances.
    """
    import cv2

    from globalmatch.images.features import to_uint8_gray

    if detector not in ("sift", "orb"):
        raise ValueError(f"`detector` must be 'sift' or 'orb', got {detector!r}")
    g1 = to_uint8_gray(image1, "image1")
    g2 = to_uint8_gray(image2, "image2")
    if detector == "sift":
        det = cv2.SIFT_create(nfeatures=int(n_features))  # type: ignore[attr-defined]
        norm = cv2.NORM_L2
    else:
        det = cv2.ORB_create(nfeatures=int(n_features))  # type: ignore[attr-defined]
        norm = cv2.NORM_HAMMING
    k1, d1 = det.detectAndCompute(g1, None)
    k2, d2 = det.detectAndCompute(g2, None)
    p1 = np.array([kp.pt for kp in k1], dtype=np.float64).reshape(-1, 2)
    p2 = np.array([kp.pt for kp in k2], dtype=np.float64).reshape(-1, 2)
    empty = Matches(np.empty(0, np.int64), np.empty(0, np.int64), np.empty(0))
    if d1 is None or d2 is None or len(k1) < 2 or len(k2) < 2:
        return p1, p2, empty
    bf = cv2.BFMatcher(norm)
    fwd = bf.knnMatch(d1, d2, k=2)
    bwd = bf.match(d2, d1)
    back = {m.queryIdx: m.trainIdx for m in bwd}
    r, c, s = [], [], []
    for pair in fwd:
        if len(pair) < 2:
            continue
        a, b = pair
        if a.distance < ratio * b.distance and back.get(a.trainIdx) == a.queryIdx:
            r.append(a.queryIdx)
            c.append(a.trainIdx)
            s.append(a.distance)
    order = np.argsort(np.asarray(r, dtype=np.int64), kind="stable")
    m = Matches(
        np.asarray(r, dtype=np.int64)[order],
        np.asarray(c, dtype=np.int64)[order],
        np.asarray(s, dtype=np.float64)[order],
    )
    if ransac:
        m = fundamental_filter(p1, p2, m, method="ransac", threshold=threshold)
    return p1, p2, m
