"""Supports: which pairs ``(i, j)`` of a correspondence problem are allowed at all.

A support is a :class:`globalmatch.Support`: int64 arrays ``rows``, ``cols`` of equal length
``m``, sorted by row then column and free of duplicates, over the shape
``(n1, n2) = (len(points1), len(points2))``; it is the sparsity pattern of a :class:`globalmatch.SparseCost`. Pairs outside it are not variables of
the problem (Maciel & Costeira 2003, Sec. 2.8). Supports are built without ever forming an
``n1 x n2`` dense array: the working memory is ``O(n1 + n2 + chunk_size + m)``.

Image points are ``(x, y) = (column, row)``. The builders:

- :func:`epipolar_band`: ``x2`` within ``max_distance`` px of the epipolar line ``F x1`` (the
  paper's Fig. 7), optionally also ``x1`` within ``max_distance`` of ``F^T x2``;
  :func:`epipolar_distance` gives the distances of given pairs, and
  :func:`fundamental_from_projections` the ``F`` of two calibrated cameras.
- :func:`rectified_band`: rectified stereo, ``|y1 - y2| <= max_dy``, together with the disparity
  bounds ``min_disparity <= x1 - x2 <= max_disparity`` (so there is no separate disparity
  support for image pairs).
- :func:`radius_support` (Euclidean ball) and :func:`box_support` (per-coordinate bounds
  ``|x2 - x1| <= half_widths``, e.g. a displacement bound for registration) in any dimension.
- :func:`intersect_supports` and :func:`union_supports` combine supports of one shape.
"""

from __future__ import annotations

import numpy as np

from globalmatch import _validation as _v
from globalmatch.solvers.support import Support, as_support, as_support_type

__all__ = [
    "Support",
    "box_support",
    "epipolar_band",
    "epipolar_distance",
    "fundamental_from_projections",
    "intersect_supports",
    "radius_support",
    "rectified_band",
    "union_supports",
]

_DEFAULT_CHUNK = 1 << 20
_EPS = np.finfo(np.float64).eps
# Relative slack that widens every candidate window (never the final test): far above the few
# ulps of rounding in the quantities the windows are built from, far below a pixel.
_SLACK = 1e-10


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
) -> Support:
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
    Support
        The allowed pairs over ``shape = (n1, n2)``: ``rows``, ``cols`` (int64), sorted by
        ``rows`` then ``cols``, unique.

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
    >>> s = rectified_band(left, right, max_dy=1.0, min_disparity=0, max_disparity=10)
    >>> s.rows.tolist(), s.cols.tolist()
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
    return _rectified_band(p1, p2, dy, dmin, dmax, int(chunk_size))


def _rectified_band(
    p1: np.ndarray,
    p2: np.ndarray,
    dy: float,
    dmin: float | None,
    dmax: float | None,
    chunk_size: int = _DEFAULT_CHUNK,
) -> Support:
    """:func:`rectified_band` on checked points and bounds."""
    n1, n2 = len(p1), len(p2)
    if n1 == 0 or n2 == 0:
        return _empty((n1, n2))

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
        return _empty((n1, n2))
    return Support._sorted((n1, n2), np.concatenate(out_rows), np.concatenate(out_cols))


# --------------------------------------------------------------------------------------------
# shared machinery


def _empty(shape: tuple[int, int]) -> Support:
    return Support._sorted(shape, np.empty(0, dtype=np.int64), np.empty(0, dtype=np.int64))


def _is_sorted_unique(rows: np.ndarray, cols: np.ndarray) -> bool:
    if len(rows) < 2:
        return True
    dr = np.diff(rows)
    return bool(np.all((dr > 0) | ((dr == 0) & (np.diff(cols) > 0))))


def _finish(pieces: list[tuple[np.ndarray, np.ndarray]], shape: tuple[int, int]) -> Support:
    """Concatenate pieces of pairs; sort by (row, col) unless they already are."""
    pieces = [p for p in pieces if len(p[0])]
    if not pieces:
        return _empty(shape)
    rows = np.concatenate([p[0] for p in pieces])
    cols = np.concatenate([p[1] for p in pieces])
    if not _is_sorted_unique(rows, cols):
        srt = np.lexsort((cols, rows))
        rows, cols = rows[srt], cols[srt]
    return Support._sorted(shape, rows, cols)


