"""Many independent linear assignment problems on one shared support, solved in parallel.

The public entry point is :func:`solve_assignment_batch`. The problems are solved in Rust
(``globalmatch._core.solve_csr_batch``) on a pool of threads with the GIL released.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from globalmatch import _validation as _v
from globalmatch.solvers.assignment import AssignmentResult, _empty_result, _result
from globalmatch.solvers.support import Support, as_support

try:
    from globalmatch import _core
except ImportError as exc:  # pragma: no cover - only in a source tree without a build
    raise ImportError(
        "the compiled extension `globalmatch._core` is missing; build and install the package "
        "with `pip install .` (needs a Rust toolchain) or `maturin develop`"
    ) from exc

__all__ = ["solve_assignment_batch"]


def _pattern(
    costs: object, support: object, shape: object
) -> tuple[tuple[int, int], NDArray[np.int64], NDArray[np.int64], NDArray[np.float64]]:
    """``shape, rows, cols, values (B, m)`` from either input form."""
    arr = np.asarray(costs) if not isinstance(costs, np.ndarray) else costs
    if arr.ndim == 3:
        if shape is not None:
            raise TypeError(
                "`shape` is only used with a 2-D `costs` of values on a support; a 3-D "
                f"`costs` carries its own shape {arr.shape[1:]}"
            )
        m = int(arr.shape[1] * arr.shape[2])
        dense = _v.as_batch_values(arr.reshape(arr.shape[0], m), m)
        n_shape = (int(arr.shape[1]), int(arr.shape[2]))
        if support is None:
            rows = np.repeat(np.arange(n_shape[0], dtype=np.int64), n_shape[1])
            cols = np.tile(np.arange(n_shape[1], dtype=np.int64), n_shape[0])
            return n_shape, rows, cols, dense
        if isinstance(support, Support):
            as_support(support, n_shape, "support")
            flat = support.rows * n_shape[1] + support.cols
            return n_shape, support.rows, support.cols, np.ascontiguousarray(dense[:, flat])
        mask = _v.as_support_mask(support, n_shape, "support")
        r, c = np.nonzero(mask)
        values = np.ascontiguousarray(dense[:, mask.ravel()])
        return n_shape, r.astype(np.int64), c.astype(np.int64), values
    if arr.ndim == 2:
        if isinstance(support, Support):
            if shape is not None and _v.as_shape(shape, "shape") != support.shape:
                raise ValueError(
                    f"`shape` must be the shape of `support` {support.shape}, got {shape}"
                )
            values = _v.as_batch_values(arr, support.nnz, "costs")
            return support.shape, support.rows, support.cols, values
        if shape is None or support is None:
            raise TypeError(
                "a 2-D `costs` holds values on a support: pass `support=(rows, cols)` and "
                "`shape=(n_rows, n_cols)` (or give dense costs of shape (n_problems, n_rows, "
                "n_cols))"
            )
        n_shape = _v.as_shape(shape, "shape")
        if isinstance(support, np.ndarray) or not isinstance(support, (tuple, list)):
            raise TypeError(
                "`support` must be a pair (rows, cols) of index arrays with a 2-D `costs`, got "
                f"{type(support).__name__}"
            )
        if len(support) != 2:
            raise ValueError(f"`support` must be a pair (rows, cols), got {len(support)} items")
        rows = _v.as_index_array(support[0], "support rows")
        cols = _v.as_index_array(support[1], "support cols")
        if rows.shape != cols.shape:
            raise ValueError(
                f"`support` rows and cols must have equal lengths, got {len(rows)} and {len(cols)}"
            )
        values = _v.as_batch_values(arr, len(rows), "costs")
        return n_shape, rows, cols, values
    raise ValueError(
        "`costs` must be 3-D (n_problems, n_rows, n_cols) or 2-D (n_problems, m) with "
        f"`support`, got shape {arr.shape}"
    )


def solve_assignment_batch(
    costs: ArrayLike,
    *,
    support: Any = None,
    shape: tuple[int, int] | None = None,
    k: int | None = None,
    constraint: _v.Constraint = "k",
    maximize: bool = False,
    curve: bool = False,
    n_threads: int | None = None,
) -> list[AssignmentResult]:
    r"""Solve many assignment problems that share one support, in parallel threads.

    For every problem :math:`b = 0, \dots, B - 1`,

    .. math::

        \min_{P} \sum_{(i, j) \in S} c^{(b)}_{ij} P_{ij}

    over the partial permutations on the common support :math:`S` with the same ``k`` /
    ``constraint`` / ``maximize`` for all (see :func:`globalmatch.solve_assignment`).

    Parameters
    ----------
    costs : array_like of float, shape (B, n_rows, n_cols) or (B, m)
        Dense costs (every pair in the support unless ``support`` is a boolean mask), or one
        value per support pair for each problem, with ``support=(rows, cols)`` and ``shape``.
    support : Support, bool array of shape (n_rows, n_cols), or (rows, cols) pair of int arrays
        The shared support. A :class:`~globalmatch.Support` with either ``costs`` (2-D: one
        value per support pair, in the support's order; ``shape`` is the support's). A mask
        with 3-D ``costs``, index pairs (any order, unique) with 2-D ``costs``. Cells of a
        dense ``costs`` outside the support are not read.
    shape : (int, int), optional
        ``(n_rows, n_cols)``, only (and always) with 2-D ``costs``.
    k, constraint, maximize, curve
        As in :func:`globalmatch.solve_assignment`, shared by every problem. ``curve``
        defaults to False here.
    n_threads : int, optional
        Number of worker threads; default one per CPU.

    Returns
    -------
    list of AssignmentResult
        ``results[b]`` for problem ``b``; identical to
        ``solve_assignment(SparseCost(shape, rows, cols, costs[b]), ...)``, whatever
        ``n_threads``, except ``time``: the seconds of problem ``b``'s own solve.

    Raises
    ------
    TypeError, ValueError
        As :func:`globalmatch.solve_assignment`; a non-finite cost names its problem
        ("`cost` of problem 3 must be finite ..."). Also for a wrong ``costs`` shape or a
        ``support`` of the wrong kind, and ``n_threads`` < 1.
    InfeasibleError
        The support admits fewer than ``k`` disjoint pairs (then no problem is feasible).

    Notes
    -----
    The support is sorted (stably, by row) and validated once; every problem borrows it and
    only its costs are read. Each problem is solved by the same sequential successive shortest
    path solver as :func:`globalmatch.solve_assignment`, so results do not depend on the
    number of threads. The problems are spread over a rayon pool without the GIL.

    Examples
    --------
    >>> import numpy as np
    >>> import globalmatch as gm
    >>> costs = np.array([[[4, 1], [2, 0]], [[0, 3], [3, 0]]], dtype=float)
    >>> [r.pairs.tolist() for r in gm.solve_assignment_batch(costs, k=2)]
    [[[0, 1], [1, 0]], [[0, 0], [1, 1]]]
    >>> [r.objective for r in gm.solve_assignment_batch(costs, k=1, maximize=True, n_threads=2)]
    [4.0, 3.0]
    """
    constraint = _v.check_constraint(constraint)
    maximize = _v.check_bool(maximize, "maximize")
    curve = _v.check_bool(curve, "curve")
    n_threads = _v.check_n_threads(n_threads)
    n_shape, rows, cols, values = _pattern(costs, support, shape)
    _v.check_rows_fit(constraint, n_shape)
    k_checked = _v.check_k(k, constraint, n_shape)
    n_problems = int(values.shape[0])
    if 0 in n_shape:
        if rows.shape[0]:
            raise ValueError(
                f"`support` must be empty when the shape {n_shape} has no cells, got "
                f"{rows.shape[0]} pairs"
            )
        return [_empty_result(n_shape, constraint, maximize, curve) for _ in range(n_problems)]
    if rows.shape[0] and (rows.min() < 0 or rows.max() >= n_shape[0]):
        bad = int(rows[(rows < 0) | (rows >= n_shape[0])][0])
        raise ValueError(f"`support` row index {bad} is out of range for {n_shape[0]} rows")
    if rows.shape[0] > 1 and np.any(rows[1:] < rows[:-1]):
        order = np.argsort(rows, kind="stable")  # keeps the input order within a row
        rows, cols, values = rows[order], cols[order], np.ascontiguousarray(values[:, order])
    indptr = np.zeros(n_shape[0] + 1, dtype=np.int64)
    np.cumsum(np.bincount(rows, minlength=n_shape[0]), out=indptr[1:])
    cols = np.ascontiguousarray(cols, dtype=np.int64)
    outs = _core.solve_csr_batch(
        n_shape[0],
        n_shape[1],
        indptr,
        cols,
        values,
        mode=constraint,
        k=k_checked,
        maximize=maximize,
        curve=curve,
        n_threads=n_threads,
    )
    return [_result(out, constraint, maximize, out["seconds"]) for out in outs]
