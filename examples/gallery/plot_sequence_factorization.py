"""
A sequence: frame-to-frame matching, tracks and factorization
=============================================================

Six orthographic views of a rotating object (seeded synthetic data with ground truth): each
frame sees 90 % of the object's 150 points, jittered by 0.3 px, in its own order, plus 15
spurious points. Consecutive frames are matched globally on a radius support by descriptor
distance (``constraint="free"``: a pair is taken only if it is closer than a threshold), the
matches are chained into tracks (:func:`globalmatch.images.sequence.chain_tracks`), tracks off
the rank-3 subspace are dropped, and Tomasi-Kanade factorization recovers the 3-D shape.
"""

import matplotlib.pyplot as plt
import numpy as np

import globalmatch as gm
from globalmatch.images import costs, sequence, support
from globalmatch.plotting import plot_point_cloud

rng = np.random.default_rng(1)
n, n_frames = 150, 6
shape3d = rng.normal(0, 40, (n, 3)) * np.array([1.0, 1.0, 0.5])
signature = rng.normal(0, 1, (n, 8))  # what a descriptor sees of each point


def view(f):
    """Frame f: the object turned by 5 deg per frame about the y axis, seen orthographically."""
    a = np.radians(5.0 * f)
    rot = np.array([[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]])
    seen = np.sort(rng.choice(n, int(0.9 * n), replace=False))
    order = rng.permutation(seen.size)
    points = (shape3d[seen] @ rot.T)[:, :2][order] + 200 + rng.normal(0, 0.3, (seen.size, 2))
    descriptors = signature[seen][order] + rng.normal(0, 0.1, (seen.size, 8))
    clutter = rng.uniform(100, 300, (15, 2))
    ids = np.concatenate([seen[order], np.full(15, -1)])  # ground truth: object point or -1
    return np.vstack([points, clutter]), np.vstack([descriptors, rng.normal(0, 1, (15, 8))]), ids


frames = [view(f) for f in range(n_frames)]

# %%
# Matching consecutive frames: a pair is allowed within 12 px, costs ``distance - 1.5``.

matches = []
for (p1, d1, ids1), (p2, d2, ids2) in zip(frames, frames[1:]):
    s = support.radius_support(p1, p2, 12.0)
    dist = costs.descriptor_distance(d1, d2, s)
    res = gm.solve_assignment(gm.SparseCost(s.shape, s.rows, s.cols, dist - 1.5), constraint="free")
    wrong = ids1[res.row_ind] != ids2[res.col_ind]
    print(f"{res.k} matches, {int(wrong.sum())} wrong, support of {s.nnz} pairs")
    matches.append(res)

tracks = sequence.chain_tracks([len(p) for p, _, _ in frames], matches)
W = sequence.track_matrix(tracks, [p for p, _, _ in frames])
inliers, residuals = sequence.reject_outlier_tracks(W, rng=0)
fact = sequence.factorize(W[:, inliers])
print(f"{tracks.n_tracks} tracks, {W.shape[1]} in every frame, {int(inliers.sum())} kept")
print(f"reprojection RMS {fact.residual_rms:.2f} px, metric upgrade ok: {fact.metric_ok}")

# %%
# The recovered shape against the truth, after the best rotation (and mirror: orthographic
# views cannot tell a shape from its mirror image in depth).

complete = np.flatnonzero(tracks.is_complete)[inliers]
truth = shape3d[frames[0][2][tracks.index[0, complete]]]
truth = truth - truth.mean(axis=0)
u, _, vt = np.linalg.svd(fact.shape.T @ truth)
aligned = fact.shape @ (u @ vt)
print(f"3-D error after alignment: {np.sqrt(((aligned - truth) ** 2).sum(1).mean()):.2f} px")

fig, ax = plt.subplots(figsize=(6, 4.5))
for p in range(W.shape[1]):
    ax.plot(W[:n_frames, p], W[n_frames:, p], "-", lw=0.8, color="tab:blue" if inliers[p] else "r")
ax.set_title("complete tracks (red: rejected by the rank-3 test)")
ax.invert_yaxis()
ax.set_aspect("equal")
cloud = plot_point_cloud(aligned, title="factorized shape (aligned to the truth)")
