"""
Wide-baseline matching: guided global matching against OpenCV
=============================================================

A picture that ships with scikit-image, and the same picture seen from a strongly slanted
viewpoint: a known foreshortening homography ``H``, so every match can be checked (correct
when image 1's point, mapped by ``H``, lands within 3 px of its partner). Two pipelines on the
same pair:

- OpenCV, as commonly used: SIFT keypoints and descriptors, the two nearest neighbours, Lowe's
  ratio test (0.8), and a RANSAC homography (3 px) to filter the matches;
- :func:`globalmatch.images.two_view.match_images` with ``descriptor="sift"``: tentative
  matches as the global optimum of the symmetric ratio costs on a nearest-descriptor support,
  a robust model, then global solves on the support the model allows, with image 2's
  descriptors recomputed where the viewpoint change is undone.
"""

import time

import cv2
import matplotlib.pyplot as plt
import numpy as np
from skimage import color, data

from globalmatch.images.two_view import match_images

image1 = (color.rgb2gray(data.astronaut()) * 255).astype(np.uint8)
h, w = image1.shape
corners = np.float32([[0, 0], [w, 0], [w, h], [0, h]])
slanted = np.float32([[150, 60], [w - 60, 0], [w - 10, h], [110, h - 90]])
H = cv2.getPerspectiveTransform(corners, slanted).astype(np.float64)
H = np.array([[0.8, -0.25, 90.0], [0.25, 0.8, 20.0], [0.0, 0.0, 1.0]]) @ H
image2 = cv2.warpPerspective(image1, H, (w + 60, h + 60))


def correct(points1, points2, tol=3.0):
    """Whether H maps each point of image 1 within ``tol`` px of its partner in image 2."""
    mapped = np.c_[points1, np.ones(len(points1))] @ H.T
    return np.linalg.norm(mapped[:, :2] / mapped[:, 2:] - points2, axis=1) <= tol


# %%
# OpenCV SIFT + ratio test + RANSAC
# ---------------------------------

tic = time.perf_counter()
sift = cv2.SIFT_create(2000)
kp1, d1 = sift.detectAndCompute(image1, None)
kp2, d2 = sift.detectAndCompute(image2, None)
knn = cv2.BFMatcher(cv2.NORM_L2).knnMatch(d1, d2, k=2)
kept = [a for a, b in knn if a.distance < 0.8 * b.distance]
q1 = np.float64([kp1[m.queryIdx].pt for m in kept])
q2 = np.float64([kp2[m.trainIdx].pt for m in kept])
_, mask = cv2.findHomography(q1, q2, cv2.RANSAC, 3.0)
inlier = mask.ravel().astype(bool)
cv_p1, cv_p2 = q1[inlier], q2[inlier]
cv_ok = correct(cv_p1, cv_p2)
cv_time = time.perf_counter() - tic
print(f"OpenCV: {len(cv_p1)} matches, {cv_ok.sum()} correct, {cv_time:.2f} s")

# %%
# Guided global matching
# ----------------------

tic = time.perf_counter()
res = match_images(image1, image2, descriptor="sift", n_points=2000)
gm_time = time.perf_counter() - tic
gm_p1, gm_p2 = res.points1[res.row_ind], res.points2[res.col_ind]
gm_ok = correct(gm_p1, gm_p2)
print(res)
print(res.geometry)
for r in res.rounds:
    print(r)
print(f"globalmatch: {res.k} matches, {gm_ok.sum()} correct, {gm_time:.2f} s")
print(f"correct matches: {gm_ok.sum() / max(cv_ok.sum(), 1):.1f}x OpenCV's")

# %%
# The matches, correct in green and wrong in red (every fourth drawn).

fig, axes = plt.subplots(1, 2, figsize=(11, 4.6))
canvas = np.zeros((max(h, image2.shape[0]), w + image2.shape[1]), dtype=np.uint8)
canvas[:h, :w] = image1
canvas[: image2.shape[0], w:] = image2
for ax, (p1, p2, ok, name) in zip(
    axes,
    [(cv_p1, cv_p2, cv_ok, "OpenCV SIFT + ratio + RANSAC"), (gm_p1, gm_p2, gm_ok, "globalmatch")],
):
    ax.imshow(canvas, cmap="gray")
    for a, b, good in list(zip(p1, p2, ok))[::4]:
        ax.plot([a[0], b[0] + w], [a[1], b[1]], "-", lw=0.5, color="tab:green" if good else "r")
    ax.set_title(f"{name}: {ok.sum()} correct of {len(ok)}")
    ax.axis("off")
fig.tight_layout()
