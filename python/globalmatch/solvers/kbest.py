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
from globalmatch._deprecation import warn_renamed
from globalmatch.solvers.assignment import SparseCost
from globalmatch.solvers.outcome import Status, pairs_array
from globalmatch.solvers.support import Support, as_support

__all__ = ["KBestResult", "k_best_assignments"]


@dataclasses.dataclass(frozen=True, eq=False, repr=False)
class KBestResult:
    """The best matchings found by :func:`k_best_assignments`, best first.

    Attributes
    ----------
    costs : ndarray of float64, shape (n,)
        Total cost of each matching; non-decreasing (non-increasing with ``maximize``).
    row_ind, col_ind : tuple of n ndarrays of int64
        The pairs of matching ``t`` are ``(row_ind[t][s], col_ind[t][s])``, sorted by row.
    constraint : str
        ``"k"``, ``"rows"`` or ``"free"``.
    maximize : bool
        Whether the costs were maximised.
    complete : bool
        True when fewer matchings than asked exist and all of them were returned.
    status : Status
        ``"optimal"``: the ranking is exact.
    success : bool
        ``status == "optimal"``.
    time : float
        Seconds in the solver.
    """

    costs: NDArray[np.float64]
    row_ind: tuple[NDArray[np.int64], ...]
    col_ind: tuple[NDArray[np.int64], ...]
    constraint: str
    maximize: bool
    complete: bool
    status: Status = "optimal"
    success: bool = True
    time: float = 0.0

    def __len__(self) -> int:
        return int(self.costs.shape[0])

    def __repr__(self) -> str:
        first = f", best={float(self.costs[0])!r}" if len(self) else ""
        return (
            f"KBestResult(n_solutions={len(self)}{first}, constraint={self.constraint!r}, "
            f"maximize={self.maximize}, complete={self.complete})"
        )

    @property
    def pairs(self) -> _PairsPerSolution:
        """The pairs of every matching: ``pairs[t]`` is a ``(k_t, 2)`` int64 array of
        ``(row, col)``. (Calling it, ``pairs(t)``, is deprecated: index it.)"""
        return _PairsPerSolution(pairs_array(r, c) for r, c in zip(self.row_ind, self.col_ind))


class _PairsPerSolution(tuple):  # type: ignore[type-arg]
    """A tuple of ``(k_t, 2)`` pair arrays; calling it (the old method) is deprecated."""

    def __call__(self, t: int) -> NDArray[np.int64]:
        warn_renamed("KBestResult.pairs(t)", "KBestResult.pairs[t]")
        return self[t]  # type: ignore[no-any-return]


def _as_coo(cost: Any, support: Any) -> SparseCost:
    if isinstance(support, Support) and not (
        isinstance(cost, SparseCost) or _v.is_scipy_sparse(cost)
    ):
        dense = _v.as_dense_cost(cost, "cost")
        as_support(support, dense.shape, "support")
        values = dense[support.rows, support.cols]
        return SparseCost(support.shape, support.rows, support.cols, values)
    if isinstance(cost, SparseCost):
        if support is not None:
            raise TypeError("`support` is only accepted with a dense `cost`, got a SparseCost")
        return cost
    if _v.is_scipy_sparse(cost):
        if support is not None:
            raise TypeError(
                "`support` is only accepted with a dense `cost`; a sparse `cost` carries its "
                "own support (its stored entries)"
            )
        return SparseCost.from_scipy(cost)
    return SparseCost.from_dense(cost, support)


def k_best_assignments(
    cost: ArrayLike | SparseCost | Any,
    n_solutions: int,
    *,
    support: ArrayLike | None = None,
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
        How many matchings to return (``>= 0``); fewer when fewer exist.
    support : array_like of bool, shape (n_rows, n_cols), optional
        Only with a dense ``cost``: True where a pair is allowed.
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
        ``costs`` and the pairs of each matching (``row_ind[t]``, ``col_ind[t]``).

    Raises
    ------
    TypeError, ValueError
        As :func:`~globalmatch.solve_assignment`, and for ``n_solutions`` not an int >= 0.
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
    >>> res.costs.tolist(), res.complete
    ([5.0, 6.0], True)
    >>> res.pairs[0].tolist()
    [[0, 1], [1, 0]]
    >>> gm.k_best_assignments(cost, 4, constraint="free").costs.tolist()
    [0.0, 1.0, 2.0, 3.0]
    """
    n = _v.check_int(n_solutions, "n_solutions", minimum=0)
    constraint = _v.check_constraint(constraint)
    maximize = _v.check_bool(maximize, "maximize")
    sc = _as_coo(cost, support)
    _v.check_rows_fit(constraint, sc.shape)
    k_checked = _v.check_k(k, constraint, sc.shape)
    tic = time.perf_counter()
    out = _core.k_best_coo(
        sc.shape[0],
        sc.shape[1],
        np.ascontiguousarray(sc.rows),
        np.ascontiguousarray(sc.cols),
        np.ascontiguousarray(sc.values),
        n,
        mode=constraint,
        k=k_checked,
        maximize=maximize,
    )
    seconds = time.perf_counter() - tic
    ptr = np.asarray(out["indptr"], dtype=np.int64)
    rows = np.asarray(out["row_ind"], dtype=np.int64)
    cols = np.asarray(out["col_ind"], dtype=np.int64)
    costs = np.asarray(out["costs"], dtype=np.float64)
    row_ind = tuple(rows[ptr[t] : ptr[t + 1]] for t in range(len(costs)))
    col_ind = tuple(cols[ptr[t] : ptr[t + 1]] for t in range(len(costs)))
    return KBestResult(
        costs=costs,
        row_ind=row_ind,
        col_ind=col_ind,
        constraint=constraint,
        maximize=maximize,
        complete=len(costs) < n,
        status="optimal",
        success=True,
        time=seconds,
    )
