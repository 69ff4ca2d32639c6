"""Seeded synthetic assignment instances for tests and benchmarks.

Every generator is deterministic for a given ``seed`` (it draws from its own
``numpy.random.default_rng(seed)``; no global state is read or changed) and every
cost is an integer divided by ``integer_scale``, so that objectives computed by
different solvers can be compared exactly: ``round(cost * integer_scale)`` is an
integer for every cost and for every sum of costs.

Generators
----------
stereo_assignment
    Two synthetic "rectified stereo" point sets with descriptors; the cost of a
    pair is minus the correlation of the descriptors, defined only on an epipolar
    band support (``|y2 - y1| <= band_dy`` and ``|x2 - x1| <= band_dx``). The
    support is enumerated without ever forming an ``n x n`` array.
dense_uniform
    A dense matrix of uniform costs in ``[0, 1)``.

Conventions: points are ``(x, y) = (column, row)``; indices are ``int64``; values
are ``float64``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

__all__ = ["StereoInstance", "dense_uniform", "stereo_assignment"]


@dataclass(frozen=True, repr=False)
class StereoInstance:
    """A sparse assignment instance with planted ground truth.

    The fields ``shape, rows, cols, values`` are exactly the arguments of
    ``globalmatch.SparseCost`` (see :meth:`to_sparse_cost`).

    Attributes
    ----------
    shape : tuple of int
        ``(p1, p2)``: number of points in image 1 (rows) and image 2 (columns).
    rows, cols : ndarray of int64, shape (m,)
        The support pairs, sorted by row, then by column; no duplicates.
    values : ndarray of float64, shape (m,)
        ``-(correlation of the two descriptors)``, rounded to a multiple of
        ``1 / integer_scale``.
    k : int
        Suggested number of pairs: the number of planted true pairs.
    true_pairs : ndarray of int64, shape (t, 2)
        The planted correspondences ``(row, col)``, sorted by row. Every true pair
        is in the support.
    integer_scale : float
        ``values * integer_scale`` are integers.
    """

    shape: tuple[int, int]
    rows: np.ndarray
    cols: np.ndarray
    values: np.ndarray
    k: int
    true_pairs: np.ndarray
    integer_scale: float = field(default=1e6)

    @property
    def nnz(self) -> int:
        """Number of support pairs ``m``."""
        return int(self.rows.shape[0])

    @property
    def nbytes(self) -> int:
        """Bytes of the three support arrays (``rows``, ``cols``, ``values``)."""
        return int(self.rows.nbytes + self.cols.nbytes + self.values.nbytes)

    def to_sparse_cost(self) -> Any:
        """Return the instance as a ``globalmatch.SparseCost`` (arrays are not copied)."""
        from globalmatch import SparseCost

        return SparseCost(self.shape, self.rows, self.cols, self.values)

    def to_scipy(self) -> Any:
        """Return the costs as a ``scipy.sparse.coo_array`` (support = stored entries)."""
        from scipy.sparse import coo_array

        return coo_array((self.values, (self.rows, self.cols)), shape=self.shape)

    def __repr__(self) -> str:
        return (
            f"StereoInstance(shape={self.shape}, nnz={self.nnz}, k={self.k}, "
            f"true_pairs={self.true_pairs.shape[0]})"
        )


def _unit_descriptors(rng: np.random.Generator, count: int, dim: int) -> np.ndarray:
    """Zero-mean, unit-norm Gaussian descriptors, shape (count, dim).

    With zero mean and unit norm, the dot product of two descriptors is their
    (Pearson) correlation.
    """
    d = rng.standard_normal((count, dim))
    return _normalise(d)


def _normalise(d: np.ndarray) -> np.ndarray:
    d = d - d.mean(axis=1, keepdims=True)
    norm = np.linalg.norm(d, axis=1, keepdims=True)
    norm[norm == 0.0] = 1.0
    return d / norm


def _check_positive_int(name: str, value: Any, *, allow_zero: bool = True) -> int:
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
        raise TypeError(f"`{name}` must be an int, got {type(value).__name__}")
    value = int(value)
    if value < 0 or (value == 0 and not allow_zero):
        raise ValueError(f"`{name}` must be {'>= 0' if allow_zero else '> 0'}, got {value}")
    return value


def stereo_assignment(
    n: int,
    *,
    seed: int = 0,
    width: float = 512,
    height: float = 480,
    true_fraction: float = 0.6,
    disparity: tuple[float, float] = (5, 60),
    band_dy: float = 7,
    band_dx: float = 100,
    dim: int = 32,
    noise: float = 0.5,
    position_noise: float = 0.5,
    integer_scale: float = 1e6,
    chunk_size: int = 2_000_000,
) -> StereoInstance:
    r"""Synthetic rectified-stereo assignment instance on an epipolar band.

    The instance is

    .. math::

        \min_P \sum_{(i, j) \in S} c_{ij} P_{ij}, \qquad
        c_{ij} = -\langle f_i, g_j \rangle,\quad
        S = \{(i, j) : |y^2_j - y^1_i| \le \text{band\_dy},\ |x^2_j - x^1_i| \le \text{band\_dx}\}

    over partial permutations ``P`` with ``k`` pairs, where ``f_i, g_j`` are
    zero-mean unit-norm descriptors (so ``<f_i, g_j>`` is their correlation).

    Image 1 has ``n`` points uniform in ``[0, width) x [0, height)``. A fraction
    ``true_fraction`` of them has a true partner in image 2 at
    ``x2 = x1 - d`` (``d`` uniform in ``disparity``), ``y2 = y1 + e`` (``e``
    Gaussian with standard deviation ``position_noise``, clipped to the band), whose
    descriptor is the partner's plus noise. The other points of image 2 are
    uniform in the image with independent descriptors. The order of image 2 is
    shuffled, so true pairs are not on the diagonal.

    Parameters
    ----------
    n : int
        Number of points in each image (``p1 = p2 = n``).
    seed : int, default 0
        Seed of the generator; the same arguments give the same instance.
    width, height : float, default 512, 480
        Image size in pixels.
    true_fraction : float, default 0.6
        Fraction of the points of image 1 with a true partner; ``k`` is
        ``round(true_fraction * n)``.
    disparity : (float, float), default (5, 60)
        Range of the true disparities ``x1 - x2``. Partners may fall left of the
        image (``x2 < 0``); this changes nothing for the band.
    band_dy, band_dx : float, default 7, 100
        Half-widths of the support band (inclusive).
    dim : int, default 32
        Descriptor dimension (>= 2).
    noise : float, default 0.5
        Descriptor noise: a partner's descriptor is ``normalise(f + noise * e)`` with
        ``e`` an independent unit descriptor, so a true pair has correlation about
        ``1 / sqrt(1 + noise**2)``; unrelated pairs have correlation about
        ``N(0, 1 / dim)``.
    position_noise : float, default 0.5
        Standard deviation of the vertical offset of a true partner, in pixels.
    integer_scale : float, default 1e6
        Costs are rounded to multiples of ``1 / integer_scale``.
    chunk_size : int, default 2,000,000
        Maximum number of candidate pairs (same band of rows) processed at once;
        bounds the working memory independently of ``n``.

    Returns
    -------
    StereoInstance
        ``shape=(n, n)``, ``rows``/``cols`` int64 sorted by row then column,
        ``values`` float64, ``k``, ``true_pairs`` (sorted by row) and
        ``integer_scale``.

    Raises
    ------
    TypeError
        If ``n``, ``dim`` or ``chunk_size`` is not an int.
    ValueError
        If a size is negative, ``true_fraction`` is outside ``[0, 1]``, the
        disparity range is not inside ``[0, band_dx]``, or a band width is negative.

    Notes
    -----
    The band is enumerated by sorting image 2 by ``y`` and, for each point of
    image 1, taking the contiguous run of points with ``|dy| <= band_dy``
    (``searchsorted``), then filtering by ``|dx| <= band_dx``; rows are processed in
    chunks of at most ``chunk_size`` candidates. Time is ``O(n log n + C)`` and
    memory ``O(n + m + chunk_size)``, where ``C`` is the number of candidates
    (about ``2 band_dy / height * n**2``) and ``m`` the number of support pairs.

    With the defaults, ``n = 5000`` gives about 2.5e5 pairs (~51 per row) and
    ``n = 20000`` about 4.1e6 (~204 per row); ``m`` grows as ``n**2``.

    Examples
    --------
    >>> from globalmatch.datasets import stereo_assignment
    >>> inst = stereo_assignment(500, seed=1)
    >>> inst.shape, inst.k
    ((500, 500), 300)
    >>> bool((inst.values >= -1).all() and (inst.values <= 1).all())
    True
    """
    n = _check_positive_int("n", n)
    dim = _check_positive_int("dim", dim)
    chunk_size = _check_positive_int("chunk_size", chunk_size, allow_zero=False)
    if dim < 2:
        raise ValueError(f"`dim` must be >= 2 (correlation needs two components), got {dim}")
    if not 0.0 <= true_fraction <= 1.0:
        raise ValueError(f"`true_fraction` must be in [0, 1], got {true_fraction}")
    if band_dy < 0 or band_dx < 0:
        raise ValueError(f"`band_dy` and `band_dx` must be >= 0, got {band_dy}, {band_dx}")
    d_lo, d_hi = (float(v) for v in disparity)
    if not 0.0 <= d_lo <= d_hi <= band_dx:
        raise ValueError(
            f"`disparity` must satisfy 0 <= low <= high <= band_dx={band_dx}, got {disparity}"
        )
    if width <= 0 or height <= 0:
        raise ValueError(f"`width` and `height` must be > 0, got {width}, {height}")
    if integer_scale <= 0:
        raise ValueError(f"`integer_scale` must be > 0, got {integer_scale}")

    rng = np.random.default_rng(seed)
    n_true = round(true_fraction * n)

    # Image 1.
    x1 = rng.uniform(0.0, width, n)
    y1 = rng.uniform(0.0, height, n)
    f1 = _unit_descriptors(rng, n, dim)

    # Image 2, unshuffled: first the partners of rows true_rows, then the rest.
    true_rows = np.sort(rng.choice(n, size=n_true, replace=False)).astype(np.int64)
    d = rng.uniform(d_lo, d_hi, n_true)
    dy = np.clip(rng.normal(0.0, position_noise, n_true), -band_dy, band_dy)
    n_rest = n - n_true
    x2 = np.concatenate([x1[true_rows] - d, rng.uniform(0.0, width, n_rest)])
    y2 = np.concatenate([y1[true_rows] + dy, rng.uniform(0.0, height, n_rest)])
    e = _unit_descriptors(rng, n_true, dim)
    f2 = np.concatenate(
        [_normalise(f1[true_rows] + noise * e), _unit_descriptors(rng, n_rest, dim)]
    )

    # Shuffle image 2: point u of the unshuffled list gets column position[u].
    perm = rng.permutation(n)  # column c holds unshuffled point perm[c]
    x2, y2, f2 = x2[perm], y2[perm], f2[perm]
    position = np.empty(n, dtype=np.int64)
    position[perm] = np.arange(n, dtype=np.int64)
    true_pairs = np.column_stack([true_rows, position[:n_true]])

    rows, cols, values = _band_pairs(
        x1, y1, f1, x2, y2, f2, band_dx, band_dy, integer_scale, chunk_size
    )
    return StereoInstance(
        shape=(n, n),
        rows=rows,
        cols=cols,
        values=values,
        k=int(n_true),
        true_pairs=true_pairs,
        integer_scale=float(integer_scale),
    )


def _band_pairs(
    x1: np.ndarray,
    y1: np.ndarray,
    f1: np.ndarray,
    x2: np.ndarray,
    y2: np.ndarray,
    f2: np.ndarray,
    band_dx: float,
    band_dy: float,
    integer_scale: float,
    chunk_size: int,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Enumerate ``|dy| <= band_dy, |dx| <= band_dx`` pairs, sorted by (row, col)."""
    n1, n2 = x1.shape[0], x2.shape[0]
    order2 = np.argsort(y2, kind="stable").astype(np.int64)
    ys = y2[order2]
    lo = np.searchsorted(ys, y1 - band_dy, side="left").astype(np.int64)
    hi = np.searchsorted(ys, y1 + band_dy, side="right").astype(np.int64)
    counts = hi - lo
    cum = np.concatenate([[0], np.cumsum(counts)])

    # Row chunks holding at most chunk_size candidates (a single row may exceed it).
    bounds = [0]
    while bounds[-1] < n1:
        start = bounds[-1]
        stop = int(np.searchsorted(cum, cum[start] + chunk_size, side="right")) - 1
        bounds.append(min(max(stop, start + 1), n1))

    pieces: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []
    for start, stop in zip(bounds[:-1], bounds[1:]):
        c = counts[start:stop]
        total = int(c.sum())
        if total == 0:
            continue
        r = np.repeat(np.arange(start, stop, dtype=np.int64), c)
        first = np.repeat(cum[start:stop] - cum[start], c)
        pos = np.repeat(lo[start:stop], c) + (np.arange(total, dtype=np.int64) - first)
        cc = order2[pos]
        del first, pos
        keep = np.abs(x2[cc] - x1[r]) <= band_dx
        r, cc = r[keep], cc[keep]
        order = np.argsort(r * n2 + cc, kind="stable")
        r, cc = r[order], cc[order]
        corr = np.einsum("ij,ij->i", f1[r], f2[cc])
        v = np.round(-corr * integer_scale) / integer_scale
        v[v == 0.0] = 0.0  # no negative zeros
        pieces.append((r, cc, v))

    m = sum(p[0].shape[0] for p in pieces)
    rows = np.empty(m, dtype=np.int64)
    cols = np.empty(m, dtype=np.int64)
    values = np.empty(m, dtype=np.float64)
    at = 0
    # Copy chunk by chunk and free each one, so the peak stays near one copy.
    while pieces:
        r, cc, v = pieces.pop(0)
        size = r.shape[0]
        rows[at : at + size] = r
        cols[at : at + size] = cc
        values[at : at + size] = v
        at += size
    return rows, cols, values


