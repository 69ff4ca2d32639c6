"""The exact MIP peer of the trinocular solver: HiGHS on the option (three-index) model.

Each point ``b`` of view 2 takes one option, (a pair ``(a, b)`` or none) x (a pair ``(b, c)`` or
none), as a 0-1 variable whose cost is the sum of its pair costs and, when both pairs are
present, their triplet cost; every point of views 1 and 3 is used at most once. This is the
integer program that :func:`globalmatch.solve_trinocular` solves, written for a general MIP
solver (``highspy``, in the ``test`` extra).
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

__all__ = ["highs_trinocular"]


def highs_trinocular(problem: Any, *, time_limit: float | None = None) -> dict[str, Any]:
    """Solve a :class:`~globalmatch.TrinocularProblem` with HiGHS (one thread).

    Returns
    -------
    dict
        ``status`` (HiGHS model status), ``objective``, ``bound`` (HiGHS' dual bound),
        ``time`` (seconds of the solve, model building excluded) and ``variables``.
    """
    import highspy
    import scipy.sparse as sp

    n1, n2, n3 = problem.shape
    (r12, c12), (r23, c23) = problem.pairs12, problem.pairs23
    e_of, f_of = problem.triplets
    tcost = dict(zip(zip(e_of.tolist(), f_of.tolist()), problem.triplet_cost.tolist()))
    by_b12: list[list[int]] = [[] for _ in range(n2)]
    by_b23: list[list[int]] = [[] for _ in range(n2)]
    for e, b in enumerate(c12.tolist()):
        by_b12[b].append(e)
    for f, b in enumerate(r23.tolist()):
        by_b23[b].append(f)
    cost: list[float] = []
    rows: list[int] = []
    cols: list[int] = []
    for b in range(n2):
        for e in [*by_b12[b], -1]:
            for f in [*by_b23[b], -1]:
                if e < 0 and f < 0:
                    continue
                k = len(cost)
                cost.append(
                    (problem.cost12[e] if e >= 0 else 0.0)
                    + (problem.cost23[f] if f >= 0 else 0.0)
                    + tcost.get((e, f), 0.0)
                )
                rows.append(b)
                cols.append(k)
                if e >= 0:
                    rows.append(n2 + int(r12[e]))
                    cols.append(k)
                if f >= 0:
                    rows.append(n2 + n1 + int(c23[f]))
                    cols.append(k)
    nr, nv = n1 + n2 + n3, len(cost)
    if nv == 0:
        return {"status": "Optimal", "objective": 0.0, "bound": 0.0, "time": 0.0, "variables": 0}
    a = sp.csc_matrix((np.ones(len(rows)), (rows, cols)), shape=(nr, nv))
    h = highspy.Highs()
    h.setOptionValue("output_flag", False)
    h.setOptionValue("threads", 1)
    if time_limit is not None:
        h.setOptionValue("time_limit", float(time_limit))
    lp = highspy.HighsLp()
    lp.num_col_, lp.num_row_ = nv, nr
    lp.col_cost_ = np.asarray(cost)
    lp.col_lower_, lp.col_upper_ = np.zeros(nv), np.ones(nv)
    lp.row_lower_, lp.row_upper_ = np.full(nr, -np.inf), np.ones(nr)
    lp.a_matrix_.format_ = highspy.MatrixFormat.kColwise
    lp.a_matrix_.start_, lp.a_matrix_.index_, lp.a_matrix_.value_ = a.indptr, a.indices, a.data
    lp.integrality_ = [highspy.HighsVarType.kInteger] * nv
    h.passModel(lp)
    t0 = time.perf_counter()
    h.run()
    seconds = time.perf_counter() - t0
    info = h.getInfo()
    return {
        "status": h.modelStatusToString(h.getModelStatus()),
        "objective": float(info.objective_function_value),
        "bound": float(info.mip_dual_bound),
        "time": seconds,
        "variables": nv,
    }
