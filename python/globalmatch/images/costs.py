"""Costs evaluated on a support only (never on all ``n1 x n2`` pairs).

Each function takes per-point data of both views and a support ``(rows, cols)`` (see
:mod:`globalmatch.images.support`) and returns the ``values`` array of a :class:`globalmatch.SparseCost`
with the same pattern.
"""

from __future__ import annotations

from typing import Literal

import numpy as np

from globalmatch import _validation as _v

__all__ = ["descriptor_distance", "patch_correlation", "squared_distance"]

_DEFAULT_CHUNK = 1 << 16


def _as_matrix(a, name: str) -> np.ndarray:
    arr = np.asarray(a)
    if arr.dtype == bool or not (
        np.issubdtype(arr.dtype, np.integer) or np.issubdtype(arr.dtype, np.floating)
    ):
        raise TypeError(f"`{name}` must hold real numbers, got dtype {arr.dtype}")
    if arr.ndim != 2:
        raise ValueError(f"`{name}` must be 2-D (one row per point), got shape {arr.shape}")
    return arr.astype(np.float64, copy=False)


def _as_index(a, name: str, bound: int, what: str) -> np.ndarray:
    arr = np.asarray(a)
    if arr.ndim != 1:
        raise ValueError(f"`{name}` must be 1-D, got shape {arr.shape}")
    if arr.size and (arr.dtype == bool or not np.issubdtype(arr.dtype, np.integer)):
        raise TypeError(f"`{name}` must hold integers, got dtype {arr.dtype}")
    arr = arr.astype(np.int64, copy=False)
    if arr.size and (arr.min() < 0 or arr.max() >= bound):
        raise ValueError(
            f"`{name}` must index the {bound} rows of `{what}` (0 <= {name} < {bound}), "
            f"got values in [{arr.min()}, {arr.max()}]"
        )
    return arr


def _as_pairs(
    rows, cols, n1: int, n2: int, what1: str, what2: str
) -> tuple[np.ndarray, np.ndarray]:
    from globalmatch.solvers.support import Support

    if isinstance(rows, Support):
        if cols is not None:
            raise TypeError("`cols` must be None when `rows` is a Support (it holds the columns)")
        rows, cols = rows.rows, rows.cols
    elif cols is None:
        raise TypeError("`cols` is required unless `rows` is a Support")
    r = _as_index(rows, "rows", n1, what1)
    c = _as_index(cols, "cols", n2, what2)
    if r.shape != c.shape:
        raise ValueError(f"`rows` and `cols` must have the same length, got {r.size} and {c.size}")
    return r, c


def _check_chunk(chunk_size) -> int:
    if isinstance(chunk_size, (bool, np.bool_)) or not isinstance(chunk_size, (int, np.integer)):
        raise TypeError(f"`chunk_size` must be an int, got {type(chunk_size).__name__}")
    if chunk_size < 1:
        raise ValueError(f"`chunk_size` must be >= 1, got {chunk_size}")
    return int(chunk_size)


