"""General C^2 criteria over partial permutations: :func:`minimize_c2` (Frank-Wolfe on the
concavification, with a Hessian bound given by the caller)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from globalmatch import _core
from globalmatch import _validation as _v
from globalmatch.solvers.outcome import Status
from globalmatch.solvers.quadratic import QuadraticResult, _result
from globalmatch.solvers.quadratic_problem import Block, QuadraticProblem

__all__ = ["minimize_c2"]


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
        order, as in :class:`~globalmatch.QuadraticProblem`.
    blocks : sequence of Block
    hessian_bound : float
        :math:`L \ge 0` bounding the largest eigenvalue of the Hessian of ``J`` on the
        polytope. Too small a bound is detected only when a step fails to descend.
    rng, n_starts, max_iter, time_limit
        As :func:`~globalmatch.solve_quadratic`.
    lower_bound : float, optional
        A known lower bound on the minimum; the result is ``"optimal"`` when it is met.

    Returns
    -------
    QuadraticResult
        ``status="heuristic"`` (no certificate) unless ``lower_bound`` is given and met
        (``"time_limit"`` or ``"interrupted"`` when the search stopped early); ``nit``
        counts the evaluations of ``fun``.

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
    >>> res.pairs.tolist(), res.status
    ([[0, 1], [1, 2], [2, 0]], 'heuristic')
    """
    if not callable(fun):
        raise TypeError(f"`fun` must be callable, got {type(fun).__name__}")
    bound = _v.as_nonnegative(hessian_bound, "hessian_bound")
    n_starts = _v.check_positive_int(n_starts, "n_starts")
    max_iter = _v.check_positive_int(max_iter, "max_iter")
    time_limit = _v.check_optional_limit(time_limit, "time_limit")
    lb = None if lower_bound is None else _v.check_finite_float(lower_bound, "lower_bound")
    seed = int(_v.as_rng(rng).integers(0, 2**63 - 1))
    import scipy.sparse as sp

    n = sum(b.nnz for b in blocks) if isinstance(blocks, Sequence) else 0
    structure = QuadraticProblem(tuple(blocks), sp.coo_array((n, n)))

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
    status: Status
    if lb is not None and objective - lb <= 1e-9 * max(1.0, abs(objective)):
        status = "optimal"  # proven by the caller's bound, however the search stopped
    elif out["interrupted"]:
        status = "interrupted"
    elif out["timed_out"]:
        status = "time_limit"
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
