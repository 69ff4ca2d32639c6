"""Input validation shared by the public functions (the one place where arguments are checked).

Every check names the argument and says what was expected and what came, for instance
"`cost` must be 2-D, got shape (3,)". Wrong types raise :class:`TypeError`, wrong values or shapes
:class:`ValueError`. Converters return the input itself when it already has the right dtype and
layout (no copy), and never modify it. The Rust core re-checks index ranges, duplicates and
feasibility; it is the single authority on those.
"""

from __future__ import annotations

import operator
import sys
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "CONSTRAINTS",
    "Constraint",
    "as_dense_cost",
    "as_index_array",
    "as_points",
    "as_shape",
    "as_support_mask",
    "as_value_array",
    "check_bool",
    "check_constraint",
    "check_k",
    "check_rows_fit",
    "is_scipy_sparse",
    "scipy_sparse_arrays",
]

Constraint = Literal["k", "rows", "free"]
CONSTRAINTS: tuple[str, ...] = ("k", "rows", "free")

# dtype kinds accepted as real numbers: signed and unsigned integers, floats.
_REAL_KINDS = "iuf"
_INT_KINDS = "iu"
_INT64_MAX = np.iinfo(np.int64).max


def _describe_dtype(dtype: np.dtype[Any]) -> str:
    if dtype.kind == "b":
        return "bool"
    if dtype.kind == "c":
        return f"complex ({dtype})"
    if dtype.kind in "US":
        return f"string ({dtype})"
    return str(dtype)


def _type_name(value: object) -> str:
    return type(value).__name__


def _as_array(value: object, name: str) -> NDArray[Any]:
    """``np.asarray`` whose failures (ragged nesting, odd objects) name the argument."""
    try:
        return np.asarray(value)
    except (ValueError, TypeError) as exc:
        raise ValueError(
            f"`{name}` must be a rectangular array_like, got a {_type_name(value)} that numpy "
            f"cannot convert ({exc})"
        ) from None


# --------------------------------------------------------------------------------------------
# options


def check_constraint(constraint: object) -> Constraint:
    """Return ``constraint`` if it is one of ``"k"``, ``"rows"``, ``"free"``."""
    if not isinstance(constraint, str) or constraint not in CONSTRAINTS:
        choices = ", ".join(repr(c) for c in CONSTRAINTS)
        raise ValueError(f"`constraint` must be one of {choices}, got {constraint!r}")
    return constraint  # type: ignore[return-value]


def check_bool(value: object, name: str) -> bool:
    """Return ``value`` as a Python bool; only ``bool`` and ``numpy.bool_`` are accepted."""
    if not isinstance(value, (bool, np.bool_)):
        raise TypeError(f"`{name}` must be a bool, got {_type_name(value)}")
    return bool(value)


def _as_int(value: object, name: str, expected: str) -> int:
    if isinstance(value, (bool, np.bool_)):
        raise TypeError(f"`{name}` must be {expected}, got bool")
    try:
        return operator.index(value)  # type: ignore[arg-type]
    except TypeError:
        raise TypeError(f"`{name}` must be {expected}, got {_type_name(value)}") from None


def check_int(value: object, name: str, minimum: int | None = None) -> int:
    """Return ``value`` as a Python int (bools refused), at least ``minimum`` when given."""
    out = _as_int(value, name, "an int")
    if minimum is not None and out < minimum:
        raise ValueError(f"`{name}` must be >= {minimum}, got {out}")
    return out


def check_k(k: object, constraint: str, shape: tuple[int, int]) -> int | None:
    """Return ``k`` as an int (or None) after checking it against ``constraint`` and ``shape``."""
    if k is None:
        return None
    k_int = _as_int(k, "k", "an int or None")
    if constraint != "k":
        raise ValueError(
            f"`k` is only used with constraint='k', got k={k_int} with constraint={constraint!r}"
        )
    k_max = min(shape)
    if not 0 <= k_int <= k_max:
        raise ValueError(
            f"`k` must satisfy 0 <= k <= min(n_rows, n_cols) = {k_max} for a cost of shape "
            f"{shape}, got {k_int}"
        )
    return k_int


def check_rows_fit(constraint: str, shape: tuple[int, int]) -> None:
    """``constraint="rows"`` matches every row, so it needs ``n_rows <= n_cols``."""
    if constraint == "rows" and shape[0] > shape[1]:
        raise ValueError(
            "constraint='rows' matches every row, so `cost` must have n_rows <= n_cols, "
            f"got shape {shape}"
        )


