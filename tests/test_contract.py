"""One result contract across every public solver and pipeline (issue 14).

Every result that holds a matching has ``pairs`` ((k, 2) int64; one per block for results over
several blocks) and the same pairs as ``row_ind`` / ``col_ind``; ``status`` is one of the
words of :data:`globalmatch.solvers.outcome.STATUSES` (registration: ``converged``,
``iteration_limit`` or, in 3D, ``ambiguous``), ``success`` is ``status == "optimal"`` (registration: ``"converged"``);
solvers report ``time`` in seconds, pipelines ``stage_times``; ``x``, where present, is a 0/1
vector. The matchings themselves are checked against oracles in the other test modules; here
each result is also checked against an independent fact of its instance (a brute-force
optimum, a planted answer).
"""

from __future__ import annotations

import dataclasses
import itertools
import types

import numpy as np
import pytest
import scipy.sparse as sparse

import globalmatch as gm
from globalmatch.solvers.outcome import STATUSES

COST = np.array([[4.0, 1.0, 3.0], [2.0, 0.0, 5.0], [3.0, 2.0, 2.0]])
BEST = 5.0  # the least total of a perfect matching of COST (brute force below)


def brute_force_best(cost: np.ndarray) -> float:
    n = cost.shape[0]
    return min(sum(cost[i, p[i]] for i in range(n)) for p in itertools.permutations(range(n)))


def qap() -> gm.QuadraticProblem:
    a = np.array([[0, 1, 2, 1], [1, 0, 1, 2], [2, 1, 0, 1], [1, 2, 1, 0.0]])
    return gm.QuadraticProblem.from_qap(-a, a + 1.0)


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


def c2_problem():
    a, b = np.array([0.0, 1.0, 3.0]), np.array([3.1, -0.1, 0.9])
    blk = gm.Block.full(3, 3, constraint="rows")
    d = (a[blk.rows] - b[blk.cols]) ** 2

    def fun(q):
        return float(np.sum(np.log1p(d * q))), d / (1 + d * q)

    return fun, blk


def images():
    rng = np.random.default_rng(0)
    left = rng.random((60, 80))
    return left, np.roll(left, -5, axis=1)


def views():
    rng = np.random.default_rng(0)
    x = np.c_[rng.uniform(-1, 1, (30, 2)), rng.uniform(4, 6, 30), np.ones(30)]
    k = np.array([[500.0, 0, 320], [0, 500, 240], [0, 0, 1]])

    def cam(tx, ty):
        return k @ np.c_[np.eye(3), [tx, ty, 0]]

    cams = [cam(0, 0), cam(-0.5, 0), cam(-0.25, -0.4)]
    return cams, [(x @ p.T)[:, :2] / (x @ p.T)[:, 2:] for p in cams]


def points2d():
    rng = np.random.default_rng(0)
    model = rng.uniform(0, 10, (12, 2))
    return model, model @ np.array([[0.8, -0.6], [0.6, 0.8]]).T + [5, 2]


def points3d():
    rng = np.random.default_rng(0)
    src = rng.normal(size=(120, 3)) * [3, 2, 1]
    return src, src + np.array([1.0, 2.0, 3.0])


def run_match_images():
    left, right = images()
    return gm.images.two_view.match_images(
        left, right, rectified=True, band=0.5, min_disparity=0, max_disparity=8, n_points=60
    )


def run_match_sequence():
    scene = np.random.default_rng(1).random((80, 140))
    frames = [scene[:, 3 * f : 3 * f + 100] for f in range(3)]
    return gm.images.sequence.match_sequence(frames, max_disparity=6, n_points=80)


def run_select_matches():
    support = gm.Support((2, 2), [0, 0, 1, 1], [0, 1, 0, 1])
    return gm.images.two_view.select_matches([0.9, 0.85, 0.3, 0.95], support)


def run_trinocular_pipeline():
    cams, pts = views()
    return gm.images.three_view.match_trinocular(cameras=cams, points=pts)


def run_baseline_matches():
    from globalmatch.baselines.correlation import greedy_matching

    return greedy_matching([0.9, 0.85, 0.3, 0.95], [0, 0, 1, 1], [0, 1, 0, 1])


# name -> (run, kind, oracle): kind says which timing field the result carries.
SQUARE = np.array([[0.0, 0.0], [4.0, 1.0], [1.0, 5.0], [6.0, 6.0], [2.0, 9.0]])

