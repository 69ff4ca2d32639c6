"""Quadratic criteria over partial permutations: problem, concavification, global solvers.

- :class:`Block`: the support pairs of one image pair and its constraint family.
- :class:`QuadraticProblem`: :math:`J(q) = q^T Q q + c^T q` over the support pairs of one or
  more blocks (:meth:`QuadraticProblem.from_qap` builds a Koopmans-Beckmann QAP).
- :func:`concavify`: :math:`J_\\varepsilon`, equal to :math:`J` at the vertices and concave.
- :func:`solve_quadratic`: branch-and-bound (``"bnb"``), extreme-point ranking
  (``"ranking"``) or Frank-Wolfe (``"frank_wolfe"``); returns a :class:`QuadraticResult`
  with the lower bound and the gap.

The algorithms run in Rust (``globalmatch._core``), without the GIL, interruptible by Ctrl-C.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from globalmatch import _core
from globalmatch import _validation as _v
from globalmatch.errors import InfeasibleError

__all__ = [
    "Block",
    "ConcaveProblem",
    "QuadraticProblem",
    "QuadraticResult",
    "concavify",
    "minimize_c2",
    "solve_quadratic",
]

Method = Literal["bnb", "ranking", "frank_wolfe"]
STATUSES = ("optimal", "time_limit", "node_limit", "interrupted", "heuristic")
_FORMAT_VERSION = 1


def _readonly(arr: NDArray[Any]) -> NDArray[Any]:
    view = arr.view()
    view.flags.writeable = False
    return view


def _write_problem_file(path: Any, arrays: dict[str, Any]) -> None:
    """Write a problem file: the arrays and the format version, as a compressed ``.npz``."""
    file = _v.as_file_path(path, "path")
    with open(file, "wb") as fh:
        np.savez_compressed(fh, format=np.array([_FORMAT_VERSION]), **arrays)


def _read_problem_file(path: Any, required: tuple[str, ...]) -> dict[str, Any]:
    """Read a problem file written by :func:`_write_problem_file`, with the ``required`` keys."""
    file = _v.as_file_path(path, "path")
    try:
        with np.load(file, allow_pickle=False) as z:
            data = {k: z[k] for k in z.files}
    except (OSError, ValueError) as exc:
        raise ValueError(f"`path` {file} is not a globalmatch problem file: {exc}") from None
    if "format" not in data or int(data["format"][0]) != _FORMAT_VERSION:
        raise ValueError(
            f"`path` {file} is not a globalmatch problem file of format {_FORMAT_VERSION}"
        )
    missing = [k for k in required if k not in data]
    if missing:
        raise ValueError(f"`path` {file} is not this kind of problem file (no {missing[0]!r})")
    return data


@dataclasses.dataclass(frozen=True, eq=False, repr=False)
class Block:
    """The support pairs of one block (an image pair) and its constraint family.

    Parameters
    ----------
    shape : (int, int)
        ``(n_rows, n_cols)``: the point counts of the two sets.
    rows, cols : array_like of int, shape (m,)
        The support pairs ``(rows[e], cols[e])``, unique. They are the block's variables, in
        this order.
    constraint : {"k", "rows", "free"}, default "k"
        Exactly ``k`` pairs, every row matched, or any number of pairs.
    k : int, optional
        Only with ``constraint="k"``; default: the largest number of disjoint pairs the
        support admits.

    Examples
    --------
    >>> import globalmatch as gm
    >>> gm.Block((2, 2), rows=[0, 0, 1], cols=[0, 1, 1], constraint="rows")
    Block(shape=(2, 2), nnz=3, constraint='rows', k=None)
    """

    shape: tuple[int, int]
    rows: NDArray[np.int64]
    cols: NDArray[np.int64]
    constraint: str = "k"
    k: int | None = None

    def __post_init__(self) -> None:
        shape = _v.as_shape(self.shape, "shape")
        rows, cols = _v.check_pairs(self.rows, self.cols, shape, "rows", "cols")
        constraint = _v.check_constraint(self.constraint)
        _v.check_rows_fit(constraint, shape)
        k = _v.check_k(self.k, constraint, shape)
        _v.check_unique_pairs(rows, cols, shape[1], "`rows`, `cols`")
        object.__setattr__(self, "shape", shape)
        object.__setattr__(self, "rows", _readonly(rows))
        object.__setattr__(self, "cols", _readonly(cols))
        object.__setattr__(self, "constraint", constraint)
        object.__setattr__(self, "k", k)

    def __repr__(self) -> str:
        return (
            f"Block(shape={self.shape}, nnz={self.nnz}, constraint={self.constraint!r}, k={self.k})"
        )

    @property
    def nnz(self) -> int:
        """Number of support pairs (variables of the block)."""
        return int(self.rows.shape[0])

    @classmethod
    def full(cls, n_rows: int, n_cols: int, *, constraint: str = "k", k: int | None = None):
        """Every pair of an ``n_rows x n_cols`` block, in row-major order."""
        rows = np.repeat(np.arange(n_rows, dtype=np.int64), n_cols)
        cols = np.tile(np.arange(n_cols, dtype=np.int64), n_rows)
        return cls((n_rows, n_cols), rows, cols, constraint=constraint, k=k)

    def _core_tuple(self) -> tuple[Any, ...]:
        return (
            self.shape[0],
            self.shape[1],
            np.ascontiguousarray(self.rows),
            np.ascontiguousarray(self.cols),
            self.constraint,
            self.k,
        )


@dataclasses.dataclass(frozen=True, eq=False, repr=False)
class QuadraticProblem:
    r"""Minimise :math:`J(q) = q^T Q q + c^T q` over the vertices of the blocks' polytope.

    The variables :math:`q` are the support pairs of every block, concatenated in block order
    (block ``b`` owns variables ``offsets[b]:offsets[b + 1]``). A vertex is one partial
    permutation per block in its family; the constraint matrix is block-diagonal and totally
    unimodular (paper, Appendix A.4). :math:`Q` couples pairs within and across blocks.

    Parameters
    ----------
    blocks : sequence of Block
        At least one block.
    Q : array_like or scipy.sparse, shape (n, n)
        ``n`` = total number of support pairs. Must be symmetric (to 1e-12 of its largest
        entry), unless ``symmetrize``. Duplicated sparse entries are summed. Entries between
        two pairs that share a row or a column of the same block never contribute at a vertex
        (such pairs are never both selected); leaving them out sharpens the concavification.
    c : array_like of float, shape (n,), optional
        Linear coefficients (default zeros).
    symmetrize : bool, default False
        Replace ``Q`` by ``(Q + Q.T) / 2``, which has the same objective ``q^T Q q``. Without
        it a non-symmetric ``Q`` is an error (it usually means each coupling was entered
        once, where ``q^T Q q`` counts ``Q_ij`` and ``Q_ji``).

    Raises
    ------
    TypeError, ValueError
        A block that is not a :class:`Block`, ``Q`` or ``c`` of the wrong shape, non-finite
        values, a non-symmetric ``Q``.
    InfeasibleError
        A block's support cannot hold its matchings (the message names the block).

    Examples
    --------
    >>> import numpy as np
    >>> import globalmatch as gm
    >>> blk = gm.Block.full(2, 2, constraint="rows")
    >>> Q = np.zeros((4, 4)); Q[0, 3] = Q[3, 0] = 1.0    # pairs (0,0) and (1,1) together cost 2
    >>> p = gm.QuadraticProblem([blk], Q, c=[0.0, 1.5, 1.5, 0.0])
    >>> p
    QuadraticProblem(n_blocks=1, n_vars=4, nnz_Q=2)
    >>> p.value([1, 0, 0, 1]), p.value([0, 1, 1, 0])
    (2.0, 3.0)
    """

    blocks: tuple[Block, ...]
    Q: Any
    c: NDArray[np.float64] | None = None
    symmetrize: bool = False

    def __post_init__(self) -> None:
        if isinstance(self.blocks, Block) or not isinstance(self.blocks, Sequence):
            raise TypeError(
                f"`blocks` must be a sequence of Block, got {type(self.blocks).__name__}"
            )
        blocks = tuple(self.blocks)
        if not blocks:
            raise ValueError("`blocks` must hold at least one Block, got an empty sequence")
        for b, blk in enumerate(blocks):
            if not isinstance(blk, Block):
                raise TypeError(f"`blocks[{b}]` must be a Block, got {type(blk).__name__}")
        symmetrize = _v.check_bool(self.symmetrize, "symmetrize")
        n = sum(blk.nnz for blk in blocks)
        q = _v.check_symmetric(_v.as_square_operator(self.Q, n, "Q"), symmetrize, "Q")
        c = _v.as_linear_term(self.c, n, "c")
        _check_feasible(blocks)
        object.__setattr__(self, "blocks", blocks)
        object.__setattr__(self, "Q", q)
        object.__setattr__(self, "c", _readonly(c))
        object.__setattr__(self, "symmetrize", symmetrize)

    def __repr__(self) -> str:
        return (
            f"QuadraticProblem(n_blocks={len(self.blocks)}, n_vars={self.n_vars}, "
            f"nnz_Q={self.Q.nnz})"
        )

    @property
    def n_vars(self) -> int:
        """Number of variables (support pairs of all blocks)."""
        return int(self.offsets[-1])

    @property
    def offsets(self) -> NDArray[np.int64]:
        """Block ``b`` owns the variables ``offsets[b]:offsets[b + 1]``."""
        return np.concatenate([[0], np.cumsum([b.nnz for b in self.blocks])]).astype(np.int64)

    def value(self, q: ArrayLike) -> float:
        """:math:`J(q) = q^T Q q + c^T q` at any point ``q`` of shape (n_vars,)."""
        x = np.asarray(q, dtype=np.float64)
        if x.shape != (self.n_vars,):
            raise ValueError(f"`q` must have shape ({self.n_vars},), got {x.shape}")
        qx = np.asarray(self.Q.tocsr() @ x, dtype=np.float64).reshape(-1)
        return float(x @ qx + self.c @ x)

    def indicator(self, matchings: Sequence[ArrayLike]) -> NDArray[np.float64]:
        """The 0/1 vector ``q`` of one matching per block (each an array of (row, col) pairs
        on the block's support)."""
        if len(matchings) != len(self.blocks):
            raise ValueError(
                f"`matchings` must hold one matching per block ({len(self.blocks)}), got "
                f"{len(matchings)}"
            )
        q = np.zeros(self.n_vars)
        for b, (blk, m, off) in enumerate(zip(self.blocks, matchings, self.offsets)):
            pairs = np.asarray(m, dtype=np.int64).reshape(-1, 2)
            index = {(int(i), int(j)): e for e, (i, j) in enumerate(zip(blk.rows, blk.cols))}
            for i, j in pairs:
                e = index.get((int(i), int(j)))
                if e is None:
                    raise ValueError(
                        f"`matchings[{b}]` has the pair ({i}, {j}), not in the block's support"
                    )
                q[off + e] = 1.0
        return q

    @classmethod
    def from_qap(cls, A: ArrayLike, B: ArrayLike) -> QuadraticProblem:
        r"""The Koopmans-Beckmann QAP :math:`\min_p \sum_{ij} A_{ij} B_{p(i) p(j)}`.

        One full ``n x n`` block with every row matched; variable ``i * n + k`` means
        :math:`p(i) = k`. :math:`Q_{(ik),(jl)} = (A_{ij} B_{kl} + A_{ji} B_{lk}) / 2` for
        :math:`i \ne j`, :math:`k \ne l` (the other entries never contribute at a vertex) and
        :math:`c_{ik} = A_{ii} B_{kk}`.
        """
        a = _v.as_real_matrix(A, "A")
        b = _v.as_real_matrix(B, "B")
        n = a.shape[0]
        if a.shape != (n, n) or b.shape != (n, n):
            raise ValueError(
                f"`A` and `B` must be square of the same size, got {a.shape} and {b.shape}"
            )
        import scipy.sparse as sp

        q4 = 0.5 * (np.einsum("ij,kl->ikjl", a, b) + np.einsum("ji,lk->ikjl", a, b))
        eye = np.eye(n, dtype=bool)
        q4[eye[:, None, :, None] | eye[None, :, None, :]] = 0.0
        q = sp.coo_array(q4.reshape(n * n, n * n))
        c = np.outer(np.diag(a), np.diag(b)).ravel()
        return cls([Block.full(n, n, constraint="rows")], q, c)

    def save(self, path: Any) -> None:
        """Write the problem to a ``.npz`` file (numpy's zip of arrays; read it with
        :meth:`load`). Stored: format version, per block its shape, pairs, constraint and
        ``k``, the COO triplets of ``Q`` and ``c``.

        Examples
        --------
        >>> import os, tempfile
        >>> import numpy as np
        >>> import globalmatch as gm
        >>> p = gm.QuadraticProblem.from_qap(np.eye(3), np.ones((3, 3)))
        >>> path = os.path.join(tempfile.mkdtemp(), "p.npz")
        >>> p.save(path)
        >>> q = gm.QuadraticProblem.load(path)
        >>> q, bool(np.array_equal(q.Q.toarray(), p.Q.toarray()))
        (QuadraticProblem(n_blocks=1, n_vars=9, nnz_Q=0), True)
        """
        arrays: dict[str, Any] = {
            "n_blocks": np.array([len(self.blocks)]),
            "Q_rows": np.asarray(self.Q.row, dtype=np.int64),
            "Q_cols": np.asarray(self.Q.col, dtype=np.int64),
            "Q_values": np.asarray(self.Q.data, dtype=np.float64),
            "c": np.asarray(self.c),
        }
        for b, blk in enumerate(self.blocks):
            arrays[f"block{b}_shape"] = np.array(blk.shape, dtype=np.int64)
            arrays[f"block{b}_rows"] = np.asarray(blk.rows)
            arrays[f"block{b}_cols"] = np.asarray(blk.cols)
            arrays[f"block{b}_constraint"] = np.array([blk.constraint])
            arrays[f"block{b}_k"] = np.array([-1 if blk.k is None else blk.k])
        _write_problem_file(path, arrays)

    @classmethod
    def load(cls, path: Any) -> QuadraticProblem:
        """Read a problem written by :meth:`save` (validated like a new problem).

        Raises
        ------
        ValueError
            Not a problem file, or a file of another format version.
        """
        data = _read_problem_file(path, ("n_blocks", "Q_rows", "Q_cols", "Q_values", "c"))
        import scipy.sparse as sp

        blocks = []
        for b in range(int(data["n_blocks"][0])):
            k = int(data[f"block{b}_k"][0])
            blocks.append(
                Block(
                    tuple(int(x) for x in data[f"block{b}_shape"]),  # type: ignore[arg-type]
                    data[f"block{b}_rows"],
                    data[f"block{b}_cols"],
                    constraint=str(data[f"block{b}_constraint"][0]),
                    k=None if k < 0 else k,
                )
            )
        n = sum(blk.nnz for blk in blocks)
        q = sp.coo_array((data["Q_values"], (data["Q_rows"], data["Q_cols"])), shape=(n, n))
        return cls(blocks, q, data["c"])

    def _core_args(self) -> tuple[Any, ...]:
        q = self.Q
        return (
            [blk._core_tuple() for blk in self.blocks],
            np.ascontiguousarray(self.c),
            np.ascontiguousarray(q.row, dtype=np.int64),
            np.ascontiguousarray(q.col, dtype=np.int64),
            np.ascontiguousarray(q.data, dtype=np.float64),
        )


def _check_feasible(blocks: tuple[Block, ...]) -> None:
    from globalmatch.solvers.assignment import SparseCost, solve_assignment

    for b, blk in enumerate(blocks):
        if blk.constraint == "free" or (blk.constraint == "k" and blk.k is None):
            continue
        zero = SparseCost(blk.shape, blk.rows, blk.cols, np.zeros(blk.nnz))
        try:
            solve_assignment(zero, k=blk.k, constraint=blk.constraint, curve=False)
        except InfeasibleError as exc:
            raise InfeasibleError(f"`blocks[{b}]`: {exc}", exc.maximum) from None


# --------------------------------------------------------------------------------------------
# concavification


@dataclasses.dataclass(frozen=True, eq=False, repr=False)
class ConcaveProblem:
    r"""The concavified objective :math:`J_\varepsilon` of a :class:`QuadraticProblem`.

    :math:`J_\varepsilon(q) = J(q) - \sum_i \varepsilon_i q_i^2 + \sum_i \varepsilon_i q_i`,
    equal to :math:`J` wherever :math:`q \in \{0, 1\}^n` (every vertex), with Hessian
    :math:`2 (Q - \operatorname{diag}(\varepsilon))`, negative definite.

    Attributes
    ----------
    problem : QuadraticProblem
    eps : ndarray of float64, shape (n_vars,)
    method : str
        ``"diagonal"`` or ``"eigen"``.
    """

    problem: QuadraticProblem
    eps: NDArray[np.float64]
    method: str

    def __repr__(self) -> str:
        return (
            f"ConcaveProblem(method={self.method!r}, n_vars={self.problem.n_vars}, "
            f"max_eps={float(self.eps.max()) if self.eps.size else 0.0!r})"
        )

    def value(self, q: ArrayLike) -> float:
        r""":math:`J_\varepsilon(q)`."""
        x = np.asarray(q, dtype=np.float64)
        return self.problem.value(x) + float(self.eps @ (x - x * x))

    def gradient(self, q: ArrayLike) -> NDArray[np.float64]:
        r""":math:`\nabla J_\varepsilon(q) = 2 Q q + c - 2 \varepsilon q + \varepsilon`."""
        x = np.asarray(q, dtype=np.float64)
        qx = np.asarray(self.problem.Q.tocsr() @ x, dtype=np.float64).reshape(-1)
        return 2.0 * qx + self.problem.c + self.eps * (1.0 - 2.0 * x)

    def hessian(self) -> Any:
        r""":math:`2 (Q - \operatorname{diag}(\varepsilon))` as a scipy.sparse CSR array."""
        import scipy.sparse as sp

        return sp.csr_array(2.0 * (self.problem.Q - sp.diags_array(self.eps)))


def _max_eigenvalue(q: Any) -> float:
    """The largest eigenvalue of the symmetric sparse ``q`` (LAPACK up to 400 variables;
    above, ARPACK's largest Ritz value plus its residual norm, which bounds its error)."""
    n = q.shape[0]
    if n == 0 or q.nnz == 0:
        return 0.0
    if n <= 400:
        return float(np.linalg.eigvalsh(q.toarray())[-1])
    import scipy.sparse.linalg as sla

    vals, vecs = sla.eigsh(q.tocsr(), k=1, which="LA", tol=1e-8)
    resid = float(np.linalg.norm(q @ vecs[:, 0] - vals[0] * vecs[:, 0]))
    return float(vals[0]) + resid


def concavify(
    problem: QuadraticProblem, *, method: Literal["diagonal", "eigen"] = "diagonal"
) -> ConcaveProblem:
    r"""Make the objective concave on the polytope without changing it at the vertices.

    .. math::

        J_\varepsilon(q) = q^T Q q + c^T q - \sum_i \varepsilon_i q_i^2
        + \sum_i \varepsilon_i q_i

    equals :math:`J(q)` for every :math:`q \in \{0, 1\}^n` (:math:`q_i^2 = q_i`), and its
    Hessian :math:`2 (Q - \operatorname{diag}(\varepsilon))` is negative definite, so its
    minimum over the polytope lies at a vertex (paper, Eqs. 17-18).

    Parameters
    ----------
    problem : QuadraticProblem
    method : {"diagonal", "eigen"}, default "diagonal"
        ``"diagonal"`` (the paper's): :math:`\varepsilon_i = Q_{ii} + \sum_{j \ne i} |Q_{ij}|
        + \delta`, by Gershgorin's theorem. ``"eigen"``: the uniform
        :math:`\varepsilon_i = \lambda_{\max}(Q) + \delta`, never larger than the largest
        diagonal value and usually much smaller (a flatter :math:`J_\varepsilon`). The margin
        is :math:`\delta = 10^{-9} (1 + \max_i \sum_j |Q_{ij}|)`.

    Returns
    -------
    ConcaveProblem

    Examples
    --------
    >>> import numpy as np
    >>> import globalmatch as gm
    >>> p = gm.QuadraticProblem([gm.Block.full(2, 2, constraint="rows")],
    ...                         np.array([[0, 0, 0, 1], [0, 0, 0, 0], [0, 0, 0, 0], [1, 0, 0, 0.]]))
    >>> cp = gm.concavify(p, method="eigen")
    >>> round(float(cp.eps[0]), 6)
    1.0
    >>> cp.value([1, 0, 0, 1]) == p.value([1, 0, 0, 1])
    True
    >>> bool(np.linalg.eigvalsh(cp.hessian().toarray()).max() < 0)
    True
    """
    if not isinstance(problem, QuadraticProblem):
        raise TypeError(f"`problem` must be a QuadraticProblem, got {type(problem).__name__}")
    method = _v.check_choice(method, "method", ("diagonal", "eigen"))
    lam = _max_eigenvalue(problem.Q) if method == "eigen" else None
    eps = np.asarray(_core.concavify_eps(*problem._core_args(), lambda_max=lam), dtype=float)
    return ConcaveProblem(problem=problem, eps=_readonly(eps), method=method)


# --------------------------------------------------------------------------------------------
# solving


@dataclasses.dataclass(frozen=True, eq=False, repr=False)
class QuadraticResult:
    """What :func:`solve_quadratic` returns: the best vertex found and its certificate.

    Attributes
    ----------
    blocks : tuple of ndarray of int64, shape (k_b, 2)
        The matching of each block as ``(row, col)`` pairs, sorted by row.
    x : ndarray of float64, shape (n_vars,)
        The same vertex as a 0/1 vector over the variables.
    objective : float
        :math:`J` at that vertex.
    lower_bound : float
        A proven lower bound on the global minimum.
    gap : float
        ``(objective - lower_bound) / max(1, |objective|)`` (0 when optimal).
    status : str
        ``"optimal"`` (the gap is closed), ``"time_limit"``, ``"node_limit"``,
        ``"interrupted"`` (Ctrl-C), or ``"heuristic"`` (Frank-Wolfe, gap not closed).
    success : bool
        ``status == "optimal"``.
    nodes : int
        Branch-and-bound nodes bounded, vertices ranked, or linear solves (Frank-Wolfe).
    root_bound : float
        The Gilmore-Lawler bound of the root.
    time : float
        Seconds in the solver.
    method : str
    message : str
    """

    blocks: tuple[NDArray[np.int64], ...]
    x: NDArray[np.float64]
    objective: float
    lower_bound: float
    gap: float
    status: str
    success: bool
    nodes: int
    root_bound: float
    time: float
    method: str
    message: str

    def __repr__(self) -> str:
        return (
            f"QuadraticResult(objective={self.objective!r}, lower_bound={self.lower_bound!r}, "
            f"status={self.status!r}, nodes={self.nodes}, method={self.method!r})"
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
        (unless ``structured=False``).
        ``"ranking"``: the paper's extreme-point ranking (Cabot & Francis) on the root
        Gilmore-Lawler underestimator, vertices in order by Murty's k-best (exact; practical
        when the root bound is tight). ``"frank_wolfe"``: the multi-start heuristic alone,
        with the root bound as its certificate.
    time_limit : float, optional
        Seconds. Reaching it is an outcome (``status="time_limit"``), not an error.
    node_limit : int, optional
        Largest number of nodes bounded (``"bnb"``) or vertices ranked (``"ranking"``).
    rng : None, int, or numpy.random.Generator
        Seeds the random starts (None: seed 0, so results are reproducible).
    n_starts : int, default 8
        Frank-Wolfe starts (the incumbent of the exact methods).
    max_iter : int, default 1000
        Frank-Wolfe steps per start.
    eps : {"diagonal", "eigen"} or array_like, default "diagonal"
        Concavification used by Frank-Wolfe (see :func:`concavify`), or the weights.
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
        With ``method="bnb"``, recognise structures that have a dedicated exact solver (the
        chained three-view structure) and use it; ``False`` always runs the Gilmore-Lawler
        branch-and-bound.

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
    while it finds nothing). The solver polls Ctrl-C every 20 ms; an interrupted solve returns its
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
    >>> res.blocks[0][:, 1].tolist() in ([2, 0, 3, 1], [0, 2, 1, 3], [1, 3, 0, 2], [3, 1, 2, 0])
    True
    """
    if not isinstance(problem, QuadraticProblem):
        raise TypeError(f"`problem` must be a QuadraticProblem, got {type(problem).__name__}")
    method = _v.check_choice(method, "method", ("bnb", "ranking", "frank_wolfe"))  # type: ignore[assignment]
    time_limit = _v.check_optional_limit(time_limit, "time_limit")
    node_limit = _v.check_optional_count(node_limit, "node_limit")
    n_starts = _v.check_positive_int(n_starts, "n_starts")
    max_iter = _v.check_positive_int(max_iter, "max_iter")
    local_search = _v.check_bool(local_search, "local_search")
    reformulate = _v.check_bool(reformulate, "reformulate")
    tol = _v.check_positive_float(tol, "tol")
    seed = int(_v.as_rng(rng).integers(0, 2**63 - 1))
    structured = _v.check_bool(structured, "structured")
    if method == "bnb" and structured:
        from globalmatch.solvers.trinocular import as_trinocular, solve_trinocular

        chained = as_trinocular(problem)
        if chained is not None:
            res = solve_trinocular(chained, time_limit=time_limit, node_limit=node_limit, tol=tol)
            m1 = problem.blocks[0].nnz
            x = np.zeros(problem.n_vars)
            x[res.x] = 1.0
            x[m1 + res.y] = 1.0
            return QuadraticResult(
                blocks=(res.pairs12, res.pairs23),
                x=x,
                objective=res.objective,
                lower_bound=res.lower_bound,
                gap=res.gap,
                status=res.status,
                success=res.success,
                nodes=res.nodes,
                root_bound=res.root_bound,
                time=res.time,
                method=method,
                message=f"{res.message}; chained blocks: trinocular Lagrangian bound",
            )
    weights: NDArray[np.float64] | None
    if isinstance(eps, str):
        eps = _v.check_choice(eps, "eps", ("diagonal", "eigen"))
        # The core computes the diagonal weights itself (no second pass over Q from here).
        weights = None if eps == "diagonal" else concavify(problem, method="eigen").eps
    else:
        weights = _v.as_linear_term(eps, problem.n_vars, "eps")
    out = _core.solve_quadratic(
        *problem._core_args(),
        method={"frank_wolfe": "heuristic"}.get(method, method),
        time_limit=time_limit,
        node_limit=node_limit,
        n_starts=n_starts,
        seed=seed,
        max_iter=max_iter,
        eps=None if weights is None else np.ascontiguousarray(weights, dtype=np.float64),
        tol=tol,
        local_search=local_search,
        reformulate=50 if reformulate else 0,
    )
    return _result(problem, out, method)


def _result(problem: QuadraticProblem, out: dict[str, Any], method: str) -> QuadraticResult:
    vars_ = np.asarray(out["vars"], dtype=np.int64)
    x = np.zeros(problem.n_vars)
    x[vars_] = 1.0
    offsets = problem.offsets
    blocks = []
    for b, blk in enumerate(problem.blocks):
        local = vars_[(vars_ >= offsets[b]) & (vars_ < offsets[b + 1])] - offsets[b]
        pairs = np.column_stack((blk.rows[local], blk.cols[local])).astype(np.int64)
        blocks.append(pairs[np.argsort(pairs[:, 0], kind="stable")])
    objective = float(out["objective"])
    lower = float(out["lower_bound"])
    status = str(out["status"])
    gap, message = _outcome(status, objective, lower, "vertex")
    return QuadraticResult(
        blocks=tuple(blocks),
        x=x,
        objective=objective,
        lower_bound=lower,
        gap=float(gap),
        status=status,
        success=status == "optimal",
        nodes=int(out["nodes"]),
        root_bound=float(out["root_bound"]),
        time=float(out["seconds"]),
        method=method,
        message=message,
    )


def _outcome(status: str, objective: float, lower: float, found: str) -> tuple[float, str]:
    """The relative gap and the message of an exact solve that ended with ``status``."""
    gap = max(0.0, objective - lower) / max(1.0, abs(objective)) if np.isfinite(lower) else np.inf
    if status == "optimal":
        gap = 0.0
    message = {
        "optimal": "optimal: the lower bound meets the objective",
        "time_limit": f"time limit reached: best {found} found with its lower bound",
        "node_limit": f"node limit reached: best {found} found with its lower bound",
        "interrupted": f"interrupted: best {found} found with its lower bound",
        "heuristic": "heuristic: no lower bound meets the objective",
    }[status]
    return float(gap), f"{message} (gap {gap:.3g})"


# --------------------------------------------------------------------------------------------
# general C^2 criteria


def minimize_c2(
    fun: Any,
    blocks: Sequence[Block],
    *,
    hessian_bound: float,
    rng: Any = None,
    n_starts: int = 8,
    max_iter: int = 1000,
    time_limit: float | None = None,
    lower_bound: float | None = None,
) -> QuadraticResult:
    r"""Minimise any C^2 criterion over the vertices by Frank-Wolfe on its concavification.

    .. math::

        \min_q J(q) \quad \text{s.t.} \quad q \text{ a vertex of }
        \mathcal{P}_1 \times \dots \times \mathcal{P}_B,
        \qquad J_\varepsilon(q) = J(q) - \varepsilon \sum_i q_i^2 + \varepsilon \sum_i q_i,

    with :math:`\varepsilon = L / 2 + \delta` for a bound :math:`L \ge \lambda_{\max}(\nabla^2
    J)` on the polytope: :math:`J_\varepsilon` is then concave and equals :math:`J` at every
    vertex (paper, Sec. 2.10).

    Parameters
    ----------
    fun : callable
        ``fun(q) -> (value, gradient)`` for ``q`` of shape (n_vars,) (float64, values in
        [0, 1]); the gradient has shape (n_vars,). Variables are the blocks' support pairs in
        order, as in :class:`QuadraticProblem`.
    blocks : sequence of Block
    hessian_bound : float
        :math:`L \ge 0` bounding the largest eigenvalue of the Hessian of ``J`` on the
        polytope. Too small a bound is detected only when a step fails to descend.
    rng, n_starts, max_iter, time_limit
        As :func:`solve_quadratic`.
    lower_bound : float, optional
        A known lower bound on the minimum; the result is ``"optimal"`` when it is met.

    Returns
    -------
    QuadraticResult
        ``status="heuristic"`` (no certificate) unless ``lower_bound`` is given and met;
        ``nodes`` counts the evaluations of ``fun``.

    Raises
    ------
    TypeError, ValueError
        ``fun`` not callable, a gradient of the wrong length or non-finite values, bad
        options. An exception raised by ``fun`` propagates unchanged.

    Notes
    -----
    At a vertex :math:`x`, the linear assignment
    :math:`y = \arg\min_y (\nabla J(x) + \varepsilon (1 - 2x))^T y` is a vertex with
    :math:`J(y) < J(x)` whenever it improves the linearisation, so each step moves from vertex
    to vertex and descends; it stops at a KKT point of :math:`J_\varepsilon`. The first start
    minimises :math:`\nabla J(0)^T y`, the others random linear costs. The solver runs in Rust
    without the GIL and takes it back for each call of ``fun``.

    Examples
    --------
    Match two 1-D point sets with a non-quadratic robust cost on their distances:

    >>> import numpy as np
    >>> import globalmatch as gm
    >>> a, b = np.array([0.0, 1.0, 3.0]), np.array([3.1, -0.1, 0.9])
    >>> blk = gm.Block.full(3, 3, constraint="rows")
    >>> d = (a[blk.rows] - b[blk.cols]) ** 2
    >>> def fun(q):  # J(q) = sum_v log(1 + d_v q_v)
    ...     return float(np.sum(np.log1p(d * q))), d / (1 + d * q)
    >>> res = gm.minimize_c2(fun, [blk], hessian_bound=0.0)
    >>> res.blocks[0].tolist(), res.status
    ([[0, 1], [1, 2], [2, 0]], 'heuristic')
    """
    if not callable(fun):
        raise TypeError(f"`fun` must be callable, got {type(fun).__name__}")
    bound = _v.as_nonnegative(hessian_bound, "hessian_bound")
    n_starts = _v.check_positive_int(n_starts, "n_starts")
    max_iter = _v.check_positive_int(max_iter, "max_iter")
    time_limit = _v.check_optional_limit(time_limit, "time_limit")
    lb = None if lower_bound is None else float(lower_bound)
    seed = int(_v.as_rng(rng).integers(0, 2**63 - 1))
    import scipy.sparse as sp

    n = sum(b.nnz for b in blocks) if isinstance(blocks, Sequence) else 0
    structure = QuadraticProblem(blocks, sp.coo_array((n, n)))

    def call(q: NDArray[np.float64]) -> tuple[float, NDArray[np.float64]]:
        value, grad = fun(q)
        return float(value), np.ascontiguousarray(grad, dtype=np.float64).reshape(-1)

    eps = bound / 2 + 1e-9 * (1.0 + bound)
    out = _core.minimize_general(
        [blk._core_tuple() for blk in structure.blocks],
        call,
        eps=eps,
        n_starts=n_starts,
        max_iter=max_iter,
        seed=seed,
        time_limit=time_limit,
    )
    objective = float(out["objective"])
    if out["interrupted"]:
        status = "interrupted"
    elif lb is not None and objective - lb <= 1e-9 * max(1.0, abs(objective)):
        status = "optimal"
    else:
        status = "heuristic"
    full = {
        "vars": out["vars"],
        "objective": objective,
        "lower_bound": -np.inf if lb is None else min(lb, objective),
        "status": status,
        "nodes": out["nodes"],
        "root_bound": -np.inf if lb is None else lb,
        "seconds": out["seconds"],
    }
    return _result(structure, full, "frank_wolfe")