# --------------------------------------------------------------------------------------------
# arrays


def as_shape(shape: object, name: str = "shape") -> tuple[int, int]:
    """Return ``shape`` as a pair of non-negative Python ints."""
    if isinstance(shape, np.ndarray):
        if shape.ndim != 1 or shape.dtype.kind not in _INT_KINDS:
            raise TypeError(
                f"`{name}` must be a pair of ints, got an array of dtype "
                f"{_describe_dtype(shape.dtype)} and shape {shape.shape}"
            )
        shape = shape.tolist()
    if isinstance(shape, (str, bytes)) or not hasattr(shape, "__len__"):
        raise TypeError(f"`{name}` must be a pair of ints, got {_type_name(shape)}")
    items = list(shape)  # type: ignore[call-overload]
    if len(items) != 2:
        raise ValueError(f"`{name}` must be a pair (n_rows, n_cols), got {len(items)} entries")
    n_rows, n_cols = (_as_int(x, name, "a pair of ints") for x in items)
    if n_rows < 0 or n_cols < 0:
        raise ValueError(f"`{name}` must be non-negative, got {(n_rows, n_cols)}")
    if max(n_rows, n_cols) > _INT64_MAX:
        raise ValueError(
            f"`{name}` entries must fit in int64 (at most 2**63 - 1), got {(n_rows, n_cols)}"
        )
    return (n_rows, n_cols)


def as_dense_cost(cost: object, name: str = "cost") -> NDArray[np.float64]:
    """Return a dense cost as a C-contiguous float64 matrix (the input itself if it is one)."""
    arr = _as_array(cost, name)
    if arr.dtype.kind not in _REAL_KINDS:
        raise TypeError(
            f"`{name}` must hold real numbers (integer or float), got dtype "
            f"{_describe_dtype(arr.dtype)}"
        )
    if arr.ndim != 2:
        raise ValueError(f"`{name}` must be 2-D, got shape {arr.shape}")
    return np.ascontiguousarray(arr, dtype=np.float64)


def as_support_mask(
    support: object, shape: tuple[int, int], name: str = "support"
) -> NDArray[np.bool_]:
    """Return a dense boolean support of the given shape as a C-contiguous bool matrix."""
    arr = _as_array(support, name)
    if arr.dtype.kind != "b":
        raise TypeError(
            f"`{name}` must be a boolean array (True = pair allowed), got dtype "
            f"{_describe_dtype(arr.dtype)}"
        )
    if arr.shape != tuple(shape):
        raise ValueError(f"`{name}` must have the shape of `cost` {tuple(shape)}, got {arr.shape}")
    return np.ascontiguousarray(arr, dtype=np.bool_)


def as_index_array(values: object, name: str) -> NDArray[np.int64]:
    """Return a 1-D integer array as C-contiguous int64 (the input itself if it is one).

    An empty sequence of any numeric dtype is accepted (``[]`` becomes float64 in numpy).
    """
    arr = _as_array(values, name)
    if arr.ndim != 1:
        raise ValueError(f"`{name}` must be 1-D, got shape {arr.shape}")
    if arr.dtype.kind not in _INT_KINDS and not (arr.size == 0 and arr.dtype.kind == "f"):
        raise TypeError(f"`{name}` must hold integers, got dtype {_describe_dtype(arr.dtype)}")
    if arr.dtype.kind == "u" and arr.dtype.itemsize >= 8 and arr.size and arr.max() > _INT64_MAX:
        raise ValueError(f"`{name}` must fit in int64, got {int(arr.max())}")
    return np.ascontiguousarray(arr, dtype=np.int64)


def as_value_array(values: object, name: str) -> NDArray[np.float64]:
    """Return a 1-D array of real numbers as C-contiguous float64 (the input itself if it is one)."""
    arr = _as_array(values, name)
    if arr.ndim != 1:
        raise ValueError(f"`{name}` must be 1-D, got shape {arr.shape}")
    if arr.dtype.kind not in _REAL_KINDS:
        raise TypeError(
            f"`{name}` must hold real numbers (integer or float), got dtype "
            f"{_describe_dtype(arr.dtype)}"
        )
    return np.ascontiguousarray(arr, dtype=np.float64)


# --------------------------------------------------------------------------------------------
# scipy.sparse


