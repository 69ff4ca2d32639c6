"""``globalmatch demo``: sparse stereo matching on a real pair with ground truth, global vs greedy.

The data is the Middlebury 2014 *Motorcycle* pair at quarter resolution as shipped inside the
scikit-image wheel (``skimage.data.stereo_motorcycle()``, no download): two rectified RGB
images of 500 x 741 px and the ground-truth disparity on the left image grid, ``inf`` where it
is unknown. The left pixel ``(x, y)`` corresponds to the right pixel ``(x - d[y, x], y)``.

Pipeline (Maciel & Costeira 2003, Sec. 4.1):

1. corners in both images (:func:`globalmatch.features.detect_corners`), 7x7 patches normalised
   to zero mean and unit norm (:func:`globalmatch.features.extract_patches`);
2. support = the rectified band ``|y2 - y1| <= max_dy``, ``0 <= x1 - x2 <= max_disparity``
   (:func:`globalmatch.support.rectified_band`);
3. cost = patch correlation ``c_ij = <x_i, y_j>`` on the support
   (:func:`globalmatch.costs.patch_correlation`);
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

import time
from pathlib import Path
from typing import Any

import numpy as np

from .costs import patch_correlation
from .features import detect_corners, extract_patches
from .support import rectified_band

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


def label_stereo_matches(
    points1, points2, rows, cols, disparity, *, tol: float = 1.0
) -> tuple[np.ndarray, np.ndarray]:
    """Label matches ``points1[rows[t]] -> points2[cols[t]]`` against a dense disparity map.

    A match is correct when ``|y2 - y1| <= tol`` and ``|x2 - (x1 - d)| <= tol`` with
    ``d = disparity[round(y1), round(x1)]`` (disparity defined on the grid of image 1); it is
    unknown when ``d`` is not finite.

    Parameters
    ----------
    points1, points2 : (n1, 2), (n2, 2) float arrays
        Points ``(x, y)``; ``points1`` must lie inside the disparity grid.
    rows, cols : (m,) int arrays
        The matches.
    disparity : (H, W) float array
        Ground-truth disparity of image 1; non-finite = unknown.
    tol : float, default 1.0
        Tolerance in pixels on both coordinates.

    Returns
    -------
    correct, unknown : (m,) bool ndarrays
        ``correct`` is False wherever ``unknown`` is True; wrong = neither.
    """
    p1 = np.asarray(points1, dtype=np.float64)
    p2 = np.asarray(points2, dtype=np.float64)
    r = np.asarray(rows, dtype=np.int64)
    c = np.asarray(cols, dtype=np.int64)
    disp = np.asarray(disparity, dtype=np.float64)
    x1, y1 = p1[r, 0], p1[r, 1]
    x2, y2 = p2[c, 0], p2[c, 1]
    gy = np.rint(y1).astype(np.int64)
    gx = np.rint(x1).astype(np.int64)
    h, w = disp.shape
    if r.size and (gy.min() < 0 or gy.max() >= h or gx.min() < 0 or gx.max() >= w):
        raise ValueError(f"`points1` must lie inside the {w} x {h} disparity grid")
    d = disp[gy, gx]
    unknown = ~np.isfinite(d)
    d = np.where(unknown, 0.0, d)
    correct = (np.abs(y2 - y1) <= tol) & (np.abs(x2 - (x1 - d)) <= tol) & ~unknown
    return correct, unknown


def _best_per_row(
    rows: np.ndarray, cols: np.ndarray, values: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """For every row of the support, its column of largest value (ties: smallest column)."""
    order = np.lexsort((cols, -values, rows))
    r = rows[order]
    first = np.ones(r.size, dtype=bool)
    first[1:] = r[1:] != r[:-1]
    sel = order[first]
    return rows[sel], cols[sel], values[sel]


def _greedy_top(
    rows: np.ndarray, cols: np.ndarray, values: np.ndarray, count: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Greedy local matches: best column per row, then the ``count`` largest (ties: by row)."""
    r, c, v = _best_per_row(rows, cols, values)
    top = np.lexsort((r, -v))[:count]
    top.sort()
    return r[top], c[top], v[top]


def _score(correct: np.ndarray, unknown: np.ndarray) -> dict[str, Any]:
    n = int(correct.size)
    n_correct = int(correct.sum())
    n_unknown = int(unknown.sum())
    known = n - n_unknown
    return {
        "matches": n,
        "correct": n_correct,
        "wrong": known - n_correct,
        "unknown": n_unknown,
        "precision": n_correct / known if known else float("nan"),
    }


def _check_positive_int(value: Any, name: str) -> int:
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
        raise TypeError(f"`{name}` must be an int, got {type(value).__name__}")
    if value < 1:
        raise ValueError(f"`{name}` must be >= 1, got {value}")
    return int(value)


