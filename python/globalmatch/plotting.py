"""Pictures: matches over an image pair or three views, the optimal value curve, a point cloud.

Every function draws on a new matplotlib ``Figure`` with its own Agg canvas (``pyplot`` is not
used, so the user's backend and global state are left alone), writes it when ``path`` is given,
and returns it. Needs matplotlib (``pip install globalmatch[images]``).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any, Literal

import numpy as np

__all__ = ["MatchPanel", "plot_curve", "plot_matches", "plot_point_cloud", "plot_trinocular"]

#: One panel of :func:`plot_matches`: ``(title, rows, cols, correct or None, unknown or None)``.
MatchPanel = tuple[str, Any, Any, Any, Any]


def _figure(width: float, height: float):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height), dpi=100)
    FigureCanvasAgg(fig)
    return fig


def _gray01(image) -> np.ndarray:
    from globalmatch.images.features import to_gray

    g = to_gray(image)
    lo, hi = float(g.min()), float(g.max())
    if lo < 0 or hi > 1:
        g = (g - lo) / (hi - lo) if hi > lo else np.zeros_like(g)
    return g


def plot_matches(
    image1,
    image2,
    points1,
    points2,
    panels: Sequence[MatchPanel],
    *,
    layout: Literal["auto", "horizontal", "vertical"] = "auto",
    path: str | Path | None = None,
):
    """The two images side by side or one above the other, one line per match; one panel each.

    Each panel is ``(title, rows, cols, correct, unknown)``: the matches
    ``points1[rows] -> points2[cols]``; with labels (bool arrays, or None), lines are green
    (correct), red (wrong, drawn thicker) or grey (unknown); without, blue. Features of both
    images are drawn as yellow dots. ``layout="vertical"`` puts image 2 below image 1, which
    keeps the lines of a rectified (horizontal) stereo pair short and readable, and the panels
    side by side; ``"auto"`` chooses it for images wider than tall.

    Returns
    -------
    matplotlib.figure.Figure
    """
    from matplotlib.collections import LineCollection

    if layout not in ("auto", "horizontal", "vertical"):
        raise ValueError(f"`layout` must be 'auto', 'horizontal' or 'vertical', got {layout!r}")
    g1 = _gray01(image1)
    g2 = _gray01(image2)
    if layout == "auto":
        layout = "vertical" if g1.shape[1] > g1.shape[0] else "horizontal"
    if layout == "vertical":
        h = g1.shape[0] + g2.shape[0]
        w = max(g1.shape[1], g2.shape[1])
        both = np.zeros((h, w))
        both[: g1.shape[0], : g1.shape[1]] = g1
        both[g1.shape[0] :, : g2.shape[1]] = g2
        offset = np.array([0.0, g1.shape[0]])
        grid = (1, len(panels))
    else:
        h = max(g1.shape[0], g2.shape[0])
        w = g1.shape[1] + g2.shape[1]
        both = np.zeros((h, w))
        both[: g1.shape[0], : g1.shape[1]] = g1
        both[: g2.shape[0], g1.shape[1] :] = g2
        offset = np.array([g1.shape[1], 0.0])
        grid = (len(panels), 1)
    p1 = np.asarray(points1, dtype=np.float64).reshape(-1, 2)
    p2 = np.asarray(points2, dtype=np.float64).reshape(-1, 2)
    fig = _figure(grid[1] * w / 100, grid[0] * (h / 100 + 0.4))
    for k, (title, rows, cols, correct, unknown) in enumerate(panels):
        r = np.asarray(rows, dtype=np.int64)
        c = np.asarray(cols, dtype=np.int64)
        ax = fig.add_subplot(grid[0], grid[1], k + 1)
        ax.imshow(both, cmap="gray", vmin=0.0, vmax=1.0, interpolation="nearest")
        ax.plot(p1[:, 0], p1[:, 1], ",", color="yellow")
        ax.plot(p2[:, 0] + offset[0], p2[:, 1] + offset[1], ",", color="yellow")
        seg = np.stack([p1[r], p2[c] + offset], axis=1)  # (n, 2 points, (x, y))
        if correct is None:
            ax.add_collection(
                LineCollection(list(seg), colors="deepskyblue", linewidths=0.4, alpha=0.8)
            )
        else:
            ok = np.asarray(correct, dtype=bool)
            unk = np.zeros_like(ok) if unknown is None else np.asarray(unknown, dtype=bool)
            wrong = ~ok & ~unk
            for mask, colour, lw in ((unk, "0.7", 0.4), (ok, "lime", 0.4), (wrong, "red", 1.2)):
                ax.add_collection(LineCollection(seg[mask], colors=colour, linewidths=lw))
        ax.set_xlim(-0.5, w - 0.5)
        ax.set_ylim(h - 0.5, -0.5)
        ax.set_title(title, fontsize=10)
        ax.set_axis_off()
    fig.tight_layout()
    if path is not None:
        fig.savefig(str(path))
    return fig


def plot_curve(
    curve,
    *,
    k: int | None = None,
    threshold: float | None = None,
    wrong: Any = None,
    path: str | Path | None = None,
    ylabel: str = "optimal total correlation",
):
    """The optimal value ``curve[t]`` against the number of matches ``t`` (Fig. 13 style).

    Below it, the marginal value ``curve[t] - curve[t - 1]`` of the ``t``-th pair, with the
    ``threshold`` of the ``k="auto"`` rule when given. ``k`` marks the chosen number of matches;
    ``wrong`` (optional ``(ks, percent)``) adds the percentage of wrong matches on a second axis
    of the top panel.

    Returns
    -------
    matplotlib.figure.Figure
    """
    c = np.asarray(curve, dtype=np.float64)
    t = np.arange(c.size)
    fig = _figure(6.4, 5.6)
    ax = fig.add_subplot(2, 1, 1)
    ax.plot(t, c, color="tab:blue", lw=1.5)
    ax.set_ylabel(ylabel, color="tab:blue")
    low = fig.add_subplot(2, 1, 2, sharex=ax)
    if c.size > 1:
        low.plot(t[1:], np.diff(c), color="tab:green", lw=1)
    low.set_ylabel("marginal value of pair t")
    low.set_xlabel("number of matches k")
    if threshold is not None:
        low.axhline(threshold, color="0.3", ls=":", lw=1)
        low.annotate(f"threshold {threshold:g}", (0, threshold), textcoords="offset points",
                     xytext=(4, 4), fontsize=8)  # fmt: skip
    if k is not None and 0 <= k < c.size:
        for a in (ax, low):
            a.axvline(k, color="0.4", ls="--", lw=1)
        ax.annotate(f"k = {k}", (k, c[k]), textcoords="offset points", xytext=(6, -12))
    if wrong is not None:
        ks, pct = wrong
        ax2 = ax.twinx()
        ax2.plot(ks, pct, "o-", color="tab:red", ms=3, lw=1)
        ax2.set_ylabel("wrong matches (%)", color="tab:red")
    for a in (ax, low):
        a.grid(alpha=0.3)
    fig.tight_layout()
    if path is not None:
        fig.savefig(str(path))
    return fig


def plot_point_cloud(
    points,
    *,
    colors=None,
    path: str | Path | None = None,
    title: str | None = None,
):
    """A 3-D scatter of a point cloud (e.g. a factorization), with equal axis scales.

    Returns
    -------
    matplotlib.figure.Figure
    """
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    fig = _figure(5.5, 5.0)
    ax = fig.add_subplot(1, 1, 1, projection="3d")
    ax.scatter(p[:, 0], p[:, 1], p[:, 2], s=8, c=colors if colors is not None else p[:, 2])
    if len(p):
        centre = (p.max(axis=0) + p.min(axis=0)) / 2
        half = max(float((p.max(axis=0) - p.min(axis=0)).max()) / 2, 1e-12)
        ax.set_xlim(centre[0] - half, centre[0] + half)
        ax.set_ylim(centre[1] - half, centre[1] + half)
        ax.set_zlim(centre[2] - half, centre[2] + half)
    ax.set_xlabel("x")
    ax.set_ylabel("y")
    ax.set_zlabel("z")
    if title:
        ax.set_title(title, fontsize=10)
    fig.tight_layout()
    if path is not None:
        fig.savefig(str(path))
    return fig


def plot_trinocular(
    images: Sequence[Any],
    points: Sequence[Any],
    triplets,
    *,
    correct=None,
    title: str | None = None,
    width: float = 18.0,
    path: str | Path | None = None,
):
    """Three views side by side; each triplet ``(a, b, c)`` as a polyline through its points.

    With ``correct`` (a bool per triplet), correct triplets are green and wrong ones red (drawn
    thicker); without, blue. Every point of every view is a yellow dot. ``width`` is the figure
    width in inches.

    Returns
    -------
    matplotlib.figure.Figure
    """
    from matplotlib.collections import LineCollection

    if len(images) != 3 or len(points) != 3:
        raise ValueError("`images` and `points` must hold three views each")
    grays = [_gray01(img) for img in images]
    h = max(g.shape[0] for g in grays)
    w = sum(g.shape[1] for g in grays)
    canvas = np.zeros((h, w))
    offsets = []
    x0 = 0
    for g in grays:
        canvas[: g.shape[0], x0 : x0 + g.shape[1]] = g
        offsets.append(np.array([x0, 0.0]))
        x0 += g.shape[1]
    pts = [np.asarray(p, dtype=np.float64).reshape(-1, 2) + o for p, o in zip(points, offsets)]
    t = np.asarray(triplets, dtype=np.int64).reshape(-1, 3)
    fig = _figure(width, width * h / w + 0.5)
    ax = fig.add_subplot(1, 1, 1)
    ax.imshow(canvas, cmap="gray", vmin=0.0, vmax=1.0, interpolation="nearest")
    for p in pts:
        ax.plot(p[:, 0], p[:, 1], ".", color="yellow", markersize=1.5)
    lines = np.stack([pts[0][t[:, 0]], pts[1][t[:, 1]], pts[2][t[:, 2]]], axis=1)
    if correct is None:
        ax.add_collection(
            LineCollection(list(lines), colors="deepskyblue", linewidths=0.5, alpha=0.8)
        )
    else:
        ok = np.asarray(correct, dtype=bool)
        ax.add_collection(LineCollection(lines[ok], colors="lime", linewidths=0.5))
        ax.add_collection(LineCollection(lines[~ok], colors="red", linewidths=1.2))
    ax.set_xlim(-0.5, w - 0.5)
    ax.set_ylim(h - 0.5, -0.5)
    ax.set_title(title if title is not None else f"{len(t)} triplets", fontsize=11)
    ax.set_axis_off()
    fig.tight_layout()
    if path is not None:
        fig.savefig(str(path))
    return fig
