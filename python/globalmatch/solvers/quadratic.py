"""Solve quadratic criteria over partial permutations globally: :func:`solve_quadratic`.

Branch-and-bound (``"bnb"``), extreme-point ranking (``"ranking"``) or Frank-Wolfe
(``"frank_wolfe"``) on a :class:`~globalmatch.QuadraticProblem`; a :class:`QuadraticResult`
carries the lower bound, the gap and which solver ran (``solved_by``). The problem types are in
:mod:`globalmatch.solvers.quadratic_problem`, the concavification in
:mod:`globalmatch.solvers.concave`, general C^2 criteria in :mod:`globalmatch.solvers.c2`.

The algorithms run in Rust (``globalmatch._core``), without the GIL, interruptible by Ctrl-C.
"""

from __future__ import annotations

import dataclasses
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from globalmatch import _core
from globalmatch import _validation as _v
from globalmatch.solvers.concave import concavify
from globalmatch.solvers.outcome import (
    BlockMatchings,
    Status,
    Succeeds,
    gap_and_message,
    pairs_array,
)
from globalmatch.solvers.quadratic_problem import QuadraticProblem
from globalmatch.solvers.trinocular import TrinocularResult, _solve_checked, as_trinocular

__all__ = ["QuadraticResult", "solve_quadratic"]

Method = Literal["bnb", "ranking", "frank_wolfe"]
SolvedBy = Literal["bnb", "ranking", "frank_wolfe", "trinocular", "qap"]


@dataclasses.dataclass(frozen=True, eq=False, repr=False)
class QuadraticResult(BlockMatchings, Succeeds):
    """What :func:`solve_quadratic` returns: the best vertex found and its certificate.

    Attributes
    ----------
    blocks : tuple of ndarray of int64, shape (k_b, 2)
        The matching of each block as ``(row, col)`` pairs in the block's own indices, sorted
        by row.
    block_shapes : tuple of (int, int)
        The shape of each block.
    pairs : ndarray of int64, shape (k, 2)
        All pairs in the block-diagonal problem's indices (property; ``row_ind``, ``col_ind``
        likewise).
    x : ndarray of float64, shape (n_vars,)
        The same vertex as a 0/1 vector over the variables.
    objective : float
        :math:`J` at that vertex.
    lower_bound : float
        A proven lower bound on the global minimum.
    gap : float
        ``(objective - lower_bound) / max(1, |objective|)`` (0 when optimal).
    status : Status
        ``"optimal"`` (the gap is closed), ``"time_limit"``, ``"node_limit"``,
        ``"interrupted"`` (Ctrl-C), or ``"heuristic"`` (Frank-Wolfe, gap not closed).
    success : bool
        True when ``status`` is a success (property).
    nodes : int
        Branch-and-bound nodes bounded (``solved_by`` ``"bnb"``, ``"qap"`` or
        ``"trinocular"``); 0 for ``"ranking"`` and ``"frank_wolfe"``.
    nit : int
        Iterations: vertices ranked (``"ranking"``), linear assignments solved
        (``"frank_wolfe"``; for :func:`~globalmatch.minimize_c2`, evaluations of ``fun``),
        relaxed assignments of the Lagrangian bound (``"trinocular"``); 0 for ``"bnb"`` and
        ``"qap"``.
    root_bound : float
        The bound of the root: Gilmore-Lawler, or the trinocular Lagrangian bound.
    time : float
        Seconds in the solver.
    method : str
        The method asked for.
    solved_by : str
        The solver that ran: the ``method``, or ``"trinocular"`` when ``method="bnb"``
        recognised the chained three-view structure (:func:`globalmatch.solve_trinocular`).
    message : str
    """

    blocks: tuple[NDArray[np.int64], ...]
    block_shapes: tuple[tuple[int, int], ...]
    x: NDArray[np.float64]
    objective: float
    lower_bound: float
    gap: float
    status: Status
    nodes: int
    nit: int
    root_bound: float
    time: float
    method: str
    solved_by: SolvedBy
    message: str

    def __repr__(self) -> str:
        return (
            f"QuadraticResult(objective={self.objective!r}, lower_bound={self.lower_bound!r}, "
            f"status={self.status!r}, nodes={self.nodes}, nit={self.nit}, "
            f"method={self.method!r}, solved_by={self.solved_by!r})"
        )


