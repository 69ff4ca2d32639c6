"""
Sparse supports
===============

A :class:`globalmatch.Support` lists the pairs that are allowed at all; pairs outside it do
not exist for the solver. The builders of :mod:`globalmatch.images.support` make one from
point positions without an ``n1 x n2`` array, and supports combine as sets.
"""

import matplotlib.pyplot as plt
import numpy as np

import globalmatch as gm
from globalmatch.images import support

rng = np.random.default_rng(0)
points1 = rng.uniform(0, 100, size=(300, 2))
# the second view: the same points about 6 px to the right, jittered, plus 60 clutter points
moved = points1 + np.array([6.0, 0.0]) + rng.normal(0, 0.4, (300, 2))
points2 = np.vstack([moved, rng.uniform(0, 100, (60, 2))])

band = support.rectified_band(points1, points2, max_dy=1.0, min_disparity=-12, max_disparity=0)
near = support.radius_support(points1, points2, 8.0)
both = band & near
print(band, near, both, sep="\n")
print(f"{both.nnz} allowed pairs of {points1.shape[0] * points2.shape[0]} in the dense problem")

# %%
# Costs live on the support only: here the squared distance after undoing the mean shift.
# ``constraint="free"`` on ``cost - 4`` keeps a pair only when it is closer than 2 px.

d = points2[both.cols] - points1[both.rows] - np.array([6.0, 0.0])
cost = gm.SparseCost(both.shape, both.rows, both.cols, (d**2).sum(axis=1) - 4.0)
res = gm.solve_assignment(cost, constraint="free")
correct = res.col_ind == res.row_ind
print(res)
print(f"{res.k} pairs, {correct.mean():.1%} of them correct")

# %%
# The support as a matrix, and the matching inside it.

fig, ax = plt.subplots(figsize=(6, 5))
ax.plot(band.cols, band.rows, ",", color="0.7", label="rectified band")
ax.plot(both.cols, both.rows, ".", ms=2, color="tab:blue", label="band & radius")
ax.plot(res.col_ind, res.row_ind, "x", ms=3, color="tab:red", label="optimal matching")
ax.set_xlabel("point of view 2")
ax.set_ylabel("point of view 1")
ax.invert_yaxis()
ax.legend(loc="lower right", markerscale=4)
fig.tight_layout()
