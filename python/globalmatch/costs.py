"""Costs evaluated on a support only (never on all ``n1 x n2`` pairs).

Each function takes per-point data of both views and a support ``(rows, cols)`` (see
:mod:`globalmatch.support`) and returns the ``values`` array of a :class:`globalmatch.SparseCost`
with the same pattern.
"""

from __future__ import annotations

import numpy as np

__all__ = ["patch_correlation"]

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


def patch_correlation(
    patches1, patches2, rows, cols, *, chunk_size: int = _DEFAULT_CHUNK
) -> np.ndarray:
    r"""Correlation of patch pairs on a support: ``values[t] = <x_{rows[t]}, y_{cols[t]}>``.

    With the patches of :func:`globalmatch.features.extract_patches` (zero mean, unit norm) this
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
    rows, cols : (m,) array_like of integers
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
    r = _as_index(rows, "rows", x.shape[0], "patches1")
    c = _as_index(cols, "cols", y.shape[0], "patches2")
    if r.shape != c.shape:
        raise ValueError(f"`rows` and `cols` must have the same length, got {r.size} and {c.size}")
    if isinstance(chunk_size, (bool, np.bool_)) or not isinstance(chunk_size, (int, np.integer)):
        raise TypeError(f"`chunk_size` must be an int, got {type(chunk_size).__name__}")
    if chunk_size < 1:
        raise ValueError(f"`chunk_size` must be >= 1, got {chunk_size}")

    out = np.empty(r.size, dtype=np.float64)
    for s in range(0, r.size, int(chunk_size)):
        e = min(s + int(chunk_size), r.size)
        np.einsum("ij,ij->i", x[r[s:e]], y[c[s:e]], out=out[s:e])
    return out
