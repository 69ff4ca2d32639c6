"""Quadratic problems over partial permutations: :class:`Block` (the support and constraint
family of one image pair) and :class:`QuadraticProblem` (:math:`J(q) = q^T Q q + c^T q` over
the support pairs of one or more blocks)."""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from globalmatch import _validation as _v
from globalmatch.errors import InfeasibleError
from globalmatch.solvers.outcome import readonly as _readonly
from globalmatch.solvers.problem_file import read_problem_file, write_problem_file
from globalmatch.solvers.support import Support

__all__ = ["Block", "QuadraticProblem"]


@dataclasses.dataclass(frozen=True, eq=False, repr=False)
class Block:
    """The support pairs of one block (an image pair) and its constraint family.

    Parameters
    ----------
    shape : (int, int), or Support
        ``(n_rows, n_cols)``: the point counts of the two sets; or a
        :class:`~globalmatch.Support`, which gives the shape and the pairs (then ``rows`` and
        ``cols`` are left out).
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
    >>> gm.Block(gm.Support((2, 2), [0, 0, 1], [0, 1, 1]), constraint="rows")
    Block(shape=(2, 2), nnz=3, constraint='rows', k=None)
    """

    shape: tuple[int, int]
    rows: NDArray[np.int64] = None  # type: ignore[assignment]
    cols: NDArray[np.int64] = None  # type: ignore[assignment]
    constraint: _v.Constraint = "k"
    k: int | None = None

    def __post_init__(self) -> None:
        if isinstance(self.shape, Support):
            if self.rows is not None or self.cols is not None:
                raise TypeError("`rows` and `cols` must be left out when `shape` is a Support")
            support = self.shape
            object.__setattr__(self, "shape", support.shape)
            object.__setattr__(self, "rows", support.rows)
            object.__setattr__(self, "cols", support.cols)
        elif self.rows is None or self.cols is None:
            raise TypeError("`rows` and `cols` are required unless `shape` is a Support")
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
    def full(
        cls, n_rows: int, n_cols: int, *, constraint: _v.Constraint = "k", k: int | None = None
    ) -> Block:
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
    c: NDArray[np.float64] = None  # type: ignore[assignment]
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
        :math:`c_{ik} = A_{ii} B_{kk}`. The problem also keeps ``A`` and ``B``, so that
        :func:`~globalmatch.solve_quadratic` (``method="bnb"``) runs the dedicated dense QAP
        solver on it.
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
        problem = cls((Block.full(n, n, constraint="rows"),), q, c)
        # Kept for the dedicated dense QAP solver that solve_quadratic dispatches to.
        object.__setattr__(problem, "_qap", (_readonly(a.copy()), _readonly(b.copy())))
        return problem

    @classmethod
    def from_affinity(
        cls,
        K: Any,
        n1: int,
        n2: int,
        *,
        constraint: _v.Constraint = "free",
        symmetrize: bool = False,
    ) -> QuadraticProblem:
        r"""A pygmtools-style affinity matrix as a minimisation.

        ``K`` (``(n1 n2) x (n1 n2)``, dense or scipy.sparse) scores a matching ``X`` by
        :math:`\mathrm{vec}(X)^T K\,\mathrm{vec}(X)`, **maximised**, with ``vec`` stacking the
        columns of ``X`` (pygmtools' and MATLAB's order: entry ``j * n1 + i`` is the pair
        ``(i, j)``). The problem is one full ``n1 x n2`` block in ``constraint`` (``"free"``:
        rows may stay unmatched) with variable ``i * n2 + j`` for the pair ``(i, j)``,
        ``Q = -K`` off the diagonal and ``c = -diag(K)``, so ``J = -score``.

        Raises
        ------
        ValueError
            ``K`` of the wrong shape, non-finite, or not symmetric without ``symmetrize``.
        """
        import scipy.sparse as sp

        n1 = _v.check_positive_int(n1, "n1")
        n2 = _v.check_positive_int(n2, "n2")
        n = n1 * n2
        k = _v.check_symmetric(
            _v.as_square_operator(K, n, "K"), _v.check_bool(symmetrize, "symmetrize"), "K"
        )
        k = sp.coo_array(k)
        # column-wise vec index a = j * n1 + i -> our row-major index i * n2 + j
        a = np.arange(n)
        ours = (a % n1) * n2 + a // n1
        r, c_, v = ours[k.row], ours[k.col], -np.asarray(k.data, dtype=np.float64)
        diag = r == c_
        lin = np.zeros(n)
        np.add.at(lin, r[diag], v[diag])
        q = sp.coo_array((v[~diag], (r[~diag], c_[~diag])), shape=(n, n))
        return cls((Block.full(n1, n2, constraint=constraint),), q, lin)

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
        write_problem_file(path, arrays)

    @classmethod
    def load(cls, path: Any) -> QuadraticProblem:
        """Read a problem written by :meth:`save` (validated like a new problem).

        Raises
        ------
        ValueError
            Not a problem file, or a file of another format version.
        """
        data = read_problem_file(path, ("n_blocks", "Q_rows", "Q_cols", "Q_values", "c"))
        import scipy.sparse as sp

        blocks = []
        for b in range(int(data["n_blocks"][0])):
            k = int(data[f"block{b}_k"][0])
            blocks.append(
                Block(
                    tuple(int(x) for x in data[f"block{b}_shape"]),  # type: ignore[arg-type]
                    data[f"block{b}_rows"],
                    data[f"block{b}_cols"],
                    constraint=_v.check_constraint(str(data[f"block{b}_constraint"][0])),
                    k=None if k < 0 else k,
                )
            )
        n = sum(blk.nnz for blk in blocks)
        q = sp.coo_array((data["Q_values"], (data["Q_rows"], data["Q_cols"])), shape=(n, n))
        return cls(tuple(blocks), q, data["c"])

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
