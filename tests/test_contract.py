"""One result contract across every public result class, found from the package itself.

The classes: every class named in a module's ``__all__``, defined in that module, that carries
a ``status`` (a dataclass field, a named-tuple field or a property). The instances: the cases
of ``tests/contract_cases/*.py`` (each module's ``CASES``, merged), made by real public calls
and checked there against a fact found another way. Every class needs a case.

For each instance (see :mod:`globalmatch.solvers.outcome`): ``status`` is a word of
``STATUSES`` in a field typed ``Status``; ``success`` is the one property of ``Succeeds``;
``pairs`` is a ``(k, 2)`` int64 array equal to ``row_ind`` / ``col_ind``, and results over
several blocks have ``blocks`` / ``block_shapes`` that make up ``pairs``; no answer means no
pairs; ``time`` and ``stage_times`` are finite seconds; ``nit`` and ``nodes`` are counts;
``objective`` is finite where the status has an answer; none of the retired names (``cost``
but for AssignmentResult, ``costs``, ``scores``, ``seconds``, ``iterations``) is an attribute;
the repr is one short line without arrays.
"""

from __future__ import annotations

import dataclasses
import importlib
import inspect
import math
import pkgutil
import sys
import typing
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

import globalmatch as gm
from globalmatch.solvers.outcome import STATUSES, SUCCESS_STATUSES, Status, Succeeds

CASES_DIR = Path(__file__).parent / "contract_cases"
#: Statuses whose result holds no answer (an empty matching).
NO_ANSWER = frozenset({"too_few_matches", "no_consensus", "degenerate", "not_run"})
#: Other names of ``objective`` (per-pair values are ``pair_scores``), ``time`` and ``nit``.
RETIRED = frozenset({"cost", "costs", "scores", "seconds", "iterations"})
#: scipy's word, kept beside ``objective`` (the same value).
KEEPS_COST = "globalmatch.solvers.assignment.AssignmentResult"


def carries_status(cls: type) -> bool:
    if dataclasses.is_dataclass(cls) and "status" in {f.name for f in dataclasses.fields(cls)}:
        return True
    if "status" in getattr(cls, "_fields", ()):  # a NamedTuple
        return True
    return isinstance(inspect.getattr_static(cls, "status", None), property)


def _raise(name: str) -> None:
    raise ImportError(f"cannot import {name} while walking the package")


def public_result_classes() -> dict[str, type]:
    found: dict[str, type] = {}
    for info in pkgutil.walk_packages(gm.__path__, "globalmatch.", onerror=_raise):
        module = importlib.import_module(info.name)
        for name in getattr(module, "__all__", ()):
            obj = getattr(module, name)
            if isinstance(obj, type) and obj.__module__ == module.__name__ and carries_status(obj):
                found[f"{obj.__module__}.{obj.__qualname__}"] = obj
    return found


def load_cases() -> dict[str, list[Callable[[], object]]]:
    merged: dict[str, list[Callable[[], object]]] = {}
    for path in sorted(CASES_DIR.glob("*.py")):
        if path.stem == "__init__":
            continue
        module = importlib.import_module(f"contract_cases.{path.stem}")
        for key, makers in module.CASES.items():
            merged.setdefault(key, []).extend(makers)
    return merged


CLASSES = public_result_classes()
CASES = load_cases()
INSTANCES = [
    pytest.param(key, make, id=f"{key.rpartition('.')[2]}-{getattr(make, '__name__', t)}")
    for key in sorted(CASES)
    for t, make in enumerate(CASES[key])
]


def test_the_walk_finds_the_solver_results():
    """The discovery itself works: the classes the package documents are found."""
    for cls in (gm.AssignmentResult, gm.KBestResult, gm.QuadraticResult, gm.TrinocularResult):
        assert f"{cls.__module__}.{cls.__qualname__}" in CLASSES


def test_every_public_result_class_has_a_case():
    missing = sorted(set(CLASSES) - set(CASES))
    assert not missing, f"no case in tests/contract_cases/ for {missing}"
    unknown = sorted(set(CASES) - set(CLASSES))
    assert not unknown, f"cases for classes that are not public result classes: {unknown}"
    assert all(CASES[key] for key in CASES)


def annotation(cls: type, name: str) -> object:
    """The evaluated annotation of ``name`` on ``cls`` (a field, or a property's return)."""
    prop = inspect.getattr_static(cls, name, None)
    if isinstance(prop, property):
        return typing.get_type_hints(prop.fget).get("return")
    for klass in cls.__mro__:
        raw = vars(klass).get("__annotations__", {}).get(name)  # 3.9 has no get_annotations
        if raw is not None:
            if isinstance(raw, str):
                return eval(raw, vars(sys.modules[klass.__module__]))
            return raw
    return None


def field_names(cls: type) -> set[str]:
    if dataclasses.is_dataclass(cls):
        names = {f.name for f in dataclasses.fields(cls)}
    else:
        names = set(getattr(cls, "_fields", ()))
    return names | {n for n in dir(cls) if not n.startswith("_")}


def check_pairs(res: object) -> None:
    pairs = res.pairs
    assert isinstance(pairs, np.ndarray) and pairs.dtype == np.int64, type(pairs)
    assert pairs.ndim == 2 and pairs.shape[1] == 2, pairs.shape
    for name, column in (("row_ind", 0), ("col_ind", 1)):
        ind = getattr(res, name)
        assert isinstance(ind, np.ndarray) and ind.dtype == np.int64, name
        np.testing.assert_array_equal(ind, pairs[:, column])


