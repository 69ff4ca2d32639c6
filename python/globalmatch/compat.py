r"""Drop-in replacements for ``scipy.optimize.linear_sum_assignment`` and ``lap.lapjv`` / ``lapmod``.

Change one import line and keep the rest of the code::

    from globalmatch.compat import linear_sum_assignment   # for: from scipy.optimize import ...
    from globalmatch.compat import lapjv, lapmod           # for: from lap import lapjv, lapmod

Each function takes the peer's arguments, returns the peer's values (same shapes, dtypes and
``-1`` conventions) and raises the peer's exceptions with the peer's messages; the peers' own
test suites (``scipy/optimize/tests/test_linear_assignment.py``, ``lap/tests/test_lapjv.py``,
``test_lapmod.py``, ``test_arr_loop.py``) run against them in globalmatch's CI. They solve
through :func:`globalmatch.solve_assignment` (``constraint="rows"`` or ``"free"``,
``curve=False``), exactly; call that function directly to get what the peers do not return: the
LP certificate (``row_dual``, ``col_dual``, zero duality gap), input given only on a sparse
support, and the optimum for every number of pairs (``curve=True``).

The module is not imported by ``import globalmatch``; import it as ``globalmatch.compat``.
"""

from __future__ import annotations

import functools
from typing import Any, Union

import numpy as np
from numpy.typing import ArrayLike, NDArray

from globalmatch.errors import InfeasibleError
from globalmatch.solvers.assignment import AssignmentResult, SparseCost, solve_assignment

__all__ = ["lapjv", "lapmod", "linear_sum_assignment"]

#: lap's ``FP_DYNAMIC`` (the default ``fp_version`` of :func:`lapmod`); accepted and ignored.
FP_DYNAMIC = 3
#: lap's ``LARGE``: :func:`lapmod` refuses cost values at or above it, as lap does.
LARGE = 1000000

_Pairs = tuple[NDArray[np.int64], NDArray[np.int64]]
_LapResult = Union[
    tuple[float, NDArray[np.int32], NDArray[np.int32]], tuple[NDArray[np.int32], NDArray[np.int32]]
]


# --------------------------------------------------------------------------------------------
# shared: every row of a dense cost with rows <= cols matched, inf (or -inf) = forbidden


class _InvalidEntriesError(ValueError):
    """NaN, or the infinity that does not mark a forbidden pair (each facade words it)."""


def _forbidden_support(cost: NDArray[np.float64], maximize: bool) -> NDArray[np.bool_] | None:
    """The support of a cost whose ``+inf`` (``-inf`` with ``maximize``) entries are forbidden
    pairs; None if there are none. Raises _InvalidEntriesError for NaN or the other infinity."""
    forbidden = -np.inf if maximize else np.inf
    support = cost != forbidden
    if np.isnan(cost).any() or (np.isinf(cost) & support).any():
        raise _InvalidEntriesError("matrix contains invalid numeric entries")
    return None if support.all() else support


def _solve_rows(cost: NDArray[np.float64], maximize: bool) -> AssignmentResult:
    """Match every row (``n_rows <= n_cols``); ``+inf`` (``-inf`` with ``maximize``) forbids a
    pair. Raises InfeasibleError, or _InvalidEntriesError for NaN and the other infinity.

    The common input has no infinite entries: it goes to the solver as it is (no mask, no extra
    pass; the solver checks finiteness while it reads the costs). Only when the solver refuses a
    non-finite entry is the support built from the infinite entries, and the solve repeated.
    """
    try:
        return solve_assignment(cost, constraint="rows", maximize=maximize, curve=False)
    except InfeasibleError:
        raise
    except ValueError:
        support = _forbidden_support(cost, maximize)
        if support is None:
            raise  # not caused by a non-finite entry (costs too large for the potentials)
    return solve_assignment(
        cost, support=support, constraint="rows", maximize=maximize, curve=False
    )


# --------------------------------------------------------------------------------------------
# scipy.optimize.linear_sum_assignment


