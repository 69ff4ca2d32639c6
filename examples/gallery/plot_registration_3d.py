"""
3-D registration of raw scans, from any pose
============================================

:func:`globalmatch.registration.register_rigid3d` registers two raw range scans of the
Stanford bunny (40k points each, read from ``$GLOBALMATCH_DATA``) with no initial guess and
no option: a working resolution picked from the clouds, sign-combination
LPs over partial permutations voted over random subsets, then a trimmed point-to-plane ICP at
full resolution. The source is first turned by a random rotation, so nothing is near the
answer. The result speaks Open3D's vocabulary (``transformation``, ``fitness``,
``inlier_rmse``) and carries a confidence; the scanner poses in ``bun.conf`` are the ground
truth.

Without ``$GLOBALMATCH_DATA`` the example says so and stops.
"""

import os
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from globalmatch.io import read_ply
from globalmatch.plotting import plot_point_cloud
from globalmatch.registration import apply_transform, register_rigid3d, rotation_angle

root = Path(os.environ.get("GLOBALMATCH_DATA", "")) / "stanford_bunny_scans"
if not os.environ.get("GLOBALMATCH_DATA") or not root.is_dir():
    print("skipped: set GLOBALMATCH_DATA to the staged data to run this example")
else:
    source = read_ply(root / "bun045.ply").points
    target = read_ply(root / "bun000.ply").points
    turn = np.eye(4)
    turn[:3, :3] = Rotation.random(random_state=3).as_matrix()
    moved = apply_transform(turn, source)

    res = register_rigid3d(moved, target, rng=0)
    print(res)
    print(res.confidence)
    print(f"fitness {res.fitness:.3f}, inlier RMSE {res.inlier_rmse * 1000:.2f} mm")

    poses = {}  # bun.conf: "bmesh file tx ty tz qx qy qz qw" for each scan
    for line in (root / "bun.conf").read_text().splitlines():
        w = line.split()
        if w and w[0] == "bmesh":
            poses[w[1]] = np.eye(4)
            poses[w[1]][:3, :3] = Rotation.from_quat(np.array(w[5:9], float)).as_matrix().T
            poses[w[1]][:3, 3] = np.array(w[2:5], float)
    truth = np.linalg.inv(poses["bun000.ply"]) @ poses["bun045.ply"]
    found = res.transform @ turn  # from bun045 as scanned to bun000
    print(f"rotation between the scans: {rotation_angle(truth[:3, :3]):.2f} deg")
    print(f"rotation error: {rotation_angle(found[:3, :3] @ truth[:3, :3].T):.3f} deg")

    every = slice(None, None, 20)
    both = np.vstack([moved[every], target[every]])
    colors = np.r_[np.zeros(len(moved[every])), np.ones(len(target[every]))]
    before = plot_point_cloud(both, colors=colors, title="before: source (dark) and target")
    aligned = np.vstack([apply_transform(res.transform, moved)[every], target[every]])
    after = plot_point_cloud(aligned, colors=colors, title=f"after ({res.status})")
