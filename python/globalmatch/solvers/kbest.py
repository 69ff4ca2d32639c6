"""The ``n`` best distinct matchings of a linear assignment problem, in order (Murty).

The public entry point is :func:`k_best_assignments`; it returns a :class:`KBestResult`. The
ranking itself runs in Rust (``globalmatch._core.k_best_coo``).
"""

from __future__ import annotations

import dataclasses
import time
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from globalmatch import _core
from globalmatch import _validation as _v
from globalmatch.solvers.assignment import SparseCost
from globalmatch.solvers.outcome import Matching, Status, Succeeds, pairs_array, readonly
from globalmatch.solvers.support import Support, as_support

__all__ = ["KBestResult", "k_best_assignments"]


@dataclasses.dataclass(frozen=True, eq=False, repr=False)
class KBestResult(Matching, Succeeds):
    """The best matchings found by :func:`k_best_assignments`, best first.

    Attributes
    ----------
    row_ind, col_ind : ndarray of int64, shape (k,)
        The pairs of the best matching, sorted by row (``pairs`` is the ``(k, 2)`` array).
    objective : float
        Total cost of the best matching (``objectives[0]``).
    solutions : tuple of ndarray of int64, shape (k_t, 2)
        The pairs ``(row, col)`` of every matching returned, best first, each sorted by row
        (``solutions[0]`` equals ``pairs``).
    objectives : ndarray of float64, shape (n,)
        Total cost of each matching of ``solutions``; non-decreasing (non-increasing with
        ``maximize``).
    constraint : str
        ``"k"``, ``"rows"`` or ``"free"``.
    maximize : bool
        Whether the costs were maximised.
    complete : bool
        True when fewer matchings than asked exist and all of them were returned.
    status : Status
        ``"optimal"``: the ranking is exact.
    time : float
        Seconds in the solver.
    """

    row_ind: NDArray[np.int64]
    col_ind: NDArray[np.int64]
    objective: float
    solutions: tuple[NDArray[np.int64], ...]
    objectives: NDArray[np.float64]
    constraint: str
    maximize: bool
    complete: bool
    status: Status
    time: float

    def __len__(self) -> int:
        return len(self.solutions)

    def __repr__(self) -> str:
        return (
            f"KBestResult(n_solutions={len(self)}, objective={self.objective!r}, "
            f"status={self.status!r}, constraint={self.constraint!r}, "
            f"maximize={self.maximize}, complete={self.complete})"
        )


def _as_coo(
    cost: Any, support: Any
) -> tuple[tuple[int, int], NDArray[np.int64], NDArray[np.int64], NDArray[np.float64]]:
    """``shape, rows, cols, values`` of any accepted input, each array converted once."""
    if isinstance(cost, SparseCost) or _v.is_scipy_sparse(cost):
        if support is not None:
            raise TypeError(
                "`support` is only accepted with a dense `cost`; a sparse `cost` carries its "
                f"own support (its stored entries), got a {type(cost).__name__} `cost`"
            )
        if isinstance(cost, SparseCost):  # validated at construction
            return cost.shape, cost.rows, cost.cols, cost.values
        return _v.scipy_sparse_arrays(cost, "cost")
    dense = _v.as_dense_cost(cost, "cost")
    shape = (int(dense.shape[0]), int(dense.shape[1]))
    if isinstance(support, Support):
        as_support(support, shape, "support")
        return shape, support.rows, support.cols, dense[support.rows, support.cols]
    if support is None:
        rows = np.repeat(np.arange(shape[0], dtype=np.int64), shape[1])
        cols = np.tile(np.arange(shape[1], dtype=np.int64), shape[0])
        return shape, rows, cols, dense.ravel()
    mask = _v.as_support_mask(support, shape, "support")
    r, c = np.nonzero(mask)
    return shape, r.astype(np.int64), c.astype(np.int64), dense[mask]