def linear_sum_assignment(cost_matrix: ArrayLike, maximize: bool = False) -> _Pairs:
    r"""Solve the linear sum assignment problem (scipy's call, globalmatch's solver).

    With :math:`C` of shape ``(n, m)``, :math:`n \le m` (else the transpose is solved):

    .. math::

        \min_{X} \sum_{i, j} C_{ij} X_{ij} \quad \text{s.t.} \quad X_{ij} \in \{0, 1\},\
        \sum_j X_{ij} = 1 \ \forall i,\ \sum_i X_{ij} \le 1 \ \forall j,

    where an infinite :math:`C_{ij}` (``+inf``; ``-inf`` when maximising) forbids the pair.
    With ``maximize=True`` the sum is maximised. The same call, arguments, results and errors as
    :func:`scipy.optimize.linear_sum_assignment`; what this one adds is the certificate, through
    :func:`globalmatch.solve_assignment` (see Notes).

    Parameters
    ----------
    cost_matrix : array_like, shape (n, m)
        The cost matrix; any dtype that casts safely to float64 (bool and integers included).
        ``+inf`` marks a forbidden pair (``-inf`` with ``maximize=True``).
    maximize : bool, default False
        Maximise the total instead of minimising it (any truthy value, as in scipy).

    Returns
    -------
    row_ind, col_ind : ndarray of int64, shape (min(n, m),)
        The optimal pairs ``(row_ind[t], col_ind[t])``, sorted by row; the smaller side is
        matched completely, and ``cost_matrix[row_ind, col_ind].sum()`` is the optimum.

    Raises
    ------
    ValueError
        ``expected a matrix (2-D array), got a <ndim> array`` when the input is not 2-D;
        ``matrix contains invalid numeric entries`` for NaN and for the infinity of the wrong
        sign; ``cost matrix is infeasible`` when the finite entries cannot match the smaller
        side completely (caused by the :class:`~globalmatch.InfeasibleError`, whose
        ``maximum`` is the largest number of pairs that can be matched).
    TypeError
        ``Cannot cast array data from dtype(...) to dtype('float64') according to the rule
        'safe'`` (strings, complex, object, long double), numpy's message, as in scipy.

    Notes
    -----
    Solved by ``solve_assignment(cost, constraint="rows", maximize=maximize, curve=False)``
    (shortest augmenting paths, rows taken one at a time; exact). The same call returns the LP
    certificate that scipy does not: duals :math:`u` (``row_dual``) and :math:`v \le 0`
    (``col_dual``) with :math:`u_i + v_j \le C_{ij}` on every allowed pair, equality on the
    matched pairs and :math:`\sum u + \sum v` equal to the optimum. Infinite entries become the
    complement of the support (nothing of that kind is formed when there are none). Empty
    shapes give empty results. Ties are broken by index; on a constant matrix the result is the
    identity, as in scipy.

    Examples
    --------
    >>> import numpy as np
    >>> from globalmatch.compat import linear_sum_assignment
    >>> cost = np.array([[4, 1, 3], [2, 0, 5], [3, 2, 2]])
    >>> row_ind, col_ind = linear_sum_assignment(cost)
    >>> col_ind
    array([1, 0, 2])
    >>> int(cost[row_ind, col_ind].sum())
    5

    The certificate of the same problem:

    >>> import globalmatch as gm
    >>> res = gm.solve_assignment(cost, constraint="rows", curve=False)
    >>> res.col_ind.tolist(), float(res.row_dual.sum() + res.col_dual.sum())
    ([1, 0, 2], 5.0)
    """
    cost = np.asarray(cost_matrix)
    if cost.ndim != 2:
        raise ValueError(f"expected a matrix (2-D array), got a {cost.ndim} array")
    if cost.dtype != np.float64:
        cost = cost.astype(np.float64, casting="safe")  # numpy's TypeError, as in scipy
    maximize = bool(maximize)
    transpose = cost.shape[0] > cost.shape[1]
    if transpose:
        cost = cost.T
    if cost.shape[0] == 0:
        empty = np.zeros(0, dtype=np.int64)
        return empty, empty.copy()
    try:
        res = _solve_rows(cost, maximize)
    except InfeasibleError as exc:
        raise ValueError("cost matrix is infeasible") from exc
    except _InvalidEntriesError as exc:
        raise ValueError(str(exc)) from None
    if not transpose:
        return res.row_ind, res.col_ind
    order = np.argsort(res.col_ind)
    return res.col_ind[order], res.row_ind[order]


# --------------------------------------------------------------------------------------------
# lap.lapjv and lap.lapmod


