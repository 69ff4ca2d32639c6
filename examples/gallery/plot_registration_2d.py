"""
2-D registration of a shape with clutter, from any pose
=======================================================

:func:`globalmatch.registration.register_affine2d` registers a model point set to a target
that holds a transformed copy of it among clutter, without an initial guess: 16
sign-combination LPs over partial permutations (Maciel & Costeira, Sec. 4.3), then a
least-squares affine map. The model is the outline of scikit-image's horse silhouette; the
target is that outline turned by 150 degrees, sheared, jittered and mixed with 40 clutter
points.
"""

import matplotlib.pyplot as plt
import numpy as np
from skimage import data, measure

from globalmatch.registration import apply_transform, register_affine2d

horse = ~data.horse()  # True on the horse
outline = max(measure.find_contours(horse.astype(float), 0.5), key=len)[:, ::-1]  # (x, y)
model = outline[:: len(outline) // 60][:60]

rng = np.random.default_rng(0)
angle = np.radians(150)
A = np.array([[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]])
A = A @ np.array([[1.0, 0.25], [0.0, 0.8]])
true = np.eye(3)
true[:2, :2], true[:2, 2] = A, [500.0, 300.0]
moved = apply_transform(true, model) + rng.normal(0, 1.0, model.shape)
clutter = rng.uniform(moved.min(0) - 50, moved.max(0) + 50, (40, 2))
target = rng.permutation(np.vstack([moved, clutter]))

res = register_affine2d(model, target)
print(res)
error = np.abs(apply_transform(res.transform, model) - apply_transform(true, model)).max()
print(
    f"largest error of a model point: {error:.2f} px (shape size {np.ptp(model, 0).max():.0f} px)"
)

# %%

fig, axes = plt.subplots(1, 2, figsize=(9, 4.2))
axes[0].plot(*model.T, "o-", ms=3, label="model")
axes[0].plot(*target.T, ".", color="0.5", label="target")
axes[0].set_title("before")
axes[1].plot(*target.T, ".", color="0.5", label="target")
axes[1].plot(*apply_transform(res.transform, model).T, "o-", ms=3, color="tab:red",
             label="registered model")  # fmt: skip
axes[1].set_title(f"after ({res.status})")
for ax in axes:
    ax.set_aspect("equal")
    ax.invert_yaxis()
    ax.legend(loc="best", fontsize=8)
fig.tight_layout()
