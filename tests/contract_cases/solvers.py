"""Instances of the solvers' result classes, each checked against a fact found another way.

Every case makes a real public call on a small input, checks its answer against brute force
or a planted answer (the lower bound below the brute-force optimum, the objective at or above
it, for the outcomes that stop early), and returns the result for the contract test. The
unhappy outcomes come from limits that no solver can meet on these inputs: one node where the
tree needs several, a time limit of a nanosecond, dual ascent without branching where the
root leaves a gap, Frank-Wolfe alone where the root bound is below the optimum.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable

import numpy as np
import scipy.sparse as sparse

import globalmatch as gm
from globalmatch.solvers.graph_matching import GraphMatchingProblem

COST = np.array([[4.0, 1.0, 3.0], [2.0, 0.0, 5.0], [3.0, 2.0, 2.0]])


def permutation_totals(cost: np.ndarray) -> list[float]:
    """Total of every perfect matching of a square cost, ascending."""
    n = cost.shape[0]
    return sorted(
        float(sum(cost[i, p[i]] for i in range(n))) for p in itertools.permutations(range(n))
    )


def qap_optimum(a: np.ndarray, b: np.ndarray) -> float:
    """min over permutations p of sum_ik a[i, k] b[p(i), p(k)], by enumeration."""
    n = a.shape[0]
    return min(
        float(np.sum(a * b[np.ix_(p, p)])) for p in map(list, itertools.permutations(range(n)))
    )


# --------------------------------------------------------------------------------------------
# AssignmentResult


def assignment_dense():
    res = gm.solve_assignment(COST)
    assert res.objective == res.cost == permutation_totals(COST)[0] == 5.0
    return res


def assignment_support():
    res = gm.solve_assignment(COST, support=gm.Support((3, 3), [0, 1, 1, 2], [1, 0, 2, 2]))
    assert res.pairs.tolist() == [[0, 1], [1, 0], [2, 2]] and res.objective == 5.0
    return res


def assignment_sparse_k():
    rows, cols = np.nonzero(np.ones_like(COST))
    csr = sparse.csr_array((COST.ravel(), (rows, cols)), shape=COST.shape)  # keeps the 0
    res = gm.solve_assignment(csr, k=2)
    best_two = min(
        COST[i, j] + COST[r, c]
        for (i, j), (r, c) in itertools.combinations(itertools.product(range(3), repeat=2), 2)
        if i != r and j != c
    )
    assert res.k == 2 and res.objective == best_two == 2.0
    return res


def assignment_maximize_free():
    res = gm.solve_assignment(COST - 2.5, constraint="free", maximize=True)
    # Free maximisation keeps only pairs of positive value: 4 - 2.5 and 5 - 2.5, disjoint.
    assert res.pairs.tolist() == [[0, 0], [1, 2]] and res.objective == 4.0
    return res


def assignment_empty():
    res = gm.solve_assignment(np.zeros((0, 3)))
    assert res.k == 0 and res.objective == 0.0
    return res


def assignment_batch():
    costs = np.stack([COST, COST.T[::-1], -COST])
    results = gm.solve_assignment_batch(costs, n_threads=2)
    for cost, res in zip(costs, results):
        assert res.objective == permutation_totals(cost)[0]
    return results[1]


# --------------------------------------------------------------------------------------------
# KBestResult


def kbest_rows():
    res = gm.k_best_assignments(COST, 4, constraint="rows")
    totals = permutation_totals(COST)
    assert res.objectives.tolist() == totals[:4] and res.objective == totals[0]
    assert not res.complete
    return res


def kbest_complete():
    res = gm.k_best_assignments(COST[:2, :2], 5, constraint="free")
    # The partial matchings of a 2 x 2 problem: {}, 4 singles, 2 pairs of pairs = 7 > 5.
    everything = sorted([0.0, 4.0, 1.0, 2.0, 0.0, 4.0 + 0.0, 1.0 + 2.0])
    assert res.objectives.tolist() == everything[:5]
    res = gm.k_best_assignments(COST[:2, :2], 10, constraint="free")
    assert res.complete and res.objectives.tolist() == everything
    return res


# --------------------------------------------------------------------------------------------
# QuadraticResult

A4 = np.array([[0, 1, 2, 1], [1, 0, 1, 2], [2, 1, 0, 1], [1, 2, 1, 0.0]])


def square_qap() -> gm.QuadraticProblem:
    return gm.QuadraticProblem.from_qap(-A4, A4 + 1.0)


def hard_qap() -> tuple[gm.QuadraticProblem, float]:
    """A random 7-facility QAP whose root bound is below its optimum (found by enumeration)."""
    rng = np.random.default_rng(5)
    a = rng.integers(0, 10, size=(7, 7)).astype(float)
    b = rng.integers(0, 10, size=(7, 7)).astype(float)
    return gm.QuadraticProblem.from_qap(a, b), qap_optimum(a, b)


def chain() -> gm.TrinocularProblem:
    return gm.TrinocularProblem(
        (2, 2, 2),
        gm.Support((2, 2), [0, 1], [0, 1]),
        [-1.0, -1.0],
        gm.Support((2, 2), [0, 1], [0, 1]),
        [-1.0, -1.0],
        triplets=([0, 1], [0, 1]),
        triplet_cost=[-0.5, -0.5],
    )


BEST_SQUARE = qap_optimum(-A4, A4 + 1.0)


def quadratic_qap():
    res = gm.solve_quadratic(square_qap())
    assert res.solved_by == "qap" and res.objective == res.lower_bound == BEST_SQUARE == -40.0
    return res


def quadratic_bnb():
    res = gm.solve_quadratic(square_qap(), structured=False)
    assert res.solved_by == "bnb" and res.objective == BEST_SQUARE and res.status == "optimal"
    return res


def quadratic_ranking():
    res = gm.solve_quadratic(square_qap(), method="ranking")
    assert res.solved_by == "ranking" and res.objective == BEST_SQUARE and res.nodes == 0
    return res


def quadratic_heuristic():
    p, best = hard_qap()
    res = gm.solve_quadratic(p, method="frank_wolfe")
    assert res.status == "heuristic" and res.lower_bound < best <= res.objective
    return res


def quadratic_node_limit():
    p, best = hard_qap()
    res = gm.solve_quadratic(p, node_limit=1, structured=False, reformulate=False)
    assert res.status == "node_limit" and res.lower_bound <= best <= res.objective
    return res


def quadratic_time_limit():
    p, best = hard_qap()
    res = gm.solve_quadratic(p, time_limit=1e-9, structured=False)
    assert res.status == "time_limit" and res.lower_bound <= best <= res.objective
    return res


def quadratic_chained():
    res = gm.solve_quadratic(chain().to_quadratic())
    # Both diagonal pairs and both chains: -1 * 4 - 0.5 * 2.
    assert res.solved_by == "trinocular" and res.objective == -5.0
    return res


def c2_problem():
    a, b = np.array([0.0, 1.0, 3.0]), np.array([3.1, -0.1, 0.9])
    blk = gm.Block.full(3, 3, constraint="rows")
    d = (a[blk.rows] - b[blk.cols]) ** 2

    def fun(q):
        return float(np.sum(np.log1p(d * q))), d / (1 + d * q)

    best = min(
        float(np.sum(np.log1p(d[np.arange(3) * 3 + p])))
        for p in map(list, itertools.permutations(range(3)))
    )
    return fun, blk, best


def c2_heuristic():
    fun, blk, best = c2_problem()
    res = gm.minimize_c2(fun, [blk], hessian_bound=0.0)
    assert res.status == "heuristic" and res.pairs.tolist() == [[0, 1], [1, 2], [2, 0]]
    assert abs(res.objective - best) < 1e-12
    return res


def c2_proven():
    fun, blk, best = c2_problem()
    res = gm.minimize_c2(fun, [blk], hessian_bound=0.0, lower_bound=best)
    assert res.status == "optimal" and abs(res.objective - best) < 1e-12
    return res


def c2_time_limit():
    fun, blk, best = c2_problem()
    res = gm.minimize_c2(fun, [blk], hessian_bound=0.0, time_limit=1e-9)
    assert res.status == "time_limit" and res.objective >= best - 1e-12
    return res


# --------------------------------------------------------------------------------------------
# TrinocularResult


def random_chain(rng: np.random.Generator, n: int) -> gm.TrinocularProblem:
    from globalmatch.solvers.trinocular import chain_pairs

    m12, m23 = rng.random((n, n)) < 0.4, rng.random((n, n)) < 0.4
    r12, c12 = np.nonzero(m12)
    r23, c23 = np.nonzero(m23)
    e, f = chain_pairs((r12, c12), (r23, c23), shape=(n, n, n))
    keep = rng.random(len(e)) < 0.9  # some chains without a triplet cost (cost 0)
    return gm.TrinocularProblem(
        (n, n, n),
        (r12, c12),
        rng.uniform(-1.0, 0.5, len(r12)),
        (r23, c23),
        rng.uniform(-1.0, 0.5, len(r23)),
        triplets=(e[keep], f[keep]),
        triplet_cost=rng.uniform(-2.0, 1.5, int(keep.sum())),
    )


def trinocular_optimal():
    res = gm.solve_trinocular(chain())
    assert res.objective == -5.0 and res.triplets.tolist() == [[0, 0, 0], [1, 1, 1]]
    return res


def trinocular_limits() -> list[gm.TrinocularResult]:
    p = random_chain(np.random.default_rng(7), 25)
    full = gm.solve_trinocular(p)
    assert full.status == "optimal" and full.nodes > 1  # one node cannot prove it
    out = [gm.solve_trinocular(p, node_limit=1), gm.solve_trinocular(p, time_limit=1e-9)]
    for res, status in zip(out, ("node_limit", "time_limit")):
        assert res.status == status
        assert res.lower_bound <= full.objective + 1e-9 <= res.objective + 2e-9
    return out


# --------------------------------------------------------------------------------------------
# GraphMatchingResult

SQUARE = np.array([[0.0, 0.0], [4.0, 1.0], [1.0, 5.0], [6.0, 6.0], [2.0, 9.0]])


def random_graph_problem(seed: int) -> GraphMatchingProblem:
    rng = np.random.default_rng(seed)
    mask = rng.random((5, 5)) < 0.7
    sup = gm.Support((5, 5), *np.nonzero(mask))
    m = sup.nnz
    pu, pv = np.triu_indices(m, 1)
    keep = rng.random(len(pu)) < 0.5
    return GraphMatchingProblem(
        sup,
        rng.integers(-5, 4, m).astype(float),
        pu[keep],
        pv[keep],
        rng.integers(-6, 5, int(keep.sum())).astype(float),
    )


def graph_brute_force(problem: GraphMatchingProblem) -> float:
    """Least J over every partial matching of the support."""
    sup = problem.support
    by_row = [np.flatnonzero(sup.rows == i) for i in range(sup.shape[0])]
    best = np.inf
    for choice in itertools.product(*[[-1, *r.tolist()] for r in by_row]):
        chosen = [v for v in choice if v >= 0]
        cols = sup.cols[chosen]
        if len(set(cols.tolist())) == len(cols):
            best = min(best, problem.value(np.stack([sup.rows[chosen], cols], axis=1)))
    return float(best)


def graphs_planted():
    res = gm.match_graphs(SQUARE, SQUARE[::-1] + 3.0)
    assert res.status == "optimal" and res.pairs.tolist() == [[i, 4 - i] for i in range(5)]
    return res


def graph_small():
    problem = GraphMatchingProblem(
        gm.Support((2, 2), [0, 0, 1, 1], [0, 1, 0, 1]), [1.0, 0, -1, 2], [0], [3], [-10.0]
    )
    res = gm.solve_graph_matching(problem)
    assert res.objective == graph_brute_force(problem) == -7.0
    return res


def graph_limits() -> list[gm.GraphMatchingResult]:
    problem = random_graph_problem(2)  # the root leaves a gap; the optimum needs 7 nodes
    best = graph_brute_force(problem)
    full = gm.solve_graph_matching(problem, time_limit=None)
    assert full.status == "optimal" and abs(full.objective - best) < 1e-9
    out = [
        gm.solve_graph_matching(problem, time_limit=None, branch=False),
        gm.solve_graph_matching(problem, time_limit=None, node_limit=1),
        gm.solve_graph_matching(problem, time_limit=1e-9),
    ]
    for res, status in zip(out, ("iteration_limit", "node_limit", "time_limit")):
        assert res.status == status and res.lower_bound <= best + 1e-9 <= res.objective + 2e-9
    return out


def each(make: Callable[[], list[object]], t: int) -> Callable[[], object]:
    """Case ``t`` of a function that checks several results of one instance together."""

    def case() -> object:
        return make()[t]

    case.__name__ = f"{make.__name__}[{t}]"
    return case


CASES: dict[str, list[Callable[[], object]]] = {
    "globalmatch.solvers.assignment.AssignmentResult": [
        assignment_dense,
        assignment_support,
        assignment_sparse_k,
        assignment_maximize_free,
        assignment_empty,
        assignment_batch,
    ],
    "globalmatch.solvers.kbest.KBestResult": [kbest_rows, kbest_complete],
    "globalmatch.solvers.quadratic.QuadraticResult": [
        quadratic_qap,
        quadratic_bnb,
        quadratic_ranking,
        quadratic_heuristic,
        quadratic_node_limit,
        quadratic_time_limit,
        quadratic_chained,
        c2_heuristic,
        c2_proven,
        c2_time_limit,
    ],
    "globalmatch.solvers.trinocular.TrinocularResult": [
        trinocular_optimal,
        each(trinocular_limits, 0),
        each(trinocular_limits, 1),
    ],
    "globalmatch.solvers.graph_matching.GraphMatchingResult": [
        graphs_planted,
        graph_small,
        each(graph_limits, 0),
        each(graph_limits, 1),
        each(graph_limits, 2),
    ],
}
