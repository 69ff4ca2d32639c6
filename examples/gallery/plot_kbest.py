"""
The k best matchings
====================

:func:`globalmatch.k_best_assignments` ranks matchings: the best, the second best, and so on
(Murty's partition of the solution space, each subproblem solved exactly). The runner-up says
how sure the best answer is: a runner-up of nearly the same cost that differs in many pairs
is an ambiguity, a distant one is a margin. Here a 7 x 7 problem of two point sets, one of
them jittered, is ranked, and the ranking is checked against all 5040 permutations.
"""

from itertools import permutations

import matplotlib.pyplot as plt
import numpy as np
from scipy.spatial.distance import cdist

import globalmatch as gm

rng = np.random.default_rng(4)
points1 = rng.uniform(0, 10, (7, 2))
points2 = points1 + rng.normal(0, 1.2, (7, 2))
cost = cdist(points1, points2)

ranked = gm.k_best_assignments(cost, 12)
print(ranked)
for t in range(4):
    print(
        f"#{t + 1}: cost {ranked.objectives[t]:.3f}, columns {ranked.solutions[t][:, 1].tolist()}"
    )

# %%
# Brute force over every permutation gives the same twelve costs.

every = np.sort([cost[np.arange(7), list(p)].sum() for p in permutations(range(7))])
print("same as brute force:", np.allclose(every[:12], ranked.objectives))

# %%
# Costs of the ranked matchings, and which pairs each one uses.

fig, (left, right) = plt.subplots(1, 2, figsize=(9, 3.8))
left.plot(np.arange(1, 13), ranked.objectives, "o-")
left.set_xlabel("rank")
left.set_ylabel("total cost")
used = np.zeros((12, 7), dtype=int)
for t in range(12):
    used[t] = ranked.solutions[t][:, 1]
right.imshow(used, cmap="tab10", aspect="auto")
right.set_xlabel("point of set 1")
right.set_ylabel("rank")
right.set_title("partner in set 2 (colour)")
fig.tight_layout()
