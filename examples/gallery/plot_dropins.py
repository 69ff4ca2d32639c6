"""
Drop-ins for scipy and lap, with the certificate they do not return
===================================================================

:mod:`globalmatch.compat` takes the calls that tracking and matching code already makes:
``scipy.optimize.linear_sum_assignment`` and lap's ``lapjv`` / ``lapmod``, with the same
arguments, results and errors. Here two frames of a tracker: 40 predicted track positions and
the detections of the next frame (3 tracks lost, 5 new objects), associated by distance with a
gate, as SORT and ByteTrack do: ``lapjv(C, extend_cost=True, cost_limit=gate)``. The answers
are checked against scipy on the same matrices, and then
:func:`globalmatch.solve_assignment` gives the same matching with its proof.
"""

import matplotlib.pyplot as plt
import numpy as np
from scipy.optimize import linear_sum_assignment as scipy_lsa
from scipy.spatial.distance import cdist

import globalmatch as gm
from globalmatch.compat import lapjv, linear_sum_assignment

rng = np.random.default_rng(3)
tracks = rng.uniform(0, 100, (40, 2))
seen = np.sort(rng.choice(40, 37, replace=False))  # 3 tracks are not detected
detections = np.vstack([tracks[seen] + rng.normal(0, 1.5, (37, 2)), rng.uniform(0, 100, (5, 2))])
C = cdist(tracks, detections)
gate = 6.0

# %%
# ``linear_sum_assignment``: every track matched (the smaller side), as scipy does.

rows, cols = linear_sum_assignment(C)
ref_rows, ref_cols = scipy_lsa(C)
print(
    "same as scipy:",
    np.array_equal(cols, ref_cols),
    C[rows, cols].sum(),
    C[ref_rows, ref_cols].sum(),
)

# %%
# ``lapjv`` with a gate: a pair is taken only if it costs less than ``gate``. lap pads ``C``
# to ``[[C, gate/2], [gate/2, 0]]``; scipy on that padded matrix is the reference.

total, x, y = lapjv(C, extend_cost=True, cost_limit=gate)
n, m = C.shape
padded = np.block([[C, np.full((n, n), gate / 2)], [np.full((m, m), gate / 2), np.zeros((m, n))]])
pr, pc = scipy_lsa(padded)
ref = np.full(n, -1)
keep = (pr < n) & (pc < m)
ref[pr[keep]] = pc[keep]
print(
    f"{(x >= 0).sum()} of {n} tracks associated; same as the padded reference: {np.array_equal(x, ref)}"
)

# %%
# The same matching from :func:`globalmatch.solve_assignment`, as the free problem on
# ``C - gate``, with the LP duals that prove it optimal: reduced costs >= 0 on every pair,
# duals <= 0, and no duality gap.

res = gm.solve_assignment(C - gate, constraint="free")
print(res)
print("same pairs:", np.array_equal(res.col_ind, x[x >= 0]))
reduced = (C - gate) - res.row_dual[:, None] - res.col_dual[None, :]
print(
    f"least reduced cost {reduced.min():.3g}, duality gap {res.dual_objective - res.objective:.3g}"
)

fig, ax = plt.subplots(figsize=(6, 5.5))
ax.plot(*tracks.T, "o", mfc="none", color="tab:blue", label="predicted tracks")
ax.plot(*detections.T, ".", color="tab:orange", label="detections")
for i, j in res.pairs:
    ax.plot(*np.c_[tracks[i], detections[j]], "-", color="tab:green", lw=1.5)
ax.set_title(f"gated association: {res.k} pairs under {gate:g} px")
ax.set_aspect("equal")
ax.legend(loc="upper right", fontsize=8)
fig.tight_layout()
