"""3D rigid registration: planted transforms, the Stanford bunny against bun.conf, bad input."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from globalmatch.io import read_ply
from globalmatch.registration import (
    apply_transform,
    fit_rigid,
    register_rigid3d,
    rotation_angle,
    voxel_downsample,
)
from globalmatch.registration.rigid3d import SIGNS_3D, radial_support


def _pose(rng):
    t = np.eye(4)
    t[:3, :3] = Rotation.random(random_state=int(rng.integers(1 << 31))).as_matrix()
    t[:3, 3] = rng.normal(size=3)
    return t


def test_sign_matrices_are_all_512_distinct():
    assert SIGNS_3D.shape == (512, 3, 3)
    assert len({tuple(s.ravel()) for s in SIGNS_3D}) == 512
    assert set(np.unique(SIGNS_3D)) == {-1.0, 1.0}


def test_fit_rigid_recovers_a_planted_pose_and_is_proper(rng):
    x = rng.normal(size=(30, 3))
    t = _pose(rng)
    est = fit_rigid(x, apply_transform(t, x))
    np.testing.assert_allclose(est, t, atol=1e-10)
    # A reflected target still gives a rotation (det +1), never a reflection.
    assert np.linalg.det(fit_rigid(x, x * [1, 1, -1])[:3, :3]) > 0


def test_radial_support_matches_its_definition(rng):
    x, y = rng.normal(size=(40, 3)), rng.normal(size=(70, 3)) + 5
    rows, cols, delta = radial_support(x, y, max_disparity=0.1)
    rx = np.linalg.norm(x - x.mean(0), axis=1)
    ry = np.linalg.norm(y - y.mean(0), axis=1)
    want = np.argwhere(np.abs(rx[:, None] - ry[None, :]) <= 0.1)
    assert sorted(map(tuple, np.column_stack([rows, cols]).tolist())) == sorted(
        map(tuple, want.tolist())
    )
    assert delta == 0.1
    rows, cols, delta = radial_support(x, y, support_fraction=0.2)
    assert len(rows) >= 0.2 * 40 * 70
    assert np.all(np.abs(rx[rows] - ry[cols]) <= delta)


def test_planted_pose_with_outliers_on_both_sides_is_recovered(rng):
    # 150 shared points plus 20 outliers in each set, arbitrary pose: exact up to rounding.
    shared = rng.normal(size=(150, 3)) * [3.0, 2.0, 1.0]
    src = np.vstack([shared, rng.uniform(-4, 4, (20, 3))])
    t = _pose(rng)
    dst = np.vstack([apply_transform(t, shared), apply_transform(t, rng.uniform(-4, 4, (20, 3)))])
    perm = rng.permutation(len(dst))
    dst = dst[perm]
    res = register_rigid3d(src, dst, n_trials=3, rng=1)
    assert rotation_angle(res.transform[:3, :3].T @ t[:3, :3]) < 1e-6
    np.testing.assert_allclose(res.transform, t, atol=1e-6)
    assert res.n_lps >= 2 * 96  # two trials at least, each a batch of the 96 rotation signs
    # Every shared point is paired with its own image (Open3D's correspondence_set).
    where = np.argsort(perm)  # row of dst that holds original row i
    pairs = res.correspondence_set
    shared_pairs = pairs[pairs[:, 0] < 150]
    assert len(shared_pairs) == 150
    assert np.array_equal(shared_pairs[:, 1], where[shared_pairs[:, 0]])
    assert set(res.stage_times) >= {"voting", "refine", "total"}


def test_callback_reports_every_problem(rng):
    x = rng.normal(size=(60, 3)) * [3, 2, 1]
    calls = []
    register_rigid3d(x, x, n_trials=2, n_points=30, n_target=40, rng=0,
                     callback=lambda done, total: calls.append((done, total)))  # fmt: skip
    assert calls == [(1, 3), (2, 3), (3, 3)]


def test_same_seed_same_result(rng):
    x = rng.normal(size=(120, 3)) * [3, 2, 1]
    y = apply_transform(_pose(rng), x)
    kw = {"n_trials": 1, "n_points": 40, "n_target": 80, "rng": 5}
    a, b = register_rigid3d(x, y, **kw), register_rigid3d(x, y, **kw)
    assert np.array_equal(a.transform, b.transform)
    assert np.array_equal(a.correspondences, b.correspondences)


def _bunny(data_dir, voxel):
    d = data_dir / "stanford_bunny_scans"
    poses = {}
    for line in (d / "bun.conf").read_text().splitlines():
        w = line.split()
        if w and w[0] == "bmesh":
            t = np.eye(4)
            t[:3, :3] = Rotation.from_quat(np.array(w[5:9], float)).as_matrix().T
            t[:3, 3] = np.array(w[2:5], float)
            poses[w[1]] = t
    a = voxel_downsample(read_ply(d / "bun000.ply").points, voxel)
    b = voxel_downsample(read_ply(d / "bun045.ply").points, voxel)
    return b, a, np.linalg.inv(poses["bun000.ply"]) @ poses["bun045.ply"]


def test_bunny_from_random_poses_against_bun_conf(data_dir, rng):
    src0, dst, truth = _bunny(data_dir, 0.007)
    for seed in range(2):
        init = _pose(rng)
        init[:3, 3] *= 0.1
        res = register_rigid3d(apply_transform(init, src0), dst, n_trials=4, rng=seed)
        true = truth @ np.linalg.inv(init)
        assert rotation_angle(res.transform[:3, :3].T @ true[:3, :3]) < 2.0
        assert np.linalg.norm(res.transform[:3, 3] - true[:3, 3]) < 0.003  # 3 mm on 15 cm


def test_bunny_ground_truth_convention(data_dir):
    # The oracle itself: with the bun.conf poses, 80 % of bun045 lies within 1 mm of bun000.
    from scipy.spatial import cKDTree

    src, dst, truth = _bunny(data_dir, 0.002)
    d, _ = cKDTree(dst).query(apply_transform(truth, src))
    assert np.mean(d < 0.002) > 0.8


@pytest.mark.parametrize(
    ("kwargs", "exc", "match"),
    [
        ({"source": np.zeros((0, 3))}, ValueError, r"`source` must hold at least one point"),
        ({"source": np.zeros((5, 2))}, ValueError, r"`source` must have shape \(N, 3\)"),
        ({"target": [[0, 0, np.nan]] * 5}, ValueError, r"`target` must be finite"),
        ({"source": [["a", "b", "c"]]}, TypeError, r"`source` must hold real numbers"),
        ({"source": np.ones((2, 3))}, ValueError, r"`source` needs at least 3 points"),
        ({"target": np.ones((5, 3))}, ValueError, r"`target` is degenerate"),
        ({"k_fraction": 1.5}, ValueError, r"`k_fraction` must be in \(0, 1\]"),
        ({"n_trials": -1}, ValueError, r"`n_trials` must be >= 0"),
        ({"rng": "seed"}, TypeError, r"`rng` must be None, an int seed or a numpy Generator"),
        ({"max_disparity": -1.0}, ValueError, r"`max_disparity` must be a finite number > 0"),
        ({"refine": 1}, TypeError, r"`refine` must be a bool"),
        ({"callback": 3}, TypeError, r"`callback` must be callable or None"),
    ],
)
def test_errors(kwargs, exc, match):
    rng = np.random.default_rng(0)
    args = {"source": rng.normal(size=(10, 3)), "target": rng.normal(size=(10, 3)), **kwargs}
    with pytest.raises(exc, match=match):
        register_rigid3d(args.pop("source"), args.pop("target"), **args)


# --------------------------------------------------------------------------------------------
# the result's names


def test_the_result_has_time_and_nit_and_no_old_names(rng):
    x = rng.normal(size=(120, 3)) * [3, 2, 1]
    res = register_rigid3d(x, apply_transform(_pose(rng), x), rng=0)
    assert res.time == res.stage_times["total"] > 0
    assert isinstance(res.nit, int) and res.nit >= 1
    assert res.success is True  # a property of the status
    with pytest.raises(AttributeError):
        res.timings  # noqa: B018
    with pytest.raises(TypeError):
        type(res)(**{**{f: getattr(res, f) for f in res.__dataclass_fields__}, "success": True})


@pytest.mark.parametrize(
    "module",
    [
        "globalmatch.registration._geometry",
        "globalmatch.registration._open3d",
        "globalmatch.collection._run",
        "globalmatch.collection._database",
    ],
)
def test_the_underscore_modules_are_gone(module):
    import importlib

    with pytest.raises(ImportError):
        importlib.import_module(module)


def test_the_public_modules_hold_the_package_names():
    import globalmatch.collection as collection
    import globalmatch.registration as registration
    from globalmatch.collection import database, pairs, reconstruction, run, tasks
    from globalmatch.registration import geometry, open3d_interop

    assert registration.fit_rigid is geometry.fit_rigid
    assert registration.import_open3d is open3d_interop.import_open3d
    assert collection.match_collection is run.match_collection
    assert collection.read_matches_file is database.read_matches_file
    assert collection.select_pairs is pairs.select_pairs
    assert collection.reconstruct is reconstruction.reconstruct
    assert tasks.extract_features.__module__ == "globalmatch.collection.tasks"


@pytest.mark.parametrize(
    ("kwargs", "error", "message"),
    [
        ({"x": np.ones((5, 2))}, ValueError, r"`x` must have shape \(N, 3\)"),
        ({"y": [[0.0, 0.0, np.nan]]}, ValueError, "`y`"),
        ({"max_disparity": -1.0}, ValueError, "`max_disparity`"),
        ({"support_fraction": 2.0}, ValueError, "`support_fraction`"),
    ],
)
def test_radial_support_errors_name_the_argument(rng, kwargs, error, message):
    args = {"x": rng.normal(size=(10, 3)), "y": rng.normal(size=(12, 3)), **kwargs}
    x, y = args.pop("x"), args.pop("y")
    with pytest.raises(error, match=message):
        radial_support(x, y, **args)


@pytest.mark.parametrize(
    ("kwargs", "error", "message"),
    [
        ({"x": np.ones((5, 2))}, ValueError, r"`x` must have shape \(N, 3\)"),
        ({"n_refine": -1}, ValueError, "`n_refine`"),
        ({"n_candidates": 0}, ValueError, "`n_candidates`"),
        ({"signs": "some"}, ValueError, "`signs`"),
    ],
)
def test_solve_rigid_lp_errors_name_the_argument(rng, kwargs, error, message):
    from globalmatch.registration.rigid3d import solve_rigid_lp

    x = rng.normal(size=(10, 3))
    args = {"x": x, "y": x + 1.0, **kwargs}
    rows, cols, _ = radial_support(x, x + 1.0, support_fraction=1.0)
    with pytest.raises(error, match=message):
        solve_rigid_lp(args.pop("x"), args.pop("y"), rows, cols, 8, **args)
