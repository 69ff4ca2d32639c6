"""Open3D interop: PointCloud inputs, Open3D's conventions checked by Open3D itself, and the
example that puts globalmatch in an Open3D pipeline. Skipped when open3d does not import."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from globalmatch.registration import apply_transform, import_open3d, register_rigid3d

try:
    o3d = import_open3d()
except ImportError as exc:  # open3d is an optional extra
    pytest.skip(f"open3d does not import: {exc}", allow_module_level=True)

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "open3d_pipeline.py"


def _blob(rng, n):
    v = rng.normal(size=(n, 3))
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    bump = 1 + 0.25 * np.sin(3 * v[:, 0] + 1) * np.cos(2 * v[:, 1]) + 0.15 * v[:, 2] ** 3
    return v * bump[:, None] * [3.0, 2.0, 1.2]


def _pcd(points):
    return o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points))


@pytest.fixture
def pair(rng):
    t = np.eye(4)
    t[:3, :3] = Rotation.random(random_state=int(rng.integers(1 << 31))).as_matrix()
    t[:3, 3] = rng.normal(size=3)
    src, other = _blob(rng, 5000), _blob(rng, 5000)
    return src, apply_transform(t, other), t


def test_point_clouds_in_give_the_same_answer_as_arrays(pair):
    src, dst, t = pair
    a = register_rigid3d(src, dst, rng=3)
    b = register_rigid3d(_pcd(src), _pcd(dst), rng=3)
    np.testing.assert_array_equal(a.transform, b.transform)
    c = (np.trace(b.transform[:3, :3].T @ t[:3, :3]) - 1) / 2
    assert np.degrees(np.arccos(np.clip(c, -1, 1))) < 0.5


def test_conventions_agree_with_open3d_evaluate_registration(pair):
    src, dst, _ = pair
    res = register_rigid3d(_pcd(src), _pcd(dst), rng=0)
    # Open3D's own evaluation of our transform at our distance: same pairs, same numbers.
    ev = o3d.pipelines.registration.evaluate_registration(
        _pcd(src), _pcd(dst), res.inlier_threshold, res.transformation
    )
    theirs = np.asarray(ev.correspondence_set)
    ours = res.correspondence_set
    assert ours.dtype == np.int64 and ours.shape[1] == 2
    assert {tuple(p) for p in ours.tolist()} == {tuple(p) for p in theirs.tolist()}
    assert res.fitness == pytest.approx(ev.fitness, abs=1e-12)
    assert res.inlier_rmse == pytest.approx(ev.inlier_rmse, rel=1e-6)
    # transformation maps source onto target, as Open3D's transform() does.
    moved = _pcd(src).transform(res.transformation)
    np.testing.assert_allclose(np.asarray(moved.points), apply_transform(res.transform, src))


def test_the_open3d_pipeline_example(capsys):
    spec = importlib.util.spec_from_file_location("_example_open3d_pipeline", EXAMPLE)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    try:
        spec.loader.exec_module(module)
        source, target, truth = module.synthetic_pair(o3d)
        transform, result = module.register(o3d, source, target, 0.005)
    finally:
        del sys.modules[spec.name]
    c = (np.trace(transform[:3, :3].T @ truth[:3, :3]) - 1) / 2
    assert np.degrees(np.arccos(np.clip(c, -1, 1))) < 0.5
    np.testing.assert_allclose(transform[:3, 3], truth[:3, 3], atol=2e-3)
    assert result.status == "converged"
    assert "open3d evaluate_registration: fitness" in capsys.readouterr().out
