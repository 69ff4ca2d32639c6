"""globalmatch in an Open3D registration pipeline, in place of RANSAC on FPFH features.

Open3D's documented global registration (the "Global registration" tutorial) is::

    source_down, source_fpfh = preprocess_point_cloud(source, voxel_size)   # downsample,
    target_down, target_fpfh = preprocess_point_cloud(target, voxel_size)   # normals, FPFH
    result = o3d.pipelines.registration.registration_ransac_based_on_feature_matching(
        source_down, target_down, source_fpfh, target_fpfh, True, 1.5 * voxel_size, ...)
    result = o3d.pipelines.registration.registration_icp(
        source, target, 0.4 * voxel_size, result.transformation, ...)       # refinement

Here the middle step is ``globalmatch.registration.register_rigid3d(source, target)``: it
takes the ``open3d.geometry.PointCloud`` objects as they are (raw, full resolution; no voxel
size, normals or features to choose), and its result speaks Open3D's language:
``transformation`` (4 x 4, source to target), ``correspondence_set`` ((n, 2) int, source
index, target index), ``fitness``, ``inlier_rmse``. The rest of the pipeline is unchanged.

Run::

    python examples/open3d_pipeline.py source.ply target.ply [--voxel 0.005] [--out T.txt]
    python examples/open3d_pipeline.py             # a synthetic pair with a known pose

Needs ``pip install "globalmatch[open3d]"``.
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np

from globalmatch.registration import import_open3d, register_rigid3d


def synthetic_pair(o3d, seed: int = 0):
    """Two samplings of a bumpy ellipsoid, the second moved by a known pose."""
    from scipy.spatial.transform import Rotation

    rng = np.random.default_rng(seed)

    def surface(n):
        v = rng.normal(size=(n, 3))
        v /= np.linalg.norm(v, axis=1, keepdims=True)
        bump = 1 + 0.25 * np.sin(3 * v[:, 0] + 1) * np.cos(2 * v[:, 1]) + 0.15 * v[:, 2] ** 3
        return v * bump[:, None] * [0.09, 0.06, 0.04]

    truth = np.eye(4)
    truth[:3, :3] = Rotation.from_euler("zyx", [130, -50, 80], degrees=True).as_matrix()
    truth[:3, 3] = [0.3, -0.1, 0.2]
    src, dst = surface(20000), surface(20000)
    dst = dst @ truth[:3, :3].T + truth[:3, 3]
    clouds = [o3d.geometry.PointCloud(o3d.utility.Vector3dVector(p)) for p in (src, dst)]
    return clouds[0], clouds[1], truth


def register(o3d, source, target, voxel: float):
    """The pipeline: the global step by globalmatch, the refinement by Open3D's ICP."""
    reg = o3d.pipelines.registration
    t0 = time.perf_counter()
    # In place of registration_ransac_based_on_feature_matching (and the preprocessing).
    result = register_rigid3d(source, target)
    t1 = time.perf_counter()
    print(
        f"globalmatch: {result.status}, fitness {result.fitness:.3f}, inlier_rmse "
        f"{result.inlier_rmse:.3g}, {len(result.correspondence_set)} correspondences, "
        f"margin {result.confidence.margin:.2f}, {t1 - t0:.2f} s"
    )
    if result.status == "ambiguous":
        print(f"  warning: {result.message}")
    # Open3D's own check of the same pose agrees with what globalmatch reports.
    check = reg.evaluate_registration(
        source, target, result.inlier_threshold, result.transformation
    )
    print(f"open3d evaluate_registration: fitness {check.fitness:.3f}")
    # The tutorial's refinement, unchanged (point-to-plane ICP on the full clouds).
    target.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(radius=2 * voxel, max_nn=30))
    refined = reg.registration_icp(
        source, target, 0.4 * voxel, result.transformation,
        reg.TransformationEstimationPointToPlane(),
    )  # fmt: skip
    print(f"open3d icp: fitness {refined.fitness:.3f}, inlier_rmse {refined.inlier_rmse:.3g}")
    return np.asarray(refined.transformation), result


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("source", nargs="?", help="the moving cloud (any file Open3D reads)")
    ap.add_argument("target", nargs="?", help="the fixed cloud")
    ap.add_argument("--voxel", type=float, default=0.005, help="scale of Open3D's ICP step")
    ap.add_argument("--out", help="write the 4 x 4 source-to-target transform here")
    args = ap.parse_args(argv)
    o3d = import_open3d()
    truth = None
    if args.source and args.target:
        source = o3d.io.read_point_cloud(args.source)
        target = o3d.io.read_point_cloud(args.target)
    elif args.source or args.target:
        ap.error("give both clouds, or none for the synthetic pair")
    else:
        source, target, truth = synthetic_pair(o3d)
    transform, _ = register(o3d, source, target, args.voxel)
    print("transformation (source -> target):")
    print(np.array2string(transform, precision=6, suppress_small=True))
    if truth is not None:
        c = (np.trace(transform[:3, :3].T @ truth[:3, :3]) - 1) / 2
        err = float(np.degrees(np.arccos(np.clip(c, -1, 1))))
        print(f"rotation error against the known pose: {err:.3f} deg")
    if args.out:
        np.savetxt(args.out, transform, fmt="%.17g")
    return 0


if __name__ == "__main__":
    sys.exit(main())
