"""Real stereo pairs with ground truth (Middlebury Motorcycle and Tsukuba): the global matcher
against the local baselines at the same number of matches, and the correctness labels against
an independent check.

Oracles: the ground-truth disparity maps (read here straight from the files, not through the
benchmark), and, for the labels, a photometric check written here with plain numpy: at
hand-picked textured points the NCC-best shift of a 9 x 9 patch along the row agrees with the
ground-truth disparity. Precision floors are measured values (benchmarks/bench_stereo.py, same
settings) minus a margin.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

from globalmatch.baselines.correlation import (
    best_per_row,
    greedy_matching,
    mutual_nearest_neighbors,
)
from globalmatch.evaluation import label_stereo_matches, summarize
from globalmatch.images.costs import patch_correlation
from globalmatch.images.features import detect_corners, extract_patches, to_gray
from globalmatch.images.selection import select_matches
from globalmatch.images.support import rectified_band


def data_root() -> Path:
    env = os.environ.get("GLOBALMATCH_DATA")
    if env:
        return Path(env)
    return Path(__file__).resolve().parents[1].parent / "shared" / "data"


MOTORCYCLE = data_root() / "stereo_motorcycle"
TSUKUBA = data_root() / "middlebury_tsukuba"
pytestmark = pytest.mark.skipif(
    not (MOTORCYCLE.is_dir() and TSUKUBA.is_dir()),
    reason=f"no Middlebury data at {data_root()}",
)


def _load(pair: str):
    io = pytest.importorskip("skimage.io")
    if pair == "motorcycle":
        left = to_gray(io.imread(MOTORCYCLE / "motorcycle_left.png"))
        right = to_gray(io.imread(MOTORCYCLE / "motorcycle_right.png"))
        disp = np.load(MOTORCYCLE / "motorcycle_disp.npz")["arr_0"].astype(np.float64)
        return left, right, disp, 64.0
    left = to_gray(io.imread(TSUKUBA / "scene1.row3.col3.ppm"))
    right = to_gray(io.imread(TSUKUBA / "scene1.row3.col4.ppm"))
    raw = io.imread(TSUKUBA / "truedisp.row3.col3.pgm").astype(np.float64)
    disp = np.where(raw == 0, np.inf, raw / 16.0)
    return left, right, disp, 16.0


# (pair, corners per image, min_distance) and the values measured by benchmarks/bench_stereo.py
# (benchmarks/results/bench_stereo.json): precision of the global optimum at K = its k="auto"
# size, and of the global optimum at the size of mutual NN + ratio 0.8.
CASES = {
    "motorcycle": (1000, 5, {"global": 0.942, "global_at_mnn": 0.871}),
    "tsukuba": (500, 4, {"global": 0.962, "global_at_mnn": 0.923}),
}
MARGIN = 0.03


@pytest.fixture(scope="module", params=sorted(CASES))
def matched(request):
    pair = request.param
    n, md, measured = CASES[pair]
    left, right, disp, dmax = _load(pair)
    c1 = detect_corners(left, n, min_distance=md)
    c2 = detect_corners(right, n, min_distance=md)
    x1, k1 = extract_patches(left, c1, 7)
    x2, k2 = extract_patches(right, c2, 7)
    p1, p2 = c1[k1], c2[k2]
    supp = rectified_band(p1, p2, max_dy=1.0, min_disparity=0.0, max_disparity=dmax)
    rows, cols = supp.rows, supp.cols
    corr = patch_correlation(x1, x2, rows, cols)
    shape = (len(p1), len(p2))

    def precision(r, c) -> float:
        return summarize(*label_stereo_matches(p1, p2, r, c, disp))["precision"]

    auto = select_matches(corr, rows, cols, shape, k="auto", threshold=0.8)
    K = auto.k
    at_k = select_matches(corr, rows, cols, shape, k=K)
    best = best_per_row(corr, rows, cols)
    top = np.lexsort((best.row_ind, -best.pair_scores))[:K]
    g11 = greedy_matching(corr, rows, cols, k=K)
    mnn = mutual_nearest_neighbors(np.sqrt(np.maximum(2 - 2 * corr, 0)), rows, cols, ratio=0.8)
    at_mnn = select_matches(corr, rows, cols, shape, k=len(mnn))
    return {
        "pair": pair,
        "measured": measured,
        "K": K,
        "sizes": (at_k.k, top.size, len(g11), len(mnn), at_mnn.k),
        "global": precision(at_k.row_ind, at_k.col_ind),
        "auto": precision(auto.row_ind, auto.col_ind),
        "best_per_row": precision(best.row_ind[top], best.col_ind[top]),
        "greedy_1to1": precision(g11.row_ind, g11.col_ind),
        "mnn": precision(mnn.row_ind, mnn.col_ind),
        "global_at_mnn": precision(at_mnn.row_ind, at_mnn.col_ind),
    }


def test_same_number_of_matches(matched):
    K = matched["K"]
    assert K > 200
    got_k, got_top, got_g11, n_mnn, got_mnn = matched["sizes"]
    assert got_k == got_top == got_g11 == K
    assert got_mnn == n_mnn > 200


def test_global_at_least_as_precise_as_greedy(matched):
    assert matched["global"] >= matched["best_per_row"]
    assert matched["global"] >= matched["greedy_1to1"]
    # The exact-k solve and the marginal rule pick the same matching at k = K here.
    assert matched["global"] == matched["auto"]
    assert matched["global"] >= matched["measured"]["global"] - MARGIN


def test_global_at_least_as_precise_as_mutual_nn_ratio(matched):
    assert matched["global_at_mnn"] >= matched["mnn"]
    assert matched["global_at_mnn"] >= matched["measured"]["global_at_mnn"] - MARGIN


def test_global_strictly_more_precise_than_best_per_row(matched):
    # At these densities best-per-row gives some right points to two left points; measured
    # 0.942 vs 0.935 (Motorcycle) and 0.962 vs 0.952 (Tsukuba). Greedy one-to-one ties here.
    assert matched["global"] > matched["best_per_row"]


# --------------------------------------------------------------------------------------------
# the labels against hand-verified matches

# Textured left points (x, y) whose ground-truth disparity was checked by hand against the
# photometric NCC-best shift (9 x 9 patches); the last of each pair has no ground truth.
HAND = {
    "tsukuba": [((168, 45), 5.0), ((28, 98), 5.0), ((209, 76), 8.0), ((303, 192), 8.0)],
    "motorcycle": [((727, 52), 20.27), ((436, 111), 18.74), ((409, 242), 51.13)],
}
UNKNOWN = {"tsukuba": (53, 277), "motorcycle": (292, 316)}


def _best_shift(left, right, x, y, dmax, h=4) -> int:
    a = left[y - h : y + h + 1, x - h : x + h + 1].ravel()
    a = (a - a.mean()) / np.linalg.norm(a - a.mean())
    scores = []
    for d in range(int(dmax) + 1):
        b = right[y - h : y + h + 1, x - d - h : x - d + h + 1].ravel()
        scores.append(a @ ((b - b.mean()) / np.linalg.norm(b - b.mean())) if b.size else -2)
    return int(np.argmax(scores))


@pytest.mark.parametrize("pair", ["motorcycle", "tsukuba"])
def test_labels_agree_with_hand_verified_matches(pair):
    left, right, disp, dmax = _load(pair)
    pts1, pts2, want_ok, want_unknown = [], [], [], []
    for (x, y), d in HAND[pair]:
        # Independent of the labeler: the file's disparity and the photometric shift agree.
        assert disp[y, x] == pytest.approx(d, abs=0.01)
        assert abs(_best_shift(left, right, x, y, dmax) - d) <= 1.0
        d_file = float(disp[y, x])
        for dx, dy, ok in [
            (-round(d), 0, True),  # the true match, at the nearest pixel
            (-round(d), 1, True),  # one row off: still within the 1 px tolerance
            (-d_file + 0.9, 0.0, True),  # 0.9 px off the exact disparity
            (-d_file - 1.1, 0.0, False),  # 1.1 px off
            (-round(d) - 2, 0, False),  # 2 px too far
            (-round(d), 2, False),  # 2 rows off
            (round(d), 0, False),  # x2 = x1 + d, the wrong sign
        ]:
            pts1.append((x, y))
            pts2.append((x + dx, y + dy))
            want_ok.append(ok)
            want_unknown.append(False)
    xu, yu = UNKNOWN[pair]
    assert not np.isfinite(disp[yu, xu])
    pts1.append((xu, yu))
    pts2.append((xu - 10, yu))
    want_ok.append(False)
    want_unknown.append(True)
    idx = np.arange(len(pts1))
    ok, unknown = label_stereo_matches(
        np.asarray(pts1, float), np.asarray(pts2, float), idx, idx, disp
    )
    assert ok.tolist() == want_ok
    assert unknown.tolist() == want_unknown
    s = summarize(ok, unknown)
    assert (s["correct"], s["wrong"], s["unknown"]) == (
        3 * len(HAND[pair]),
        4 * len(HAND[pair]),
        1,
    )