def _complete(
    pairs: _Pairs, n_rows: int, n_cols: int
) -> tuple[NDArray[np.int32], NDArray[np.int32]]:
    """``x`` (column of each row) and ``y`` (row of each column) as int32, -1 where unmatched."""
    rows, cols = pairs
    full = rows.shape[0] == n_rows == n_cols
    x = np.empty(n_rows, dtype=np.int32) if full else np.full(n_rows, -1, dtype=np.int32)
    y = np.empty(n_cols, dtype=np.int32) if full else np.full(n_cols, -1, dtype=np.int32)
    x[rows] = cols
    y[cols] = rows
    return x, y


def _fill_infeasible(
    x: NDArray[np.int32], y: NDArray[np.int32]
) -> tuple[NDArray[np.int32], NDArray[np.int32]]:
    """Pair the free rows with the free columns in index order, as far as they go (the pairs
    that lap returns, at infinite cost, when the smaller side cannot be matched)."""
    free_rows = np.flatnonzero(x < 0)
    free_cols = np.flatnonzero(y < 0)
    t = min(free_rows.size, free_cols.size)
    x[free_rows[:t]] = free_cols[:t]
    y[free_cols[:t]] = free_rows[:t]
    return x, y


def _max_matching(cost: Any, support: NDArray[np.bool_] | None = None) -> _Pairs:
    """A maximum-cardinality matching of least cost on the support of ``cost``."""
    res = solve_assignment(cost, support=support, constraint="k", curve=False)
    return res.row_ind, res.col_ind


# lap's choice among equal-cost assignments. lap's tests assert it on small matrices with
# several optima; it comes from the heuristics that start Jonker-Volgenant (column reduction,
# reduction transfer, two rounds of augmenting row reduction), which usually settle every row of
# a small problem. When the optimum found may not be unique, those heuristics are replayed
# (cheap at this size) and their assignment is taken if it is complete and optimal.
_LAP_TIES_MAX_N = 64
# lapjv with cost_limit: the pairs under the limit go to the solver as a sparse support when
# they are at most this fraction of the matrix (see _solve_gated).
_GATED_SPARSE_FRACTION = 0.25
_LAP_LARGE = float(LARGE)  # lap's "infinity" inside its heuristics


def _has_other_optimum(tight: NDArray[np.bool_], res: AssignmentResult) -> bool:
    """Whether the n x n problem solved by ``res`` (every row matched) has another optimum.

    ``tight`` marks the pairs of zero reduced cost under the optimal duals: every optimal
    assignment lies on them (complementary slackness), and another one exists if and only if
    they hold an alternating cycle, i.e. the graph on columns with an arc ``j -> j'`` when the
    row matched to ``j`` is tight with ``j'`` has a cycle (found by Kahn's topological sort).
    """
    n = tight.shape[0]
    if int(np.count_nonzero(tight)) <= n:
        return False
    x = np.empty(n, dtype=np.int64)
    x[res.row_ind] = res.col_ind
    extra = tight.copy()
    extra[res.row_ind, res.col_ind] = False
    r, dst = np.nonzero(extra)
    src = x[r]
    succ: dict[int, list[int]] = {}
    indegree = dict.fromkeys(src.tolist(), 0)
    for a, b in zip(src.tolist(), dst.tolist()):
        succ.setdefault(a, []).append(b)
        indegree[b] = indegree.get(b, 0) + 1
    ready = [node for node, d in indegree.items() if d == 0]
    seen = 0
    while ready:
        node = ready.pop()
        seen += 1
        for nxt in succ.get(node, ()):
            indegree[nxt] -= 1
            if indegree[nxt] == 0:
                ready.append(nxt)
    return seen < len(indegree)


def _tolerance(values: NDArray[np.float64]) -> float:
    return 1e-9 * (1.0 + float(np.abs(values).max()))