def solve_quadratic(
    problem: QuadraticProblem,
    *,
    method: Method = "bnb",
    time_limit: float | None = None,
    node_limit: int | None = None,
    rng: Any = None,
    n_starts: int = 8,
    max_iter: int = 1000,
    eps: Literal["diagonal", "eigen"] | ArrayLike = "diagonal",
    local_search: bool = True,
    reformulate: bool = True,
    tol: float = 1e-9,
    structured: bool = True,
) -> QuadraticResult:
    r"""Globally minimise :math:`J(q) = q^T Q q + c^T q` over the partial permutations.

    .. math::

        \min_q \; q^T Q q + c^T q \quad \text{s.t.} \quad q \text{ a vertex of }
        \mathcal{P}_1 \times \dots \times \mathcal{P}_B

    where :math:`\mathcal{P}_b` is the polytope of block ``b``'s matchings in its family.

    Parameters
    ----------
    problem : QuadraticProblem
    method : {"bnb", "ranking", "frank_wolfe"}, default "bnb"
        ``"bnb"``: best-first branch-and-bound with Gilmore-Lawler bounds (exact). Problems
        with the chained structure of three views (two free blocks ``(n1, n2)``, ``(n2, n3)``
        coupled only through shared points of the middle set; see
        :func:`globalmatch.solvers.trinocular.as_trinocular`) are solved by
        :func:`globalmatch.solve_trinocular` instead, whose Lagrangian bound is far stronger
        (unless ``structured=False``); the result says so (``solved_by="trinocular"``, its
        ``nodes``, ``nit`` and ``root_bound`` those of that solver). Problems made by
        :meth:`~globalmatch.QuadraticProblem.from_qap` go to the dedicated dense Koopmans-Beckmann solver
        (``solved_by="qap"``; see Notes).
        ``"ranking"``: the paper's extreme-point ranking (Cabot & Francis) on the root
        Gilmore-Lawler underestimator, vertices in order by Murty's k-best (exact; practical
        when the root bound is tight). ``"frank_wolfe"``: the multi-start heuristic alone,
        with the root bound as its certificate.
    time_limit : float, optional
        Seconds. Reaching it is an outcome (``status="time_limit"``), not an error.
    node_limit : int, optional
        Largest number of branch-and-bound nodes bounded (``"bnb"``, counted in ``nodes``)
        or of vertices ranked (``"ranking"``, counted in ``nit``); reaching it is an outcome
        (``status="node_limit"``).
    rng : None, int, or numpy.random.Generator
        Seeds the random starts (None: seed 0, so results are reproducible).
    n_starts : int, default 8
        Frank-Wolfe starts (the incumbent of the exact methods).
    max_iter : int, default 1000
        Frank-Wolfe steps per start.
    eps : {"diagonal", "eigen"} or array_like, default "diagonal"
        Concavification used by Frank-Wolfe (see :func:`~globalmatch.concavify`), or the weights.
    local_search : bool, default True
        Pair-exchange local search between Frank-Wolfe phases.
    reformulate : bool, default True
        For ``"bnb"`` and ``"ranking"`` on a single full-permutation block (square, every row
        matched, full support, up to 1600 variables, as QAPs): first apply up to 50 rounds of
        the dual reformulation of Carraresi & Malucelli, an objective equal at every vertex
        whose Gilmore-Lawler bounds are larger (the rounds stop early once one closes less
        than 1% of the gap to the Frank-Wolfe incumbent).
    tol : float, default 1e-9
        Relative gap at which the search stops as optimal.
    structured : bool, default True
        With ``method="bnb"``, recognise structures that have a dedicated exact solver (a
        problem from :meth:`~globalmatch.QuadraticProblem.from_qap`, the chained three-view structure) and
        use it; ``False`` always runs the general sparse Gilmore-Lawler branch-and-bound.

    Returns
    -------
    QuadraticResult

    Raises
    ------
    TypeError, ValueError
        Bad options (names the argument).

    Notes
    -----
    *Frank-Wolfe* on :math:`J_\varepsilon`: at a vertex :math:`x` the linear assignment
    :math:`y = \arg\min_y \nabla J_\varepsilon(x)^T y` is a vertex with
    :math:`J(y) < J(x)` whenever it improves the linearisation (concavity), so the iterates
    move from vertex to vertex; a pair-exchange local search (swap two columns, move a pair
    to a free row or column, add or drop a pair in free blocks) runs between phases; starts
    are the minimiser of :math:`c_i + Q_{ii}` and vertices of random linear costs.

    *Bounds*: for a node with forced pairs :math:`F` and free pairs :math:`V`,
    :math:`J(x) \ge J(F) + \min_x \sum_v l_v x_v` with
    :math:`l_v = c_v + Q_{vv} + 2 \sum_{f \in F} Q_{vf} + \min_y \sum_{j \in V} Q_{vj} y_j`,
    the inner minimum over the completions that select :math:`v` (one exact linear assignment
    per coupled block) and the outer one a linear assignment on the same polytope
    (Gilmore-Lawler). On a single full-permutation block the objective is first rewritten
    (``reformulate``): the LP duals :math:`\alpha, \beta` of each inner problem move
    :math:`\sum \alpha + \sum \beta` into :math:`c_v` and leave reduced couplings
    :math:`R_{vj} \ge 0`, replaced by :math:`(R + R^T) / 2`; the value at every vertex is
    unchanged (every row and column is matched once) and the bound never decreases.
    Branching on the undecided row (or, when every column is matched, column) with fewest
    children surviving the reduced-cost test; on a square block the children's inner problems
    are warm-started from the parent's (one augmenting path each); incumbents from Frank-Wolfe
    and from every bound's vertex, improved by local search at expanded nodes (backing off
    while it finds nothing).

    *Dense QAP* (``solved_by="qap"``, problems from :meth:`~globalmatch.QuadraticProblem.from_qap`): the
    objective :math:`\sum_{ik} A_{ik} B_{p(i) p(k)}` is searched depth first. The incumbent
    comes from robust tabu search (Taillard) from 4 seeded starts and from every node's bound
    assignment. The bound is Gilmore-Lawler in Koopmans-Beckmann form: the placed facilities'
    interactions are kept as linear costs, the free-free part of facility :math:`i` at
    location :math:`j` is bounded by the minimal scalar product of row :math:`i` of
    :math:`A` and row :math:`j` of :math:`B` on the free facilities and locations (sorted
    once), and one :math:`m \times m` assignment on the sum bounds the node
    (:math:`O(m^3)`). The root also gets a dual-ascent bound (Hahn & Grant style, on the
    level-1 RLT form :math:`k + \sum l_{ab} x_{ab} + \sum r_{abcd} x_{ab} x_{cd}`, equal to
    the cost at every permutation: spread the linear costs over the couplings, balance each
    coupling with its twin, move each coupling matrix's assignment value into :math:`l` and
    the outer assignment's into :math:`k`; :math:`O(m^5)` per round, up to 100 rounds),
    followed by up to 150 subgradient steps on the twin transfers (the Lagrangian of the
    level-1 RLT relaxation with the twin equalities dualised; Polyak steps towards the
    incumbent). When it closes at least half the gap that Gilmore-Lawler leaves at the root,
    every node uses dual ascent (children inherit the reduced form, up to 8 rounds each, in
    which only the pairs cheaper than the gap get an assignment per coupling matrix, the
    others their row minima); otherwise the nodes below the root use Gilmore-Lawler. Children are pruned by the assignment's reduced
    costs; the search branches on the free facility or location with the fewest surviving
    children; near the root, when ``B`` has automorphisms (found by a bounded search), a
    facility is placed on one location per orbit of those fixing the placed locations; with
    integer ``A`` and ``B`` bounds are rounded up. ``n_starts``, ``max_iter``, ``eps``,
    ``local_search`` and ``reformulate`` do not apply there.
    The solver polls Ctrl-C every 20 ms; an interrupted solve returns its
    incumbent and bound with ``status="interrupted"``.

    References
    ----------
    .. [1] J. Maciel and J. P. Costeira, "A global solution to sparse correspondence
           problems", IEEE TPAMI 25(2):187-199, 2003 (Secs. 2.7, 2.10, 3).
    .. [2] P. C. Gilmore, "Optimal and suboptimal algorithms for the quadratic assignment
           problem", J. SIAM 10(2):305-313, 1962; E. L. Lawler, "The quadratic assignment
           problem", Management Science 9(4):586-599, 1963.
    .. [3] P. Carraresi and F. Malucelli, "A new lower bound for the quadratic assignment
           problem", Operations Research 40(Suppl. 1):S22-S27, 1992.
    .. [4] A. V. Cabot and R. L. Francis, "Solving certain nonconvex quadratic minimization
           problems by ranking the extreme points", Operations Research 18(1):82-86, 1970.
    .. [5] P. Hahn and T. Grant, "Lower bounds for the quadratic assignment problem based
           upon a dual formulation", Operations Research 46(6):912-922, 1998.
    .. [6] E. D. Taillard, "Robust taboo search for the quadratic assignment problem",
           Parallel Computing 17:443-455, 1991.

    Examples
    --------
    A 4-point QAP (distances between two squares, one relabelled):

    >>> import numpy as np
    >>> import globalmatch as gm
    >>> A = np.array([[0, 1, 2, 1], [1, 0, 1, 2], [2, 1, 0, 1], [1, 2, 1, 0.]])
    >>> perm = [2, 0, 3, 1]
    >>> B = A[np.ix_(np.argsort(perm), np.argsort(perm))] + 1.0
    >>> res = gm.solve_quadratic(gm.QuadraticProblem.from_qap(-A, B))
    >>> res.status, res.objective, res.gap
    ('optimal', -40.0, 0.0)
    >>> res.solved_by                          # from_qap problems: the dense QAP solver
    'qap'
    >>> q = res.pairs[:, 1]                    # perm, or perm composed with a square symmetry
    >>> float(np.sum(-A * B[np.ix_(q, q)]))
    -40.0
    """
    if not isinstance(problem, QuadraticProblem):
        raise TypeError(f"`problem` must be a QuadraticProblem, got {type(problem).__name__}")
    method = _v.check_choice(method, "method", ("bnb", "ranking", "frank_wolfe"))  # type: ignore[assignment]
    time_limit = _v.check_optional_limit(time_limit, "time_limit")
    node_limit = _v.check_optional_count(node_limit, "node_limit")
    options: dict[str, Any] = {
        "n_starts": _v.check_positive_int(n_starts, "n_starts"),
        "max_iter": _v.check_positive_int(max_iter, "max_iter"),
        "local_search": _v.check_bool(local_search, "local_search"),
        "reformulate": 50 if _v.check_bool(reformulate, "reformulate") else 0,
        "tol": _v.check_positive_float(tol, "tol"),
        "seed": int(_v.as_rng(rng).integers(0, 2**63 - 1)),
    }
    if method == "bnb" and _v.check_bool(structured, "structured"):
        qap = getattr(problem, "_qap", None)
        if qap is not None:
            out = _core.solve_qap(
                np.ascontiguousarray(qap[0], dtype=np.float64),
                np.ascontiguousarray(qap[1], dtype=np.float64),
                time_limit=time_limit,
                node_limit=node_limit,
                tol=options["tol"],
                seed=options["seed"],
            )
            return _result(problem, out, method, solved_by="qap")
        chained = as_trinocular(problem)
        if chained is not None:
            res = _solve_checked(
                chained, time_limit=time_limit, node_limit=node_limit, tol=options["tol"]
            )
            return _from_trinocular(problem, res)
    out = _core.solve_quadratic(
        *problem._core_args(),
        method="heuristic" if method == "frank_wolfe" else method,
        time_limit=time_limit,
        node_limit=node_limit,
        eps=_concave_weights(problem, eps),
        **options,
    )
    return _result(problem, out, method)