def is_scipy_sparse(value: object) -> bool:
    """True for any scipy.sparse matrix or array (without importing scipy when it is unused)."""
    sparse = sys.modules.get("scipy.sparse")
    # An object of a scipy.sparse class cannot exist unless scipy.sparse has been imported.
    return sparse is not None and bool(sparse.issparse(value))


def scipy_sparse_arrays(
    matrix: Any, name: str = "cost"
) -> tuple[tuple[int, int], NDArray[np.int64], NDArray[np.int64], NDArray[np.float64]]:
    """Return ``shape, rows, cols, values`` of the stored entries of a 2-D scipy.sparse input.

    Every stored entry counts, explicit zeros included; duplicated entries are kept (not summed)
    so that the solver can report them. Formats other than COO go through ``tocoo()``, which
    neither sums nor drops entries (except DIA, which only stores a band and drops its zeros).
    """
    shape = tuple(int(s) for s in matrix.shape)
    if len(shape) != 2:
        raise ValueError(f"`{name}` must be 2-D, got shape {shape}")
    if matrix.dtype.kind not in _REAL_KINDS:
        raise TypeError(
            f"`{name}` must hold real numbers (integer or float), got dtype "
            f"{_describe_dtype(matrix.dtype)}"
        )
    coo = matrix if matrix.format == "coo" else matrix.tocoo(copy=False)
    rows = np.ascontiguousarray(coo.row, dtype=np.int64)
    cols = np.ascontiguousarray(coo.col, dtype=np.int64)
    values = np.ascontiguousarray(coo.data, dtype=np.float64)
    return (shape[0], shape[1]), rows, cols, values


def as_points(points: object, name: str, dim: int | None = 2) -> NDArray[np.float64]:
    """``points`` as a finite float64 (N, dim) array, one point per row (no copy when it is one).

    ``dim=2`` (the default) means image points ``(x, y)``; ``dim=None`` accepts any dimension.
    """
    arr = np.asarray(points)
    if arr.dtype == bool or not (
        np.issubdtype(arr.dtype, np.integer) or np.issubdtype(arr.dtype, np.floating)
    ):
        raise TypeError(f"`{name}` must hold real numbers, got dtype {arr.dtype}")
    if dim == 2 and (arr.ndim != 2 or arr.shape[1] != 2):
        raise ValueError(f"`{name}` must have shape (N, 2) with (x, y) rows, got shape {arr.shape}")
    if dim is None and (arr.ndim != 2 or arr.shape[1] < 1):
        raise ValueError(
            f"`{name}` must have shape (N, d), one point per row, got shape {arr.shape}"
        )
    if dim is not None and dim != 2 and (arr.ndim != 2 or arr.shape[1] != dim):
        raise ValueError(f"`{name}` must have shape (N, {dim}), got shape {arr.shape}")
    arr = arr.astype(np.float64, copy=False)
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"`{name}` must be finite (no NaN or inf)")
    return arr


# --------------------------------------------------------------------------------------------
# sequences, factorization and point-cloud files (globalmatch.images.sequence, globalmatch.io)

__all__ += [
    "as_colors",
    "as_file_path",
    "as_frame_counts",
    "as_match_pair",
    "as_real_matrix",
    "as_rng",
    "as_track_matrix",
    "check_choice",
    "check_finite_float",
    "check_positive_float",
]


def check_finite_float(value: object, name: str) -> float:
    """Return ``value`` as a finite float (bools and non-numbers refused)."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.number)):
        raise TypeError(f"`{name}` must be a real number, got {_type_name(value)}")
    out = float(value)  # type: ignore[arg-type]
    if not np.isfinite(out):
        raise ValueError(f"`{name}` must be finite, got {out!r}")
    return out


def check_positive_float(value: object, name: str) -> float:
    """Return ``value`` as a finite float > 0 (bools and non-numbers refused)."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.number)):
        raise TypeError(f"`{name}` must be a positive number, got {_type_name(value)}")
    out = float(value)  # type: ignore[arg-type]
    if not (np.isfinite(out) and out > 0):
        raise ValueError(f"`{name}` must be a finite number > 0, got {out!r}")
    return out


def check_choice(value: object, name: str, choices: tuple[str, ...]) -> str:
    """Return ``value`` if it is one of the strings ``choices``."""
    if not isinstance(value, str) or value not in choices:
        listed = ", ".join(repr(c) for c in choices)
        raise ValueError(f"`{name}` must be one of {listed}, got {value!r}")
    return value