def k_best_assignments(
    cost: ArrayLike | SparseCost | Any,
    n_solutions: int,
    *,
    support: Support | ArrayLike | None = None,
    k: int | None = None,
    constraint: _v.Constraint = "k",
    maximize: bool = False,
) -> KBestResult:
    r"""The ``n_solutions`` best distinct matchings of a linear assignment problem, in order.

    With :math:`\mathcal{P}` the feasible partial permutations on the support :math:`S` (the
    family of :func:`~globalmatch.solve_assignment`: exactly ``k`` pairs, every row matched,
    or free), returns :math:`P_1, P_2, \dots` with
    :math:`\sum c_{ij} (P_1)_{ij} \le \sum c_{ij} (P_2)_{ij} \le \dots`, each matching once,
    such that no matching left out is cheaper than the last one returned.

    Parameters
    ----------
    cost : array_like of shape (n_rows, n_cols), scipy.sparse matrix or array, or SparseCost
        The cost, as for :func:`~globalmatch.solve_assignment` (sparse input is never
        densified; a dense array with ``support`` keeps only the supported entries).
    n_solutions : int
        How many matchings to return (``>= 1``); fewer when fewer exist.
    support : Support, or array_like of bool of shape (n_rows, n_cols), optional
        Only with a dense ``cost``: the pairs allowed (a :class:`~globalmatch.Support`, or
        True where a pair is allowed).
    k : int, optional
        Only with ``constraint="k"``: the number of pairs. Default: the largest number of
        disjoint pairs the support admits.
    constraint : {"k", "rows", "free"}, default "k"
        The family of matchings ranked. ``"free"`` ranks every partial matching, the empty
        one included.
    maximize : bool, default False
        Rank by decreasing total instead.

    Returns
    -------
    KBestResult
        The best matching (``pairs``, ``objective``), and every matching returned
        (``solutions[t]``, ``objectives[t]``).

    Raises
    ------
    TypeError, ValueError
        As :func:`~globalmatch.solve_assignment`, and for ``n_solutions`` not an int >= 1.
    InfeasibleError
        The support admits no matching of the family.

    Notes
    -----
    Murty's partitioning (1968): the best matching :math:`S` of a node (forced pairs,
    forbidden pairs) is reported and the rest of the node is split into disjoint children: with
    :math:`e_1, \dots, e_r` the pairs of :math:`S` that are not forced, child :math:`t` forces
    :math:`e_1 .. e_{t-1}` and forbids :math:`e_t`. For ``"free"`` one more child forces all
    of :math:`S` and asks for at least :math:`|S| + 1` pairs (the matchings that contain
    :math:`S`), solved as a free assignment or, when that is too small, an exact one (the cost
    curve is convex). Each child costs one exact sparse assignment (successive shortest
    paths) on the support with its forced rows and columns and forbidden pairs removed, so
    ``n`` matchings cost at most :math:`1 + n \min(n_1, n_2)` solves. Equal costs come in a
    deterministic order (creation order of the nodes).

    References
    ----------
    .. [1] K. G. Murty, "An algorithm for ranking all the assignments in order of increasing
           cost", Operations Research 16(3):682-687, 1968.

    Examples
    --------
    >>> import numpy as np
    >>> import globalmatch as gm
    >>> cost = np.array([[1.0, 2.0], [3.0, 5.0]])
    >>> res = gm.k_best_assignments(cost, 3, constraint="rows")
    >>> res.objectives.tolist(), res.complete
    ([5.0, 6.0], True)
    >>> res.pairs.tolist()
    [[0, 1], [1, 0]]
    >>> res.solutions[1].tolist()
    [[0, 0], [1, 1]]
    >>> gm.k_best_assignments(cost, 4, constraint="free").objectives.tolist()
    [0.0, 1.0, 2.0, 3.0]
    """
    n = _v.check_int(n_solutions, "n_solutions", minimum=1)
    constraint = _v.check_constraint(constraint)
    maximize = _v.check_bool(maximize, "maximize")
    shape, rows, cols, values = _as_coo(cost, support)
    _v.check_rows_fit(constraint, shape)
    k_checked = _v.check_k(k, constraint, shape)
    tic = time.perf_counter()
    out = _core.k_best_coo(
        shape[0],
        shape[1],
        np.ascontiguousarray(rows),
        np.ascontiguousarray(cols),
        np.ascontiguousarray(values),
        n,
        mode=constraint,
        k=k_checked,
        maximize=maximize,
    )
    seconds = time.perf_counter() - tic
    ptr = np.asarray(out["indptr"], dtype=np.int64)
    pairs = pairs_array(
        np.asarray(out["row_ind"], dtype=np.int64), np.asarray(out["col_ind"], dtype=np.int64)
    )
    objectives = np.asarray(out["costs"], dtype=np.float64)
    solutions = tuple(readonly(pairs[ptr[t] : ptr[t + 1]]) for t in range(len(objectives)))
    return KBestResult(
        row_ind=np.ascontiguousarray(solutions[0][:, 0]),
        col_ind=np.ascontiguousarray(solutions[0][:, 1]),
        objective=float(objectives[0]),
        solutions=solutions,
        objectives=readonly(objectives),
        constraint=constraint,
        maximize=maximize,
        complete=len(objectives) < n,
        status="optimal",
        time=seconds,
    )
