"""
Graph matching with outliers, with a lower bound
================================================

:func:`globalmatch.match_graphs` matches two point sets by their geometry alone: each point's
shape context gives it a few candidate partners, the edges of its nearest neighbours must go
to edges of similar length and direction, and a point may stay unmatched, so outliers are
rejected in the same solve. The answer comes with a Lagrangian lower bound: ``"optimal"``
means no matching of the model is better. Here 24 landmarks, turned, deformed and jittered,
with 6 outliers on each side (seeded synthetic data with ground truth).
"""

import matplotlib.pyplot as plt
import numpy as np

import globalmatch as gm

rng = np.random.default_rng(5)
landmarks = rng.uniform(0, 100, (24, 2))
angle = np.radians(25)
rot = np.array([[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]])
warped = (landmarks - 50) @ rot.T * [1.05, 0.95] + 60 + rng.normal(0, 0.8, (24, 2))
points1 = np.vstack([landmarks, rng.uniform(0, 100, (6, 2))])
order = rng.permutation(30)  # the second set in its own order
points2 = np.vstack([warped, rng.uniform(10, 110, (6, 2))])[order]
truth = np.full(30, -1)
truth[:24] = np.argsort(order)[:24]  # truth[i]: the partner of point i of set 1, -1 for none

res = gm.match_graphs(points1, points2, time_limit=10)
print(res)
print(f"status {res.status}: objective {res.objective:.3f}, lower bound {res.lower_bound:.3f}")
right = truth[res.row_ind] == res.col_ind
print(f"{res.pairs.shape[0]} pairs, {right.sum()} correct; landmarks found: {right.sum()} of 24")

# %%

fig, ax = plt.subplots(figsize=(6.5, 5.5))
ax.plot(*points1[:24].T, "o", color="tab:blue", label="set 1")
ax.plot(*points1[24:].T, "x", color="tab:blue", label="set 1 outliers")
ax.plot(*points2.T, "s", mfc="none", color="tab:orange", label="set 2")
for (i, j), ok in zip(res.pairs, right):
    ax.plot(*np.c_[points1[i], points2[j]], "-", color="tab:green" if ok else "r", lw=1)
ax.set_title(f"match_graphs ({res.status}): {right.sum()} of 24 landmarks")
ax.set_aspect("equal")
ax.legend(loc="lower right", fontsize=8)
fig.tight_layout()