def _expand(seg_row, seg_start, seg_count, perm, chunk_size, accept, out) -> None:
    """Expand candidate segments ``perm[start : start + count]`` of row ``seg_row`` in chunks.

    The candidates of all segments, in order, are cut into chunks of ``chunk_size`` (a segment
    may straddle two chunks); ``accept(rows, cols)`` filters each chunk and the survivors,
    sorted, are appended to ``out``. Working memory ``O(chunk_size + len(seg_row))``.
    """
    keep = seg_count > 0
    seg_row, seg_start, seg_count = seg_row[keep], seg_start[keep], seg_count[keep]
    if not len(seg_row):
        return
    ends = np.cumsum(seg_count)
    begins = ends - seg_count
    total = int(ends[-1])
    c0 = 0
    while c0 < total:
        c1 = min(c0 + chunk_size, total)
        sa = int(np.searchsorted(ends, c0, side="right"))
        sb = int(np.searchsorted(begins, c1, side="left"))
        lb = np.maximum(begins[sa:sb], c0)
        cnt = np.minimum(ends[sa:sb], c1) - lb
        first = np.cumsum(cnt) - cnt
        row = np.repeat(seg_row[sa:sb], cnt)
        offset = seg_start[sa:sb] + (lb - begins[sa:sb]) - first
        pos = np.arange(c1 - c0, dtype=np.int64) + np.repeat(offset, cnt)
        row, col = accept(row, perm[pos])
        srt = np.lexsort((col, row))
        out.append((row[srt], col[srt]))
        c0 = c1


# --------------------------------------------------------------------------------------------
# epipolar geometry


def _lines(F: np.ndarray, pts: np.ndarray):
    """Lines ``F [x, y, 1]`` of every point: ``a, b, c``, ``h = hypot(a, b)`` and degeneracy.

    A line is degenerate when ``F x`` vanishes up to rounding, ``|F x| <= 64 eps |F| |x|``:
    ``x`` is (numerically) the epipole, in the null space of ``F``.
    """
    x, y = pts[:, 0], pts[:, 1]
    a = F[0, 0] * x + F[0, 1] * y + F[0, 2]
    b = F[1, 0] * x + F[1, 1] * y + F[1, 2]
    c = F[2, 0] * x + F[2, 1] * y + F[2, 2]
    h = np.hypot(a, b)
    tiny = 64.0 * _EPS * np.linalg.norm(F) * np.sqrt(x * x + y * y + 1.0)
    degenerate = np.hypot(h, c) <= tiny
    return a, b, c, h, degenerate


def _epipole(F: np.ndarray) -> np.ndarray | None:
    """The left null vector ``e`` of ``F`` (``e^T F = 0``) as a point ``(x, y)``; None at infinity.

    For a matrix of rank 3 it is the left singular vector of the smallest singular value.
    """
    u = np.linalg.svd(F)[0][:, 2]
    if u[2] == 0:
        return None
    with np.errstate(over="ignore"):
        e = u[:2] / u[2]
    return e if bool(np.all(np.isfinite(e))) else None


def _regular_distance(a, b, c, h, x, y):
    # The one formula of the distance of (x, y) to the line a x + b y + c = 0 (h = hypot(a, b)).
    return np.abs(a * x + b * y + c) / h


def _epipole_distance(e, x, y):
    if e is None:
        return np.full(np.shape(x), np.inf)
    return np.hypot(x - e[0], y - e[1])


def _distances(lines, e, line_idx, px, py):
    """Distance of points ``(px, py)`` to the lines ``line_idx`` (any kind of line)."""
    a, b, c, h, degenerate = lines
    a, b, c, h, deg = a[line_idx], b[line_idx], c[line_idx], h[line_idx], degenerate[line_idx]
    with np.errstate(divide="ignore", invalid="ignore"):
        d = _regular_distance(a, b, c, h, px, py)
    d = np.where(h > 0, d, np.inf)  # a line at infinity is infinitely far from every point
    if deg.any():
        d[deg] = _epipole_distance(e, px[deg], py[deg])
    return d