def as_rng(rng: object, name: str = "rng") -> np.random.Generator:
    """A Generator from ``rng``: None (a fixed seed, 0, so results are reproducible), an int
    seed, a SeedSequence or a Generator (used as is)."""
    if rng is None:
        return np.random.default_rng(0)
    if isinstance(rng, (bool, np.bool_)) or not isinstance(
        rng, (int, np.integer, np.random.SeedSequence, np.random.Generator)
    ):
        raise TypeError(
            f"`{name}` must be None, an int seed or a numpy Generator, got {_type_name(rng)}"
        )
    if isinstance(rng, (int, np.integer)) and rng < 0:
        raise ValueError(f"`{name}` seed must be non-negative, got {int(rng)}")
    return np.random.default_rng(rng)


def as_frame_counts(n_points: object, name: str = "n_points") -> tuple[int, ...]:
    """``n_points`` (one feature count per frame, at least one frame) as a tuple of ints >= 0."""
    if isinstance(n_points, (str, bytes)) or not hasattr(n_points, "__len__"):
        raise TypeError(
            f"`{name}` must be a sequence of ints (features per frame), got {_type_name(n_points)}"
        )
    items = list(n_points)  # type: ignore[call-overload]
    if not items:
        raise ValueError(f"`{name}` must list at least one frame, got an empty sequence")
    counts = tuple(_as_int(n, f"{name}[{f}]", "an int") for f, n in enumerate(items))
    for f, n in enumerate(counts):
        if n < 0:
            raise ValueError(f"`{name}[{f}]` must be >= 0, got {n}")
    return counts


def as_match_pair(
    match: object, shape: tuple[int, int], name: str
) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """``match`` = ``(rows, cols)`` (or an object with ``row_ind``/``col_ind``, such as an
    :class:`~globalmatch.AssignmentResult`) as two int64 arrays of one-to-one pairs within
    ``shape = (n_from, n_to)``."""
    if hasattr(match, "row_ind") and hasattr(match, "col_ind"):
        pair: list[object] = [match.row_ind, match.col_ind]  # type: ignore[attr-defined]
    elif isinstance(match, (str, bytes)) or not hasattr(match, "__len__"):
        raise TypeError(f"`{name}` must be a pair (rows, cols), got {_type_name(match)}")
    else:
        pair = list(match)  # type: ignore[call-overload]
        if len(pair) != 2:
            raise ValueError(f"`{name}` must be a pair (rows, cols), got {len(pair)} entries")
    rows = as_index_array(pair[0], f"{name} rows")
    cols = as_index_array(pair[1], f"{name} cols")
    if rows.shape != cols.shape:
        raise ValueError(
            f"`{name}` rows and cols must have equal lengths, got {len(rows)} and {len(cols)}"
        )
    for idx, n, what in ((rows, shape[0], "rows"), (cols, shape[1], "cols")):
        if idx.size and (idx.min() < 0 or idx.max() >= n):
            bad = int(idx[(idx < 0) | (idx >= n)][0])
            raise ValueError(
                f"`{name}` {what} must lie in [0, {n}) (the frame's number of features), got {bad}"
            )
        uniq, counts = np.unique(idx, return_counts=True)
        if uniq.size != idx.size:
            dup = int(uniq[counts > 1][0])
            raise ValueError(
                f"`{name}` must be one-to-one, but {what} index {dup} is matched more than once"
            )
    return rows, cols


def as_real_matrix(value: object, name: str) -> NDArray[np.float64]:
    """``value`` as a finite, C-contiguous float64 2-D array (no copy when it already is one)."""
    arr = as_dense_cost(value, name)
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"`{name}` must be finite (no NaN or inf), got {arr.shape} with some")
    return arr


def as_track_matrix(
    W: object, name: str = "W", *, min_frames: int = 1, min_points: int = 1
) -> NDArray[np.float64]:
    """A finite (2F, P) track matrix ``[U; V]`` with ``F >= min_frames``, ``P >= min_points``."""
    arr = as_real_matrix(W, name)
    n_rows, n_cols = arr.shape
    if n_rows % 2:
        raise ValueError(
            f"`{name}` must have an even number of rows 2F (u of every frame, then v), "
            f"got shape {arr.shape}"
        )
    if n_rows // 2 < min_frames:
        raise ValueError(
            f"`{name}` must hold at least {min_frames} frames ({2 * min_frames} rows), "
            f"got shape {arr.shape}"
        )
    if n_cols < min_points:
        raise ValueError(
            f"`{name}` must hold at least {min_points} points (columns), got shape {arr.shape}"
        )
    return arr


