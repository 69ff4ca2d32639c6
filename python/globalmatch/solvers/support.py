"""The support of a correspondence problem: which pairs ``(i, j)`` are allowed at all.

:class:`Support` is the one value type for it: the support builders of
:mod:`globalmatch.images.support` return it, and every solver takes it (``support=``).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from globalmatch import _validation as _v

__all__ = ["Support"]


def _frozen(arr: NDArray[np.int64]) -> NDArray[np.int64]:
    arr.flags.writeable = False
    return arr


class Support:
    r"""A set :math:`S \subseteq \{0..n_1-1\} \times \{0..n_2-1\}` of allowed pairs.

    Variables outside the support do not exist (Maciel & Costeira 2003, Sec. 2.8): a pair is
    allowed because it is in the support, never because its cost is finite. The pairs are
    stored sorted by row, then column, without duplicates, as read-only int64 arrays; a support
    is never a dense ``n1 x n2`` mask.

    Parameters
    ----------
    shape : (int, int)
        ``(n1, n2)``.
    rows, cols : array_like of int, shape (m,)
        The pairs ``(rows[e], cols[e])``, in any order; duplicates are merged.

    Attributes
    ----------
    shape : (int, int)
    rows, cols : ndarray of int64, shape (m,)
        Sorted by ``rows`` then ``cols``, unique, read-only.

    Raises
    ------
    TypeError, ValueError
        Indices that are not integers, of different lengths, or out of range for ``shape``.

    Notes
    -----
    Set operations (:meth:`union`, :meth:`intersection`, :meth:`difference`, and ``|``,
    ``&``, ``-``) encode a pair as ``rows * n2 + cols``: :math:`O(m \log m)`, never dense.

    Examples
    --------
    >>> import globalmatch as gm
    >>> s = gm.Support((2, 3), rows=[1, 0, 0], cols=[0, 2, 2])
    >>> s
    Support(shape=(2, 3), nnz=2)
    >>> s.pairs.tolist()
    [[0, 2], [1, 0]]
    >>> (s | gm.Support((2, 3), [1], [1])).pairs.tolist()
    [[0, 2], [1, 0], [1, 1]]
    """

    __slots__ = ("_cols", "_rows", "_shape")
    _shape: tuple[int, int]
    _rows: NDArray[np.int64]
    _cols: NDArray[np.int64]

    def __init__(self, shape: Any, rows: ArrayLike, cols: ArrayLike) -> None:
        n_shape = _v.as_shape(shape, "shape")
        r, c = _v.check_pairs(rows, cols, n_shape, "rows", "cols")
        if n_shape[0] * n_shape[1] > np.iinfo(np.int64).max:
            raise ValueError(f"`shape` must have n1 * n2 < 2**63 to encode pairs, got {n_shape}")
        keys = np.unique(r * max(n_shape[1], 1) + c)
        self._set(n_shape, *_decode(keys, n_shape[1]))

    def _set(self, shape: tuple[int, int], rows: NDArray[np.int64], cols: NDArray[np.int64]):
        object.__setattr__(self, "_shape", shape)
        object.__setattr__(self, "_rows", _frozen(rows))
        object.__setattr__(self, "_cols", _frozen(cols))

    @classmethod
    def _sorted(
        cls, shape: tuple[int, int], rows: NDArray[np.int64], cols: NDArray[np.int64]
    ) -> Support:
        """A support from pairs the caller guarantees in range, sorted and unique (no check)."""
        out = cls.__new__(cls)
        out._set(shape, np.array(rows, dtype=np.int64), np.array(cols, dtype=np.int64))
        return out

    def __setattr__(self, name: str, value: Any) -> None:
        raise AttributeError("Support is immutable")

    @property
    def shape(self) -> tuple[int, int]:
        """``(n1, n2)``."""
        return self._shape

    @property
    def rows(self) -> NDArray[np.int64]:
        """Row index of each pair, non-decreasing (read-only int64)."""
        return self._rows

    @property
    def cols(self) -> NDArray[np.int64]:
        """Column index of each pair, increasing within a row (read-only int64)."""
        return self._cols

    @property
    def nnz(self) -> int:
        """Number of pairs ``m``."""
        return int(self._rows.shape[0])

    @property
    def pairs(self) -> NDArray[np.int64]:
        """The pairs as an ``(m, 2)`` int64 array of ``(row, col)``."""
        return np.column_stack((self._rows, self._cols)).astype(np.int64, copy=False)

    @classmethod
    def full(cls, shape: Any) -> Support:
        """Every pair of ``shape``, in row-major order."""
        n1, n2 = _v.as_shape(shape, "shape")
        rows = np.repeat(np.arange(n1, dtype=np.int64), n2)
        cols = np.tile(np.arange(n2, dtype=np.int64), n1)
        return cls._sorted((n1, n2), rows, cols)

    @classmethod
    def from_mask(cls, mask: ArrayLike) -> Support:
        """The True cells of a boolean ``(n1, n2)`` array."""
        arr = np.asarray(mask)
        if arr.ndim != 2:
            raise ValueError(f"`mask` must be 2-D, got shape {arr.shape}")
        m = _v.as_support_mask(arr, arr.shape, "mask")
        r, c = np.nonzero(m)
        shape = (int(m.shape[0]), int(m.shape[1]))
        return cls._sorted(shape, r.astype(np.int64), c.astype(np.int64))

    def to_mask(self) -> NDArray[np.bool_]:
        """The support as a dense boolean ``(n1, n2)`` array (for small problems and plots)."""
        mask = np.zeros(self._shape, dtype=bool)
        mask[self._rows, self._cols] = True
        return mask

    def _keys(self) -> NDArray[np.int64]:
        return self._rows * max(self._shape[1], 1) + self._cols

    def _other_keys(self, others: tuple[Support, ...], op: str) -> list[NDArray[np.int64]]:
        for k, other in enumerate(others):
            if not isinstance(other, Support):
                raise TypeError(
                    f"`{op}` takes Support arguments, got {type(other).__name__} at position {k}"
                )
            if other.shape != self._shape:
                raise ValueError(
                    f"`{op}` needs supports of one shape, got {self._shape} and {other.shape}"
                )
        return [o._keys() for o in others]

    def _from_keys(self, keys: NDArray[np.int64]) -> Support:
        return Support._sorted(self._shape, *_decode(keys, self._shape[1]))

    def union(self, *others: Support) -> Support:
        r""":math:`S \cup S_1 \cup \dots`: the pairs in any of the supports."""
        keys = self._other_keys(others, "union")
        return self._from_keys(np.unique(np.concatenate([self._keys(), *keys])))

    def intersection(self, *others: Support) -> Support:
        r""":math:`S \cap S_1 \cap \dots`: the pairs in every support."""
        out = self._keys()
        for k in self._other_keys(others, "intersection"):
            out = np.intersect1d(out, k, assume_unique=True)
        return self._from_keys(out)

    def difference(self, *others: Support) -> Support:
        r""":math:`S \setminus (S_1 \cup \dots)`: the pairs of this support in no other."""
        out = self._keys()
        for k in self._other_keys(others, "difference"):
            out = np.setdiff1d(out, k, assume_unique=True)
        return self._from_keys(out)

    def __or__(self, other: Support) -> Support:
        return self.union(other)

    def __and__(self, other: Support) -> Support:
        return self.intersection(other)

    def __sub__(self, other: Support) -> Support:
        return self.difference(other)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Support):
            return NotImplemented
        return (
            self._shape == other._shape
            and np.array_equal(self._rows, other._rows)
            and np.array_equal(self._cols, other._cols)
        )

    __hash__ = None  # type: ignore[assignment]

    def __repr__(self) -> str:
        return f"Support(shape={self._shape}, nnz={self.nnz})"

    def __reduce__(self) -> tuple[Any, ...]:
        return (Support, (self._shape, np.array(self._rows), np.array(self._cols)))


def _decode(keys: NDArray[np.int64], n2: int) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    n2 = max(n2, 1)
    return (keys // n2).astype(np.int64), (keys % n2).astype(np.int64)


def as_support(
    support: object, shape: tuple[int, int], name: str = "support"
) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """A support ``(rows, cols)``: a :class:`~globalmatch.Support` of this shape, or a pair of
    index arrays checked by :func:`check_pairs` (order and duplicates not checked)."""
    if isinstance(support, Support):
        if support.shape != tuple(shape):
            raise ValueError(f"`{name}` must have shape {tuple(shape)}, got {support.shape}")
        return support.rows, support.cols
    if isinstance(support, np.ndarray) or not isinstance(support, (tuple, list)):
        raise TypeError(
            f"`{name}` must be a Support or a pair (rows, cols) of index arrays, got "
            f"{_v._type_name(support)}"
        )
    if len(support) != 2:
        raise ValueError(f"`{name}` must be a pair (rows, cols), got {len(support)} entries")
    return _v.check_pairs(support[0], support[1], shape, f"{name} rows", f"{name} cols")


def as_support_type(support: object, shape: tuple[int, int], name: str = "support") -> Any:
    """``support`` as a :class:`~globalmatch.Support` of ``shape`` (from a Support or a pair
    ``(rows, cols)`` in any order; duplicates merged)."""
    if isinstance(support, Support):
        as_support(support, shape, name)
        return support
    rows, cols = as_support(support, shape, name)
    return Support(shape, rows, cols)
