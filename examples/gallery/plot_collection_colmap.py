"""
A collection into a COLMAP database, on Dask
============================================

:func:`globalmatch.collection.match_collection` matches every chosen pair of a collection of
images with guided global matching, as Dask tasks, and writes keypoints, descriptors, matches
and two-view geometries into a COLMAP database (and, here, an npz matches file) from the
calling process. The collection is five views of a scikit-image picture, each warped by its own
known homography, so every inlier match can be checked. A client of in-process threads keeps
the example small; with no client a local cluster of worker processes is started, and any
Dask cluster can be given.
"""

import shutil
import tempfile
from pathlib import Path

import cv2
import matplotlib.pyplot as plt
import numpy as np
from distributed import Client
from skimage import color, data

from globalmatch.collection import match_collection, read_matches_file

picture = (color.rgb2gray(data.astronaut())[::2, ::2] * 255).astype(np.uint8)  # 256 x 256
rng = np.random.default_rng(0)
folder = Path(tempfile.mkdtemp())
homographies, names = [], []
for view in range(5):
    a = np.radians(8.0 * view)
    H = np.array([[np.cos(a), -np.sin(a), 40.0], [np.sin(a), np.cos(a), 20.0], [0, 0, 1.0]])
    H = H @ np.array([[1.0, 0.1 * view / 4, 0], [0, 1.0, 0], [0.0006 * view, 0, 1.0]])
    homographies.append(H)
    names.append(folder / f"view{view}.png")
    cv2.imwrite(str(names[-1]), cv2.warpPerspective(picture, H, (340, 340)))

with Client(processes=False, n_workers=1, threads_per_worker=2, dashboard_address=None) as client:
    summary = match_collection(
        names,
        database=folder / "views.db",
        pairs="sequential:2",
        client=client,
        n_points=600,
        model="homography",
        matches_file=folder / "matches.npz",
    )
print(summary)
print(summary.report())

# %%
# Every inlier match checked against the known warps: view ``i``'s point ``x`` is correct when
# ``H_j H_i^-1 x`` lands within 3 px of its partner in view ``j``.

found = read_matches_file(folder / "matches.npz")
counts = np.zeros((5, 5), dtype=int)
for (i, j), inliers in zip(found["pairs"], found["inliers"]):
    x = found["keypoints"][i][inliers[:, 0]]
    y = found["keypoints"][j][inliers[:, 1]]
    h = homographies[j] @ np.linalg.inv(homographies[i])
    mapped = np.c_[x, np.ones(len(x))] @ h.T
    ok = np.linalg.norm(mapped[:, :2] / mapped[:, 2:] - y, axis=1) <= 3
    counts[i, j] = counts[j, i] = ok.sum()
    print(f"views {i}-{j}: {len(inliers)} inlier matches, {ok.sum()} correct")

fig, ax = plt.subplots(figsize=(4.8, 4))
im = ax.imshow(counts, cmap="viridis")
ax.set_xlabel("view")
ax.set_ylabel("view")
ax.set_title("correct inlier matches per pair")
fig.colorbar(im, ax=ax)
fig.tight_layout()
shutil.rmtree(folder)  # the images, the database and the matches file
