r"""``globalmatch demo``: wide-baseline matching of a picture seen at 50 degrees, against OpenCV.

The data ships with scikit-image (no download). Image 1 is ``skimage.data.astronaut()`` in
gray (512 x 512 px). Image 2 is the same picture seen by a camera turned 50 degrees about the
vertical axis: the homography :math:`H = S\,K R_y(50^\circ) K^{-1}`, with :math:`K` a pinhole
of focal length 512 px centred on the image (a 53 degree field of view) and :math:`S` the
scale and shift that fit the warped picture into a 512 x 512 frame with a 5 % margin
(:func:`oblique_view`). The far (left) side of the picture shrinks to a quarter of the near
side's height and its texture is foreshortened: the kind of wide-baseline view where local
descriptors alone lose most of their matches. :math:`H` is known, so every match is scored:
**correct** when its transfer error :math:`\|H x_1 - x_2\|` is at most 3 px.

Two methods, on the same SIFT keypoints and descriptors (OpenCV's, as
:func:`globalmatch.images.two_view.match_images` detects them):

- **globalmatch**: :func:`~globalmatch.images.two_view.match_images` with its defaults and
  ``descriptor="sift"`` (:mod:`globalmatch.images.guided`): the optimal one-to-one matching
  of the symmetric ratio test, a robust homography that must pass the a-contrario consensus
  test, then guided global re-matching within 2 px of the homography transfer, scored by the
  descriptor recomputed on image 2 warped back into image 1's frame.
- **OpenCV**, the tool a user would otherwise pick: brute-force nearest neighbours, Lowe's
  ratio test at 0.8, and ``cv2.findHomography`` with RANSAC at 3 px; its inliers are its
  matches.

Measured on this 2-core machine (2026-12-22): globalmatch 238 correct of 239 matches,
OpenCV 113 of 113 (2.1x), about 6 s for both. The same warp on other scikit-image pictures:
``camera`` 265 / 77 (3.4x), ``chelsea`` 198 / 58 (3.4x), ``coffee`` 394 / 33 (11.9x); at
45 degrees ``astronaut`` 346 / 194 (1.8x), at 40 degrees 422 / 298 (1.4x): the gap grows
with the viewpoint change. At 60 degrees both fail: globalmatch returns no match and
says ``no_consensus``; OpenCV returns 9 matches, all wrong.

:func:`run_stereo_demo` (``globalmatch demo --stereo``) is the paper's rectified correlation
stereo on the Motorcycle pair, global against greedy matching, scored against the
ground-truth disparity.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from globalmatch._stages import StageTimer
from globalmatch.baselines.correlation import best_per_row, mutual_nearest_neighbors
from globalmatch.evaluation import (
    label_homography_matches,
    label_stereo_matches,
    summarize,
)
from globalmatch.images.costs import patch_correlation
from globalmatch.images.features import detect_corners, extract_patches
from globalmatch.images.selection import select_matches
from globalmatch.images.support import rectified_band

__all__ = [
    "label_stereo_matches",
    "load_motorcycle",
    "oblique_view",
    "opencv_sift_ransac",
    "run_demo",
    "run_stereo_demo",
]

#: The picture and the viewpoint change of :func:`run_demo`.
IMAGE = "astronaut"
ANGLE = 50.0
#: Transfer error (px) within which a match is correct.
TOLERANCE = 3.0


def oblique_view(shape: tuple[int, int], angle: float, *, margin: float = 0.05) -> np.ndarray:
    r"""The homography of a picture of ``shape`` (rows, columns) seen by a camera turned
    ``angle`` degrees about the vertical axis: :math:`S\,K R_y K^{-1}`, :math:`K` of focal
    length ``max(shape)`` px centred on the picture, :math:`S` the scale and shift that fit
    the warped corners into a frame of the same shape with ``margin`` (a share of its sides)
    left on each side. Normalised to ``H[2, 2] = 1``.

    Examples
    --------
    >>> h = oblique_view((100, 200), 0.0)
    >>> np.allclose(h, [[0.9, 0, 10], [0, 0.9, 5], [0, 0, 1]])
    True
    """
    rows, cols = shape
    f = float(max(rows, cols))
    k = np.array([[f, 0.0, cols / 2], [0.0, f, rows / 2], [0.0, 0.0, 1.0]])
    a = np.deg2rad(angle)
    ry = np.array([[np.cos(a), 0.0, np.sin(a)], [0.0, 1.0, 0.0], [-np.sin(a), 0.0, np.cos(a)]])
    h = k @ ry @ np.linalg.inv(k)
    corners = np.array([[0, 0, 1], [cols, 0, 1], [cols, rows, 1], [0, rows, 1.0]]) @ h.T
    corners = corners[:, :2] / corners[:, 2:]
    lo, hi = corners.min(axis=0), corners.max(axis=0)
    s = (1 - 2 * margin) * min(cols / (hi - lo)[0], rows / (hi - lo)[1])
    fit = np.array(
        [[s, 0.0, margin * cols - s * lo[0]], [0.0, s, margin * rows - s * lo[1]], [0, 0, 1.0]]
    )
    out = fit @ h
    return np.asarray(out / out[2, 2], dtype=np.float64)


def opencv_sift_ransac(
    points1: np.ndarray,
    descriptors1: np.ndarray,
    points2: np.ndarray,
    descriptors2: np.ndarray,
    *,
    ratio: float = 0.8,
    threshold: float = 3.0,
) -> tuple[np.ndarray, np.ndarray]:
    """OpenCV's usual wide-baseline recipe on given keypoints: brute-force 2 nearest
    neighbours (L2), Lowe's ratio test, ``cv2.findHomography`` with RANSAC at ``threshold``
    px. Returns the RANSAC inliers as ``(rows, cols)`` (empty when fewer than 4 pass the
    ratio test or RANSAC finds nothing)."""
    import cv2

    empty = np.empty(0, dtype=np.int64)
    if len(descriptors1) == 0 or len(descriptors2) < 2:
        return empty, empty
    knn = cv2.BFMatcher(cv2.NORM_L2).knnMatch(descriptors1, descriptors2, k=2)
    rc = np.array(
        [(m[0].queryIdx, m[0].trainIdx) for m in knn
         if len(m) == 2 and m[0].distance < ratio * m[1].distance],
        dtype=np.int64,
    ).reshape(-1, 2)  # fmt: skip
    if len(rc) < 4:
        return empty, empty
    _, mask = cv2.findHomography(points1[rc[:, 0]], points2[rc[:, 1]], cv2.RANSAC, threshold)
    if mask is None:
        return empty, empty
    keep = mask.ravel().astype(bool)
    return rc[keep, 0], rc[keep, 1]


def _score(p1: np.ndarray, p2: np.ndarray, r: np.ndarray, c: np.ndarray, h: np.ndarray):
    ok = label_homography_matches(p1, p2, r, c, h, tol=TOLERANCE)
    n = len(r)
    return ok, {
        "matches": n,
        "correct": int(ok.sum()),
        "precision": float(ok.mean()) if n else 0.0,
    }


def run_demo(
    *,
    plot: str | Path | None = "globalmatch_demo.png",
    n_features: int = 2000,
    angle: float = ANGLE,
    image: str = IMAGE,
    verbose: bool = True,
    progress: bool = False,
) -> dict[str, Any]:
    """Match a scikit-image picture to its view at ``angle`` degrees with globalmatch and with
    OpenCV; score both against the known homography (module docstring).

    Parameters
    ----------
    plot : str or Path or None, default "globalmatch_demo.png"
        Where to write the picture (PNG; needs matplotlib): the matches of both methods over
        the two images, correct in green, wrong in red. None for no picture.
    n_features : int, default 2000
        SIFT keypoints per image (``match_images``' ``n_points``).
    angle : float, default 50
        The viewpoint change in degrees (:func:`oblique_view`).
    image : str, default "astronaut"
        The name of a ``skimage.data`` picture.
    verbose : bool, default True
        Print the table to stdout.
    progress : bool, default False
        Write what runs to stderr.

    Returns
    -------
    dict
        ``{"image", "angle", "size", "homography", "tolerance", "n_features",
        "globalmatch": {"matches", "correct", "precision", "time", "status"},
        "peer": {"name", "matches", "correct", "precision", "time"}, "ratio",
        "seconds", "plot", "same_keypoints"}``; ``ratio`` is globalmatch's correct matches
        over OpenCV's (None when OpenCV has none); ``time`` is each method's seconds (its
        features included), ``seconds`` the whole demo's wall time.
    """
    import cv2
    from skimage import data

    from globalmatch.images.features import to_uint8_gray
    from globalmatch.images.two_view import _opencv_features, match_images

    n_features = _check_positive_int(n_features, "n_features")
    if not np.isfinite(angle) or not -80 <= float(angle) <= 80:
        raise ValueError(f"`angle` must be a number of degrees in [-80, 80], got {angle!r}")
    if not isinstance(image, str) or not hasattr(data, image):
        raise ValueError(f"`image` must name a skimage.data picture, got {image!r}")

    def say(text: str) -> None:
        if progress:
            print(f"globalmatch demo: {text}", file=sys.stderr, flush=True)

    tic = time.perf_counter()
    g1 = to_uint8_gray(getattr(data, image)())
    h = oblique_view(g1.shape, float(angle))
    g2 = cv2.warpPerspective(g1, h, (g1.shape[1], g1.shape[0]), flags=cv2.INTER_LINEAR)
    say(f"{image} ({g1.shape[1]} x {g1.shape[0]} px) and its view at {angle:g} degrees")

    say("globalmatch: match_images(descriptor='sift') ...")
    t0 = time.perf_counter()
    res = match_images(g1, g2, descriptor="sift", n_points=int(n_features))
    t_gm = time.perf_counter() - t0
    ok_gm, gm = _score(res.points1, res.points2, res.row_ind, res.col_ind, h)
    gm.update(time=t_gm, status=res.status)
    say(f"globalmatch: {gm['correct']} correct of {gm['matches']} in {t_gm:.1f} s")

    say("OpenCV: SIFT, ratio 0.8, RANSAC homography ...")
    t0 = time.perf_counter()
    p1, _, _, d1 = _opencv_features(g1, "sift", int(n_features))
    p2, _, _, d2 = _opencv_features(g2, "sift", int(n_features))
    r_cv, c_cv = opencv_sift_ransac(p1, d1, p2, d2)
    t_cv = time.perf_counter() - t0
    ok_cv, cv = _score(p1, p2, r_cv, c_cv, h)
    cv.update(name="OpenCV SIFT + ratio 0.8 + RANSAC homography", time=t_cv)
    say(f"OpenCV: {cv['correct']} correct of {cv['matches']} in {t_cv:.1f} s")

    same = np.array_equal(p1, res.points1) and np.array_equal(p2, res.points2)
    out: dict[str, Any] = {
        "image": f"skimage.data.{image}",
        "angle": float(angle),
        "size": [int(g1.shape[1]), int(g1.shape[0])],
        "homography": h.tolist(),
        "tolerance": TOLERANCE,
        "n_features": [len(p1), len(p2)],
        "same_keypoints": bool(same),
        "globalmatch": gm,
        "peer": cv,
        "ratio": gm["correct"] / cv["correct"] if cv["correct"] else None,
        "plot": None,
    }
    if plot is not None:
        from globalmatch.plotting import plot_matches

        say(f"picture -> {plot}")
        # One set of points for both panels (the peer's indices shifted past ours; the two
        # sets are the same keypoints, detected twice).
        n1, n2 = len(res.points1), len(res.points2)
        plot_matches(
            g1, g2, np.vstack([res.points1, p1]), np.vstack([res.points2, p2]),
            [(f"globalmatch (guided global matching): {gm['correct']} correct (green) of "
              f"{gm['matches']}", res.row_ind, res.col_ind, ok_gm, None),
             (f"{cv['name']}: {cv['correct']} correct of {cv['matches']}", r_cv + n1,
              c_cv + n2, ok_cv, None)],
            layout="vertical", path=plot,
        )  # fmt: skip
        out["plot"] = str(plot)
    out["seconds"] = time.perf_counter() - tic
    if verbose:
        print(report(out))
    return out


def report(m: dict[str, Any]) -> str:
    """The short table :func:`run_demo` prints."""
    gm, cv = m["globalmatch"], m["peer"]
    w, h = m["size"]
    lines = [
        f"globalmatch demo: {m['image']} ({w} x {h} px) against its view at "
        f"{m['angle']:g} degrees (known homography; correct = transfer error <= "
        f"{m['tolerance']:g} px)",
        f"  SIFT keypoints: {m['n_features'][0]} and {m['n_features'][1]}, the same for both",
        "",
        f"  {'method':<46} {'matches':>7} {'correct':>7} {'precision':>9} {'seconds':>7}",
    ]
    for name, r in (("globalmatch (guided global matching)", gm), (cv["name"], cv)):
        lines.append(
            f"  {name:<46} {r['matches']:>7} {r['correct']:>7} {r['precision']:>9.3f} "
            f"{r['time']:>7.1f}"
        )
    lines.append("")
    if m["ratio"] is not None:
        lines.append(f"  globalmatch finds {m['ratio']:.1f}x the correct matches of OpenCV")
    if m["plot"] is not None:
        lines.append(f"  picture: {m['plot']}")
    lines.append(f"  total {m['seconds']:.1f} s")
    return "\n".join(lines)


def load_motorcycle() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The Motorcycle pair from scikit-image, as grayscale float64 in ``[0, 1]``.

    Returns
    -------
    left, right : (500, 741) float64 ndarrays
        Rectified grayscale images (``skimage.color.rgb2gray``).
    disparity : (500, 741) float64 ndarray
        Ground-truth disparity on the left image grid; ``inf`` where unknown.
    """
    from skimage import color, data

    left, right, disparity = data.stereo_motorcycle()
    return (
        color.rgb2gray(left).astype(np.float64, copy=False),
        color.rgb2gray(right).astype(np.float64, copy=False),
        np.asarray(disparity, dtype=np.float64),
    )


def _check_positive_int(value: Any, name: str) -> int:
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
        raise TypeError(f"`{name}` must be an int, got {type(value).__name__}")
    if value < 1:
        raise ValueError(f"`{name}` must be >= 1, got {value}")
    return int(value)


def run_stereo_demo(
    *,
    plot: str | Path | None = "globalmatch_stereo.png",
    n_features: int = 1000,
    patch_size: int = 7,
    max_dy: float = 1.0,
    max_disparity: float = 64.0,
    min_correlation: float = 0.8,
    verbose: bool = True,
) -> dict[str, Any]:
    """Match corners of the Motorcycle stereo pair globally and greedily; score both
    (``globalmatch demo --stereo``).

    The data is the Middlebury 2014 *Motorcycle* pair at quarter resolution as shipped inside
    the scikit-image wheel (``skimage.data.stereo_motorcycle()``, no download): two rectified
    RGB images of 500 x 741 px and the ground-truth disparity on the left image grid, ``inf``
    where it is unknown. The left pixel ``(x, y)`` corresponds to the right pixel
    ``(x - d[y, x], y)``.

    Pipeline (Maciel & Costeira 2003, Sec. 4.1): corners in both images, 7x7 patches
    normalised to zero mean and unit norm; support = the rectified band ``|y2 - y1| <=
    max_dy``, ``0 <= x1 - x2 <= max_disparity``; cost = patch correlation on the support; the
    **global** match is the partial matching that maximises ``sum (c_ij - t)``
    (``constraint="free"`` on the correlations shifted by ``t = min_correlation``): every
    matched pair has ``c_ij > t`` and among all one-to-one sets of such pairs it is the one of
    largest total correlation, the paper's rank-``k`` solution for the ``k`` it picks.

    The **greedy** baseline gives every left point the candidate of highest correlation in
    the same band, independently of the others (two left points may take the same right
    point); it keeps its ``K`` most correlated matches, ``K`` the size of the global
    matching. A match is **correct** when ``|y2 - y1| <= 1`` and ``|x2 - (x1 - d)| <= 1`` px;
    where ``d`` is unknown the match is **unknown**, excluded from the precision
    ``correct / (matches - unknown)``. On this rectified pair the band leaves few
    candidates, so the two are close (0.942 against 0.935 at 1000 corners).

    Parameters
    ----------
    plot : str or Path or None, default "globalmatch_demo.png"
        Where to write the picture (PNG; needs matplotlib); None for no picture.
    n_features : int, default 1000
        Corners detected in each image (fewer when the image has fewer candidates). With a
        3-px band and 500 corners per image a left point has 0.9 candidates on average and
        greedy never takes a right point twice, so the global solve cannot differ from it;
        at 1000 the band holds 1.2 candidates per point and the difference shows.
    patch_size : int, default 7
        Side of the correlation patches (odd).
    max_dy : float, default 1.0
        Half-width of the epipolar band in pixels (the pair is rectified).
    max_disparity : float, default 64.0
        Largest disparity ``x1 - x2`` allowed; the smallest is 0. The ground truth of this pair
        spans 7.2 to 59.9 px.
    min_correlation : float, default 0.8
        The threshold ``t``: the global matching maximises ``sum (c_ij - t)``, so only pairs
        with correlation above ``t`` are matched.
    verbose : bool, default True
        Print the report.

    Returns
    -------
    metrics : dict
        ``n_features`` (left, right, after dropping border/flat patches), ``n_support``,
        ``n_known`` (left points with known disparity), ``n_matchable`` (left points whose
        correct match is in the support), ``min_correlation``, ``optimal`` and ``greedy``
        (each with ``matches``, ``correct``, ``wrong``, ``unknown``, ``precision``,
        ``total_correlation``; greedy also ``conflicts``: right points taken more than once),
        ``mutual`` (mutual nearest neighbours + ratio test 0.8 on the same support) and
        ``optimal_same_k`` (the global optimum with exactly ``mutual["matches"]`` pairs),
        ``status`` of the solve, ``stage_times`` (seconds per stage), ``plot`` (path or None).

    Examples
    --------
    >>> m = run_stereo_demo(plot=None, n_features=200, verbose=False)  # doctest: +SKIP
    >>> m["optimal"]["precision"] >= m["greedy"]["precision"]  # doctest: +SKIP
    True
    """
    n_features = _check_positive_int(n_features, "n_features")
    patch_size = _check_positive_int(patch_size, "patch_size")
    if not np.isfinite(min_correlation):
        raise ValueError(f"`min_correlation` must be finite, got {min_correlation!r}")
    t = float(min_correlation)

    timer = StageTimer()
    lap = timer.lap
    left, right, disparity = load_motorcycle()
    lap("load")

    # Keep the detector's border at least the patch half-size, so no corner is lost to it.
    border = max(8, patch_size // 2)
    c1 = detect_corners(left, n_features, border=border)
    c2 = detect_corners(right, n_features, border=border)
    lap("features")

    x1, k1 = extract_patches(left, c1, patch_size)
    x2, k2 = extract_patches(right, c2, patch_size)
    p1, p2 = c1[k1], c2[k2]
    lap("patches")

    support = rectified_band(p1, p2, max_dy=max_dy, min_disparity=0.0, max_disparity=max_disparity)
    rows, cols = support.rows, support.cols
    lap("support")

    corr = patch_correlation(x1, x2, support)
    lap("costs")

    sel = select_matches(corr, support, k="auto", threshold=t)
    oi, oj, ov = sel.row_ind, sel.col_ind, sel.pair_scores
    lap("solve")

    # Local baselines on the same support and scores. Greedy: the best candidate of every left
    # point, its K most correlated kept (K = size of the global matching). Mutual nearest
    # neighbours + ratio test (patch distance sqrt(2 - 2 NCC)), and the global optimum with
    # exactly as many matches, one more solve.
    best = best_per_row(corr, rows, cols)
    top = np.lexsort((best.row_ind, -best.pair_scores))[: oi.size]
    top.sort()
    gi, gj, gv = best.row_ind[top], best.col_ind[top], best.pair_scores[top]
    mnn = mutual_nearest_neighbors(
        np.sqrt(np.maximum(2.0 - 2.0 * corr, 0.0)), rows, cols, ratio=0.8
    )
    same = select_matches(corr, support, k=len(mnn)) if len(mnn) else None
    lap("baselines")

    o_correct, o_unknown = label_stereo_matches(p1, p2, oi, oj, disparity)
    g_correct, g_unknown = label_stereo_matches(p1, p2, gi, gj, disparity)
    s_correct, _ = label_stereo_matches(p1, p2, rows, cols, disparity)
    m_correct, m_unknown = label_stereo_matches(p1, p2, mnn.row_ind, mnn.col_ind, disparity)
    lap("evaluate")

    optimal = summarize(o_correct, o_unknown)
    optimal["total_correlation"] = float(ov.sum())
    greedy = summarize(g_correct, g_unknown)
    greedy["total_correlation"] = float(gv.sum())
    greedy["conflicts"] = int(gj.size - np.unique(gj).size)
    mutual = summarize(m_correct, m_unknown)
    mutual["total_correlation"] = float(np.sum(1.0 - mnn.pair_scores**2 / 2.0))
    if same is not None:
        optimal_same = summarize(
            *label_stereo_matches(p1, p2, same.row_ind, same.col_ind, disparity)
        )
        optimal_same["total_correlation"] = float(same.pair_scores.sum())
    else:
        optimal_same = summarize(np.zeros(0, dtype=bool))
        optimal_same["total_correlation"] = 0.0

    gy = np.rint(p1[:, 1]).astype(np.int64)
    gx = np.rint(p1[:, 0]).astype(np.int64)
    metrics: dict[str, Any] = {
        "n_features": (len(p1), len(p2)),
        "n_support": int(rows.size),
        "n_known": int(np.isfinite(disparity[gy, gx]).sum()),
        "n_matchable": int(np.unique(rows[s_correct]).size),
        "min_correlation": t,
        "optimal": optimal,
        "greedy": greedy,
        "mutual": mutual,
        "optimal_same_k": optimal_same,
        "status": str(sel.status),
        "stage_times": timer.times,
        "plot": None,
    }

    if plot is not None:
        from globalmatch.plotting import plot_matches

        plot_matches(
            left,
            right,
            p1,
            p2,
            [
                (
                    f"global (globalmatch, free, NCC > {t:g}): {optimal['matches']} matches, "
                    f"precision {optimal['precision']:.3f}",
                    oi,
                    oj,
                    o_correct,
                    o_unknown,
                ),
                (
                    f"greedy (best NCC per left point, top {greedy['matches']}): "
                    f"precision {greedy['precision']:.3f}, {greedy['conflicts']} conflicts",
                    gi,
                    gj,
                    g_correct,
                    g_unknown,
                ),
            ],
            path=plot,
        )
        lap("plot")
        metrics["plot"] = str(plot)

    if verbose:
        print(_stereo_report(metrics, max_dy=max_dy, max_disparity=max_disparity, size=patch_size))
    return metrics


def _stereo_report(m: dict[str, Any], *, max_dy: float, max_disparity: float, size: int) -> str:
    tm = m["stage_times"]
    n1, n2 = m["n_features"]
    per_row = m["n_support"] / n1 if n1 else 0.0
    lines = [
        "globalmatch demo: Middlebury 2014 Motorcycle (scikit-image), rectified, 741 x 500 px",
        f"  features   {n1} left, {n2} right (Shi-Tomasi corners, {size}x{size} patches)"
        f"   {tm['features'] + tm['patches']:.3f} s",
        f"  support    {m['n_support']} pairs: |dy| <= {max_dy:g}, 0 <= d <= {max_disparity:g}"
        f" ({per_row:.2f} per left point)   {tm['support']:.3f} s",
        f"  costs      patch correlation (NCC) on the support   {tm['costs']:.3f} s",
        f"  solve      constraint='free', maximize sum(NCC - {m['min_correlation']:g}): "
        f"{m['status']}   {tm['solve']:.3f} s",
        f"  truth      {m['n_known']} left points with known disparity, {m['n_matchable']} "
        "with their true match in the support (tolerance 1 px)",
        "",
        "                  matches  correct  wrong  unknown  precision  sum NCC",
    ]
    rows = (
        ("global optimum", m["optimal"]),
        ("greedy (local)", m["greedy"]),
        ("mutual NN+ratio", m["mutual"]),
        ("global, same k", m["optimal_same_k"]),
    )
    for name, s in rows:
        lines.append(
            f"  {name:<15} {s['matches']:>7}  {s['correct']:>7}  {s['wrong']:>5}  "
            f"{s['unknown']:>7}  {s['precision']:>9.3f}  {s['total_correlation']:>7.2f}"
        )
    lines.append(
        f"  greedy gives {m['greedy']['conflicts']} right points to two or more left points; "
        "precision = correct / (matches - unknown)"
    )
    lines.append(
        "  mutual NN+ratio: each other's best candidate, ratio 0.8; 'global, same k' is the "
        "global optimum with exactly as many matches"
    )
    if m["plot"] is not None:
        lines.append(f"  picture    {m['plot']}   {tm['plot']:.3f} s")
    lines.append(f"  total      {sum(tm.values()):.3f} s (load {tm['load']:.3f} s)")
    return "\n".join(lines)