def as_file_path(path: object, name: str = "path") -> str:
    """``path`` (str or os.PathLike) as a str."""
    import os

    if isinstance(path, (bytes, bytearray)) or not isinstance(path, (str, os.PathLike)):
        raise TypeError(f"`{name}` must be a str or os.PathLike, got {_type_name(path)}")
    return os.fspath(path)  # type: ignore[return-value]


def as_colors(colors: object, n: int, name: str = "colors") -> NDArray[np.uint8]:
    """RGB ``colors`` of ``n`` points as an (n, 3) uint8 array; integer values in [0, 255]."""
    arr = _as_array(colors, name)
    if arr.dtype.kind not in _INT_KINDS:
        raise TypeError(
            f"`{name}` must hold integers in [0, 255] (uint8 RGB), got dtype "
            f"{_describe_dtype(arr.dtype)}; scale float colours with (255 * c).round()"
        )
    if arr.shape != (n, 3):
        raise ValueError(
            f"`{name}` must have shape ({n}, 3), one RGB row per point, got {arr.shape}"
        )
    if arr.size and (arr.min() < 0 or arr.max() > 255):
        raise ValueError(
            f"`{name}` must lie in [0, 255], got values in [{int(arr.min())}, {int(arr.max())}]"
        )
    return np.ascontiguousarray(arr, dtype=np.uint8)


# --------------------------------------------------------------------------------------------
# supports and epipolar geometry (globalmatch.images.support)

__all__ += [
    "as_camera",
    "as_fundamental",
    "as_matrix",
    "as_nonnegative",
    "check_pairs",
    "check_positive_int",
    "check_unique_pairs",
]


def as_matrix(value: object, name: str, shape: tuple[int, int]) -> NDArray[np.float64]:
    """``value`` as a finite float64 matrix of exactly ``shape`` (no copy when it is one)."""
    arr = _as_array(value, name)
    if arr.dtype.kind not in _REAL_KINDS:
        raise TypeError(
            f"`{name}` must hold real numbers (integer or float), got dtype "
            f"{_describe_dtype(arr.dtype)}"
        )
    if arr.shape != tuple(shape):
        raise ValueError(f"`{name}` must have shape {tuple(shape)}, got shape {arr.shape}")
    arr = arr.astype(np.float64, copy=False)
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"`{name}` must be finite (no NaN or inf)")
    return arr


def as_fundamental(value: object, name: str = "fundamental") -> NDArray[np.float64]:
    """A fundamental matrix: finite real (3, 3), not all zero. Its rank is not checked."""
    arr = as_matrix(value, name, (3, 3))
    if not np.any(arr):
        raise ValueError(f"`{name}` must not be all zero (a fundamental matrix has rank 2)")
    return arr


def as_camera(value: object, name: str) -> NDArray[np.float64]:
    """A camera projection matrix: finite real (3, 4) of rank 3 (it has a centre)."""
    arr = as_matrix(value, name, (3, 4))
    s = np.linalg.svd(arr, compute_uv=False)
    if not s[2] > 1e-12 * s[0]:
        raise ValueError(
            f"`{name}` must have rank 3 (a camera with a centre), got singular values "
            f"{np.array2string(s, precision=3)}"
        )
    return arr


def as_nonnegative(value: object, name: str) -> float:
    """A finite real number ``>= 0`` as a Python float (bool is rejected; 0-d arrays accepted)."""
    if isinstance(value, np.ndarray) and value.ndim == 0:
        value = value[()]
    return check_positive(value, name, allow_zero=True)


def check_positive_int(value: object, name: str) -> int:
    """``value`` as a Python int ``>= 1`` (bool is rejected)."""
    return check_int(value, name, 1)


def check_pairs(
    rows: object, cols: object, shape: tuple[int, int], rows_name: str, cols_name: str
) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """Index pairs: ``rows``, ``cols`` as int64 1-D arrays of equal length inside ``shape``.

    Order and duplicates are not checked (the callers that need sorted unique pairs make them).
    """
    r = as_index_array(rows, rows_name)
    c = as_index_array(cols, cols_name)
    if len(r) != len(c):
        raise ValueError(
            f"`{rows_name}` and `{cols_name}` must have the same length, got {len(r)} and {len(c)}"
        )
    for label, idx, bound in ((rows_name, r, shape[0]), (cols_name, c, shape[1])):
        if idx.size and (idx.min() < 0 or idx.max() >= bound):
            bad = int(idx.min()) if idx.min() < 0 else int(idx.max())
            raise ValueError(
                f"`{label}` must lie in [0, {bound}) for shape {tuple(shape)}, got {bad}"
            )
    return r, c


