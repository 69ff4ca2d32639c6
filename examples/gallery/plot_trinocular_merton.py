"""
Trinocular matching on Merton College
=====================================

Three calibrated views (Oxford VGG Merton College I, read from ``$GLOBALMATCH_DATA``): the
matchings of views 1-2 and 2-3 are chosen together, and the implied matching of views 1-3 must
agree with the third epipolar geometry, so the third view confirms or rejects every pair of
the other two. :func:`globalmatch.images.three_view.match_trinocular` solves this quadratic
problem exactly and returns a proof (a lower bound equal to the optimum). The triplets are
scored against the dataset's ground-truth tracks.

Without ``$GLOBALMATCH_DATA`` (the staged data beside a checkout) the example says so and
stops.
"""

import os
from pathlib import Path

import numpy as np
from skimage import io

from globalmatch.images.three_view import match_trinocular
from globalmatch.io import read_vgg_views
from globalmatch.plotting import plot_trinocular

root = Path(os.environ.get("GLOBALMATCH_DATA", "")) / "vgg_merton_college1"
if not os.environ.get("GLOBALMATCH_DATA") or not root.is_dir():
    print("skipped: set GLOBALMATCH_DATA to the staged data to run this example")
else:
    views = read_vgg_views(root)
    images = [io.imread(path) for path in views.images]
    m = match_trinocular(images, cameras=views.cameras, points=views.points)
    print(m.result)
    print(f"status {m.status}, optimum {m.result.objective:.3f}, bound {m.result.lower_bound:.3f}")

    tracks = {tuple(t) for t in views.tracks.tolist() if min(t) >= 0}
    correct = np.array([tuple(t) in tracks for t in m.triplets.tolist()], dtype=bool)
    print(f"{len(m.triplets)} triplets, {int(correct.sum())} of them ground-truth tracks")
    fig = plot_trinocular(
        images, views.points, m.triplets, correct=correct, title="triplets (green: in a track)"
    )
