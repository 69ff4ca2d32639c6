"""
Assignment with its certificate, and the cost curve
===================================================

:func:`globalmatch.solve_assignment` finds the matching of least total cost over a sparse
support, and returns the LP duals that prove it optimal. Here the instance is a seeded
synthetic stereo problem (:func:`globalmatch.datasets.stereo_assignment`): descriptors of two
point sets, costs only on an epipolar band.
"""

import matplotlib.pyplot as plt
import numpy as np

import globalmatch as gm
from globalmatch.datasets import stereo_assignment

instance = stereo_assignment(600, seed=0)
cost = instance.to_sparse_cost()
print(instance)

res = gm.solve_assignment(cost, curve=True)
print(res)

# %%
# The certificate
# ---------------
# With ``u = row_dual``, ``v = col_dual`` and ``lam = k_dual``: every support pair has a
# non-negative reduced cost ``c_ij - u_i - v_j - lam``, matched pairs have zero, ``u, v <= 0``,
# and the dual objective equals the cost. By weak duality no matching of ``k`` pairs costs
# less; the check needs nothing from the solver but these numbers.

u, v, lam = res.row_dual, res.col_dual, res.k_dual
rows, cols = np.asarray(cost.rows), np.asarray(cost.cols)
reduced = np.asarray(cost.values) - (u[rows] + v[cols] + lam)
print(f"least reduced cost on the support: {reduced.min():.3g}")
print(f"duals <= 0: {(u <= 1e-12).all() and (v <= 1e-12).all()}")
print(f"duality gap: {res.dual_objective - res.objective:.3g}")

# %%
# The curve
# ---------
# One run of successive shortest paths gives the optimal cost for every number of pairs
# (``curve=True``). It is convex in ``k``: each pair added costs at least as much as the one
# before. The correct pairs of this instance are known, so the precision of the optimum with
# ``k`` pairs can be drawn beside it.

truth = {tuple(p) for p in instance.true_pairs.tolist()}
ks = np.linspace(50, res.k, 12).astype(int)
precision = [
    np.mean([tuple(p) in truth for p in gm.solve_assignment(cost, k=int(k)).pairs.tolist()])
    for k in ks
]

fig, (top, low) = plt.subplots(2, 1, figsize=(6.4, 5.6), sharex=True)
top.plot(res.curve, lw=1.5)
top.set_ylabel("optimal total cost")
right = top.twinx()
right.plot(ks, precision, "o-", color="tab:red", ms=3)
right.set_ylabel("precision", color="tab:red")
low.plot(np.arange(1, len(res.curve)), np.diff(res.curve), color="tab:green", lw=1)
low.set_ylabel("marginal cost of pair k")
low.set_xlabel("number of pairs k")
fig.tight_layout()