SOLVERS = {
    "solve_assignment": (lambda: gm.solve_assignment(COST), "time", lambda r: r.cost == BEST),
    "solve_assignment/support": (
        lambda: gm.solve_assignment(COST, support=gm.Support.full(COST.shape)),
        "time",
        lambda r: r.cost == BEST,
    ),
    "solve_assignment/sparse": (
        lambda: gm.solve_assignment(sparse.csr_array(COST)),
        "time",
        lambda r: r.cost == BEST,
    ),
    "solve_assignment_batch": (
        lambda: gm.solve_assignment_batch(COST[None])[0],
        "time",
        lambda r: r.cost == BEST,
    ),
    "k_best_assignments": (
        lambda: gm.k_best_assignments(COST, 2),
        "time",
        lambda r: r.costs[0] == BEST,
    ),
    "solve_quadratic/bnb": (
        lambda: gm.solve_quadratic(qap(), structured=False),
        "time",
        lambda r: r.objective == -40.0 and r.solved_by == "bnb",
    ),
    "solve_quadratic/qap": (
        lambda: gm.solve_quadratic(qap()),
        "time",
        lambda r: r.objective == -40.0 and r.lower_bound == -40.0 and r.solved_by == "qap",
    ),
    "solve_quadratic/ranking": (
        lambda: gm.solve_quadratic(qap(), method="ranking"),
        "time",
        lambda r: r.objective == -40.0 and r.solved_by == "ranking",
    ),
    "solve_quadratic/frank_wolfe": (
        lambda: gm.solve_quadratic(qap(), method="frank_wolfe"),
        "time",
        lambda r: r.objective >= -40.0 and r.solved_by == "frank_wolfe",
    ),
    "solve_quadratic/chained": (
        lambda: gm.solve_quadratic(chain().to_quadratic()),
        "time",
        lambda r: r.objective == -5.0 and r.solved_by == "trinocular" and r.method == "bnb",
    ),
    "match_graphs": (
        lambda: gm.match_graphs(SQUARE, SQUARE[::-1] + 3.0),
        "time",
        lambda r: r.status == "optimal" and r.pairs.tolist() == [[i, 4 - i] for i in range(5)],
    ),
    "solve_graph_matching": (
        lambda: gm.solve_graph_matching(
            gm.GraphMatchingProblem(
                gm.Support((2, 2), [0, 0, 1, 1], [0, 1, 0, 1]), [1.0, 0, -1, 2], [0], [3], [-10.0]
            )
        ),
        "time",
        lambda r: r.objective == -7.0 and r.pairs.tolist() == [[0, 0], [1, 1]],
    ),
    "minimize_c2": (
        lambda: gm.minimize_c2(c2_problem()[0], [c2_problem()[1]], hessian_bound=0.0),
        "time",
        lambda r: r.pairs[0].tolist() == [[0, 1], [1, 2], [2, 0]],
    ),
    "solve_trinocular": (
        lambda: gm.solve_trinocular(chain()),
        "time",
        lambda r: r.objective == -5.0,
    ),
    "select_matches": (run_select_matches, "time", lambda r: r.pairs.tolist() == [[0, 0], [1, 1]]),
    "match_images": (
        run_match_images,
        "stage_times",
        lambda r: bool(np.all(r.matches[:, 0] - r.matches[:, 2] == 5)),
    ),
    "match_sequence": (
        run_match_sequence,
        "stage_times",
        lambda r: int(r.tracks.is_complete.sum()) > 20,
    ),
    "match_trinocular": (
        run_trinocular_pipeline,
        "time",
        lambda r: bool(np.all(r.triplets[:, 0] == r.triplets[:, 2])),
    ),
    "register_affine2d": (
        lambda: gm.registration.register_affine2d(*points2d()),
        "stage_times",
        lambda r: bool(np.array_equal(r.pairs[:, 0], r.pairs[:, 1])),
    ),
    "register_rigid3d": (
        lambda: gm.registration.register_rigid3d(*points3d(), n_trials=1, rng=0),
        "stage_times",
        lambda r: bool(np.allclose(r.transform[:3, 3], [1.0, 2.0, 3.0], atol=1e-6)),
    ),
    "baselines.greedy_matching": (
        run_baseline_matches,
        None,
        lambda r: r.pairs.tolist() == [[0, 0], [1, 1]],
    ),
}


def check_pairs(pairs, row_ind, col_ind) -> None:
    assert isinstance(pairs, np.ndarray) and pairs.dtype == np.int64
    assert pairs.ndim == 2 and pairs.shape[1] == 2
    for ind, column in ((row_ind, 0), (col_ind, 1)):
        assert isinstance(ind, np.ndarray) and ind.dtype == np.int64
        np.testing.assert_array_equal(ind, pairs[:, column])


@pytest.mark.parametrize("name", sorted(SOLVERS))
def test_result_contract(name):
    run, kind, oracle = SOLVERS[name]
    res = run()
    if isinstance(res.pairs, tuple):  # one matching per block
        assert len(res.pairs) == len(res.row_ind) == len(res.col_ind) >= 1
        for p, r, c in zip(res.pairs, res.row_ind, res.col_ind):
            check_pairs(p, r, c)
    else:
        check_pairs(res.pairs, res.row_ind, res.col_ind)
    if name.startswith("register_"):
        assert res.status in ("converged", "iteration_limit", "ambiguous")
        assert res.success == (res.status == "converged")
    else:
        assert res.status in STATUSES
        assert res.success == (res.status == "optimal")
    if kind == "time":
        assert isinstance(res.time, float) and res.time >= 0
    elif kind == "stage_times":
        assert res.stage_times and all(
            isinstance(v, float) and v >= 0 for v in res.stage_times.values()
        )
    if "x" in {f.name for f in dataclasses.fields(res)}:  # (TrinocularResult.x: deprecated)
        assert res.x.dtype == np.float64 and set(np.unique(res.x).tolist()) <= {0.0, 1.0}
    assert oracle(res)


def test_brute_force_oracle_of_the_contract_instance():
    assert brute_force_best(COST) == BEST


def test_every_public_solver_is_covered():
    """Every public function of the top-level package that returns a result is listed."""
    solvers = {
        name
        for name in gm.__all__
        if isinstance(getattr(gm, name), types.FunctionType)
        and name not in ("concavify", "shape_context")  # no result: a transform, descriptors
    }
    covered = {name.split("/")[0] for name in SOLVERS}
    assert solvers <= covered, solvers - covered


def test_status_words():
    assert STATUSES == (
        "optimal",
        "time_limit",
        "node_limit",
        "iteration_limit",
        "interrupted",
        "heuristic",
        "ambiguous",
    )