def patch_correlation(
    patches1, patches2, rows, cols=None, *, chunk_size: int = _DEFAULT_CHUNK
) -> np.ndarray:
    r"""Correlation of patch pairs on a support: ``values[t] = <x_{rows[t]}, y_{cols[t]}>``.

    With the patches of :func:`globalmatch.images.features.extract_patches` (zero mean, unit norm) this
    is the normalised cross-correlation, in ``[-1, 1]``. Maciel & Costeira (2003, Eq. 21) match
    by maximising the total correlation ``tr(P Y X^T) = sum_{(i,j) in P} <x_i, y_j>``; pass the
    values with ``maximize=True`` to :func:`globalmatch.solve_assignment`, or negate them to
    minimise.

    Parameters
    ----------
    patches1 : (n1, D) array_like of real numbers
        One row ``x_i`` per point of view 1.
    patches2 : (n2, D) array_like of real numbers
        One row ``y_j`` per point of view 2, same ``D``.
    rows, cols : (m,) array_like of integers, or a Support and None
        The pairs: ``rows``, ``cols`` index arrays, or a :class:`globalmatch.Support` as
        ``rows`` (then ``cols`` is left out).
        The support pairs (any order; duplicates allowed, they are evaluated twice).
    chunk_size : int, default 65536
        Pairs evaluated at once; the working memory is ``O(chunk_size * D)`` besides the output.

    Returns
    -------
    values : (m,) float64 ndarray
        ``values[t] = sum_d patches1[rows[t], d] * patches2[cols[t], d]``.

    Examples
    --------
    >>> import numpy as np
    >>> x = np.eye(3); y = np.array([[0.6, 0.8, 0.0]])
    >>> patch_correlation(x, y, [0, 1, 2], [0, 0, 0]).tolist()
    [0.6, 0.8, 0.0]
    """
    x = _as_matrix(patches1, "patches1")
    y = _as_matrix(patches2, "patches2")
    if x.shape[1] != y.shape[1]:
        raise ValueError(
            "`patches1` and `patches2` must have the same number of columns, "
            f"got {x.shape[1]} and {y.shape[1]}"
        )
    r, c = _as_pairs(rows, cols, x.shape[0], y.shape[0], "patches1", "patches2")
    chunk = _check_chunk(chunk_size)

    out = np.empty(r.size, dtype=np.float64)
    for s in range(0, r.size, chunk):
        e = min(s + chunk, r.size)
        np.einsum("ij,ij->i", x[r[s:e]], y[c[s:e]], out=out[s:e])
    return out


def squared_distance(
    points1, points2, rows, cols=None, *, chunk_size: int = _DEFAULT_CHUNK
) -> np.ndarray:
    r"""Proximity cost on a support: ``values[t] = ||p_{rows[t]} - q_{cols[t]}||^2``.

    The linear cost of matching by proximity (Maciel & Costeira 2003, Sec. 2.2: the trace
    ``tr(P^T D)`` with ``D_ij = ||p_i - q_j||^2``); minimise it. Points of any dimension.

    Parameters
    ----------
    points1 : (n1, d) array_like of real numbers
    points2 : (n2, d) array_like of real numbers, same ``d``
    rows, cols : (m,) array_like of integers, or a Support and None
        The pairs: ``rows``, ``cols`` index arrays, or a :class:`globalmatch.Support` as
        ``rows`` (then ``cols`` is left out).
        The support pairs.
    chunk_size : int, default 65536
        Pairs evaluated at once.

    Returns
    -------
    values : (m,) float64 ndarray

    Examples
    --------
    >>> squared_distance([[0.0, 0.0]], [[3.0, 4.0], [1.0, 0.0]], [0, 0], [0, 1]).tolist()
    [25.0, 1.0]
    """
    p = _v.as_points(points1, "points1", dim=None)
    q = _v.as_points(points2, "points2", dim=None)
    if p.shape[1] != q.shape[1]:
        raise ValueError(
            "`points1` and `points2` must have the same dimension, "
            f"got {p.shape[1]} and {q.shape[1]}"
        )
    r, c = _as_pairs(rows, cols, p.shape[0], q.shape[0], "points1", "points2")
    chunk = _check_chunk(chunk_size)
    out = np.empty(r.size, dtype=np.float64)
    for s in range(0, r.size, chunk):
        e = min(s + chunk, r.size)
        diff = p[r[s:e]] - q[c[s:e]]
        np.einsum("ij,ij->i", diff, diff, out=out[s:e])
    return out


_POPCOUNT = np.array([bin(i).count("1") for i in range(256)], dtype=np.uint8)