def check_unique_pairs(
    rows: NDArray[np.int64], cols: NDArray[np.int64], n_cols: int, label: str
) -> None:
    """Refuse a pair that appears twice; ``label`` names the argument(s) in the message."""
    keys = rows * max(n_cols, 1) + cols
    if np.unique(keys).size != keys.size:
        order = np.argsort(keys, kind="stable")
        dup = order[np.flatnonzero(np.diff(keys[order]) == 0)[0]]
        raise ValueError(
            f"{label} must be unique pairs, got ({int(rows[dup])}, {int(cols[dup])}) more than once"
        )


# --------------------------------------------------------------------------------------------
# batch solving and registration (globalmatch.solvers.batch, globalmatch.registration)

__all__ += [
    "as_batch_values",
    "as_point_set",
    "check_count",
    "check_fraction",
    "check_n_threads",
    "check_positive",
    "check_same_dim",
]


def check_n_threads(n_threads: object) -> int | None:
    """Return ``n_threads`` as a positive int, or None (one thread per CPU)."""
    if n_threads is None:
        return None
    value = _as_int(n_threads, "n_threads", "a positive int or None")
    if value < 1:
        raise ValueError(f"`n_threads` must be >= 1 or None, got {value}")
    return value


def as_batch_values(values: object, m: int, name: str = "costs") -> NDArray[np.float64]:
    """Return a batch of cost vectors as a C-contiguous float64 (B, m) array."""
    arr = _as_array(values, name)
    if arr.dtype.kind not in _REAL_KINDS:
        raise TypeError(
            f"`{name}` must hold real numbers (integer or float), got dtype "
            f"{_describe_dtype(arr.dtype)}"
        )
    if arr.ndim != 2 or arr.shape[1] != m:
        raise ValueError(
            f"`{name}` must have shape (n_problems, {m}) (one value per support pair), "
            f"got shape {arr.shape}"
        )
    return np.ascontiguousarray(arr, dtype=np.float64)


def as_point_set(points: object, name: str, dim: int | None = None) -> NDArray[np.float64]:
    """``points`` as a finite float64 (N, d) array, N >= 1 (d = ``dim`` when given)."""
    arr = _as_array(points, name)
    if arr.dtype.kind not in _REAL_KINDS:
        raise TypeError(
            f"`{name}` must hold real numbers (integer or float), got dtype "
            f"{_describe_dtype(arr.dtype)}"
        )
    if arr.ndim != 2 or (dim is not None and arr.shape[1] != dim):
        want = f"(N, {dim})" if dim is not None else "(N, d)"
        raise ValueError(f"`{name}` must have shape {want} with one point per row, got {arr.shape}")
    if arr.shape[0] == 0:
        raise ValueError(f"`{name}` must hold at least one point, got shape {arr.shape}")
    arr = np.ascontiguousarray(arr, dtype=np.float64)
    if not np.all(np.isfinite(arr)):
        bad = int(np.flatnonzero(~np.all(np.isfinite(arr), axis=1))[0])
        raise ValueError(
            f"`{name}` must be finite (no NaN or inf), got {arr[bad].tolist()} at row {bad}"
        )
    return arr


def check_same_dim(a: NDArray[Any], b: NDArray[Any], name_a: str, name_b: str) -> None:
    """Two point sets must live in the same dimension."""
    if a.shape[1] != b.shape[1]:
        raise ValueError(
            f"`{name_a}` and `{name_b}` must have the same dimension, got {a.shape[1]} and "
            f"{b.shape[1]}"
        )