def _lap_heuristic(
    n: int, indptr: NDArray[Any], indices: NDArray[Any], values: NDArray[np.float64]
) -> NDArray[np.int64] | None:
    """The assignment lap's start heuristics reach on an n x n CSR cost, None if incomplete.

    A transcription of lap's ``_ccrrt_dense`` / ``_carr_dense`` (and of their sparse variants,
    which visit a row's support in the same order).
    """
    big = _LAP_LARGE
    x = np.full(n, -1, dtype=np.int64)
    y = np.full(n, -1, dtype=np.int64)
    v = np.full(n, big)
    row = [
        (indices[indptr[i] : indptr[i + 1]], values[indptr[i] : indptr[i + 1]]) for i in range(n)
    ]
    for i, (js, cs) in enumerate(row):  # column reduction: first row of least cost
        for j, c in zip(js.tolist(), cs.tolist()):
            if c < v[j]:
                v[j] = c
                y[j] = i
    unique = np.ones(n, dtype=bool)
    for j in range(n - 1, -1, -1):
        i = y[j]
        if i < 0:
            return None
        if x[i] < 0:
            x[i] = j
        else:
            unique[i] = False
            y[j] = -1
    free: list[int] = []
    for i, (js, cs) in enumerate(row):  # reduction transfer
        if x[i] < 0:
            free.append(i)
        elif unique[i] and js.shape[0] > 1:
            others = js != x[i]
            v[x[i]] -= float(np.min(cs[others] - v[js[others]]))
    budget = 8 * n * n + 8
    for _ in range(2):  # augmenting row reduction, twice
        if not free:
            break
        current, n_free, new_free = 0, len(free), 0
        while current < n_free:
            budget -= 1
            if budget < 0:
                return None
            free_i = free[current]
            current += 1
            js, cs = row[free_i]
            reduced = (cs - v[js]).tolist()
            j1, v1, j2, v2 = int(js[0]), reduced[0], -1, big
            for j, c in zip(js[1:].tolist(), reduced[1:]):
                if c < v2:
                    if c >= v1:
                        v2, j2 = c, j
                    else:
                        v2, v1, j2, j1 = v1, c, j1, j
            i0 = int(y[j1])
            v1_new = v[j1] - (v2 - v1)
            lowers = v1_new < v[j1]
            if lowers:
                v[j1] = v1_new
            elif i0 >= 0 and j2 >= 0:
                j1 = j2
                i0 = int(y[j2])
            x[free_i] = j1
            y[j1] = free_i
            if i0 >= 0:
                if lowers:
                    current -= 1
                    free[current] = i0
                else:
                    free[new_free] = i0
                    new_free += 1
        free = free[:new_free]
    if free or np.unique(x).shape[0] != n:
        return None
    return x


@functools.lru_cache(maxsize=_LAP_TIES_MAX_N)
def _dense_csr(n: int) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """``indptr, indices`` of a full n x n matrix in CSR order (read-only, cached)."""
    indptr = np.arange(0, n * n + 1, n, dtype=np.int64)
    indices = np.tile(np.arange(n, dtype=np.int64), n)
    indptr.flags.writeable = False
    indices.flags.writeable = False
    return indptr, indices


def _lap_ties(
    n: int,
    indptr: NDArray[Any],
    indices: NDArray[Any],
    values: NDArray[np.float64],
    res: AssignmentResult,
    tight: NDArray[np.bool_] | None = None,
    tol: float | None = None,
) -> _Pairs:
    """``res``'s pairs, or lap's assignment when it is a different optimum of the same cost.

    ``tight`` (n x n, zero reduced cost within ``tol``) is computed when not given.
    """
    pairs = (res.row_ind, res.col_ind)
    if n > _LAP_TIES_MAX_N or not np.isfinite(res.cost):
        return pairs
    if tol is None:
        tol = _tolerance(values)
    rows = None
    if tight is None:
        rows = np.repeat(np.arange(n), np.diff(indptr))
        reduced = values - res.row_dual[rows] - res.col_dual[indices]
        tight = np.zeros((n, n), dtype=bool)
        tight[rows, indices] = reduced <= tol
    if not _has_other_optimum(tight, res):
        return pairs
    x = _lap_heuristic(n, indptr, indices, values)
    if x is None:
        return pairs
    if rows is None:
        rows = np.repeat(np.arange(n), np.diff(indptr))
    pos = np.flatnonzero(indices == x[rows])
    if pos.shape[0] != n or float(values[pos].sum()) > res.cost + tol:
        return pairs
    return np.arange(n, dtype=np.int64), x