def _concave_weights(problem: QuadraticProblem, eps: object) -> NDArray[np.float64] | None:
    """The concavification weights for Frank-Wolfe; None: the core computes the diagonal ones
    itself (no second pass over Q from here)."""
    if isinstance(eps, str):
        choice = _v.check_choice(eps, "eps", ("diagonal", "eigen"))
        return (
            None
            if choice == "diagonal"
            else np.ascontiguousarray(concavify(problem, method="eigen").eps, dtype=np.float64)
        )
    return np.ascontiguousarray(_v.as_linear_term(eps, problem.n_vars, "eps"), dtype=np.float64)


def _from_trinocular(problem: QuadraticProblem, res: TrinocularResult) -> QuadraticResult:
    """The trinocular solver's result as the result of the chained quadratic problem."""
    x = np.zeros(problem.n_vars)
    x[res.index12] = 1.0
    x[problem.blocks[0].nnz + res.index23] = 1.0
    return QuadraticResult(
        blocks=(res.pairs12, res.pairs23),
        block_shapes=tuple(b.shape for b in problem.blocks),
        x=x,
        objective=res.objective,
        lower_bound=res.lower_bound,
        gap=res.gap,
        status=res.status,
        nodes=res.nodes,
        nit=res.nit,
        root_bound=res.root_bound,
        time=res.time,
        method="bnb",
        solved_by="trinocular",
        message=f"{res.message}; chained blocks: solved by the trinocular solver",
    )


