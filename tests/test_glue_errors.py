"""Garbage that passes the Python checks reaches the Rust core, and comes back as ValueError.

Non-finite costs on the support are checked only in Rust, while the graph is built (one pass
over the values). A spy around every function of ``globalmatch._core`` records the calls and
what they raised, so these tests prove that the input crossed the FFI and that the error was
raised on the Rust side, never a PanicException or another crash.
"""

from __future__ import annotations

import numpy as np
import pytest

import globalmatch as gm
from globalmatch import _core


class Spy:
    """Counts the calls of the extension's functions and keeps what they raised."""

    def __init__(self) -> None:
        self.calls: list[str] = []
        self.raised: list[BaseException] = []

    def wrap(self, name: str, fn):
        def spy(*args, **kwargs):
            self.calls.append(name)
            try:
                return fn(*args, **kwargs)
            except BaseException as exc:
                self.raised.append(exc)
                raise

        return spy


@pytest.fixture
def spy(monkeypatch) -> Spy:
    s = Spy()
    for name in _core.__all__:
        fn = getattr(_core, name)
        if callable(fn):
            monkeypatch.setattr(_core, name, s.wrap(name, fn))
    return s


def garbage_costs(rng: np.random.Generator, n: int):
    """Dense costs with a NaN or an infinity planted on a random cell, and their support."""
    for _ in range(n):
        n1, n2 = int(rng.integers(1, 7)), int(rng.integers(1, 7))
        cost = rng.normal(size=(n1, n2))
        i, j = int(rng.integers(n1)), int(rng.integers(n2))
        cost[i, j] = rng.choice([np.nan, np.inf, -np.inf])
        yield cost, (i, j)


@pytest.mark.parametrize("form", ["dense", "support", "sparse", "batch"])
def test_non_finite_costs_are_rejected_in_rust(spy, form):
    rng = np.random.default_rng(["dense", "support", "sparse", "batch"].index(form))
    n_cases = 0
    for cost, (i, j) in garbage_costs(rng, 60):
        n1, n2 = cost.shape
        rows = np.repeat(np.arange(n1), n2)
        cols = np.tile(np.arange(n2), n1)
        before = len(spy.calls)
        with pytest.raises(ValueError, match="finite") as info:
            if form == "dense":
                gm.solve_assignment(cost)
            elif form == "support":
                gm.solve_assignment(cost, support=gm.Support(cost.shape, [i], [j]))
            elif form == "sparse":
                gm.solve_assignment(gm.SparseCost(cost.shape, rows, cols, cost.ravel()))
            else:
                gm.solve_assignment_batch(cost[None])
        # The call crossed into Rust, and the error is the one Rust raised.
        assert len(spy.calls) == before + 1
        assert spy.raised and spy.raised[-1] is info.value
        assert type(info.value) is ValueError
        n_cases += 1
    assert n_cases == 60


def test_finite_garbage_values_are_solved_in_rust(spy):
    """Huge, tiny and signed-zero costs are valid: they reach Rust and give sane results."""
    rng = np.random.default_rng(3)
    for _ in range(40):
        n1, n2 = int(rng.integers(1, 6)), int(rng.integers(1, 6))
        cost = rng.choice([0.0, -0.0, 1e-300, -1e-300, 1e300, -1e300, 5e-324], size=(n1, n2))
        try:
            res = gm.solve_assignment(cost)
        except ValueError as exc:  # potentials that would overflow: refused, with the reason
            assert spy.raised and spy.raised[-1] is exc
            assert "overflow" in str(exc) or "magnitude" in str(exc)
            continue
        assert res.status == "optimal" and res.pairs.shape == (res.k, 2)
    assert spy.calls.count("solve_dense") == 40


@pytest.mark.parametrize("method", ["nope", "", "BNB", "frank_wolfe"])
def test_glue_refuses_an_unknown_quadratic_method(spy, method):
    """The glue itself refuses a method it does not know (it used to fall through to the
    heuristic); the Python wrapper spells Frank-Wolfe "frank_wolfe", the core "heuristic"."""
    p = gm.QuadraticProblem.from_qap(np.eye(3), np.ones((3, 3)))
    with pytest.raises(ValueError, match="`method` must be 'bnb', 'ranking' or 'heuristic'"):
        _core.solve_quadratic(
            *p._core_args(),
            method=method,
            time_limit=None,
            node_limit=None,
            n_starts=1,
            seed=0,
            max_iter=10,
            eps=None,
            tol=1e-9,
            local_search=True,
        )
    assert spy.calls[-1] == "solve_quadratic" and isinstance(spy.raised[-1], ValueError)