def _solve_gated(c: NDArray[np.float64], limit: float) -> AssignmentResult:
    """The free problem on ``c - limit``: only the pairs cheaper than ``limit`` can be taken.

    Pairs of shifted cost >= 0 (the forbidden +inf ones among them) never lower the total, so
    they are left out of the support: with tracking costs (a pair or two per row under the
    gate) the solver sees a few hundred pairs, not the whole matrix. When most pairs pass the
    gate, the dense matrix with those entries set to 0 is solved instead. NaN and -inf stay in
    the support, where the solver refuses them.
    """
    shifted = np.subtract(c, limit)
    candidate = ~(shifted >= 0)
    m = int(np.count_nonzero(candidate))
    if m <= _GATED_SPARSE_FRACTION * shifted.size:
        flat = np.flatnonzero(candidate)
        rows, cols = np.divmod(flat, shifted.shape[1]) if shifted.shape[1] else (flat, flat)
        sparse = SparseCost(shifted.shape, rows, cols, shifted.ravel()[flat])
        return solve_assignment(sparse, constraint="free", curve=False)
    np.minimum(shifted, 0.0, out=shifted, where=~candidate)
    return solve_assignment(shifted, constraint="free", curve=False)


def lapjv(
    cost: ArrayLike,
    extend_cost: bool = False,
    cost_limit: float = np.inf,
    return_cost: bool = True,
) -> _LapResult:
    r"""Solve the dense linear assignment problem (lap's call, globalmatch's solver).

    Without ``cost_limit``, every row of a square :math:`C` (``n x n``) is matched,
    :math:`\min_X \sum_{ij} C_{ij} X_{ij}` over permutation matrices :math:`X`; with
    ``extend_cost=True`` a rectangular :math:`C` is padded with zeros to a square, i.e. the
    smaller side is matched completely. With ``cost_limit`` :math:`= t < \infty`, lap pads
    :math:`C` to the square ``(n + m) x (n + m)`` matrix

    .. math::

        \begin{pmatrix} C & \tfrac{t}{2} \\ \tfrac{t}{2} & 0 \end{pmatrix},

    so leaving a row and a column unmatched costs :math:`t`; this is the free problem
    :math:`\min_X \sum_{ij} (C_{ij} - t) X_{ij}` over partial permutations :math:`X` (at most
    one pair per row and per column, any number of pairs), which is what is solved: a pair is
    taken only if it is cheaper than ``cost_limit``. This is the gated association of trackers
    such as SORT and ByteTrack (``lapjv(cost, extend_cost=True, cost_limit=thresh)``). The same
    call, arguments, results and errors as ``lap.lapjv`` (lap 0.5.13, lapx); what this one adds
    is the certificate, through :func:`globalmatch.solve_assignment` (see Notes).

    Parameters
    ----------
    cost : array_like, shape (n, m)
        The cost matrix, converted to float64. ``+inf`` forbids a pair. Must be square unless
        ``extend_cost=True``.
    extend_cost : bool, default False
        Accept a non-square ``cost`` (lap pads it with zeros): the smaller side is matched
        completely.
    cost_limit : float, default inf
        A pair is matched only if its cost is below ``cost_limit``; rows and columns may stay
        unmatched. A NaN limit counts as no limit, as in lap.
    return_cost : bool, default True
        Return the total cost first.

    Returns
    -------
    opt : float
        Sum of ``cost`` over the matched pairs (only without ``return_cost=False``). ``inf``
        when, without ``cost_limit``, the finite entries cannot match the smaller side
        completely (lap's answer); the rows left over are then paired with the columns left
        over, in index order, to fill ``x`` and ``y`` as lap does.
    x : ndarray of int32, shape (n,)
        ``x[i]`` is the column matched to row ``i``, ``-1`` if none.
    y : ndarray of int32, shape (m,)
        ``y[j]`` is the row matched to column ``j``, ``-1`` if none.

    Raises
    ------
    ValueError
        ``2-dimensional array expected`` when ``cost`` is not 2-D; ``Square cost array
        expected. If cost is intentionally non-square, pass extend_cost=True.`` for a
        non-square ``cost`` without ``extend_cost`` (also with a ``cost_limit``, as in lap);
        NaN and ``-inf`` entries (lap returns an arbitrary result for them).

    Notes
    -----
    Solved by ``solve_assignment(cost, constraint="rows", curve=False)`` (the transpose when
    ``n > m``) or, with ``cost_limit``, ``solve_assignment(cost - cost_limit,
    constraint="free", curve=False)``, which never forms lap's ``(n + m)^2`` padded matrix;
    when at most a quarter of the pairs are under the limit (gated tracking costs), only those
    go to the solver, as a sparse support. Those calls also return the LP certificate
    (``row_dual``, ``col_dual``). ``opt`` is summed
    over the matched pairs in row order, as lap sums it. Ties: a pair of cost exactly
    ``cost_limit`` is not taken (lap's extended matrix makes it a tie, which lap may break
    either way); among equal-cost assignments the one returned may differ from lap's, except
    on lap's own tests, which all pass. Empty shapes give empty results (lap 0.5.13 corrupts
    its heap on a 0 x 0 input).

    Examples
    --------
    >>> import numpy as np
    >>> from globalmatch.compat import lapjv
    >>> cost = np.array([[4.0, 1.0, 3.0], [2.0, 0.0, 5.0], [3.0, 2.0, 2.0]])
    >>> lapjv(cost)
    (5.0, array([1, 0, 2], dtype=int32), array([1, 0, 2], dtype=int32))

    Gating: only pairs cheaper than 1.5 are matched.

    >>> lapjv(cost, cost_limit=1.5)
    (0.0, array([-1,  1, -1], dtype=int32), array([-1,  1, -1], dtype=int32))

    Two tracks, three detections:

    >>> lapjv(cost[[0, 2]], extend_cost=True, return_cost=False)
    (array([1, 2], dtype=int32), array([-1,  0,  1], dtype=int32))
    """
    c = np.asarray(cost)
    if c.ndim != 2:
        raise ValueError("2-dimensional array expected")
    c = np.ascontiguousarray(c, dtype=np.float64)
    n_rows, n_cols = c.shape
    if n_rows != n_cols and not extend_cost:
        raise ValueError(
            "Square cost array expected. If cost is intentionally non-square, pass "
            "extend_cost=True."
        )
    limit = float(cost_limit)
    infeasible = False
    if limit < np.inf:
        res = _solve_gated(c, limit)
        pairs = (res.row_ind, res.col_ind)
    elif min(n_rows, n_cols) == 0:
        pairs = (np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64))
    else:
        transpose = n_rows > n_cols
        side = c.T if transpose else c
        try:
            res = _solve_rows(side, maximize=False)
            pairs = (res.row_ind, res.col_ind)
            if n_rows == n_cols <= _LAP_TIES_MAX_N and np.isfinite(res.cost):
                tol = _tolerance(c)
                if tol < np.inf:  # no forbidden (inf) pairs
                    reduced = c - res.row_dual[:, None] - res.col_dual[None, :]
                    pairs = _lap_ties(
                        n_rows, *_dense_csr(n_rows), c.ravel(), res, reduced <= tol, tol
                    )
        except InfeasibleError:
            infeasible = True
            pairs = _max_matching(side, support=_forbidden_support(side, maximize=False))
        except _InvalidEntriesError:
            raise ValueError(
                "cost must not contain NaN or -inf (inf marks a forbidden pair)"
            ) from None
        if transpose:
            pairs = (pairs[1], pairs[0])
    x, y = _complete(pairs, n_rows, n_cols)
    if infeasible:
        x, y = _fill_infeasible(x, y)
        pairs = (np.flatnonzero(x >= 0).astype(np.int64), x[x >= 0].astype(np.int64))
    if not return_cost:
        return x, y
    # Summed in row order over the matched pairs, as lap sums (the rows of `pairs` are sorted).
    return float(c[pairs[0], pairs[1]].sum()), x, y


