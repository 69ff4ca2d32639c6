"""Match labels and summaries (globalmatch.evaluation) on hand-built cases.

Oracles: matches whose truth is known by construction (a given homography, a constant
disparity map, identity labels) and counts worked out by hand.
"""

from __future__ import annotations

import numpy as np
import pytest

from globalmatch.evaluation import (
    label_by_identity,
    label_homography_matches,
    label_stereo_matches,
    summarize,
)

# --------------------------------------------------------------------------------------------
# evaluation


def test_homography_labels_and_identity_labels():
    h = np.array([[2.0, 0, 1], [0, 2, -1], [0, 0, 1]])
    p1 = np.array([[0.0, 0.0], [1.0, 1.0]])
    p2 = np.array([[1.0, -1.0], [3.0, 1.0], [50.0, 50.0]])
    assert label_homography_matches(p1, p2, [0, 1, 1], [0, 1, 2], h, tol=0.5).tolist() == [
        True,
        True,
        False,
    ]
    with pytest.raises(ValueError, match="`homography` must be a finite 3 x 3"):
        label_homography_matches(p1, p2, [0], [0], np.eye(2))
    correct, unknown = label_by_identity([0, 1, 3, 4], [0, 3, 1, 9], [0, 1, 2], [0, 1, 2])
    assert correct.tolist() == [True, False, False, False]
    assert unknown.tolist() == [False, False, False, True]
    s = summarize(correct, unknown)
    assert (s["matches"], s["correct"], s["wrong"], s["unknown"]) == (4, 1, 2, 1)
    assert s["precision"] == pytest.approx(1 / 3)
    assert np.isnan(summarize([], [])["precision"])


def test_label_stereo_matches_small():
    disp = np.full((5, 10), 2.0)
    disp[0, 0] = np.inf
    p1 = np.array([[5.0, 1.0], [0.0, 0.0], [6.0, 2.0], [7.0, 3.0]])
    p2 = np.array([[3.0, 1.0], [4.0, 3.5], [9.0, 3.0]])
    correct, unknown = label_stereo_matches(p1, p2, [0, 1, 2, 3, 3], [0, 0, 1, 1, 2], disp)
    # 0->0: exact; 1: unknown; 2->1: dy = 1.5 > 1; 3->1: x2 = 4 vs 5, dy = 0.5; 3->2: x2 = 9.
    assert correct.tolist() == [True, False, False, True, False]
    assert unknown.tolist() == [False, True, False, False, False]