def epipolar_distance(
    points1, points2, fundamental, rows, cols=None, *, symmetric: bool = False
) -> np.ndarray:
    r"""Distance of ``points2[cols]`` to the epipolar lines of ``points1[rows]``, in pixels.

    .. math::

        d_t = \frac{|l_{r_t}^\top \tilde x^{(2)}_{c_t}|}{\sqrt{l_{r_t,1}^2 + l_{r_t,2}^2}},
        \qquad l_i = F\,\tilde x^{(1)}_i, \quad \tilde x = (x, y, 1)^\top,

    for the convention :math:`\tilde x_2^\top F \tilde x_1 = 0`. With ``symmetric=True`` it is
    :math:`\max(d_t, d'_t)` where :math:`d'_t` is the distance of ``points1[rows]`` to the line
    :math:`F^\top \tilde x^{(2)}_{c_t}` in image 1.

    Parameters
    ----------
    points1, points2 : (n1, 2), (n2, 2) array_like of real numbers
        Points ``(x, y) = (column, row)`` of images 1 and 2.
    fundamental : (3, 3) array_like of real numbers
        The fundamental matrix ``F``, any scale; finite and not all zero (its rank is not
        checked).
    rows, cols : (m,) array_like of int, or a Support and None
        The pairs ``(rows[t], cols[t])``, indices into ``points1`` and ``points2``; or a
        :class:`~globalmatch.Support` as ``rows`` (then ``cols`` is left out).
    symmetric : bool, default False
        Also measure the distance in image 1 and return the larger one.

    Returns
    -------
    (m,) float64 ndarray
        The distances. :func:`epipolar_band` keeps exactly the pairs with
        ``epipolar_distance(...) <= max_distance`` (the same floating-point formula).

    Raises
    ------
    TypeError, ValueError
        Bad points, ``fundamental`` not a finite real 3 x 3 matrix or all zero, indices of
        another length or out of range.

    Notes
    -----
    A point of image 1 at the epipole :math:`e_1` (``F x1 = 0`` up to rounding, see
    :func:`epipolar_band`) has no epipolar line; it images a scene point on the baseline, whose
    image in view 2 is the epipole :math:`e_2`, so its distance is :math:`|x_2 - e_2|`
    (infinite when :math:`e_2` is at infinity). A line ``F x1 = (0, 0, c)`` (the line at
    infinity) is infinitely far from every point.

    Examples
    --------
    >>> F = [[0, 0, 0], [0, 0, -1], [0, 1, 0]]  # rectified pair: the lines are y2 = y1
    >>> d = epipolar_distance([[5.0, 10.0]], [[1.0, 10.5], [9.0, 13.0]], F, [0, 0], [0, 1])
    >>> d.tolist()
    [0.5, 3.0]
    """
    p1 = _v.as_points(points1, "points1")
    p2 = _v.as_points(points2, "points2")
    F = _v.as_fundamental(fundamental, "fundamental")
    if isinstance(rows, Support):
        if cols is not None:
            raise TypeError("`cols` must be None when `rows` is a Support (it holds the columns)")
        r, c = as_support(rows, (len(p1), len(p2)), "rows")
    elif cols is None:
        raise TypeError("`cols` is required unless `rows` is a Support")
    else:
        r, c = _v.check_pairs(rows, cols, (len(p1), len(p2)), "rows", "cols")
    symmetric = _v.check_bool(symmetric, "symmetric")
    if not len(r):
        return np.empty(0, dtype=np.float64)
    lines1 = _lines(F, p1)
    d = _distances(lines1, _epipole(F), r, p2[c, 0], p2[c, 1])
    if symmetric:
        lines2 = _lines(F.T, p2)
        d = np.maximum(d, _distances(lines2, _epipole(F.T), c, p1[r, 0], p1[r, 1]))
    return d