def _plot(
    path: str | Path,
    left: np.ndarray,
    right: np.ndarray,
    p1: np.ndarray,
    p2: np.ndarray,
    panels: list[tuple[str, np.ndarray, np.ndarray, np.ndarray, np.ndarray]],
) -> None:
    """Left | right side by side, one row per panel; lines green/red/grey = correct/wrong/unknown."""
    # Lazy, and without pyplot: the Agg canvas is attached to this figure only, so the user's
    # global matplotlib backend is left alone.
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.collections import LineCollection
    from matplotlib.figure import Figure

    h, w = left.shape
    both = np.hstack([left, right])
    fig = Figure(figsize=(2 * w / 100, len(panels) * (h / 100 + 0.4)), dpi=100)
    FigureCanvasAgg(fig)
    for k, (title, r, c, correct, unknown) in enumerate(panels):
        ax = fig.add_subplot(len(panels), 1, k + 1)
        ax.imshow(both, cmap="gray", vmin=0.0, vmax=1.0, interpolation="nearest")
        ax.plot(p1[:, 0], p1[:, 1], ",", color="yellow")
        ax.plot(p2[:, 0] + w, p2[:, 1], ",", color="yellow")
        wrong = ~correct & ~unknown
        for mask, colour, width in (
            (unknown, "0.7", 0.4),
            (correct, "lime", 0.4),
            (wrong, "red", 1.0),
        ):
            seg = np.stack(
                [p1[r[mask]], p2[c[mask]] + np.array([w, 0.0])], axis=1
            )  # (n, 2 points, (x, y))
            ax.add_collection(LineCollection(seg, colors=colour, linewidths=width))
        ax.set_xlim(-0.5, 2 * w - 0.5)
        ax.set_ylim(h - 0.5, -0.5)
        ax.set_title(title, fontsize=10)
        ax.set_axis_off()
    fig.tight_layout()
    fig.savefig(str(path))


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
        ``status`` of the solve, ``times`` (seconds per stage), ``plot`` (path or None).

    Examples
    --------
    >>> m = run_demo(plot=None, n_features=200, verbose=False)  # doctest: +SKIP
    >>> m["optimal"]["precision"] >= m["greedy"]["precision"]  # doctest: +SKIP
    True
    """
    import globalmatch as gm

    n_features = _check_positive_int(n_features, "n_features")
    patch_size = _check_positive_int(patch_size, "patch_size")
    if not np.isfinite(min_correlation):
        raise ValueError(f"`min_correlation` must be finite, got {min_correlation!r}")
    t = float(min_correlation)

    times: dict[str, float] = {}
    tic = time.perf_counter()

    def lap(stage: str) -> None:
        nonlocal tic
        now = time.perf_counter()
        times[stage] = now - tic
        tic = now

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

    rows, cols = rectified_band(
        p1, p2, max_dy=max_dy, min_disparity=0.0, max_disparity=max_disparity
    )
    lap("support")

    corr = patch_correlation(x1, x2, rows, cols)
    lap("costs")

    shape = (len(p1), len(p2))
    result = gm.solve_assignment(
        gm.SparseCost(shape, rows, cols, corr - t), maximize=True, constraint="free"
    )
    oi = np.asarray(result.row_ind, dtype=np.int64)
    oj = np.asarray(result.col_ind, dtype=np.int64)
    lap("solve")

    # Correlation of each matched pair, looked up in the (row, col)-sorted support.
    key = rows * max(shape[1], 1) + cols
    ov = corr[np.searchsorted(key, oi * max(shape[1], 1) + oj)]
    gi, gj, gv = _greedy_top(rows, cols, corr, oi.size)
    lap("greedy")

    o_correct, o_unknown = label_stereo_matches(p1, p2, oi, oj, disparity)
    g_correct, g_unknown = label_stereo_matches(p1, p2, gi, gj, disparity)
    s_correct, _ = label_stereo_matches(p1, p2, rows, cols, disparity)
    lap("evaluate")

    optimal = _score(o_correct, o_unknown)
    optimal["total_correlation"] = float(ov.sum())
    greedy = _score(g_correct, g_unknown)
    greedy["total_correlation"] = float(gv.sum())
    greedy["conflicts"] = int(gj.size - np.unique(gj).size)

    gy = np.rint(p1[:, 1]).astype(np.int64)
    gx = np.rint(p1[:, 0]).astype(np.int64)
    metrics: dict[str, Any] = {
        "n_features": (shape[0], shape[1]),
        "n_support": int(rows.size),
        "n_known": int(np.isfinite(disparity[gy, gx]).sum()),
        "n_matchable": int(np.unique(rows[s_correct]).size),
        "min_correlation": t,
        "optimal": optimal,
        "greedy": greedy,
        "status": str(result.status),
        "times": times,
        "plot": None,
    }

    if plot is not None:
        _plot(
            plot,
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
        )
        lap("plot")
        metrics["plot"] = str(plot)

    if verbose:
        print(_report(metrics, max_dy=max_dy, max_disparity=max_disparity, size=patch_size))
    return metrics


def _report(m: dict[str, Any], *, max_dy: float, max_disparity: float, size: int) -> str:
    tm = m["times"]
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
    for name, s in (("global optimum", m["optimal"]), ("greedy (local)", m["greedy"])):
        lines.append(
            f"  {name:<15} {s['matches']:>7}  {s['correct']:>7}  {s['wrong']:>5}  "
            f"{s['unknown']:>7}  {s['precision']:>9.3f}  {s['total_correlation']:>7.2f}"
        )
    lines.append(
        f"  greedy gives {m['greedy']['conflicts']} right points to two or more left points; "
        "precision = correct / (matches - unknown)"
    )
    if m["plot"] is not None:
        lines.append(f"  picture    {m['plot']}   {tm['plot']:.3f} s")
    lines.append(f"  total      {sum(tm.values()):.3f} s (load {tm['load']:.3f} s)")
    return "\n".join(lines)