def descriptor_distance(
    descriptors1,
    descriptors2,
    rows,
    cols=None,
    *,
    metric: Literal["euclidean", "sqeuclidean", "cosine", "hamming"] = "euclidean",
    chunk_size: int = _DEFAULT_CHUNK,
) -> np.ndarray:
    r"""Descriptor distance on a support, for feature descriptors such as SIFT or ORB.

    .. math::

        \text{euclidean: } \|a - b\|_2, \quad \text{sqeuclidean: } \|a - b\|_2^2, \quad
        \text{cosine: } 1 - \frac{\langle a, b\rangle}{\|a\|\|b\|}, \quad
        \text{hamming: number of differing bits}

    with ``a = descriptors1[rows[t]]``, ``b = descriptors2[cols[t]]``. Minimise it. ``hamming``
    expects packed binary descriptors (uint8 rows, as OpenCV's ORB, BRISK and AKAZE return);
    the others accept any real dtype. For zero-mean unit-norm patches
    (:func:`globalmatch.images.features.extract_patches`), ``sqeuclidean = 2 - 2 NCC``, so minimising it
    is maximising the correlation.

    Parameters
    ----------
    descriptors1 : (n1, D) array_like
    descriptors2 : (n2, D) array_like, same ``D`` and, for ``hamming``, dtype uint8
    rows, cols : (m,) array_like of integers, or a Support and None
        The pairs: ``rows``, ``cols`` index arrays, or a :class:`globalmatch.Support` as
        ``rows`` (then ``cols`` is left out).
        The support pairs.
    metric : {"euclidean", "sqeuclidean", "cosine", "hamming"}, default "euclidean"
    chunk_size : int, default 65536
        Pairs evaluated at once.

    Returns
    -------
    values : (m,) float64 ndarray

    Raises
    ------
    ValueError
        For a zero descriptor with ``metric="cosine"`` (no direction), or mismatched widths.

    Examples
    --------
    >>> import numpy as np
    >>> a = np.array([[0b1111_0000]], dtype=np.uint8); b = np.array([[0b1010_0000]], dtype=np.uint8)
    >>> descriptor_distance(a, b, [0], [0], metric="hamming").tolist()
    [2.0]
    >>> descriptor_distance([[3.0, 4.0]], [[0.0, 0.0]], [0], [0]).tolist()
    [5.0]
    """
    if metric not in ("euclidean", "sqeuclidean", "cosine", "hamming"):
        raise ValueError(
            "`metric` must be one of 'euclidean', 'sqeuclidean', 'cosine', 'hamming', "
            f"got {metric!r}"
        )
    if metric == "hamming":
        a = np.asarray(descriptors1)
        b = np.asarray(descriptors2)
        for arr, name in ((a, "descriptors1"), (b, "descriptors2")):
            if arr.dtype != np.uint8:
                raise TypeError(
                    f"`{name}` must be packed binary descriptors (dtype uint8) for "
                    f"metric='hamming', got dtype {arr.dtype}"
                )
            if arr.ndim != 2:
                raise ValueError(f"`{name}` must be 2-D (one row per point), got shape {arr.shape}")
    else:
        a = _as_matrix(descriptors1, "descriptors1")
        b = _as_matrix(descriptors2, "descriptors2")
        for arr, name in ((a, "descriptors1"), (b, "descriptors2")):
            if not np.all(np.isfinite(arr)):
                raise ValueError(f"`{name}` must be finite (no NaN or inf)")
    if a.shape[1] != b.shape[1]:
        raise ValueError(
            "`descriptors1` and `descriptors2` must have the same number of columns, "
            f"got {a.shape[1]} and {b.shape[1]}"
        )
    r, c = _as_pairs(rows, cols, a.shape[0], b.shape[0], "descriptors1", "descriptors2")
    chunk = _check_chunk(chunk_size)
    if metric == "cosine":
        na = np.linalg.norm(a, axis=1)
        nb = np.linalg.norm(b, axis=1)
        for nrm, name in ((na, "descriptors1"), (nb, "descriptors2")):
            if np.any(nrm == 0):
                raise ValueError(
                    f"`{name}` has a zero row (index {int(np.argmin(nrm))}); "
                    "metric='cosine' needs nonzero descriptors"
                )
        a = a / na[:, None]
        b = b / nb[:, None]
    out = np.empty(r.size, dtype=np.float64)
    for s in range(0, r.size, chunk):
        e = min(s + chunk, r.size)
        if metric == "hamming":
            out[s:e] = _POPCOUNT[np.bitwise_xor(a[r[s:e]], b[c[s:e]])].sum(axis=1)
        elif metric == "cosine":
            out[s:e] = 1.0 - np.einsum("ij,ij->i", a[r[s:e]], b[c[s:e]])
        else:
            diff = a[r[s:e]] - b[c[s:e]]
            np.einsum("ij,ij->i", diff, diff, out=out[s:e])
            if metric == "euclidean":
                np.sqrt(out[s:e], out=out[s:e])
    return out