def epipolar_band(
    points1,
    points2,
    fundamental,
    *,
    max_distance: float = 2.0,
    symmetric: bool = False,
    chunk_size: int = _DEFAULT_CHUNK,
) -> Support:
    r"""Epipolar band: pairs whose point of image 2 lies near the epipolar line of the first.

    .. math::

        S = \{(i, j) : d(x^{(2)}_j, F \tilde x^{(1)}_i) \le \delta\},
        \qquad d(x, l) = \frac{|l_1 x + l_2 y + l_3|}{\sqrt{l_1^2 + l_2^2}},

    the band of Maciel & Costeira (2003, Fig. 7). **Convention:** :math:`\tilde x_2^\top F
    \tilde x_1 = 0` for corresponding points, with :math:`\tilde x = (x, y, 1)^\top` and
    ``(x, y) = (column, row)`` in pixels; ``F`` maps points of image 1 to lines of image 2. With
    ``symmetric=True`` the pair must also satisfy :math:`d(x^{(1)}_i, F^\top \tilde x^{(2)}_j)
    \le \delta` (the band in image 1).

    Parameters
    ----------
    points1 : (n1, 2) array_like of real numbers
        Points ``(x, y)`` of image 1.
    points2 : (n2, 2) array_like of real numbers
        Points ``(x, y)`` of image 2.
    fundamental : (3, 3) array_like of real numbers
        ``F``, any scale and sign. Finite, real and not all zero; its rank is not checked (see
        Notes for a matrix of rank 3).
    max_distance : float, default 2.0
        Band half-width :math:`\delta` in pixels, ``>= 0``; the test is inclusive.
    symmetric : bool, default False
        Also require the distance in image 1 to be at most :math:`\delta`.
    chunk_size : int, default 2**20
        Number of candidate pairs examined at once; the working memory is
        ``O(n1 + n2 + chunk_size + m)``.

    Returns
    -------
    Support
        The pairs over ``shape = (n1, n2)``, sorted by ``rows`` then ``cols``, unique. They are
        exactly the pairs with ``epipolar_distance(points1, points2, F, rows, cols,
        symmetric=symmetric) <= max_distance``, computed with the same floating-point formula.

    Raises
    ------
    TypeError
        Points or ``fundamental`` not real, ``symmetric`` not a bool, ``chunk_size`` not an int.
    ValueError
        Points not of shape (N, 2) or not finite; ``fundamental`` not 3 x 3, not finite or all
        zero; ``max_distance`` negative or not finite; ``chunk_size < 1``.

    Notes
    -----
    All epipolar lines pass through the epipole :math:`e_2` (:math:`e_2^\top F = 0`), so with
    :math:`x_2 - e_2 = r (\cos\varphi, \sin\varphi)` and :math:`\theta_i` the direction of line
    :math:`i`, :math:`d = r |\sin(\varphi - \theta_i)|`. The points of image 2 are split into
    geometric tiers :math:`r \in [\rho, 2\rho)` (and one tier :math:`r < \delta`) and sorted by
    angle modulo :math:`\pi` in each; line :math:`i` takes in each tier the angular window
    :math:`|\varphi - \theta_i| \le \arcsin\min(1, D_i / \rho_{\min})` (with wrap-around), where
    :math:`D_i` is :math:`\delta` plus the distance of :math:`e_2` to the computed line plus a
    rounding slack, and :math:`\rho_{\min}` the smallest radius of the tier. When the epipole is
    at infinity, or so far that the lines are parallel to within :math:`\delta` over the extent
    :math:`R` of ``points2`` (:math:`\max_i |n_i - n_0| R \le \delta` for the unit normals
    :math:`n_i`, or below the angles' rounding slack :math:`10^{-10} |e_2|`, which decides for
    an epipole numerically at infinity), ``points2`` are instead sorted by their projection on a mean normal
    :math:`n_0` and line :math:`i` takes the window of half-width
    :math:`D_i + |n_i - n_0| R`. Both windows are rigorous supersets of the band (for any
    ``F``); the exact distance test is then applied to the candidates, so the output does not
    depend on the method. Cost :math:`O((n_1 T + n_2) \log n_2 + c)` for :math:`T` tiers
    (:math:`\approx \log_2(r_{\max}/\delta)`) and :math:`c` candidates, at most about twice
    the band for a rank-2 ``F``.

    *Degenerate lines.* A point of image 1 at the epipole :math:`e_1` (``F x1`` vanishes up to
    rounding, :math:`|F \tilde x_1| \le 64\,\varepsilon \|F\|_F |\tilde x_1|`) has no epipolar
    line: it is the image of a scene point on the baseline, whose image in view 2 is
    :math:`e_2`. Its pairs are the points of image 2 within :math:`\delta` of :math:`e_2`, and
    none when :math:`e_2` is at infinity. A line ``F x1 = (0, 0, c)`` (the line at infinity)
    has no pairs.

    *Rank 3.* A matrix of rank 3 is not a fundamental matrix and has no epipole; the result is
    still exact (the windows widen by the distance of each line to the point closest to all of
    them), but the cost grows towards :math:`O(n_1 n_2)` time (memory stays chunked). Enforce
    rank 2 before calling (e.g. zero the smallest singular value) to keep it fast.

    References
    ----------
    Maciel, J. and Costeira, J. P., "A global solution to sparse correspondence problems",
    IEEE TPAMI 25(2), 2003, Sec. 4.1 and Fig. 7. Hartley, R. and Zisserman, A., *Multiple View
    Geometry*, 2nd ed., Sec. 9.2.

    Examples
    --------
    A rectified pair, where the epipolar line of ``(x, y)`` is the row ``y`` of image 2:

    >>> F = [[0, 0, 0], [0, 0, -1], [0, 1, 0]]
    >>> left = [[10.0, 5.0], [30.0, 20.0]]
    >>> right = [[4.0, 5.5], [28.0, 20.0], [9.0, 9.0]]
    >>> s = epipolar_band(left, right, F, max_distance=1.0)
    >>> s.rows.tolist(), s.cols.tolist()
    ([0, 1], [0, 1])
    """
    return _epipolar_band(
        _v.as_points(points1, "points1"),
        _v.as_points(points2, "points2"),
        _v.as_fundamental(fundamental, "fundamental"),
        _v.as_nonnegative(max_distance, "max_distance"),
        symmetric=_v.check_bool(symmetric, "symmetric"),
        chunk=_v.check_positive_int(chunk_size, "chunk_size"),
    )


