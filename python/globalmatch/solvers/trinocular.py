r"""Three views in a chain: matchings P12 and P23 coupled through P13 = P12 P23, exactly.

- :class:`TrinocularProblem`: linear costs on the support pairs of views 1-2 and 2-3 and a
  triplet cost on every chain ``(a, b) -> (b, c)``, the cost of the implied pair ``(a, c)``.
- :func:`chain_pairs`: every chain of two support pairs through the same point of view 2.
- :func:`solve_trinocular`: the global minimum with a proven lower bound
  (:class:`TrinocularResult`).

The objective is the quadratic criterion of Maciel & Costeira (2003, Sec. 4.2) in the stacked
variables :math:`q = (\operatorname{vec} P_{12}, \operatorname{vec} P_{23})`;
:meth:`TrinocularProblem.to_quadratic` gives it as a :class:`~globalmatch.QuadraticProblem`
with two free blocks, which :func:`~globalmatch.solve_quadratic` also solves (much more
slowly: its Gilmore-Lawler bound is far weaker than the bound used here).
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from globalmatch import _core
from globalmatch import _validation as _v
from globalmatch.solvers.outcome import (
    ChainMatching,
    Status,
    Succeeds,
    gap_and_message,
    pairs_array,
)
from globalmatch.solvers.outcome import readonly as _readonly
from globalmatch.solvers.support import as_support

__all__ = [
    "TrinocularProblem",
    "TrinocularResult",
    "as_trinocular",
    "chain_pairs",
    "solve_trinocular",
]


def _as_shape3(shape: object) -> tuple[int, int, int]:
    if not isinstance(shape, (tuple, list, np.ndarray)):
        raise TypeError(f"`shape` must be (n1, n2, n3), got {type(shape).__name__}")
    if len(shape) != 3:
        raise ValueError(f"`shape` must be (n1, n2, n3), got {len(shape)} entries")
    n1, n2, n3 = (_v.check_int(n, f"shape[{i}]", minimum=0) for i, n in enumerate(shape))
    return n1, n2, n3


def chain_pairs(
    pairs12: tuple[ArrayLike, ArrayLike],
    pairs23: tuple[ArrayLike, ArrayLike],
    *,
    shape: tuple[int, int, int],
) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """Every chain of a pair ``e = (a, b)`` of views 1-2 and a pair ``f = (b, c)`` of views 2-3.

    Parameters
    ----------
    pairs12, pairs23 : (rows, cols)
        The supports, as index arrays.
    shape : (n1, n2, n3)
        Point counts of the three views.

    Returns
    -------
    e, f : ndarray of int64
        Positions in ``pairs12`` and ``pairs23``; chain ``t`` joins ``(a, b) = pairs12[e[t]]``
        to ``(b, c) = pairs23[f[t]]``. Sorted by ``e``, then ``f``. Memory is
        ``O(number of chains)``; nothing ``n1 x n3`` is built.

    Examples
    --------
    >>> from globalmatch.solvers.trinocular import chain_pairs
    >>> e, f = chain_pairs(([0, 1], [0, 0]), ([0, 0, 1], [1, 2, 0]), shape=(2, 2, 3))
    >>> e.tolist(), f.tolist()
    ([0, 0, 1, 1], [0, 1, 0, 1])
    """
    n = _as_shape3(shape)
    r12, c12 = as_support(pairs12, (n[0], n[1]), "pairs12")
    r23, _ = as_support(pairs23, (n[1], n[2]), "pairs23")
    order = np.argsort(r23, kind="stable")
    starts = np.searchsorted(r23[order], np.arange(n[1] + 1))
    counts = np.diff(starts)[c12]
    e = np.repeat(np.arange(len(r12), dtype=np.int64), counts)
    # Position of each chain within the run of its b.
    offset = np.arange(e.size, dtype=np.int64) - np.repeat(np.cumsum(counts) - counts, counts)
    f = order[np.repeat(starts[c12], counts) + offset].astype(np.int64)
    return e, f


@dataclasses.dataclass(frozen=True, eq=False, repr=False)
class TrinocularProblem:
    r"""Minimise :math:`J(P_{12}, P_{23})` over two partial matchings chained through view 2.

    .. math::

        J = \sum_{e} c^{12}_e x_e + \sum_{f} c^{23}_f y_f
            + \sum_{(e, f)} t_{ef}\, x_e\, y_f

    where :math:`x` selects support pairs ``e = (a, b)`` of views 1-2, :math:`y` pairs
    ``f = (b, c)`` of views 2-3 (no point used twice in either, any number of pairs), and the
    triplet cost :math:`t_{ef}` is paid when both pairs of a chain through ``b`` are selected,
    i.e. for each pair ``(a, c)`` of :math:`P_{13} = P_{12} P_{23}`. Unlisted chains cost 0.

    Parameters
    ----------
    shape : (n1, n2, n3)
        Point counts of the views.
    pairs12 : Support or (rows, cols)
        Support of views 1-2: unique pairs ``(a, b)`` (a Support is in its sorted order).
    cost12 : array_like of float, shape (m12,)
        Cost of each pair of ``pairs12`` (negative: the pair is worth selecting on its own).
    pairs23 : Support or (rows, cols)
        Support of views 2-3: unique pairs ``(b, c)``.
    cost23 : array_like of float, shape (m23,)
    triplets : (e, f)
        Chains, as positions in ``pairs12`` and ``pairs23`` whose pairs share ``b`` (see
        :func:`chain_pairs`); unique.
    triplet_cost : array_like of float, shape (n_triplets,)

    Raises
    ------
    TypeError, ValueError
        Wrong types or lengths, indices out of range, repeated pairs or chains, chains whose
        pairs do not share their view-2 point, non-finite costs (the message names the
        argument).

    Examples
    --------
    One point per view; the chain is worth more than its pairs alone:

    >>> from globalmatch.solvers.trinocular import TrinocularProblem, solve_trinocular
    >>> p = TrinocularProblem((1, 1, 1), ([0], [0]), [-1.0], ([0], [0]), [-1.0],
    ...                       triplets=([0], [0]), triplet_cost=[-0.5])
    >>> res = solve_trinocular(p)
    >>> res.status, res.objective, res.triplets.tolist()
    ('optimal', -2.5, [[0, 0, 0]])
    """

    shape: tuple[int, int, int]
    pairs12: tuple[NDArray[np.int64], NDArray[np.int64]]
    cost12: NDArray[np.float64]
    pairs23: tuple[NDArray[np.int64], NDArray[np.int64]]
    cost23: NDArray[np.float64]
    triplets: tuple[NDArray[np.int64], NDArray[np.int64]] = (
        np.zeros(0, np.int64),
        np.zeros(0, np.int64),
    )
    triplet_cost: NDArray[np.float64] = dataclasses.field(default_factory=lambda: np.zeros(0))

    def __post_init__(self) -> None:
        n = _as_shape3(self.shape)
        r12, c12 = as_support(self.pairs12, (n[0], n[1]), "pairs12")
        r23, c23 = as_support(self.pairs23, (n[1], n[2]), "pairs23")
        _v.check_unique_pairs(r12, c12, n[1], "`pairs12`")
        _v.check_unique_pairs(r23, c23, n[2], "`pairs23`")
        w12 = self._costs(self.cost12, len(r12), "cost12", "pairs12")
        w23 = self._costs(self.cost23, len(r23), "cost23", "pairs23")
        e, f = as_support(self.triplets, (len(r12), len(r23)), "triplets")
        if np.any(c12[e] != r23[f]):
            t = int(np.argmax(c12[e] != r23[f]))
            raise ValueError(
                f"`triplets` must chain pairs through the same point of view 2: chain {t} joins "
                f"pairs12[{e[t]}] = ({r12[e[t]]}, {c12[e[t]]}) to pairs23[{f[t]}] = "
                f"({r23[f[t]]}, {c23[f[t]]})"
            )
        _v.check_unique_pairs(e, f, len(r23), "`triplets`")
        w = self._costs(self.triplet_cost, len(e), "triplet_cost", "triplets")
        object.__setattr__(self, "shape", n)
        object.__setattr__(self, "pairs12", (_readonly(r12), _readonly(c12)))
        object.__setattr__(self, "pairs23", (_readonly(r23), _readonly(c23)))
        object.__setattr__(self, "cost12", _readonly(w12))
        object.__setattr__(self, "cost23", _readonly(w23))
        object.__setattr__(self, "triplets", (_readonly(e), _readonly(f)))
        object.__setattr__(self, "triplet_cost", _readonly(w))

    @staticmethod
    def _costs(values: object, m: int, name: str, of: str) -> NDArray[np.float64]:
        w = _v.as_value_array(values, name)
        if len(w) != m:
            raise ValueError(
                f"`{name}` must have one value per entry of `{of}` ({m}), got {len(w)}"
            )
        if not np.all(np.isfinite(w)):
            t = int(np.argmax(~np.isfinite(w)))
            raise ValueError(f"`{name}` must be finite, got {w[t]} at position {t}")
        return w

    def __repr__(self) -> str:
        return (
            f"TrinocularProblem(shape={self.shape}, n_pairs12={len(self.cost12)}, "
            f"n_pairs23={len(self.cost23)}, n_triplets={len(self.triplet_cost)})"
        )

    def value(self, x: ArrayLike, y: ArrayLike) -> float:
        """``J`` at the selected pairs ``x`` (positions in ``pairs12``) and ``y`` (in ``pairs23``)."""
        xi = _v.as_index_array(x, "x")
        yi = _v.as_index_array(y, "y")
        for name, idx, m in (("x", xi, len(self.cost12)), ("y", yi, len(self.cost23))):
            if idx.size and (idx.min() < 0 or idx.max() >= m):
                raise ValueError(f"`{name}` must hold positions in [0, {m}), got {idx.tolist()}")
        sx = np.zeros(len(self.cost12), bool)
        sy = np.zeros(len(self.cost23), bool)
        sx[xi] = True
        sy[yi] = True
        e, f = self.triplets
        chained = sx[e] & sy[f]
        return float(
            self.cost12[sx].sum() + self.cost23[sy].sum() + self.triplet_cost[chained].sum()
        )

    def save(self, path: Any) -> None:
        """Write the problem to a ``.npz`` file (read it with :meth:`load`).

        Examples
        --------
        >>> import os, tempfile
        >>> from globalmatch.solvers.trinocular import TrinocularProblem
        >>> p = TrinocularProblem((1, 1, 1), ([0], [0]), [-1.0], ([0], [0]), [-1.0],
        ...                       triplets=([0], [0]), triplet_cost=[-0.5])
        >>> path = os.path.join(tempfile.mkdtemp(), "t.npz")
        >>> p.save(path)
        >>> TrinocularProblem.load(path)
        TrinocularProblem(shape=(1, 1, 1), n_pairs12=1, n_pairs23=1, n_triplets=1)
        """
        from globalmatch.solvers.problem_file import write_problem_file

        names = ("rows12", "cols12", "rows23", "cols23", "triplets12", "triplets23")
        pairs = (*self.pairs12, *self.pairs23, *self.triplets)
        arrays: dict[str, Any] = dict(zip(names, (np.asarray(a) for a in pairs)))
        arrays.update(
            kind=np.array(["trinocular"]),
            shape=np.array(self.shape, dtype=np.int64),
            cost12=np.asarray(self.cost12),
            cost23=np.asarray(self.cost23),
            triplet_cost=np.asarray(self.triplet_cost),
        )
        write_problem_file(path, arrays)

    @classmethod
    def load(cls, path: Any) -> TrinocularProblem:
        """Read a problem written by :meth:`save` (validated like a new problem).

        Raises
        ------
        ValueError
            Not a trinocular problem file, or one of another format version.
        """
        from globalmatch.solvers.problem_file import read_problem_file

        keys = ("kind", "shape", "rows12", "cols12", "cost12", "rows23", "cols23", "cost23")
        d = read_problem_file(path, (*keys, "triplets12", "triplets23", "triplet_cost"))
        if str(d["kind"][0]) != "trinocular":
            raise ValueError(f"`path` {path} holds a {d['kind'][0]} problem, not a trinocular one")
        return cls(
            tuple(int(n) for n in d["shape"]),  # type: ignore[arg-type]
            (d["rows12"], d["cols12"]),
            d["cost12"],
            (d["rows23"], d["cols23"]),
            d["cost23"],
            triplets=(d["triplets12"], d["triplets23"]),
            triplet_cost=d["triplet_cost"],
        )

    def to_quadratic(self) -> Any:
        """The same objective as a :class:`~globalmatch.QuadraticProblem` with two free blocks.

        Variables: the pairs of ``pairs12``, then those of ``pairs23``; each triplet cost is
        split evenly between ``Q[e, m12 + f]`` and ``Q[m12 + f, e]``.
        """
        import scipy.sparse as sp

        from globalmatch.solvers.quadratic_problem import Block, QuadraticProblem

        n1, n2, n3 = self.shape
        m1, m2 = len(self.cost12), len(self.cost23)
        e, f = self.triplets
        half = self.triplet_cost / 2.0
        q = sp.coo_matrix(
            (np.r_[half, half], (np.r_[e, m1 + f], np.r_[m1 + f, e])), shape=(m1 + m2, m1 + m2)
        ).tocsr()
        blocks = (
            Block((n1, n2), rows=self.pairs12[0], cols=self.pairs12[1], constraint="free"),
            Block((n2, n3), rows=self.pairs23[0], cols=self.pairs23[1], constraint="free"),
        )
        return QuadraticProblem(blocks, q, c=np.r_[self.cost12, self.cost23])


@dataclasses.dataclass(frozen=True, eq=False, repr=False)
class TrinocularResult(ChainMatching, Succeeds):
    """What :func:`solve_trinocular` returns.

    Attributes
    ----------
    shape : (int, int, int)
        ``(n1, n2, n3)``, the number of points of each view.
    index12, index23 : ndarray of int64
        Selected positions in the problem's ``pairs12`` and ``pairs23``, increasing.
    blocks : tuple of 2 ndarray of int64
        ``(pairs12, pairs23)``: the matching of each view pair (property; ``block_shapes``
        is ``((n1, n2), (n2, n3))``).
    pairs : ndarray of int64, shape (k12 + k23, 2)
        Both matchings in the indices of the block-diagonal problem, as for
        :class:`~globalmatch.QuadraticResult` (property; ``row_ind``, ``col_ind`` likewise).
    pairs12 : ndarray of int64, shape (k12, 2)
        Matched ``(a, b)`` of views 1-2, sorted by ``a``.
    pairs23 : ndarray of int64, shape (k23, 2)
        Matched ``(b, c)`` of views 2-3, sorted by ``b``.
    triplets : ndarray of int64, shape (t, 3)
        The chains ``(a, b, c)`` (points matched in all three views), sorted by ``a``.
    objective : float
    lower_bound : float
        A proven lower bound on the global minimum.
    gap : float
        ``(objective - lower_bound) / max(1, |objective|)``.
    status : Status
        ``"optimal"``, ``"time_limit"``, ``"node_limit"`` or ``"interrupted"``.
    success : bool
        True when ``status`` is a success (property).
    nodes : int
        Branch-and-bound nodes bounded.
    root_bound : float
        The Lagrangian (three-index LP) bound at the root.
    nit : int
        Relaxed assignments solved (subgradient steps).
    time : float
        Seconds in the solver.
    message : str
    """

    shape: tuple[int, int, int]
    index12: NDArray[np.int64]
    index23: NDArray[np.int64]
    pairs12: NDArray[np.int64]
    pairs23: NDArray[np.int64]
    triplets: NDArray[np.int64]
    objective: float
    lower_bound: float
    gap: float
    status: Status
    nodes: int
    root_bound: float
    nit: int
    time: float
    message: str

    def __repr__(self) -> str:
        return (
            f"TrinocularResult(objective={self.objective!r}, lower_bound={self.lower_bound!r}, "
            f"status={self.status!r}, pairs12={len(self.pairs12)}, pairs23={len(self.pairs23)}, "
            f"triplets={len(self.triplets)}, nodes={self.nodes})"
        )


def solve_trinocular(
    problem: TrinocularProblem,
    *,
    time_limit: float | None = None,
    node_limit: int | None = None,
    tol: float = 1e-6,
) -> TrinocularResult:
    r"""Globally minimise a :class:`TrinocularProblem`, with a proven lower bound.

    Parameters
    ----------
    problem : TrinocularProblem
    time_limit : float, optional
        Seconds. Reaching it is an outcome (``status="time_limit"``), not an error.
    node_limit : int, optional
        Largest number of branch-and-bound nodes bounded.
    tol : float, default 1e-6
        Relative gap at which the search stops as optimal.

    Returns
    -------
    TrinocularResult

    Notes
    -----
    Each point ``b`` of view 2 takes one option: a pair ``(a, b)`` or none, and a pair
    ``(b, c)`` or none. In these option variables :math:`J` is linear and exact (each product
    :math:`x_e y_f` is one option), and the only constraints left are that no ``a`` and no
    ``c`` is used twice: the LP relaxation is the three-index assignment LP, with no
    linearisation gap. Relaxing the ``a`` constraints with multipliers :math:`\mu_a \ge 0`
    leaves a free bipartite assignment between views 2 and 3 (solved exactly by the linear
    solver); its value minus :math:`\sum_a \mu_a` bounds the optimum for every
    :math:`\mu \ge 0`, and its maximum over :math:`\mu` is the LP bound. Projected subgradient
    steps (Polyak's step towards the incumbent) raise it. Branch-and-bound fixes the pair of a
    point ``a`` (one child per pair, one leaving ``a`` unmatched); incumbents come from
    alternating exact assignments (the best :math:`P_{12}` given :math:`P_{23}`, and back),
    which never increase :math:`J`. On vision instances the LP is usually integral, and the
    root closes the gap. The solver runs in Rust without the GIL and polls Ctrl-C.

    Examples
    --------
    Two candidates for point 0 of view 1; only one of them is confirmed by view 3:

    >>> from globalmatch.solvers.trinocular import TrinocularProblem, solve_trinocular
    >>> p = TrinocularProblem(
    ...     (1, 2, 1),
    ...     pairs12=([0, 0], [0, 1]), cost12=[-1.0, -1.2],
    ...     pairs23=([0, 1], [0, 0]), cost23=[-1.0, -1.0],
    ...     triplets=([0, 1], [0, 1]), triplet_cost=[-1.0, 2.0])
    >>> res = solve_trinocular(p)
    >>> res.status, res.objective, res.triplets.tolist(), res.pairs23.tolist()
    ('optimal', -3.0, [[0, 0, 0]], [[0, 0]])
    """
    if not isinstance(problem, TrinocularProblem):
        raise TypeError(f"`problem` must be a TrinocularProblem, got {type(problem).__name__}")
    return _solve_checked(
        problem,
        time_limit=_v.check_optional_limit(time_limit, "time_limit"),
        node_limit=_v.check_optional_count(node_limit, "node_limit"),
        tol=_v.check_positive_float(tol, "tol"),
    )


def _solve_checked(
    problem: TrinocularProblem, *, time_limit: float | None, node_limit: int | None, tol: float
) -> TrinocularResult:
    """:func:`solve_trinocular` on options already checked (by it, or by
    :func:`~globalmatch.solve_quadratic` for a chained problem)."""
    (r12, c12), (r23, c23) = problem.pairs12, problem.pairs23
    e, f = problem.triplets
    out = _core.solve_trinocular(
        list(problem.shape),
        r12,
        c12,
        problem.cost12,
        r23,
        c23,
        problem.cost23,
        e,
        f,
        problem.triplet_cost,
        time_limit=time_limit,
        node_limit=node_limit,
        tol=tol,
        root_iterations=3000,
        node_iterations=300,
    )
    x = np.asarray(out["x"], dtype=np.int64)
    y = np.asarray(out["y"], dtype=np.int64)
    p12 = pairs_array(r12[x], c12[x])
    p23 = pairs_array(r23[y], c23[y])
    p12 = p12[np.argsort(p12[:, 0], kind="stable")]
    p23 = p23[np.argsort(p23[:, 0], kind="stable")]
    c_of_b = np.full(problem.shape[1], -1, dtype=np.int64)
    c_of_b[p23[:, 0]] = p23[:, 1]
    chained = c_of_b[p12[:, 1]] >= 0
    triplets = np.column_stack((p12[chained], c_of_b[p12[chained, 1]])).astype(np.int64)
    objective = float(out["objective"])
    lower = float(out["lower_bound"])
    status: Status = out["status"]  # type: ignore[assignment]
    gap, message = gap_and_message(status, objective, lower, "matching")
    return TrinocularResult(
        shape=problem.shape,
        index12=_readonly(x),
        index23=_readonly(y),
        pairs12=_readonly(p12),
        pairs23=_readonly(p23),
        triplets=_readonly(triplets.reshape(-1, 3)),
        objective=objective,
        lower_bound=lower,
        gap=gap,
        status=status,
        nodes=int(out["nodes"]),
        root_bound=float(out["root_bound"]),
        nit=int(out["iterations"]),
        time=float(out["seconds"]),
        message=message,
    )


def as_trinocular(problem: Any) -> TrinocularProblem | None:
    """The :class:`TrinocularProblem` of a :class:`~globalmatch.QuadraticProblem` with the
    chained structure, or None.

    The structure: two free blocks of shapes ``(n1, n2)`` and ``(n2, n3)``, and ``Q`` coupling
    only a pair ``(a, b)`` of the first with a pair ``(b, c)`` of the second through the same
    ``b`` (diagonal entries are allowed: at a vertex :math:`q_v^2 = q_v`, so they join ``c``).
    Each triplet cost is ``2 Q[e, m12 + f]`` (both halves of the symmetric ``Q``).
    :func:`~globalmatch.solve_quadratic` uses it to solve such problems with the trinocular
    solver's Lagrangian bound.

    Examples
    --------
    >>> import globalmatch as gm
    >>> from globalmatch.solvers.trinocular import as_trinocular
    >>> p = gm.TrinocularProblem((1, 1, 1), ([0], [0]), [-1.0], ([0], [0]), [-1.0],
    ...                          triplets=([0], [0]), triplet_cost=[-0.5])
    >>> as_trinocular(p.to_quadratic())
    TrinocularProblem(shape=(1, 1, 1), n_pairs12=1, n_pairs23=1, n_triplets=1)
    >>> as_trinocular(gm.QuadraticProblem.from_qap([[0, 1], [1, 0]], [[0, 2], [2, 0]])) is None
    True
    """
    blocks: tuple[Any, ...] = tuple(getattr(problem, "blocks", ()))
    if len(blocks) != 2 or any(b.constraint != "free" for b in blocks):
        return None
    b12, b23 = blocks
    if b12.shape[1] != b23.shape[0]:
        return None
    m1 = b12.nnz
    q = problem.Q.tocsr()
    q.sum_duplicates()
    q = q.tocoo()
    i, j, v = q.row.astype(np.int64), q.col.astype(np.int64), q.data
    nonzero = v != 0
    i, j, v = i[nonzero], j[nonzero], v[nonzero]
    diag = i == j
    cross = (i < m1) & (j >= m1)
    if not np.all(diag | cross | ((i >= m1) & (j < m1))):
        return None  # couplings within a block
    e, f, t = i[cross], j[cross] - m1, 2.0 * v[cross]
    if np.any(b12.cols[e] != b23.rows[f]):
        return None  # couplings between pairs through different points of view 2
    c = np.array(problem.c, dtype=np.float64)
    np.add.at(c, i[diag], v[diag])
    return TrinocularProblem(
        (b12.shape[0], b12.shape[1], b23.shape[1]),
        (b12.rows, b12.cols),
        c[:m1],
        (b23.rows, b23.cols),
        c[m1:],
        triplets=(e, f),
        triplet_cost=t,
    )
