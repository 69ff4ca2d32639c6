"""The public surface: every ``__all__`` name resolves, module names are unique, and every
moved or renamed name still works for one release with a DeprecationWarning naming the new
spelling."""

from __future__ import annotations

import importlib
import pkgutil
import sys

import numpy as np
import pytest

import globalmatch as gm
from globalmatch._deprecation import MOVED_MODULES

# Modules that need an optional dependency that the test environment always has.
MODULES = ["globalmatch"] + [
    m.name
    for m in pkgutil.walk_packages(gm.__path__, "globalmatch.")
    if not m.name.endswith("__main__")
]


@pytest.mark.parametrize("name", MODULES)
def test_every_all_name_resolves(name):
    module = importlib.import_module(name)
    for item in getattr(module, "__all__", ()):
        assert getattr(module, item) is not None, f"{name}.{item}"


def test_no_two_modules_share_a_name():
    leaves = [name.rpartition(".")[2] for name in MODULES if name != "globalmatch"]
    leaves = [leaf for leaf in leaves if not leaf.startswith("__")]
    assert len(leaves) == len(set(leaves)), sorted(x for x in leaves if leaves.count(x) > 1)


def test_package_layers_are_packages():
    for name in ("images", "io", "cli", "solvers", "registration", "baselines"):
        assert hasattr(importlib.import_module(f"globalmatch.{name}"), "__path__")
    assert gm.io.read_instance is importlib.import_module("globalmatch.io.qaplib").read_instance


@pytest.mark.parametrize("old", sorted(MOVED_MODULES))
def test_moved_module_warns_and_forwards(old):
    new = importlib.import_module(MOVED_MODULES[old][0])
    sys.modules.pop(old, None)
    with pytest.warns(DeprecationWarning, match=f"use `{MOVED_MODULES[old][0]}`"):
        module = importlib.import_module(old)
    for item in new.__all__:
        assert getattr(module, item) is getattr(new, item)
    sys.modules.pop(old, None)


def test_old_matching_module_still_has_match_sequence():
    sys.modules.pop("globalmatch.matching", None)
    with pytest.warns(DeprecationWarning, match="globalmatch.images.two_view"):
        from globalmatch.matching import match_sequence
    assert match_sequence is gm.images.sequence.match_sequence
    sys.modules.pop("globalmatch.matching", None)


def deprecated(obj, old: str, new: str):
    with pytest.warns(DeprecationWarning, match=f"use `{type(obj).__name__}.{new}`"):
        value = getattr(obj, old)
    return value


def test_renamed_result_fields_warn_and_forward():
    support = gm.Support((2, 2), [0, 0, 1, 1], [0, 1, 0, 1])
    sel = gm.images.two_view.select_matches([0.9, 0.85, 0.3, 0.95], support)
    assert deprecated(sel, "rows", "row_ind") is sel.row_ind
    assert deprecated(sel, "cols", "col_ind") is sel.col_ind

    p = gm.QuadraticProblem.from_qap(np.eye(3), np.ones((3, 3)))
    q = gm.solve_quadratic(p)
    assert deprecated(q, "blocks", "pairs") is q.pairs

    t = gm.solve_trinocular(gm.TrinocularProblem((1, 1, 1), ([0], [0]), [-1.0], ([0], [0]), [-1.0]))
    assert deprecated(t, "x", "index12") is t.index12
    assert deprecated(t, "y", "index23") is t.index23

    kb = gm.k_best_assignments(np.array([[1.0, 2.0], [3.0, 0.0]]), 2)
    with pytest.warns(DeprecationWarning, match=r"use `KBestResult.pairs\[t\]`"):
        first = kb.pairs(0)
    np.testing.assert_array_equal(first, kb.pairs[0])

    from globalmatch.baselines.correlation import greedy_matching

    m = greedy_matching([0.9, 0.85, 0.3, 0.95], [0, 0, 1, 1], [0, 1, 0, 1])
    assert deprecated(m, "rows", "row_ind") is m.row_ind

    rng = np.random.default_rng(0)
    model = rng.uniform(0, 10, (8, 2))
    reg = gm.registration.register_affine2d(model, model + 1.0)
    assert deprecated(reg, "timings", "stage_times") is reg.stage_times


def test_renamed_pipeline_fields_warn_and_forward():
    rng = np.random.default_rng(0)
    left = rng.random((60, 80))
    res = gm.images.two_view.match_images(
        left, np.roll(left, -5, axis=1), rectified=True, band=0.5, max_disparity=8, n_points=40
    )
    assert deprecated(res, "rows", "row_ind") is res.row_ind
    assert deprecated(res, "cols", "col_ind") is res.col_ind
    assert deprecated(res, "times", "stage_times") is res.stage_times


@pytest.mark.parametrize(
    ("name", "new"),
    [
        ("Block", "globalmatch.solvers.quadratic_problem"),
        ("ConcaveProblem", "globalmatch.solvers.concave"),
        ("minimize_c2", "globalmatch.solvers.c2"),
    ],
)
def test_names_moved_out_of_solvers_quadratic(name, new):
    import globalmatch.solvers.quadratic as quadratic

    with pytest.warns(DeprecationWarning, match=f"use `{new}.{name}`"):
        old = getattr(quadratic, name)
    assert old is getattr(importlib.import_module(new), name)


def test_solvers_quadratic_still_uses_its_problem_and_concavify():
    """solve_quadratic takes a QuadraticProblem and concavifies: both stay importable there."""
    import globalmatch.solvers.quadratic as quadratic

    assert quadratic.QuadraticProblem is gm.QuadraticProblem
    assert quadratic.concavify is gm.concavify


def test_multiview_pairs_method_is_renamed(tmp_path):
    from globalmatch.io.vgg import MultiView

    mv = MultiView(("a", "b"), (), (), np.array([[0, 1], [1, -1], [2, 0]]), (None, None))
    with pytest.warns(DeprecationWarning, match=r"use `MultiView.true_pairs\(i, j\)`"):
        old = mv.pairs(0, 1)
    np.testing.assert_array_equal(old, mv.true_pairs(0, 1))
    assert mv.true_pairs(0, 1).tolist() == [[0, 1], [2, 0]]
