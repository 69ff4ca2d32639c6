"""The public surface: every ``__all__`` name resolves, the layers are packages, and no old
spelling of a module or an attribute exists (plain ImportError / AttributeError)."""

from __future__ import annotations

import importlib
import pkgutil
from pathlib import Path

import numpy as np
import pytest

import globalmatch as gm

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


def test_package_layers_are_packages():
    for name in ("images", "io", "cli", "solvers", "registration", "baselines"):
        assert hasattr(importlib.import_module(f"globalmatch.{name}"), "__path__")
    assert gm.io.read_instance is importlib.import_module("globalmatch.io.qaplib").read_instance


# Spellings that an earlier layout used: none of them exists, nothing half-works.
OLD_MODULES = [
    "globalmatch.support",
    "globalmatch.features",
    "globalmatch.costs",
    "globalmatch.matching",
    "globalmatch.sequence",
    "globalmatch.trinocular",
    "globalmatch.io_qaplib",
    "globalmatch.baselines.trinocular",
    "globalmatch.baselines.registration",
    "globalmatch.solvers.sparsity",
]


@pytest.mark.parametrize("old", OLD_MODULES)
def test_old_module_names_do_not_import(old):
    with pytest.raises(ModuleNotFoundError, match=f"No module named '{old}'"):
        importlib.import_module(old)
    leaf = old.rpartition(".")[2]
    parent = importlib.import_module(old.rpartition(".")[0])
    with pytest.raises(AttributeError, match=leaf):
        getattr(parent, leaf)


def test_old_attribute_names_are_gone():
    import globalmatch.solvers.quadratic as quadratic
    from globalmatch.io.vgg import MultiView

    for name in ("Block", "ConcaveProblem", "minimize_c2", "STATUSES"):
        with pytest.raises(AttributeError):
            getattr(quadratic, name)
    t = gm.solve_trinocular(gm.TrinocularProblem((1, 1, 1), ([0], [0]), [-1.0], ([0], [0]), [-1.0]))
    kb = gm.k_best_assignments(np.array([[1.0, 2.0], [3.0, 0.0]]), 2)
    q = gm.solve_quadratic(gm.QuadraticProblem.from_qap(np.eye(3), np.ones((3, 3))))
    a = gm.solve_assignment(np.eye(2))
    mv = MultiView(("a", "b"), (), (), np.array([[0, 1], [1, -1], [2, 0]]), (None, None))
    gone = [
        (t, ("x", "y", "iterations", "seconds")),
        (kb, ("costs", "seconds")),
        (q, ("costs", "seconds", "iterations")),
        (a, ("seconds", "iterations")),
        (mv, ("pairs",)),
    ]
    for obj, names in gone:
        for name in names:
            with pytest.raises(AttributeError):
                getattr(obj, name)
    with pytest.raises(TypeError, match="not callable"):
        kb.pairs(0)  # a (k, 2) array, never a method


def test_no_deprecation_layer_in_the_package():
    root = Path(gm.__file__).parent
    assert not (root / "_deprecation.py").exists()
    hits = [
        f"{path.relative_to(root)}:{n}"
        for path in sorted(root.rglob("*.py"))
        for n, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1)
        if "deprecat" in line.lower() or "renamed(" in line
    ]
    assert not hits, hits


def test_solvers_quadratic_still_uses_its_problem_and_concavify():
    """solve_quadratic takes a QuadraticProblem and concavifies: both stay importable there."""
    import globalmatch.solvers.quadratic as quadratic

    assert quadratic.QuadraticProblem is gm.QuadraticProblem
    assert quadratic.concavify is gm.concavify