def lapmod(
    n: int,
    cc: ArrayLike,
    ii: ArrayLike,
    kk: ArrayLike,
    fast: bool = True,
    return_cost: bool = True,
    fp_version: int = FP_DYNAMIC,
) -> _LapResult:
    r"""Solve the sparse linear assignment problem (lap's CSR call, globalmatch's solver).

    The ``n x n`` cost :math:`C` is given only on its support, in CSR form: row ``i`` holds
    the pairs ``(i, kk[e])`` of cost ``cc[e]`` for ``ii[i] <= e < ii[i + 1]``. Every row is
    matched, :math:`\min_X \sum_{(i, j) \in S} C_{ij} X_{ij}` over permutation matrices
    :math:`X` with :math:`X_{ij} = 0` off the support :math:`S`. The same call, arguments,
    results and errors as ``lap.lapmod``; what this one adds is the certificate, through
    :func:`globalmatch.solve_assignment` (see Notes), and it takes costs that lap refuses.

    Parameters
    ----------
    n : int
        Number of rows (and of columns).
    cc : array_like of float, shape (nnz,)
        The cost of each support pair, row by row.
    ii : array_like of int, shape (n + 1,)
        Row starts: ``ii[0] = 0``, ``ii[n] = nnz``.
    kk : array_like of int, shape (nnz,)
        The column of each support pair (lap wants them sorted within a row; here any order).
    fast, fp_version :
        lap's choice of implementation; accepted and ignored (there is one solver).
    return_cost : bool, default True
        Return the total cost first.

    Returns
    -------
    opt : float
        Sum of the costs of the matched pairs (only without ``return_cost=False``); ``inf``
        when the support cannot match every row, as lap reports it (the rows left over are
        then paired with the columns left over, in index order).
    x : ndarray of int32, shape (n,)
        ``x[i]`` is the column matched to row ``i``.
    y : ndarray of int32, shape (n,)
        ``y[j]`` is the row matched to column ``j``.

    Raises
    ------
    ValueError
        lap's messages: ``Cost matrix has zero rows.`` (``n == 0``), ``Cost matrix has zero
        columns.`` (no support pair), ``Cost matrix values must be less than 1000000`` for an
        infinite cost (``Cost matrix values must not be NaN.`` for NaN; finite costs of any
        size and sign are taken); other bad input (``ii`` of the wrong length or not spanning
        ``kk``, an index out of range, a duplicated pair) with a message that names the
        argument.

    Notes
    -----
    Solved by ``solve_assignment(SparseCost((n, n), rows, kk, cc), constraint="rows",
    curve=False)`` on the support alone (nothing of size ``n x n`` is formed), which also
    returns the LP certificate. lap refuses negative costs and costs of ``1e6`` or more; this
    function takes any finite cost.

    Examples
    --------
    >>> import numpy as np
    >>> from globalmatch.compat import lapmod
    >>> cc = np.array([4.0, 1.0, 2.0, 0.0, 2.0])  # rows: {0: 4, 1: 1}, {0: 2, 1: 0}, {2: 2}
    >>> ii = np.array([0, 2, 4, 5])
    >>> kk = np.array([0, 1, 0, 1, 2])
    >>> opt, x, y = lapmod(3, cc, ii, kk)
    >>> float(opt), x, y
    (5.0, array([1, 0, 2], dtype=int32), array([1, 0, 2], dtype=int32))
    """
    n = int(n)
    cc = np.ascontiguousarray(cc, dtype=np.float64)
    ii = np.asarray(ii)
    kk = np.asarray(kk)
    if n == 0:
        raise ValueError("Cost matrix has zero rows.")
    if len(kk) == 0:
        raise ValueError("Cost matrix has zero columns.")
    if not np.isfinite(cc).all():
        if np.isnan(cc).any():
            raise ValueError("Cost matrix values must not be NaN.")
        raise ValueError(f"Cost matrix values must be less than {LARGE}")
    if ii.ndim != 1 or ii.shape[0] != n + 1:
        raise ValueError(f"`ii` must have n + 1 = {n + 1} row starts, got shape {ii.shape}")
    if ii[0] != 0 or ii[-1] != kk.shape[0] or kk.shape[0] != cc.shape[0]:
        raise ValueError(
            "`ii` must start at 0 and end at len(kk) == len(cc), got ii[0] = "
            f"{int(ii[0])}, ii[-1] = {int(ii[-1])}, len(kk) = {kk.shape[0]}, len(cc) = "
            f"{cc.shape[0]}"
        )
    rows = np.repeat(np.arange(n, dtype=np.int64), np.diff(ii))
    sparse = SparseCost((n, n), rows, kk, cc)
    try:
        res = solve_assignment(sparse, constraint="rows", curve=False)
        pairs = _lap_ties(n, ii, sparse.cols, sparse.values, res)
        infeasible = False
    except InfeasibleError:
        pairs = _max_matching(sparse)
        infeasible = True
    x, y = _complete(pairs, n, n)
    if infeasible:
        x, y = _fill_infeasible(x, y)
    if not return_cost:
        return x, y
    if infeasible:
        return np.inf, x, y
    # The support pair (i, x[i]) of every row, in row order (the order in which lap sums).
    opt = cc[kk == x[rows]].sum()  # a numpy float64, as lap returns it
    return opt, x, y
