"""
Stereo matching on the Motorcycle pair
======================================

The Middlebury Motorcycle pair ships with scikit-image, with its ground-truth disparity.
:func:`globalmatch.images.two_view.match_images` detects corners, allows only the pairs in a
rectified band (``|y2 - y1| <= 1``, disparity 0-64 px), scores them by patch correlation and
takes the globally optimal one-to-one matching; ``k="auto"`` keeps adding pairs while the next
one correlates better than 0.8. The local baseline takes, for every left corner, its best
candidate on the same support and scores (two left corners may take the same right one), cut
to the same number of matches.
"""

import numpy as np
from skimage import color, data

from globalmatch.baselines.correlation import best_per_row
from globalmatch.evaluation import label_stereo_matches, summarize
from globalmatch.images.two_view import match_images
from globalmatch.plotting import plot_curve, plot_matches

left_rgb, right_rgb, disparity = data.stereo_motorcycle()  # disparity: inf where unknown
left, right = color.rgb2gray(left_rgb), color.rgb2gray(right_rgb)
res = match_images(
    left, right, rectified=True, band=1, min_disparity=0, max_disparity=64, n_points=1000
)
print(res)
print({stage: round(seconds, 3) for stage, seconds in res.stage_times.items()})

# %%
# Scored against the ground truth (a match is correct within 1 px of the true disparity;
# pixels without ground truth leave their matches unknown).

p1, p2 = res.points1, res.points2
good, unknown = label_stereo_matches(p1, p2, res.row_ind, res.col_ind, disparity)
local = best_per_row(res.support_scores, res.support.rows, res.support.cols)
best = np.argsort(-local.pair_scores, kind="stable")[: res.k]
l_rows, l_cols = local.row_ind[best], local.col_ind[best]
l_good, l_unknown = label_stereo_matches(p1, p2, l_rows, l_cols, disparity)
print("global:", summarize(good, unknown))
print("best per row:", summarize(l_good, l_unknown))

fig = plot_matches(
    left,
    right,
    p1,
    p2,
    [
        (f"global, k = {res.k}", res.row_ind, res.col_ind, good, unknown),
        (f"best per row, k = {best.size}", l_rows, l_cols, l_good, l_unknown),
    ],
)

# %%
# The optimal total correlation for every number of matches, from the same solve, and the
# marginal correlation of each pair: ``k="auto"`` stops where it falls below the threshold.

curve_fig = plot_curve(res.curve, k=res.k, threshold=0.8)
print(f"marginal correlation of the last pair kept: {np.diff(res.curve)[res.k - 1]:.3f}")
