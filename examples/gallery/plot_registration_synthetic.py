"""
3-D registration of two synthetic scans with outliers
=====================================================

Two range scans of one surface, as a scanner would take them from two places: each sees 70 %
of the surface (they overlap on 40 %), with 0.2 % noise, 30 % scattered outliers, and the
second turned by a random rotation, so nothing is near the answer.
:func:`globalmatch.registration.register_rigid3d` registers them with no initial guess and no
option: a working resolution picked from the clouds, sign-combination LPs over partial
permutations voted over random subsets, then a trimmed point-to-plane ICP. The rotation that
was applied is the ground truth.
"""

import numpy as np
from scipy.spatial.transform import Rotation

from globalmatch.plotting import plot_point_cloud
from globalmatch.registration import apply_transform, register_rigid3d, rotation_angle

rng = np.random.default_rng(0)


def surface(n):
    """n points of a bumpy, asymmetric surface patch over [0, 1] x [0, 1]."""
    x, y = rng.uniform(0, 1, (2, n))
    z = 0.25 * np.exp(-((x - 0.3) ** 2 + (y - 0.6) ** 2) / 0.02) + 0.1 * np.sin(5 * x) * y
    return np.c_[x, y, z]


def scan(lo, hi, n=8000):
    """The part of the surface with lo <= x < hi, noise, and 30 % outliers in its box."""
    points = surface(3 * n)
    points = points[(points[:, 0] >= lo) & (points[:, 0] < hi)][:n]
    points = points + rng.normal(0, 0.002, points.shape)
    outliers = rng.uniform(points.min(0), points.max(0), (int(0.3 * len(points)), 3))
    return np.vstack([points, outliers])


target = scan(0.0, 0.7)
source = scan(0.3, 1.0)
truth = np.eye(4)
truth[:3, :3] = Rotation.random(random_state=1).as_matrix()
truth[:3, 3] = [0.5, -0.2, 0.3]
moved = apply_transform(np.linalg.inv(truth), source)  # the source as the second scanner saw it

res = register_rigid3d(moved, target, rng=0)
print(res)
print(res.confidence)
error = rotation_angle(res.transform[:3, :3] @ truth[:3, :3].T)
print(f"rotation applied: {rotation_angle(truth[:3, :3]):.1f} deg, error {error:.3f} deg")
print({stage: round(seconds, 3) for stage, seconds in res.stage_times.items()})

# %%
# Before and after: the source (dark) and the target.

every = slice(None, None, 4)
colors = np.r_[np.zeros(len(moved[every])), np.ones(len(target[every]))]
before = plot_point_cloud(np.vstack([moved[every], target[every]]), colors=colors, title="before")
aligned = apply_transform(res.transform, moved)
after = plot_point_cloud(
    np.vstack([aligned[every], target[every]]), colors=colors, title=f"after ({res.status})"
)
