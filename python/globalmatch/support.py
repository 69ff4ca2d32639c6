"""Supports: which pairs ``(i, j)`` of a correspondence problem are allowed at all.

A support is a pair of int64 arrays ``(rows, cols)`` of equal length ``m``, sorted by row then
column and free of duplicates, over the shape ``(n1, n2) = (len(points1), len(points2))``; it is
the sparsity pattern of a :class:`globalmatch.SparseCost`. Pairs outside it are not variables of
the problem (Maciel & Costeira 2003, Sec. 2.8). Supports are built without ever forming an
``n1 x n2`` dense array.
"""

from __future__ import annotations

import numpy as np

from globalmatch import _validation as _v

__all__ = ["rectified_band"]

_DEFAULT_CHUNK = 1 << 20


def _as_bound(value, name: str) -> float | None:
    if value is None:
        return None
    if isinstance(value, (bool, np.bool_)):
        raise TypeError(f"`{name}` must be a real number or None, got bool")
    try:
        out = float(value)
    except (TypeError, ValueError):
        raise TypeError(
            f"`{name}` must be a real number or None, got {type(value).__name__}"
        ) from None
    if not np.isfinite(out):
        raise ValueError(f"`{name}` must be finite, got {value!r}")
    return out


def rectified_band(
    points1,
    points2,
    *,
    max_dy: float = 1.0,
    min_disparity: float | None = None,
    max_disparity: float | None = None,
    chunk_size: int = _DEFAULT_CHUNK,
) -> tuple[np.ndarray, np.ndarray]:
    r"""Support of a rectified stereo pair: same row (within ``max_dy``) and a disparity range.

    .. math::

        S = \{(i, j) : |y^{(2)}_j - y^{(1)}_i| \le \Delta y,\;
               d_{\min} \le x^{(1)}_i - x^{(2)}_j \le d_{\max}\}

    **Convention.** ``points1`` are in the left (reference) image, ``points2`` in the right one,
    both ``(x, y) = (column, row)``. The disparity of a pair is ``d = x1 - x2``, so that the
    left pixel ``(x, y)`` corresponds to the right pixel ``(x - d, y)``; it is positive for scene
    points in front of the cameras (the Middlebury convention). A bound that is ``None`` is not
    applied. All comparisons are inclusive.

    Parameters
    ----------
    points1 : (n1, 2) array_like of real numbers
        Left-image points ``(x, y)``.
    points2 : (n2, 2) array_like of real numbers
        Right-image points ``(x, y)``.
    max_dy : float, default 1.0
        Largest allowed ``|y2 - y1|`` (epipolar band half-width, px), ``>= 0``.
    min_disparity, max_disparity : float or None
        Inclusive bounds on ``d = x1 - x2``; ``min_disparity <= max_disparity`` when both given.
    chunk_size : int, default 2**20
        Number of candidate pairs (inside the ``y`` band) examined at once; bounds the working
        memory to ``O(chunk_size + m)``. A single left point with more candidates than
        ``chunk_size`` is processed on its own.

    Returns
    -------
    rows, cols : (m,) int64 ndarrays
        The allowed pairs, sorted by ``rows`` then ``cols``, unique. Use them with
        ``shape = (n1, n2)``.

    Notes
    -----
    ``points2`` are sorted by ``y`` once; the ``y`` window of every left point is found with
    :func:`numpy.searchsorted` (``O((n1 + n2) log n2)``), the windows are expanded in chunks and
    the disparity bounds are applied to the expanded candidates. Total cost
    ``O((n1 + n2) log n2 + c log c)`` for ``c`` candidates in the ``y`` band.

    Examples
    --------
    >>> left = [[10.0, 5.0], [30.0, 5.0]]
    >>> right = [[4.0, 5.5], [28.0, 5.0], [9.0, 9.0]]
    >>> rows, cols = rectified_band(left, right, max_dy=1.0, min_disparity=0, max_disparity=10)
    >>> rows.tolist(), cols.tolist()
    ([0, 1], [0, 1])
    """
    p1 = _v.as_points(points1, "points1")
    p2 = _v.as_points(points2, "points2")
    dy = _as_bound(max_dy, "max_dy")
    if dy is None or dy < 0:
        raise ValueError(f"`max_dy` must be a finite number >= 0, got {max_dy!r}")
    dmin = _as_bound(min_disparity, "min_disparity")
    dmax = _as_bound(max_disparity, "max_disparity")
    if dmin is not None and dmax is not None and dmin > dmax:
        raise ValueError(
            f"`min_disparity` must be <= `max_disparity`, got {min_disparity!r} > {max_disparity!r}"
        )
    if isinstance(chunk_size, (bool, np.bool_)) or not isinstance(chunk_size, (int, np.integer)):
        raise TypeError(f"`chunk_size` must be an int, got {type(chunk_size).__name__}")
    if chunk_size < 1:
        raise ValueError(f"`chunk_size` must be >= 1, got {chunk_size}")

    empty = np.empty(0, dtype=np.int64)
    n1, n2 = len(p1), len(p2)
    if n1 == 0 or n2 == 0:
        return empty, empty.copy()

    order2 = np.argsort(p2[:, 1], kind="stable")
    y2 = p2[order2, 1]
    x2 = p2[order2, 0]
    # The windows are widened by a relative 1e-12 so that rounding in y1 -/+ dy can never lose a
    # pair; the defining test |y2 - y1| <= max_dy is then applied exactly to the candidates.
    margin = 1e-12 * (np.abs(p1[:, 1]) + dy + 1.0)
    lo = np.searchsorted(y2, p1[:, 1] - dy - margin, side="left")
    hi = np.searchsorted(y2, p1[:, 1] + dy + margin, side="right")
    count = (hi - lo).astype(np.int64)
    ends = np.cumsum(count)

    out_rows, out_cols = [], []
    start = 0
    while start < n1:
        base = ends[start - 1] if start > 0 else 0
        # Largest stop such that the candidates of rows [start, stop) fit in chunk_size.
        stop = int(np.searchsorted(ends, base + chunk_size, side="right"))
        stop = max(stop, start + 1)
        cnt = count[start:stop]
        total = int(cnt.sum())
        if total:
            row = np.repeat(np.arange(start, stop, dtype=np.int64), cnt)
            # Position inside each window: 0..cnt-1, then offset by the window start.
            first = np.repeat(np.cumsum(cnt) - cnt, cnt)
            pos = np.arange(total, dtype=np.int64) - first + np.repeat(lo[start:stop], cnt)
            keep = np.abs(y2[pos] - p1[row, 1]) <= dy
            if dmin is not None or dmax is not None:
                disp = p1[row, 0] - x2[pos]
                if dmin is not None:
                    keep &= disp >= dmin
                if dmax is not None:
                    keep &= disp <= dmax
            row = row[keep]
            col = order2[pos[keep]].astype(np.int64)
            srt = np.lexsort((col, row))
            out_rows.append(row[srt])
            out_cols.append(col[srt])
        start = stop

    if not out_rows:
        return empty, empty.copy()
    return np.concatenate(out_rows), np.concatenate(out_cols)