def _result(
    problem: QuadraticProblem, out: Any, method: str, solved_by: str | None = None
) -> QuadraticResult:
    vars_ = np.asarray(out["vars"], dtype=np.int64)
    x = np.zeros(problem.n_vars)
    x[vars_] = 1.0
    offsets = problem.offsets
    blocks = []
    for b, blk in enumerate(problem.blocks):
        local = vars_[(vars_ >= offsets[b]) & (vars_ < offsets[b + 1])] - offsets[b]
        pairs = pairs_array(blk.rows[local], blk.cols[local])
        blocks.append(pairs[np.argsort(pairs[:, 0], kind="stable")])
    objective = float(out["objective"])
    lower = float(out["lower_bound"])
    status: Status = out["status"]
    gap, message = gap_and_message(status, objective, lower, "vertex")
    # The core counts what its method repeats: nodes of a search, iterations otherwise.
    count = int(out["nodes"])
    counts_iterations = method in ("ranking", "frank_wolfe")
    return QuadraticResult(
        blocks=tuple(blocks),
        block_shapes=tuple(blk.shape for blk in problem.blocks),
        x=x,
        objective=objective,
        lower_bound=lower,
        gap=float(gap),
        status=status,
        nodes=0 if counts_iterations else count,
        nit=count if counts_iterations else 0,
        root_bound=float(out["root_bound"]),
        time=float(out["seconds"]),
        method=method,
        solved_by=solved_by or method,  # type: ignore[arg-type]
        message=message if solved_by is None else f"{message}; solved by the dense QAP solver",
    )