def _epipolar_band(
    p1: np.ndarray,
    p2: np.ndarray,
    F: np.ndarray,
    delta: float,
    *,
    symmetric: bool = False,
    chunk: int = _DEFAULT_CHUNK,
) -> Support:
    """:func:`epipolar_band` on checked points, matrix and options."""
    n1, n2 = len(p1), len(p2)
    if n1 == 0 or n2 == 0:
        return _empty((n1, n2))

    lines1 = _lines(F, p1)
    a, b, c, h, degenerate = lines1
    e2 = _epipole(F)
    x2, y2 = p2[:, 0], p2[:, 1]
    if symmetric:
        lines2 = _lines(F.T, p2)
        e1 = _epipole(F.T)

    def accept_regular(i, j):
        keep = _regular_distance(a[i], b[i], c[i], h[i], x2[j], y2[j]) <= delta
        i, j = i[keep], j[keep]
        if symmetric:
            keep = _distances(lines2, e1, j, p1[i, 0], p1[i, 1]) <= delta
            i, j = i[keep], j[keep]
        return i, j

    pieces: list[tuple[np.ndarray, np.ndarray]] = []
    regular = np.flatnonzero(~degenerate & (h > 0))
    if len(regular):
        _band_regular(regular, lines1, e2, p2, delta, chunk, accept_regular, pieces)

    # Points of image 1 at the epipole e1: the points of image 2 near e2 (see Notes).
    singular = np.flatnonzero(degenerate)
    if len(singular) and e2 is not None:
        near = np.flatnonzero(_epipole_distance(e2, x2, y2) <= delta)
        if len(near):
            i = np.repeat(singular, len(near))
            j = np.tile(near, len(singular))
            if symmetric:
                keep = _distances(lines2, e1, j, p1[i, 0], p1[i, 1]) <= delta
                i, j = i[keep], j[keep]
            pieces.append((i, j))
    return _finish(pieces, (n1, n2))


