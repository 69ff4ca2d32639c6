"""Concavification: :math:`J_\\varepsilon`, equal to :math:`J` at every vertex and concave on
the polytope (Maciel & Costeira 2003, Eqs. 17-18)."""

from __future__ import annotations

import dataclasses
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from globalmatch import _core
from globalmatch import _validation as _v
from globalmatch.solvers.outcome import readonly as _readonly
from globalmatch.solvers.quadratic_problem import QuadraticProblem

__all__ = ["ConcaveProblem", "concavify"]


@dataclasses.dataclass(frozen=True, eq=False, repr=False)
class ConcaveProblem:
    r"""The concavified objective :math:`J_\varepsilon` of a :class:`~globalmatch.QuadraticProblem`.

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
    choice = _v.check_choice(method, "method", ("diagonal", "eigen"))
    lam = _max_eigenvalue(problem.Q) if choice == "eigen" else None
    eps = np.asarray(_core.concavify_eps(*problem._core_args(), lambda_max=lam), dtype=float)
    return ConcaveProblem(problem=problem, eps=_readonly(eps), method=choice)