def check_blocks(res: object) -> None:
    blocks, shapes = res.blocks, res.block_shapes
    assert isinstance(blocks, tuple) and isinstance(shapes, tuple)
    assert len(blocks) == len(shapes) >= 1
    offset = np.zeros(2, dtype=np.int64)
    parts = []
    for block, shape in zip(blocks, shapes):
        assert isinstance(block, np.ndarray) and block.dtype == np.int64
        assert block.ndim == 2 and block.shape[1] == 2, block.shape
        assert len(shape) == 2 and all(isinstance(n, (int, np.integer)) for n in shape)
        assert np.all(block >= 0) and np.all(block < np.asarray(shape)), "outside its block"
        parts.append(block + offset)
        offset = offset + np.asarray(shape, dtype=np.int64)
    np.testing.assert_array_equal(res.pairs, np.concatenate(parts).reshape(-1, 2))
    if hasattr(res, "shape") and len(res.shape) == 3:  # a chain of three views
        n1, n2, n3 = res.shape
        assert shapes == ((n1, n2), (n2, n3))


def check_seconds(value: object, what: str) -> None:
    assert isinstance(value, float) and math.isfinite(value) and value >= 0, (what, value)


@pytest.mark.parametrize(("key", "make"), INSTANCES)
def test_result_contract(key, make):
    cls = CLASSES.get(key)
    assert cls is not None, f"{key} is not a public result class"
    res = make()
    assert type(res) is cls, f"the case returned a {type(res).__name__}, not a {cls.__name__}"

    assert res.status in STATUSES, res.status
    assert annotation(cls, "status") == Status, annotation(cls, "status")

    assert issubclass(cls, Succeeds)
    assert inspect.getattr_static(cls, "success") is Succeeds.__dict__["success"]
    fields = {f.name for f in dataclasses.fields(cls)} if dataclasses.is_dataclass(cls) else set()
    assert "success" not in fields and "success" not in getattr(cls, "_fields", ())
    assert res.success is (res.status in SUCCESS_STATUSES)

    if hasattr(res, "pairs"):
        check_pairs(res)
        if res.status in NO_ANSWER:
            assert len(res.pairs) == 0, f"{res.status} with {len(res.pairs)} pairs"
    if hasattr(res, "blocks"):
        check_blocks(res)
    if hasattr(res, "time"):
        check_seconds(res.time, "time")
    if hasattr(res, "stage_times"):
        assert isinstance(res.stage_times, dict) and res.stage_times
        for stage, seconds in res.stage_times.items():
            assert isinstance(stage, str)
            check_seconds(seconds, f"stage_times[{stage!r}]")
    for count in ("nit", "nodes"):
        if hasattr(res, count):
            value = getattr(res, count)
            assert isinstance(value, int) and not isinstance(value, bool) and value >= 0, count
    if hasattr(res, "objective") and res.status not in NO_ANSWER:
        assert isinstance(res.objective, float) and math.isfinite(res.objective), res.objective
    if hasattr(res, "x") and isinstance(res.x, np.ndarray):
        assert res.x.dtype == np.float64 and set(np.unique(res.x).tolist()) <= {0.0, 1.0}

    retired = RETIRED - ({"cost"} if key == KEEPS_COST else set())
    assert not field_names(cls) & retired, sorted(field_names(cls) & retired)
    if key == KEEPS_COST:
        assert res.cost == res.objective

    text = repr(res)
    assert "\n" not in text and len(text) <= 400, text
    assert "array(" not in text and "[[" not in text, text


# The pipelines' results against planted answers (the pipelines' own cases, in the other
# modules of contract_cases/, check their contract).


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
    return gm.images.selection.select_matches([0.9, 0.85, 0.3, 0.95], support)


def run_baseline_matches():
    from globalmatch.baselines.correlation import greedy_matching

    return greedy_matching([0.9, 0.85, 0.3, 0.95], [0, 0, 1, 1], [0, 1, 0, 1])


PLANTED = {
    # the right image is the left one shifted by 5 columns
    "match_images": (
        run_match_images,
        lambda r: (
            bool(np.all(r.pairs[:, 0] >= 0))
            and bool(np.all(r.matches[:, 0] - r.matches[:, 2] == 5))
        ),
    ),
    # three crops of one scene, 3 columns apart: most points are tracked through all frames
    "match_sequence": (run_match_sequence, lambda r: int(r.tracks.is_complete.sum()) > 20),
    # the best disjoint pairs of the 2 x 2 scores: the two diagonal ones (0.9 + 0.95)
    "select_matches": (run_select_matches, lambda r: r.pairs.tolist() == [[0, 0], [1, 1]]),
    "greedy_matching": (run_baseline_matches, lambda r: r.pairs.tolist() == [[0, 0], [1, 1]]),
    # the same 30 points seen by three cameras: every triplet is one point
    "match_trinocular": (
        lambda: gm.images.three_view.match_trinocular(cameras=views()[0], points=views()[1]),
        lambda r: bool(np.all(r.triplets[:, 0] == r.triplets[:, 2])),
    ),
    # a rotated and shifted copy: point i matches point i
    "register_affine2d": (
        lambda: gm.registration.register_affine2d(*points2d()),
        lambda r: bool(np.array_equal(r.pairs[:, 0], r.pairs[:, 1])),
    ),
    # a translated copy: the translation is found
    "register_rigid3d": (
        lambda: gm.registration.register_rigid3d(*points3d(), n_trials=1, rng=0),
        lambda r: bool(np.allclose(r.transform[:3, 3], [1.0, 2.0, 3.0], atol=1e-6)),
    ),
}


@pytest.mark.parametrize("name", sorted(PLANTED))
def test_pipeline_results_against_planted_answers(name):
    run, planted = PLANTED[name]
    assert planted(run())