def _band_regular(regular, lines1, e2, p2, delta, chunk, accept, out) -> None:
    """Candidates of the regular lines (``h > 0``): angular tiers or parallel projection."""
    a, b, c, h, _ = lines1
    nx, ny = a[regular] / h[regular], b[regular] / h[regular]
    cc = c[regular] / h[regular]
    x2, y2 = p2[:, 0], p2[:, 1]
    # The line through n . x + cc = 0 is the same with (n, cc) -> (-n, -cc): align the normals.
    flip = nx * nx[0] + ny * ny[0] < 0
    nx, ny, cc = np.where(flip, -nx, nx), np.where(flip, -ny, ny), np.where(flip, -cc, cc)
    n0 = np.array([nx.sum(), ny.sum()])
    norm0 = np.hypot(n0[0], n0[1])
    n0 = n0 / norm0 if norm0 > 0 else np.array([nx[0], ny[0]])
    origin = 0.5 * (p2.min(axis=0) + p2.max(axis=0))
    extent = float(np.max(np.hypot(x2 - origin[0], y2 - origin[1])))
    spread = np.hypot(nx - n0[0], ny - n0[1]) * extent * (1 + _SLACK)
    coord = float(np.max(np.abs(p2)))
    slack = _SLACK * (2 * coord + np.abs(cc) + delta + 1.0)

    # The angular windows carry a rounding slack that grows with |e2|: beyond the point where
    # it exceeds the parallel windows' excess, the projection is the better (tighter) method.
    angular_slack = np.inf if e2 is None else _SLACK * (2 * coord + 2 * float(np.abs(e2).sum()))
    if float(spread.max()) <= max(delta, angular_slack):
        # Nearly parallel lines: sort by the projection on n0, one window per line.
        proj = n0[0] * (x2 - origin[0]) + n0[1] * (y2 - origin[1])
        perm = np.argsort(proj, kind="stable")
        sorted_proj = proj[perm]
        t = nx * origin[0] + ny * origin[1] + cc
        half = delta + spread + slack + _SLACK * np.abs(t)
        lo = np.searchsorted(sorted_proj, -t - half, side="left")
        hi = np.searchsorted(sorted_proj, -t + half, side="right")
        _expand(regular, lo, hi - lo, perm, chunk, accept, out)
        return

    # Pencil of lines through e2: angle windows in geometric tiers of the radius.
    ux, uy = x2 - e2[0], y2 - e2[1]
    r = np.hypot(ux, uy)
    phi = np.arctan2(uy, ux)
    phi = np.where(phi < 0, phi + np.pi, phi)
    phi = np.where(phi >= np.pi, phi - np.pi, phi)
    rho0 = delta if delta > 0 else _SLACK * (coord + float(np.abs(e2).max()) + 1.0)
    tier = np.zeros(len(r), dtype=np.int64)
    far = r >= rho0
    tier[far] = np.floor(np.log2(r[far] / rho0)).astype(np.int64) + 1
    perm = np.lexsort((phi, tier))
    tier_sorted, phi_sorted = tier[perm], phi[perm]
    _, starts, sizes = np.unique(tier_sorted, return_index=True, return_counts=True)
    rho_min = np.minimum.reduceat(r[perm], starts)

    theta = np.arctan2(nx, -ny)  # direction (-b, a) of the line, modulo pi
    theta = np.where(theta < 0, theta + np.pi, theta)
    theta = np.where(theta >= np.pi, theta - np.pi, theta)
    dist_e2 = np.abs(nx * e2[0] + ny * e2[1] + cc)
    scale = coord + float(np.abs(e2).sum()) + float(r.max())
    reach = delta + dist_e2 * (1 + _SLACK) + slack + _SLACK * scale

    n_tiers = len(starts)
    block = max(1, chunk // (8 * n_tiers))
    for b0 in range(0, len(regular), block):
        sl = slice(b0, b0 + block)
        th, dd = theta[sl], reach[sl]
        nb = len(th)
        seg_start = np.zeros((nb, n_tiers, 2), dtype=np.int64)
        seg_count = np.zeros((nb, n_tiers, 2), dtype=np.int64)
        for k in range(n_tiers):
            s0, size = int(starts[k]), int(sizes[k])
            ang = phi_sorted[s0 : s0 + size]
            with np.errstate(divide="ignore"):
                q = dd / rho_min[k]
            w = np.arcsin(np.minimum(q, 1.0)) + _SLACK
            full = w >= 0.5 * np.pi - 1e-6
            lo, hi = th - w, th + w
            a_start = np.searchsorted(ang, np.maximum(lo, 0.0), side="left")
            a_end = np.searchsorted(ang, np.minimum(hi, np.pi), side="right")
            wrap_lo, wrap_hi = lo < 0, hi >= np.pi
            b_start = np.where(
                wrap_lo, np.searchsorted(ang, lo + np.pi, side="left"), np.where(wrap_hi, 0, size)
            )
            b_end = np.where(
                wrap_lo, size, np.where(wrap_hi, np.searchsorted(ang, hi - np.pi, side="right"), 0)
            )
            # The two pieces of a wrapped window never overlap (w < pi/2), clip for safety.
            b_start = np.where(wrap_lo, np.maximum(b_start, a_end), b_start)
            b_end = np.where(wrap_hi, np.minimum(b_end, a_start), b_end)
            a_start = np.where(full, 0, a_start)
            a_end = np.where(full, size, a_end)
            b_end = np.where(full, 0, b_end)
            b_start = np.where(full, 0, b_start)
            seg_start[:, k, 0] = s0 + a_start
            seg_count[:, k, 0] = np.maximum(a_end - a_start, 0)
            seg_start[:, k, 1] = s0 + b_start
            seg_count[:, k, 1] = np.maximum(b_end - b_start, 0)
        seg_row = np.repeat(regular[sl], 2 * n_tiers)
        _expand(seg_row, seg_start.ravel(), seg_count.ravel(), perm, chunk, accept, out)


def _skew(v: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def fundamental_from_projections(P1, P2) -> np.ndarray:
    r"""Fundamental matrix of two cameras: :math:`F = [e_2]_\times P_2 P_1^+`.

    .. math::

        \tilde x_2^\top F \tilde x_1 = 0 \quad\text{for}\quad \tilde x_1 \simeq P_1 X,\;
        \tilde x_2 \simeq P_2 X,

    with :math:`e_2 = P_2 C_1` the epipole in image 2 (the image of the centre :math:`C_1` of
    camera 1, :math:`P_1 C_1 = 0`) and :math:`P_1^+` the pseudo-inverse. This is the ``F`` of
    :func:`epipolar_band` (points of image 1 to lines of image 2).

    Parameters
    ----------
    P1, P2 : (3, 4) array_like of real numbers
        Camera projection matrices (any scale), finite and of rank 3.

    Returns
    -------
    F : (3, 3) float64 ndarray
        Rank 2, scaled to unit Frobenius norm with its largest-magnitude entry positive (the
        scale of ``F`` is arbitrary; this makes the result unique).

    Raises
    ------
    TypeError
        A matrix that is not real.
    ValueError
        A matrix that is not 3 x 4, not finite or not of rank 3; two cameras with the same
        centre (no epipolar geometry: the images are related by a homography).

    References
    ----------
    Hartley, R. and Zisserman, A., *Multiple View Geometry*, 2nd ed., Result 9.1 / Eq. (9.1).

    Examples
    --------
    Two cameras side by side (translation along x) give the rectified ``F`` (up to sign):

    >>> P1 = [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0]]
    >>> P2 = [[1, 0, 0, -1], [0, 1, 0, 0], [0, 0, 1, 0]]
    >>> (fundamental_from_projections(P1, P2) * 2**0.5).round(12) + 0.0
    array([[ 0.,  0.,  0.],
           [ 0.,  0.,  1.],
           [ 0., -1.,  0.]])
    """
    A = _v.as_camera(P1, "P1")
    B = _v.as_camera(P2, "P2")
    centre = np.linalg.svd(A)[2][-1]  # P1 C1 = 0, |C1| = 1
    e2 = B @ centre
    if not np.linalg.norm(e2) > 1e-12 * np.linalg.norm(B):
        raise ValueError(
            "`P1` and `P2` must have different centres (the centre of `P1` projects to "
            "e2 = 0 by `P2`); cameras with one centre have no epipolar geometry"
        )
    F = _skew(e2) @ B @ np.linalg.pinv(A)
    F /= np.linalg.norm(F)
    flat = F.ravel()
    if flat[np.argmax(np.abs(flat))] < 0:
        F = -F
    return F


# --------------------------------------------------------------------------------------------
# metric supports (any dimension)


def _point_sets(points1, points2) -> tuple[np.ndarray, np.ndarray]:
    p1 = _v.as_points(points1, "points1", dim=None)
    p2 = _v.as_points(points2, "points2", dim=None)
    if p1.shape[1] != p2.shape[1]:
        raise ValueError(
            f"`points2` must have the dimension of `points1` ({p1.shape[1]}), got shape {p2.shape}"
        )
    return p1, p2


def _tree_pairs(q1: np.ndarray, q2: np.ndarray, reach: float, p: float):
    from scipy.spatial import cKDTree

    pairs = cKDTree(q1).sparse_distance_matrix(cKDTree(q2), reach, p=p, output_type="ndarray")
    return pairs["i"].astype(np.int64), pairs["j"].astype(np.int64)


def radius_support(points1, points2, radius: float) -> Support:
    r"""Pairs of points closer than a radius, in any dimension.

    .. math::

        S = \{(i, j) : \|x^{(2)}_j - x^{(1)}_i\|_2 \le r\}

    Parameters
    ----------
    points1 : (n1, d) array_like of real numbers
        One point per row (image points ``(x, y)``, 3D points ...).
    points2 : (n2, d) array_like of real numbers
        Same dimension ``d`` as ``points1``.
    radius : float
        :math:`r \ge 0`, inclusive.

    Returns
    -------
    Support
        The pairs over ``shape = (n1, n2)``, sorted by ``rows`` then ``cols``, unique.

    Raises
    ------
    TypeError
        Points not real, ``radius`` not a number.
    ValueError
        Points not 2-D arrays, not finite, or of different dimensions; ``radius`` negative or
        not finite.

    Notes
    -----
    Two :class:`scipy.spatial.cKDTree` and ``sparse_distance_matrix`` with a radius widened by
    a relative :math:`10^{-10}` give candidates; the distance is then computed as
    ``sqrt(sum((x1 - x2)**2))`` and compared with ``radius``. Time
    :math:`O((n_1 + n_2) \log(n_1 + n_2) + m)` for well-spread points, memory :math:`O(n_1 +
    n_2 + m)`.

    Examples
    --------
    >>> s = radius_support([[0, 0], [10, 0]], [[1, 0], [0, 3], [10, 1]], 2.0)
    >>> s.rows.tolist(), s.cols.tolist()
    ([0, 1], [0, 2])
    """
    p1, p2 = _point_sets(points1, points2)
    return _radius_support(p1, p2, _v.as_nonnegative(radius, "radius"))


def _radius_support(p1: np.ndarray, p2: np.ndarray, r: float) -> Support:
    """:func:`radius_support` on checked points (float64, one per row) and radius."""
    if len(p1) == 0 or len(p2) == 0:
        return _empty((len(p1), len(p2)))
    coord = max(float(np.abs(p1).max()), float(np.abs(p2).max()))
    i, j = _tree_pairs(p1, p2, r * (1 + _SLACK) + _SLACK * coord, 2.0)
    diff = p1[i] - p2[j]
    keep = np.sqrt(np.sum(diff * diff, axis=1)) <= r
    return _finish([(i[keep], j[keep])], (len(p1), len(p2)))


def box_support(points1, points2, half_widths) -> Support:
    r"""Pairs within a box: every coordinate differs by at most its half-width.

    .. math::

        S = \{(i, j) : |x^{(2)}_{jk} - x^{(1)}_{ik}| \le w_k \text{ for } k = 1..d\}

    The displacement bound of registration (each coordinate may move by at most ``w_k``);
    for rectified image pairs, :func:`rectified_band` gives the row band with disparity bounds.

    Parameters
    ----------
    points1 : (n1, d) array_like of real numbers
        One point per row.
    points2 : (n2, d) array_like of real numbers
        Same dimension ``d``.
    half_widths : float or (d,) array_like of real numbers
        :math:`w_k \ge 0`, finite, inclusive; a scalar is used for every coordinate.

    Returns
    -------
    Support
        The pairs over ``shape = (n1, n2)``, sorted by ``rows`` then ``cols``, unique.

    Raises
    ------
    TypeError
        Points or ``half_widths`` not real.
    ValueError
        Points not 2-D arrays, not finite, or of different dimensions; ``half_widths`` of
        another length, negative or not finite.

    Notes
    -----
    Coordinates are divided by their half-widths and a :class:`scipy.spatial.cKDTree` with
    the Chebyshev metric (``p = inf``) and unit radius gives candidates (a coordinate with
    ``w_k = 0`` is left out of the tree); the defining test is then applied exactly.

    Examples
    --------
    >>> s = box_support([[0, 0], [5, 5]], [[1, 0.5], [0, 3], [5, 5]], [1.0, 0.5])
    >>> s.rows.tolist(), s.cols.tolist()
    ([0, 1], [0, 2])
    """
    p1, p2 = _point_sets(points1, points2)
    d = p1.shape[1]
    if np.ndim(half_widths) == 0:
        w = np.full(d, _v.as_nonnegative(half_widths, "half_widths"))
    else:
        w = _v.as_value_array(half_widths, "half_widths")
        if len(w) != d:
            raise ValueError(
                f"`half_widths` must be a number or have one entry per coordinate ({d}), "
                f"got {len(w)} entries"
            )
        if not (np.all(np.isfinite(w)) and np.all(w >= 0)):
            raise ValueError(f"`half_widths` must be finite and >= 0, got {w.tolist()}")
    if len(p1) == 0 or len(p2) == 0:
        return _empty((len(p1), len(p2)))
    positive = w > 0
    if positive.any():
        scale = np.where(positive, 1.0 / np.where(positive, w, 1.0), 0.0)
        reach = 1.0
    else:
        scale, reach = np.ones(d), 0.0
    q1, q2 = p1 * scale, p2 * scale
    coord = max(float(np.abs(q1).max()), float(np.abs(q2).max()))
    i, j = _tree_pairs(q1, q2, reach * (1 + _SLACK) + _SLACK * coord, np.inf)
    keep = np.all(np.abs(p2[j] - p1[i]) <= w, axis=1)
    return _finish([(i[keep], j[keep])], (len(p1), len(p2)))


# --------------------------------------------------------------------------------------------
# combining supports


def _as_supports(supports, shape) -> list[Support]:
    n_shape = _v.as_shape(shape, "shape")
    if not supports:
        raise ValueError("`supports` must hold at least one support, got none")
    return [as_support_type(s, n_shape, f"supports[{k}]") for k, s in enumerate(supports)]


def intersect_supports(*supports, shape) -> Support:
    r"""Pairs in every support: :math:`S_1 \cap S_2 \cap \dots`.

    Parameters
    ----------
    *supports : Support, or pairs ``(rows, cols)`` of (m_k,) int array_likes
        At least one support over ``shape``; pairs in any order, duplicates allowed.
    shape : (int, int), keyword-only
        ``(n1, n2)``; every index must satisfy ``0 <= rows < n1``, ``0 <= cols < n2``.

    Returns
    -------
    Support
        Over ``shape``; sorted by ``rows`` then ``cols``, unique.

    Raises
    ------
    TypeError, ValueError
        No support, a support that is not a pair of integer arrays of equal length, an index
        out of range, a bad ``shape``.

    Notes
    -----
    A pair is encoded as ``rows * n2 + cols`` (hence ``n1 * n2 < 2**63``) and the keys are
    intersected with :func:`numpy.intersect1d`: :math:`O(\sum_k m_k \log m_k)`, never dense.

    Examples
    --------
    >>> band = ([0, 0, 1], [0, 2, 1])
    >>> near = ([0, 1, 1], [2, 0, 1])
    >>> s = intersect_supports(band, near, shape=(2, 3))
    >>> s.rows.tolist(), s.cols.tolist()
    ([0, 1], [2, 1])
    """
    first, *rest = _as_supports(supports, shape)
    return first.intersection(*rest)


def union_supports(*supports, shape) -> Support:
    r"""Pairs in any support: :math:`S_1 \cup S_2 \cup \dots`.

    Parameters
    ----------
    *supports : Support, or pairs ``(rows, cols)`` of (m_k,) int array_likes
        At least one support over ``shape``; pairs in any order, duplicates allowed.
    shape : (int, int), keyword-only
        ``(n1, n2)``; every index must satisfy ``0 <= rows < n1``, ``0 <= cols < n2``.

    Returns
    -------
    Support
        Over ``shape``; sorted by ``rows`` then ``cols``, unique.

    Raises
    ------
    TypeError, ValueError
        As :func:`intersect_supports`.

    Notes
    -----
    Keys ``rows * n2 + cols`` of all supports, :func:`numpy.unique`:
    :math:`O(m \log m)` for :math:`m = \sum_k m_k`.

    Examples
    --------
    >>> s = union_supports(([1, 0], [0, 2]), ([0], [2]), ([1], [1]), shape=(2, 3))
    >>> s.rows.tolist(), s.cols.tolist()
    ([0, 1, 1], [2, 0, 1])
    """
    first, *rest = _as_supports(supports, shape)
    return first.union(*rest)
