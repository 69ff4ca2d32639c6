"""
Graph matching as a quadratic problem, solved globally
======================================================

Two point sets whose pairwise distances should be preserved: 12 points, and the same points
turned, shifted, jittered and shuffled. Matching them is a quadratic assignment problem,
``min sum_ij (D1_ij - D2_p(i)p(j))^2``, equivalently the Koopmans-Beckmann QAP with ``A = -D1``
and ``B = D2`` (:meth:`globalmatch.QuadraticProblem.from_qap`).
:func:`globalmatch.solve_quadratic` proves its answer optimal by branch-and-bound (a lower
bound equal to the objective); scipy's FAQ heuristic on the same problem is the baseline.
"""

import matplotlib.pyplot as plt
import numpy as np
from scipy.optimize import quadratic_assignment
from scipy.spatial.distance import cdist

import globalmatch as gm

rng = np.random.default_rng(2)
n = 12
points1 = rng.uniform(0, 100, (n, 2))
angle = np.radians(70)
rot = np.array([[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]])
truth = rng.permutation(n)  # point i of set 1 is point truth[i] of set 2
points2 = np.empty_like(points1)
points2[truth] = points1 @ rot.T + [150, 20] + rng.normal(0, 2.0, (n, 2))
D1, D2 = cdist(points1, points1), cdist(points2, points2)

problem = gm.QuadraticProblem.from_qap(-D1, D2)
res = gm.solve_quadratic(problem, time_limit=20)
print(res)
ours = res.blocks[0][:, 1]  # the partner of each point of set 1 (one block)
print(f"status {res.status}, objective {res.objective:.1f}, lower bound {res.lower_bound:.1f}")
print(f"correct matches: {(ours == truth).sum()} of {n}")

faq = quadratic_assignment(-D1, D2, method="faq", options={"rng": np.random.default_rng(0)})
print(f"FAQ: objective {faq.fun:.1f}, correct {(faq.col_ind == truth).sum()} of {n}")

# %%

fig, axes = plt.subplots(1, 2, figsize=(10, 4))
for ax, cols, title in [
    (axes[0], ours, f"globalmatch ({res.status})"),
    (axes[1], faq.col_ind, "FAQ"),
]:
    ax.plot(*points1.T, "o", color="tab:blue")
    ax.plot(*points2.T, "s", color="tab:orange")
    for i, j in enumerate(cols):
        color = "tab:green" if j == truth[i] else "tab:red"
        ax.plot(*np.c_[points1[i], points2[j]], "-", color=color, lw=1)
    ax.set_title(title)
    ax.set_aspect("equal")
fig.tight_layout()
