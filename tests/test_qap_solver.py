"""The dense Koopmans-Beckmann QAP solver behind ``solve_quadratic`` on ``from_qap`` problems,
against brute force, the general branch-and-bound and QAPLIB's published optima."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

import globalmatch as gm
from globalmatch.io import qaplib as io_qaplib


def brute_force(a: np.ndarray, b: np.ndarray) -> float:
    n = a.shape[0]
    return min(float(np.sum(a * b[np.ix_(p, p)])) for p in itertools.permutations(range(n)))


def random_qap(rng, n: int, integer: bool, symmetric: bool) -> tuple[np.ndarray, np.ndarray]:
    def one():
        m = rng.uniform(-2, 8, size=(n, n)) * (rng.random((n, n)) > 0.35)
        m = np.round(m) if integer else m
        return np.triu(m) + np.triu(m, 1).T if symmetric else m

    return one(), one()


@pytest.mark.parametrize("case", range(24))
def test_tiny_qaps_against_brute_force(case):
    rng = np.random.default_rng(case)
    n = 2 + case % 6
    a, b = random_qap(rng, n, integer=case % 2 == 0, symmetric=case % 3 == 0)
    best = brute_force(a, b)
    p = gm.QuadraticProblem.from_qap(a, b)
    res = gm.solve_quadratic(p)
    assert res.solved_by == "qap" and res.status == "optimal"
    assert res.objective == pytest.approx(best, abs=1e-9 * max(1, abs(best)))
    assert res.root_bound <= best + 1e-9 * max(1, abs(best))
    assert p.value(res.x) == pytest.approx(res.objective, abs=1e-9 * max(1, abs(best)))
    general = gm.solve_quadratic(p, structured=False)
    assert general.solved_by == "bnb"
    assert general.objective == pytest.approx(best, abs=1e-9 * max(1, abs(best)))
    cut = gm.solve_quadratic(p, node_limit=1)
    assert (
        cut.lower_bound
        <= best + 1e-9 * max(1, abs(best))
        <= cut.objective + 2e-9 * max(1, abs(best))
    )
    # One node proves it exactly when the unlimited search needs no more than one.
    assert cut.status == ("optimal" if res.nodes <= 1 else "node_limit")
    assert (cut.gap == 0) == (cut.status == "optimal")


@pytest.mark.parametrize("zero", ["both", "A", "B"])
def test_zero_matrices(zero):
    rng = np.random.default_rng(3)
    a, b = random_qap(rng, 6, integer=False, symmetric=False)
    if zero in ("both", "A"):
        a = np.zeros_like(a)
    if zero in ("both", "B"):
        b = np.zeros_like(b)
    best = brute_force(a, b)
    res = gm.solve_quadratic(gm.QuadraticProblem.from_qap(a, b))
    assert res.status == "optimal" and res.objective == pytest.approx(best, abs=1e-12)
    assert res.root_bound <= best + 1e-12


def test_same_input_same_output_at_a_size_reduced_in_parallel():
    # n >= 10: the dual ascent reduces its coupling matrices on several threads.
    rng = np.random.default_rng(5)
    a, b = random_qap(rng, 12, integer=True, symmetric=True)
    p = gm.QuadraticProblem.from_qap(a, b)
    runs = [gm.solve_quadratic(p, node_limit=300) for _ in range(2)]
    assert np.array_equal(runs[0].x, runs[1].x)
    assert runs[0].lower_bound == runs[1].lower_bound
    assert runs[0].root_bound == runs[1].root_bound and runs[0].nodes == runs[1].nodes
    assert runs[0].lower_bound <= runs[0].objective


@pytest.mark.parametrize(
    ("options", "status"), [({"node_limit": 1}, "node_limit"), ({"time_limit": 1e-9}, "time_limit")]
)
def test_limits_are_statuses(options, status):
    rng = np.random.default_rng(7)
    a, b = random_qap(rng, 14, integer=True, symmetric=False)
    res = gm.solve_quadratic(gm.QuadraticProblem.from_qap(a, b), **options)
    assert res.status == status and not res.success and res.lower_bound < res.objective
    assert "limit reached" in res.message


@pytest.mark.parametrize("name", ["chr12b", "scr12", "tai12a", "had14", "nug14"])
def test_qaplib_small_instances_reach_the_published_optimum(name, data_dir):
    root = data_dir / "qaplib_small"
    if not root.is_dir():
        pytest.skip("qaplib_small not staged")
    inst = io_qaplib.read_instance(
        root / "qapdata" / f"{name}.dat", root / "qapsoln" / f"{name}.sln"
    )
    res = gm.solve_quadratic(inst.problem())
    assert res.solved_by == "qap" and res.status == "optimal"
    assert res.objective == inst.optimum == res.lower_bound
    assert res.root_bound <= inst.optimum
    assert io_qaplib.qap_cost(inst.A, inst.B, res.pairs[:, 1]) == inst.optimum