def check_positive(value: object, name: str, *, allow_zero: bool = False) -> float:
    """A finite real number > 0 (>= 0 with ``allow_zero``)."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(
        value, (int, float, np.integer, np.floating)
    ):
        raise TypeError(f"`{name}` must be a real number, got {_type_name(value)}")
    out = float(value)
    if not np.isfinite(out) or out < 0 or (out == 0 and not allow_zero):
        bound = ">= 0" if allow_zero else "> 0"
        raise ValueError(f"`{name}` must be a finite number {bound}, got {value!r}")
    return out


def check_fraction(value: object, name: str) -> float:
    """A real number in (0, 1]."""
    out = check_positive(value, name)
    if out > 1:
        raise ValueError(f"`{name}` must be in (0, 1], got {value!r}")
    return out


def check_count(value: object, name: str, *, minimum: int = 1) -> int:
    """An int >= ``minimum``."""
    return check_int(value, name, minimum)


# quadratic problems


def check_optional_limit(value: object, name: str) -> float | None:
    """``None`` or a finite number ``> 0`` (a time limit in seconds) as a float."""
    if value is None:
        return None
    return check_positive_float(value, name)


def check_optional_count(value: object, name: str) -> int | None:
    """``None`` or an int ``>= 1`` (a node limit)."""
    if value is None:
        return None
    return check_positive_int(value, name)


def as_square_operator(value: object, n: int, name: str = "Q") -> Any:
    """``Q`` as a canonical scipy.sparse COO array of shape (n, n): duplicates summed, explicit
    zeros dropped, values float64 and finite. Accepts a dense array_like or any scipy.sparse
    matrix or array."""
    import scipy.sparse as sp

    if is_scipy_sparse(value):
        mat: Any = value
        if mat.dtype.kind not in _REAL_KINDS:
            raise TypeError(
                f"`{name}` must hold real numbers, got dtype {_describe_dtype(mat.dtype)}"
            )
        mat = sp.coo_array(mat, dtype=np.float64)
    else:
        arr = _as_array(value, name)
        if arr.dtype.kind not in _REAL_KINDS:
            raise TypeError(
                f"`{name}` must hold real numbers (integer or float), got dtype "
                f"{_describe_dtype(arr.dtype)}"
            )
        if arr.ndim != 2:
            raise ValueError(f"`{name}` must be 2-D, got shape {arr.shape}")
        mat = sp.coo_array(np.asarray(arr, dtype=np.float64))
    if tuple(mat.shape) != (n, n):
        raise ValueError(
            f"`{name}` must have shape ({n}, {n}) (one row and column per support pair of all "
            f"blocks), got shape {tuple(mat.shape)}"
        )
    mat.sum_duplicates()
    if not np.all(np.isfinite(mat.data)):
        e = int(np.flatnonzero(~np.isfinite(mat.data))[0])
        raise ValueError(
            f"`{name}` must be finite, got {mat.data[e]} at ({int(mat.row[e])}, {int(mat.col[e])})"
        )
    mat.eliminate_zeros()
    return mat


def check_symmetric(mat: Any, symmetrize: bool, name: str = "Q") -> Any:
    """``mat`` if it is symmetric (to 1e-12 of its largest entry), ``(mat + mat.T) / 2`` when
    ``symmetrize``; otherwise ValueError stating the convention."""
    import scipy.sparse as sp

    diff = (mat - mat.T).tocoo()
    scale = float(np.abs(mat.data).max()) if mat.nnz else 0.0
    bad = np.abs(diff.data) > 1e-12 * scale
    if not np.any(bad):
        return mat
    if symmetrize:
        out = sp.coo_array((mat + mat.T) * 0.5)
        out.sum_duplicates()
        out.eliminate_zeros()
        return out
    e = int(np.flatnonzero(bad)[0])
    i, j = int(diff.row[e]), int(diff.col[e])
    dense_ij = mat.tocsr()[i, j]
    dense_ji = mat.tocsr()[j, i]
    raise ValueError(
        f"`{name}` must be symmetric: {name}[{i}, {j}] = {dense_ij} but {name}[{j}, {i}] = "
        f"{dense_ji}. The objective q^T Q q only depends on (Q + Q.T) / 2; pass "
        "symmetrize=True to use it"
    )


def as_linear_term(value: object, n: int, name: str = "c") -> NDArray[np.float64]:
    """The linear coefficients: None (zeros) or a finite float64 vector of length n."""
    if value is None:
        return np.zeros(n)
    arr = as_value_array(value, name)
    if arr.shape != (n,):
        raise ValueError(
            f"`{name}` must have one value per support pair of all blocks ({n},), got shape "
            f"{arr.shape}"
        )
    if not np.all(np.isfinite(arr)):
        e = int(np.flatnonzero(~np.isfinite(arr))[0])
        raise ValueError(f"`{name}` must be finite, got {arr[e]} at entry {e}")
    return arr
