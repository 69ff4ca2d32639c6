"""``globalmatch demo``: sparse stereo matching on a real pair with ground truth, global vs greedy.

The data is the Middlebury 2014 *Motorcycle* pair at quarter resolution as shipped inside the
scikit-image wheel (``skimage.data.stereo_motorcycle()``, no download): two rectified RGB
images of 500 x 741 px and the ground-truth disparity on the left image grid, ``inf`` where it
is unknown. The left pixel ``(x, y)`` corresponds to the right pixel ``(x - d[y, x], y)``.

Pipeline (Maciel & Costeira 2003, Sec. 4.1):

1. corners in both images (:func:`globalmatch.images.features.detect_corners`), 7x7 patches normalised
   to zero mean and unit norm (:func:`globalmatch.images.features.extract_patches`);
2. support = the rectified band ``|y2 - y1| <= max_dy``, ``0 <= x1 - x2 <= max_disparity``
   (:func:`globalmatch.images.support.rectified_band`);
3. cost = patch correlation ``c_ij = <x_i, y_j>`` on the support
   (:func:`globalmatch.images.costs.patch_correlation`);
4. the **global** match: the partial matching ``P`` that maximises
   ``sum_{(i,j) in P} (c_ij - t)``, i.e. ``constraint="free"`` with ``maximize=True`` on the
   correlations shifted by the threshold ``t = min_correlation``.

Why ``free`` with a shift rather than an exact ``k``: the number of true correspondences is not
known in advance (features that were not detected in the other image, or are occluded, have
none), so ``k`` would be a guess. The threshold has a meaning of its own -- a pair is worth
matching only if its correlation exceeds ``t`` -- and the rule is exact: in the optimum every
matched pair has ``c_ij > t`` (dropping one with ``c_ij <= t`` would not lower the objective),
and among all one-to-one sets of such pairs it is the one of largest total correlation. It is
also the paper's rank-``k`` solution for the ``k`` it picks: the free optimum maximises
``curve(k) - k t`` over ``k``, where ``curve(k)`` is the (concave) best total correlation with
exactly ``k`` pairs, so it stops where adding one more pair gains less than ``t``.

The **greedy** baseline is what a local matcher does: every left point takes the candidate of
highest correlation in the same band, independently of the others (so two left points may take
the same right point). For a fair comparison at the *same number of matches* ``K`` (the size of
the global matching), greedy keeps its ``K`` most correlated matches.

A match ``(x1, y1) -> (x2, y2)`` is **correct** when ``|y2 - y1| <= 1`` and
``|x2 - (x1 - d(x1, y1))| <= 1`` px, with ``d`` the ground-truth disparity at the left point
(rounded to the nearest pixel). When ``d`` is unknown (``inf``) the match is **unknown**: it is
excluded from the precision ``correct / (matches - unknown)`` and counted separately.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from globalmatch._stages import StageTimer
from globalmatch.baselines.correlation import best_per_row, mutual_nearest_neighbors
from globalmatch.evaluation import label_stereo_matches, summarize
from globalmatch.images.costs import patch_correlation
from globalmatch.images.features import detect_corners, extract_patches
from globalmatch.images.support import rectified_band
from globalmatch.images.two_view import select_matches

__all__ = ["label_stereo_matches", "load_motorcycle", "run_demo"]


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


def run_demo(
    *,
    plot: str | Path | None = "globalmatch_demo.png",
    n_features: int = 1000,
    patch_size: int = 7,
    max_dy: float = 1.0,
    max_disparity: float = 64.0,
    min_correlation: float = 0.8,
    verbose: bool = True,
) -> dict[str, Any]:
    """Match corners of the Motorcycle stereo pair globally and greedily; score both.

    See the module docstring for the pipeline, the matching rule and the correctness rule.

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
    >>> m = run_demo(plot=None, n_features=200, verbose=False)  # doctest: +SKIP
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
    oi, oj, ov = sel.row_ind, sel.col_ind, sel.scores
    lap("solve")

    # Local baselines on the same support and scores. Greedy: the best candidate of every left
    # point, its K most correlated kept (K = size of the global matching). Mutual nearest
    # neighbours + ratio test (patch distance sqrt(2 - 2 NCC)), and the global optimum with
    # exactly as many matches, one more solve.
    best = best_per_row(corr, rows, cols)
    top = np.lexsort((best.row_ind, -best.scores))[: oi.size]
    top.sort()
    gi, gj, gv = best.row_ind[top], best.col_ind[top], best.scores[top]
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
    mutual["total_correlation"] = float(np.sum(1.0 - mnn.scores**2 / 2.0))
    if same is not None:
        optimal_same = summarize(
            *label_stereo_matches(p1, p2, same.row_ind, same.col_ind, disparity)
        )
        optimal_same["total_correlation"] = float(same.scores.sum())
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
        print(_report(metrics, max_dy=max_dy, max_disparity=max_disparity, size=patch_size))
    return metrics


def _report(m: dict[str, Any], *, max_dy: float, max_disparity: float, size: int) -> str:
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