def dense_uniform(
    n: int,
    *,
    seed: int = 0,
    integer_scale: float = 1e6,
    n_cols: int | None = None,
) -> np.ndarray:
    r"""Dense matrix of uniform costs ``c_ij ~ U[0, 1)``, rounded to ``1 / integer_scale``.

    Parameters
    ----------
    n : int
        Number of rows.
    seed : int, default 0
        Seed of the generator; the same arguments give the same matrix.
    integer_scale : float, default 1e6
        Costs are multiples of ``1 / integer_scale``.
    n_cols : int, optional
        Number of columns (default ``n``).

    Returns
    -------
    ndarray of float64, shape (n, n_cols)
        C-contiguous.

    Examples
    --------
    >>> from globalmatch.datasets import dense_uniform
    >>> c = dense_uniform(3, seed=0)
    >>> c.shape, c.dtype.name
    ((3, 3), 'float64')
    """
    n = _check_positive_int("n", n)
    n_cols = n if n_cols is None else _check_positive_int("n_cols", n_cols)
    if integer_scale <= 0:
        raise ValueError(f"`integer_scale` must be > 0, got {integer_scale}")
    rng = np.random.default_rng(seed)
    c = rng.uniform(0.0, 1.0, (n, n_cols))
    np.multiply(c, integer_scale, out=c)
    np.round(c, out=c)
    np.divide(c, integer_scale, out=c)
    return c
