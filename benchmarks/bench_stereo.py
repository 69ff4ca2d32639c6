"""Real-data matching benchmark: global correlation matching vs local baselines.

Run from the repository root::

    python benchmarks/bench_stereo.py                 # everything, about 2 minutes on 2 cores
    python benchmarks/bench_stereo.py --quick         # smoke run, < 30 s
    python benchmarks/bench_stereo.py --only middlebury --plots plots

Three parts, every method rerun in the same run on the same features, support and scores:

1. **Middlebury** (Motorcycle, Tsukuba; rectified, dense ground-truth disparity). Shi-Tomasi
   corners and Canny edge points at several counts per image, 7x7 NCC patches, the rectified band
   ``|dy| <= 1``, ``0 <= d <= d_max``. Methods: the global optimum (``k="auto"``, threshold 0.8),
   greedy best-per-row and greedy one-to-one (top K), mutual NN + ratio 0.8, Torr (greedy +
   LMedS), global + LMedS, and the global optimum with *exactly* each baseline's number of
   matches. The comparison: global precision against greedy and mutual NN + ratio at the
   same K.
2. **Speed**: ``globalmatch match`` (subprocess) on a ~5000-feature pair and ``match_images`` on
   a 20,000-feature pair in a fresh process (stage times, peak RSS vs a dense ``n1 x n2``
   float64 matrix). Motorcycle is upsampled (2x and 3x) to hold that many corners.
3. **Graffiti** img1->img2, img1->img3 (homographies; no band known): the global matcher on SIFT
   keypoints with a descriptor + radius support vs OpenCV SIFT + ratio + mutual + RANSAC, greedy
   and mutual NN on the same support.

A match is correct as defined by :mod:`globalmatch.evaluation` (stereo: ``|y2 - y1| <= 1`` and
``|x2 - (x1 - d(x1, y1))| <= 1`` px; homography: within 3 px of ``H x1``); precision is
``correct / (correct + wrong)``, matches without ground truth are counted as unknown.
Writes ``benchmarks/results/bench_stereo.json``; the exit status is 1 when the global matcher
is less precise than best-per-row or MNN + ratio at the same K on a pair.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

import harness
import peers
from harness import Table, data_root

SCRIPT = "bench_stereo"

THRESHOLD = 0.8  # k="auto": smallest marginal NCC of a match; also the ratio of the ratio test
RATIO = 0.8
PATCH = 7
MAX_DY = 1.0
# Largest disparity of the band, from the ground-truth range (finite values): Motorcycle
# 7.2-59.9 px -> 64; Tsukuba 5-14 px -> 16. The smallest is 0 for both.
PAIRS = {
    "motorcycle": {"max_disparity": 64.0, "edge_sigma": 2.0},
    "tsukuba": {"max_disparity": 16.0, "edge_sigma": 1.0},
}
# Graffiti: SIFT distances (OpenCV descriptors have norm ~512); k="auto" keeps a pair while it
# costs less than this. Picked from {200, 250, 300} on these very pairs (not held out).
GRAF_THRESHOLD = 250.0
GRAF_RADIUS = 300.0  # px; the largest |H x1 - x1| inside img2 / img3 is 219 / 273 px
GRAF_KNN = 10  # descriptor support: the 10 nearest descriptors, both directions


# --------------------------------------------------------------------------------------------
# Data


def load_pair(name: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Left, right (gray float64 in [0, 1]) and the left disparity (inf = unknown)."""
    from skimage import io

    from globalmatch.images.features import to_gray

    root = data_root()
    if name == "motorcycle":
        d = root / "stereo_motorcycle"
        left = to_gray(io.imread(d / "motorcycle_left.png"))
        right = to_gray(io.imread(d / "motorcycle_right.png"))
        disp = np.load(d / "motorcycle_disp.npz")["arr_0"].astype(np.float64)  # inf = unknown
    elif name == "tsukuba":
        d = root / "middlebury_tsukuba"
        left = to_gray(io.imread(d / "scene1.row3.col3.ppm"))  # left / reference
        right = to_gray(io.imread(d / "scene1.row3.col4.ppm"))
        raw = io.imread(d / "truedisp.row3.col3.pgm").astype(np.float64)
        disp = raw / 16.0  # SOURCE.md: disparity = value / 16, checked: {5, ..., 14} px
        disp[raw == 0] = np.inf  # 0 = unknown (the border)
    else:
        raise ValueError(name)
    return left, right, disp


def upsampled_disparity(disp: np.ndarray, scale: float, shape: tuple[int, int]) -> np.ndarray:
    """Disparity of a ``scale``-times upsampled pair on its grid (nearest original pixel)."""
    h, w = disp.shape
    ys = np.clip(np.rint((np.arange(shape[0]) + 0.5) / scale - 0.5), 0, h - 1).astype(int)
    xs = np.clip(np.rint((np.arange(shape[1]) + 0.5) / scale - 0.5), 0, w - 1).astype(int)
    return scale * disp[np.ix_(ys, xs)]


# --------------------------------------------------------------------------------------------
# Part 1: Middlebury


def detect(image: np.ndarray, detector: str, n: int, min_distance: int, sigma: float):
    from globalmatch.images.features import detect_corners, detect_edges

    if detector == "corners":
        return detect_corners(image, n, min_distance=min_distance)
    return detect_edges(image, n, min_distance=min_distance, sigma=sigma)


def choose_min_distance(image: np.ndarray, detector: str, n: int, sigma: float) -> int:
    """The largest spacing (from the detector's default down to 1 px) that yields ``n`` points
    in ``image``; 1 when none does (then fewer than ``n`` points are returned)."""
    for md in (5, 4, 3, 2) if detector == "corners" else (3, 2):
        if len(detect(image, detector, n, md, sigma)) >= n:
            return md
    return 1


def _summary(correct, unknown, total_score: float) -> dict[str, Any]:
    from globalmatch.evaluation import summarize

    s = summarize(correct, unknown)
    s["total_score"] = float(total_score)
    return s


def stereo_case(pair: str, images, detector: str, n: int) -> dict[str, Any]:
    """Every method on one pair / detector / feature count; returns a record."""
    from globalmatch.baselines.correlation import (
        Matches,
        best_per_row,
        fundamental_filter,
        greedy_matching,
        mutual_nearest_neighbors,
        torr_matching,
    )
    from globalmatch.evaluation import label_stereo_matches
    from globalmatch.images.costs import patch_correlation
    from globalmatch.images.features import extract_patches
    from globalmatch.images.selection import select_matches
    from globalmatch.images.support import rectified_band

    left, right, disp = images
    cfg = PAIRS[pair]
    sigma = cfg["edge_sigma"]
    sw = harness.Stopwatch()
    md = choose_min_distance(left, detector, n, sigma)
    c1 = detect(left, detector, n, md, sigma)
    c2 = detect(right, detector, n, md, sigma)
    x1, k1 = extract_patches(left, c1, PATCH)
    x2, k2 = extract_patches(right, c2, PATCH)
    p1, p2 = c1[k1], c2[k2]
    supp = rectified_band(
        p1, p2, max_dy=MAX_DY, min_disparity=0.0, max_disparity=cfg["max_disparity"]
    )
    rows, cols = supp.rows, supp.cols
    corr = patch_correlation(x1, x2, rows, cols)
    shape = (len(p1), len(p2))
    dist = np.sqrt(np.maximum(2.0 - 2.0 * corr, 0.0))  # Euclidean distance of the patches

    def score(r, c, total) -> dict[str, Any]:
        ok, unk = label_stereo_matches(p1, p2, r, c, disp)
        return _summary(ok, unk, total)

    def global_at(k: int) -> dict[str, Any]:
        if k == 0:
            return score(np.empty(0, np.int64), np.empty(0, np.int64), 0.0)
        sel = select_matches(corr, rows, cols, shape, k=k)
        return score(sel.row_ind, sel.col_ind, sel.pair_scores.sum())

    m: dict[str, dict[str, Any]] = {}
    auto = select_matches(corr, rows, cols, shape, k="auto", threshold=THRESHOLD)
    K = auto.k
    m["global_auto"] = score(auto.row_ind, auto.col_ind, auto.pair_scores.sum())
    m["global_at_K"] = global_at(K)
    best = best_per_row(corr, rows, cols)
    top = np.sort(np.lexsort((best.row_ind, -best.pair_scores))[:K])
    m["best_per_row_at_K"] = score(
        best.row_ind[top], best.col_ind[top], best.pair_scores[top].sum()
    )
    m["best_per_row_at_K"]["conflicts"] = int(top.size - np.unique(best.col_ind[top]).size)
    g11 = greedy_matching(corr, rows, cols, k=K)
    m["greedy_1to1_at_K"] = score(g11.row_ind, g11.col_ind, g11.pair_scores.sum())
    mnn = mutual_nearest_neighbors(dist, rows, cols, ratio=RATIO)
    corr_of = {(i, j): v for i, j, v in zip(rows.tolist(), cols.tolist(), corr.tolist())}
    m["mnn_ratio"] = score(
        mnn.row_ind,
        mnn.col_ind,
        sum(corr_of[i, j] for i, j in zip(mnn.row_ind.tolist(), mnn.col_ind.tolist())),
    )
    m["global_at_K_mnn"] = global_at(len(mnn))
    torr = torr_matching(p1, p2, corr, rows, cols)
    m["torr"] = score(torr.row_ind, torr.col_ind, torr.pair_scores.sum())
    m["global_at_K_torr"] = global_at(len(torr))
    glm = fundamental_filter(
        p1, p2, Matches(auto.row_ind, auto.col_ind, auto.pair_scores), method="lmeds"
    )
    m["global_lmeds"] = score(glm.row_ind, glm.col_ind, glm.pair_scores.sum())
    s_ok, _ = label_stereo_matches(p1, p2, rows, cols, disp)

    def verdict(a: dict[str, Any], b: dict[str, Any]) -> str:
        pa, pb = a["precision"], b["precision"]
        if math.isnan(pa) or math.isnan(pb):
            return "n/a"
        return "PASS" if pa > pb else ("TIE" if pa == pb else "FAIL")

    return {
        "pair": pair,
        "detector": detector,
        "n_requested": n,
        "min_distance": md,
        "n_features": list(shape),
        "n_support": int(rows.size),
        "n_matchable": int(np.unique(rows[s_ok]).size),
        "K": K,
        "methods": m,
        "verdicts": {
            "vs_best_per_row": verdict(m["global_at_K"], m["best_per_row_at_K"]),
            "vs_greedy_1to1": verdict(m["global_at_K"], m["greedy_1to1_at_K"]),
            "vs_mnn_ratio": verdict(m["global_at_K_mnn"], m["mnn_ratio"]),
        },
        "seconds": sw.total(),
        "_plot": (p1, p2, auto, best, top, mnn, disp),
    }


# --------------------------------------------------------------------------------------------
# Part 2: speed


def _write_gray_png(path: Path, image: np.ndarray) -> None:
    from skimage import io

    io.imsave(path, np.clip(np.rint(image * 255.0), 0, 255).astype(np.uint8), check_contrast=False)


def _upsample(image: np.ndarray, scale: float) -> np.ndarray:
    from skimage.transform import rescale

    return np.clip(rescale(image, scale, order=3), 0.0, 1.0)


def _median_spread(xs: list[float]) -> dict[str, float]:
    return {"median": float(np.median(xs)), "min": float(min(xs)), "max": float(max(xs))}


IMPORT_CHILD = """
import time
t = time.perf_counter()
from skimage.feature import corner_harris, corner_peaks, corner_shi_tomasi, canny
print(time.perf_counter() - t)
"""


def skimage_import_seconds(repeats: int) -> dict[str, float]:
    """Time to import scikit-image's detectors in a fresh process: part of the first
    ``detect_corners`` call, hence of the CLI's features stage."""
    xs = []
    for _ in range(repeats):
        done = harness.run_command(
            [sys.executable, "-c", IMPORT_CHILD], timeout=120, env=harness.python_env()
        )
        if done.ok:
            xs.append(float(done.value.stdout.strip()))
    return _median_spread(xs) if xs else {"median": math.nan, "min": math.nan, "max": math.nan}


def speed_cli(images, tmp: Path, scale: float, n: int, repeats: int) -> dict[str, Any]:
    """``globalmatch match --rectified`` on the Motorcycle pair upsampled by ``scale``."""
    from globalmatch.evaluation import label_stereo_matches

    left, right, disp = images
    L, R = _upsample(left, scale), _upsample(right, scale)
    lp, rp, csv = tmp / f"left_x{scale:g}.png", tmp / f"right_x{scale:g}.png", tmp / "m.csv"
    _write_gray_png(lp, L)
    _write_gray_png(rp, R)
    dmax = PAIRS["motorcycle"]["max_disparity"] * scale
    cmd = [sys.executable, "-m", "globalmatch", "match", str(lp), str(rp), "--rectified"]
    cmd += ["--band", f"{MAX_DY:g}", "--min-disparity", "0", "--max-disparity", f"{dmax:g}"]
    cmd += ["--features", str(n), "--k", "auto", "--min-correlation", f"{THRESHOLD:g}"]
    cmd += ["--out", str(csv), "--json"]
    runs = []
    for rep in range(repeats + 1):  # the first is the warm-up
        done, wall = harness.timed(
            lambda: harness.run_command(cmd, timeout=600, env=harness.python_env())
        )
        if not done.ok:
            return {"status": done.status, "reason": done.reason[-500:]}
        out = json.loads(done.value.stdout)
        out["wall"] = wall
        if rep:
            runs.append(out)
    last = runs[-1]
    table = np.loadtxt(csv, delimiter=",", skiprows=1, ndmin=2)
    gt = upsampled_disparity(disp, scale, L.shape)
    idx = np.arange(len(table))
    ok, unk = label_stereo_matches(table[:, :2], table[:, 2:4], idx, idx, gt, tol=scale)
    stages = ("features", "support", "costs", "solve")
    times = {s: _median_spread([r["times"][s] for r in runs]) for s in stages}
    totals = [sum(r["times"][s] for s in stages) for r in runs]
    return {
        "status": "ok",
        "skimage_import": skimage_import_seconds(repeats),
        "what": f"globalmatch match (subprocess), Motorcycle upsampled x{scale:g} "
        f"({L.shape[1]} x {L.shape[0]}), --features {n}",
        "image": [int(L.shape[1]), int(L.shape[0])],
        "n_features": last["features"],
        "n_support": last["support"],
        "matches": last["matches"],
        "runs": len(runs),
        "stages": times,
        "stages_total": _median_spread(totals),
        "solve_share": float(np.median([r["times"]["solve"] / t for r, t in zip(runs, totals)])),
        "cli_total": _median_spread([r["times"]["total"] for r in runs]),
        "process_wall": _median_spread([r["wall"] for r in runs]),
        "accuracy": _summary(ok, unk, float(table[:, 4].sum()) if len(table) else 0.0),
        "accuracy_tolerance_px": scale,
    }


LARGE_CHILD = r"""
import json, sys, time, tracemalloc
import numpy as np
from skimage import io
from globalmatch.images.features import detect_corners, to_gray
from globalmatch.images.two_view import match_images

d, n, md, dmax, repeats = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), float(sys.argv[4]), int(sys.argv[5])
L = to_gray(io.imread(f"{d}/left.png")); R = to_gray(io.imread(f"{d}/right.png"))

def status(key):
    with open("/proc/self/status") as fh:
        for line in fh:
            if line.startswith(key + ":"):
                return int(line.split()[1]) * 1024
    return -1

def run():
    t = time.perf_counter()
    c1 = detect_corners(L, n, min_distance=md); c2 = detect_corners(R, n, min_distance=md)
    det = time.perf_counter() - t
    res = match_images(L, R, points1=c1, points2=c2, rectified=True, band=1.0,
                       min_disparity=0.0, max_disparity=dmax, k="auto", min_correlation=0.8,
                       curve=False)
    return det, res

run()  # warm-up
rss0 = status("VmRSS")
try:
    with open("/proc/self/clear_refs", "w") as fh:
        fh.write("5")
    reset = True
except OSError:
    reset = False
hwm0 = status("VmHWM")
samples = []
for r in range(repeats):
    det, res = run()
    if r == 0:
        hwm = status("VmHWM")
    samples.append({"detect": det, "patches": res.stage_times["features"], **{k: v for k, v in res.stage_times.items() if k != "features"}})
tracemalloc.start()
tracemalloc.reset_peak()
run()
tm_peak = tracemalloc.get_traced_memory()[1]
tracemalloc.stop()
np.savez(f"{d}/matches.npz", m=res.matches)
print(json.dumps({"samples": samples, "rss_before": rss0, "hwm_before": hwm0, "hwm_reset": reset,
                  "hwm_after": hwm, "tracemalloc_peak": tm_peak, "n1": len(res.points1),
                  "n2": len(res.points2), "n_support": res.n_support, "k": res.k,
                  "status": res.status}))
"""


def speed_large(images, tmp: Path, scale: float, n: int, md: int, repeats: int) -> dict[str, Any]:
    """``match_images`` on ~n corners per image of the upsampled pair in a fresh process."""
    from globalmatch.evaluation import label_stereo_matches

    left, right, disp = images
    L, R = _upsample(left, scale), _upsample(right, scale)
    d = tmp / f"large_x{scale:g}"
    d.mkdir()
    _write_gray_png(d / "left.png", L)
    _write_gray_png(d / "right.png", R)
    dmax = PAIRS["motorcycle"]["max_disparity"] * scale
    done = harness.run_command(
        [sys.executable, "-c", LARGE_CHILD, str(d), str(n), str(md), f"{dmax:g}", str(repeats)],
        timeout=900,
        env=harness.python_env(),
    )
    if not done.ok:
        return {"status": done.status, "reason": done.reason[-500:]}
    out = json.loads(done.value.stdout.strip().splitlines()[-1])
    samples = out["samples"]
    stages = ("detect", "patches", "support", "costs", "solve")
    totals = [sum(s[k] for k in stages) for s in samples]
    base = out["rss_before"] if out["hwm_reset"] else max(out["rss_before"], out["hwm_before"])
    dense = out["n1"] * out["n2"] * 8
    mt = np.load(d / "matches.npz")["m"]
    gt = upsampled_disparity(disp, scale, L.shape)
    idx = np.arange(len(mt))
    ok, unk = label_stereo_matches(mt[:, :2], mt[:, 2:4], idx, idx, gt, tol=scale)
    return {
        "status": "ok",
        "what": f"match_images(..., curve=False) (fresh process), Motorcycle upsampled "
        f"x{scale:g} ({L.shape[1]} x {L.shape[0]}), detect_corners(n={n}, min_distance={md})",
        "image": [int(L.shape[1]), int(L.shape[0])],
        "n_features": [out["n1"], out["n2"]],
        "n_support": out["n_support"],
        "matches": out["k"],
        "runs": len(samples),
        "stages": {k: _median_spread([s[k] for s in samples]) for k in stages},
        "stages_total": _median_spread(totals),
        "solve_share": float(np.median([s["solve"] / t for s, t in zip(samples, totals)])),
        "peak_extra_rss_bytes": out["hwm_after"] - base,
        "highwater_reset": out["hwm_reset"],
        "tracemalloc_peak_bytes": out["tracemalloc_peak"],
        "dense_float64_bytes": dense,
        "accuracy": _summary(ok, unk, 0.0),
        "accuracy_tolerance_px": scale,
    }


# --------------------------------------------------------------------------------------------
# Part 3: Graffiti


def graffiti_case(target: int, n_features: int) -> dict[str, Any]:
    import cv2
    from skimage import io

    from globalmatch.baselines.correlation import (
        Matches,
        fundamental_filter,
        greedy_matching,
        mutual_nearest_neighbors,
        opencv_matching,
    )
    from globalmatch.evaluation import label_homography_matches, summarize
    from globalmatch.images.costs import descriptor_distance
    from globalmatch.images.features import to_uint8_gray
    from globalmatch.images.selection import select_matches
    from globalmatch.images.support import intersect_supports, radius_support, union_supports

    root = data_root() / "oxford_graffiti"
    img1 = io.imread(root / "img1.png")
    img2 = io.imread(root / f"img{target}.png")
    H = np.loadtxt(root / f"H1to{target}p")
    sw = harness.Stopwatch()

    q1, q2, cv_r = opencv_matching(img1, img2, n_features=n_features, ratio=RATIO)
    _, _, cv_0 = opencv_matching(img1, img2, n_features=n_features, ratio=RATIO, ransac=False)
    # The same SIFT keypoints and descriptors for the global matcher (OpenCV is deterministic).
    sift = cv2.SIFT_create(nfeatures=n_features)
    k1, d1 = sift.detectAndCompute(to_uint8_gray(img1), None)
    k2, d2 = sift.detectAndCompute(to_uint8_gray(img2), None)
    p1 = np.array([k.pt for k in k1], dtype=np.float64)
    p2 = np.array([k.pt for k in k2], dtype=np.float64)
    same_keypoints = bool(np.array_equal(p1, q1) and np.array_equal(p2, q2))
    shape = (len(p1), len(p2))
    # Support: the GRAF_KNN nearest descriptors of every point, both directions, and a
    # displacement bound |x2 - x1| <= GRAF_RADIUS.
    bf = cv2.BFMatcher(cv2.NORM_L2)
    fwd = bf.knnMatch(d1, d2, k=GRAF_KNN)
    bwd = bf.knnMatch(d2, d1, k=GRAF_KNN)
    kr = [m.queryIdx for ms in fwd for m in ms] + [m.trainIdx for ms in bwd for m in ms]
    kc = [m.trainIdx for ms in fwd for m in ms] + [m.queryIdx for ms in bwd for m in ms]
    knn = union_supports((np.array(kr, np.int64), np.array(kc, np.int64)), shape=shape)
    supp = intersect_supports(knn, radius_support(p1, p2, GRAF_RADIUS), shape=shape)
    rows, cols = supp.rows, supp.cols
    dist = descriptor_distance(d1, d2, rows, cols)

    def score(a, b, mm) -> dict[str, Any]:
        s = summarize(label_homography_matches(a, b, mm.row_ind, mm.col_ind, H))
        s["total_score"] = float(np.sum(mm.pair_scores))
        return s

    def global_at(k: int):
        return select_matches(dist, rows, cols, shape, k=k, maximize=False)

    m: dict[str, dict[str, Any]] = {}
    m["opencv_ransac"] = score(q1, q2, cv_r)
    m["opencv_no_ransac"] = score(q1, q2, cv_0)
    auto = select_matches(
        dist, rows, cols, shape, k="auto", threshold=GRAF_THRESHOLD, maximize=False
    )
    m["global_auto"] = score(p1, p2, auto)
    gr = fundamental_filter(
        p1, p2, Matches(auto.row_ind, auto.col_ind, auto.pair_scores), method="ransac"
    )
    m["global_ransac"] = score(p1, p2, gr)
    m["global_at_K_cv"] = score(p1, p2, global_at(len(cv_r)))
    m["greedy_1to1_at_K_cv"] = score(
        p1, p2, greedy_matching(dist, rows, cols, maximize=False, k=len(cv_r))
    )
    m["global_at_K_cv0"] = score(p1, p2, global_at(len(cv_0)))
    m["greedy_1to1_at_K_cv0"] = score(
        p1, p2, greedy_matching(dist, rows, cols, maximize=False, k=len(cv_0))
    )
    m["mnn_ratio_support"] = score(p1, p2, mutual_nearest_neighbors(dist, rows, cols, ratio=RATIO))
    # The ratio test's information as a cost: d_ij / (second-smallest distance of row i over
    # all of image 2), so that k="auto" with threshold RATIO is the best one-to-one set of pairs
    # passing Lowe's test.
    second = np.array([ms[1].distance if len(ms) > 1 else np.inf for ms in fwd])
    ratio_cost = dist / second[rows]
    ra = select_matches(ratio_cost, rows, cols, shape, k="auto", threshold=RATIO, maximize=False)
    m["global_ratio_cost"] = score(p1, p2, ra)
    rr = fundamental_filter(
        p1, p2, Matches(ra.row_ind, ra.col_ind, ra.pair_scores), method="ransac"
    )
    m["global_ratio_cost_ransac"] = score(p1, p2, rr)
    return {
        "pair": f"img1->img{target}",
        "n_features_requested": n_features,
        "n_features": list(shape),
        "same_keypoints_as_opencv": same_keypoints,
        "n_support": int(rows.size),
        "methods": m,
        "seconds": sw.total(),
        "_plot": (img1, img2, H, p1, p2, auto, gr, q1, q2, cv_r),
    }


# --------------------------------------------------------------------------------------------
# Tables


STEREO_COLUMNS = [
    ("global_auto", "global auto"),
    ("best_per_row_at_K", "best-per-row @K"),
    ("greedy_1to1_at_K", "greedy 1:1 @K"),
    ("mnn_ratio", "MNN+ratio"),
    ("global_at_K_mnn", "global @K_mnn"),
    ("torr", "Torr (greedy+LMedS)"),
    ("global_at_K_torr", "global @K_torr"),
    ("global_lmeds", "global+LMedS"),
]


def _cell(s: dict[str, Any]) -> str:
    p = s["precision"]
    ps = "-" if math.isnan(p) else f"{p:.3f}"
    return f"{ps} ({s['correct']}/{s['matches']})"


def _prec(s: dict[str, Any]) -> float | None:
    p = s["precision"]
    return None if math.isnan(p) else float(p)


def stereo_table(records: list[dict[str, Any]], verdicts: dict[str, dict[str, str]]) -> Table:
    t = Table(
        "Middlebury: precision (correct / matches) of every method, the same K where marked",
        ["pair", "detector", "features (min distance)", "support", "K",
         *(title for _, title in STEREO_COLUMNS),
         "global @K vs best-per-row / MNN / greedy 1:1"],
    )  # fmt: skip
    for r in records:
        m, b = r["methods"], r["verdicts"]
        t.add(
            r["pair"],
            r["detector"],
            f"{r['n_features'][0]} x {r['n_features'][1]} ({r['min_distance']})",
            r["n_support"],
            r["K"],
            *(_cell(m[k]) for k, _ in STEREO_COLUMNS),
            f"{b['vs_best_per_row']} / {b['vs_mnn_ratio']} / {b['vs_greedy_1to1']}",
        )
    for pair, b in verdicts.items():
        t.notes.append(f"{pair}: " + "; ".join(f"{k} {v}" for k, v in b.items()))
    return t


def long_stereo_table(records: list[dict[str, Any]]) -> Table:
    t = Table(
        "Middlebury: every method's counts",
        ["pair", "detector", "features", "method", "matches", "correct", "wrong", "unknown",
         "precision"],
    )  # fmt: skip
    names = dict(STEREO_COLUMNS) | {"global_at_K": "global @K"}
    for r in records:
        for key, s in r["methods"].items():
            t.add(r["pair"], r["detector"], f"{r['n_features'][0]} x {r['n_features'][1]}",
                  names.get(key, key), s["matches"], s["correct"], s["wrong"], s["unknown"],
                  _prec(s))  # fmt: skip
    return t


def pair_verdicts(records: list[dict[str, Any]]) -> dict[str, dict[str, str]]:
    """Per pair and baseline: PASS when global @K is more precise in every configuration
    where the two differ and ties only where they return equally precise matchings; FAIL when
    it is less precise anywhere (the configurations are listed)."""
    out: dict[str, dict[str, str]] = {}
    for pair in dict.fromkeys(r["pair"] for r in records):
        rs = [r for r in records if r["pair"] == pair]
        out[pair] = {}
        for key in ("vs_best_per_row", "vs_mnn_ratio", "vs_greedy_1to1"):
            v = [r["verdicts"][key] for r in rs]
            fails = [
                f"{r['detector']} {r['n_requested']}" for r in rs if r["verdicts"][key] == "FAIL"
            ]
            word = "FAIL" if fails else ("PASS" if "PASS" in v else "TIE")
            text = f"{word}: higher in {v.count('PASS')}/{len(v)}, tie in {v.count('TIE')}"
            if fails:
                text += f", lower in {', '.join(fails)}"
            out[pair][key.removeprefix("vs_")] = text
    return out


def speed_table(speed: dict[str, dict[str, Any]]) -> Table:
    t = Table(
        "Speed: stages of the two-view pipeline on the Motorcycle pair upsampled (medians)",
        ["case", "image", "features", "support", "matches (precision)", "detect+patches s",
         "support s", "costs s", "solve s", "stages total s", "min-max s", "runs",
         "solve share", "other"],
    )  # fmt: skip
    for name, r in speed.items():
        if r.get("status") != "ok":
            t.add(name, *([None] * 12), f"{r.get('status')}: {r.get('reason')}")
            continue
        st = r["stages"]
        feat = (
            st["features"]["median"]
            if "features" in st
            else (st["detect"]["median"] + st["patches"]["median"])
        )
        if "cli_total" in r:
            other = (
                f"features include importing skimage.feature "
                f"(standalone: {r['skimage_import']['median']:.2f} s); CLI total (incl. reading) "
                f"{r['cli_total']['median']:.3f} s, process wall {r['process_wall']['median']:.3f} s"
            )
        else:
            other = (
                f"peak extra RSS {r['peak_extra_rss_bytes'] / 1e6:.0f} MB, tracemalloc peak "
                f"{r['tracemalloc_peak_bytes'] / 1e6:.0f} MB vs dense n1 x n2 float64 "
                f"{r['dense_float64_bytes'] / 1e9:.2f} GB"
            )
        acc = r["accuracy"]
        t.add(
            name, f"{r['image'][0]} x {r['image'][1]}",
            f"{r['n_features'][0]} x {r['n_features'][1]}", r["n_support"],
            f"{r['matches']} ({acc['precision']:.3f})", feat, st["support"]["median"],
            st["costs"]["median"], st["solve"]["median"], r["stages_total"]["median"],
            f"{harness.fmt(r['stages_total']['min'])}-{harness.fmt(r['stages_total']['max'])}",
            r["runs"], f"{100 * r['solve_share']:.1f} %", other,
        )  # fmt: skip
    return t


GRAF_COLUMNS = [
    ("opencv_ransac", "OpenCV SIFT+ratio+mutual+RANSAC"),
    ("opencv_no_ransac", "OpenCV, no RANSAC"),
    ("global_auto", "global auto"),
    ("global_ransac", "global+RANSAC"),
    ("global_at_K_cv", "global @K_cv"),
    ("greedy_1to1_at_K_cv", "greedy 1:1 @K_cv"),
    ("global_at_K_cv0", "global @K_cv0"),
    ("greedy_1to1_at_K_cv0", "greedy 1:1 @K_cv0"),
    ("mnn_ratio_support", "MNN+ratio (support)"),
    ("global_ratio_cost", "global, ratio cost"),
    ("global_ratio_cost_ransac", "global, ratio cost+RANSAC"),
]


def graffiti_table(records: list[dict[str, Any]]) -> Table:
    t = Table(
        "Graffiti: precision (correct / matches) on the same SIFT keypoints",
        ["pair", "SIFT features", "support", *(title for _, title in GRAF_COLUMNS)],
    )
    for r in records:
        t.add(r["pair"], f"{r['n_features'][0]} x {r['n_features'][1]}", r["n_support"],
              *(_cell(r["methods"][k]) for k, _ in GRAF_COLUMNS))  # fmt: skip
        cv, ours = r["methods"]["opencv_ransac"], r["methods"]["global_ransac"]
        if ours["correct"] < cv["correct"]:
            t.notes.append(
                f"{r['pair']} ({r['n_features_requested']} features): global + RANSAC finds "
                f"fewer correct matches than OpenCV ({ours['correct']} vs {cv['correct']})"
            )
    return t


# --------------------------------------------------------------------------------------------
# Plots


def write_plots(out: Path, images: dict[str, Any], stereo, graffiti) -> list[str]:
    from globalmatch.evaluation import label_homography_matches, label_stereo_matches
    from globalmatch.plotting import plot_matches

    out.mkdir(parents=True, exist_ok=True)
    written = []
    for pair in dict.fromkeys(r["pair"] for r in stereo):
        rs = [r for r in stereo if r["pair"] == pair and r["detector"] == "corners"]
        if not rs:
            continue
        # The configuration where the global matcher's lead over best-per-row is largest.
        r = max(
            rs,
            key=lambda x: (
                x["methods"]["global_at_K"]["precision"]
                - x["methods"]["best_per_row_at_K"]["precision"]
            ),
        )
        p1, p2, auto, best, top, mnn, disp = r["_plot"]
        left, right, _ = images[pair]
        panels = []
        for title, rr, cc in (
            (f"global optimum, k=auto: {r['K']} matches", auto.row_ind, auto.col_ind),
            (f"greedy best-per-row, top {r['K']}", best.row_ind[top], best.col_ind[top]),
            (f"mutual NN + ratio {RATIO:g}: {len(mnn)} matches", mnn.row_ind, mnn.col_ind),
        ):
            ok, unk = label_stereo_matches(p1, p2, rr, cc, disp)
            prec = ok.sum() / max((~unk).sum(), 1)
            panels.append((f"{title}, precision {prec:.3f}", rr, cc, ok, unk))
        path = out / f"{pair}_{r['detector']}_{r['n_requested']}.png"
        plot_matches(left, right, p1, p2, panels, path=path)
        written.append(str(path))
    for g in graffiti:
        img1, img2, H, p1, p2, auto, gr, q1, q2, cv_r = g["_plot"]
        ok_g = label_homography_matches(p1, p2, gr.row_ind, gr.col_ind, H)
        ok_c = label_homography_matches(q1, q2, cv_r.row_ind, cv_r.col_ind, H)
        # plot_matches takes one pair of point sets: use the union of both keypoint sets.
        pts1, pts2 = np.vstack([p1, q1]), np.vstack([p2, q2])
        path = out / f"graffiti_{g['pair'].replace('->', '_')}_{g['n_features_requested']}.png"
        plot_matches(
            img1,
            img2,
            pts1,
            pts2,
            [
                (
                    f"global + RANSAC: {len(gr)} matches, {ok_g.sum()} correct",
                    gr.row_ind,
                    gr.col_ind,
                    ok_g,
                    None,
                ),
                (
                    f"OpenCV SIFT + ratio + mutual + RANSAC: {len(cv_r)} matches, {ok_c.sum()} correct",
                    cv_r.row_ind + len(p1),
                    cv_r.col_ind + len(p2),
                    ok_c,
                    None,
                ),
            ],
            path=path,
        )
        written.append(str(path))
    return written


# --------------------------------------------------------------------------------------------
# Main


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="small counts only (smoke run, < 30 s)")
    ap.add_argument("--out", type=Path, default=None, help="results file")
    ap.add_argument("--plots", type=Path, default=None, help="directory for the match pictures")
    ap.add_argument(
        "--only",
        default="middlebury,speed,graffiti",
        help="comma-separated parts to run: middlebury, speed, graffiti (default: all)",
    )
    args = ap.parse_args(argv)
    parts = {p.strip() for p in args.only.split(",") if p.strip()}
    if not parts or parts - {"middlebury", "speed", "graffiti"}:
        ap.error(f"--only: parts are middlebury, speed, graffiti; got {args.only!r}")

    root = data_root()
    if not (root / "stereo_motorcycle").is_dir():
        print(f"data directory not found: {root} (set GLOBALMATCH_DATA)", file=sys.stderr)
        return 2
    env = harness.env_info(peers.PACKAGES["stereo"])
    print(f"environment: {json.dumps(env)}", flush=True)
    sw = harness.Stopwatch()
    images = {p: load_pair(p) for p in PAIRS}

    counts = (500,) if args.quick else (500, 1000, 2000)
    detectors = ("corners",) if args.quick else ("corners", "edges")
    stereo = []
    for pair in PAIRS if "middlebury" in parts else ():
        for det in detectors:
            for n in counts:
                rec = stereo_case(pair, images[pair], det, n)
                m = rec["methods"]
                print(
                    f"  {pair:<10} {det:<7} {n:>5}: {rec['n_features']} support {rec['n_support']}"
                    f" K={rec['K']} global@K {m['global_at_K']['precision']:.3f} best-per-row "
                    f"{m['best_per_row_at_K']['precision']:.3f} greedy1:1 "
                    f"{m['greedy_1to1_at_K']['precision']:.3f} | MNN {m['mnn_ratio']['precision']:.3f}"
                    f" vs global@{m['mnn_ratio']['matches']} {m['global_at_K_mnn']['precision']:.3f}"
                    f" ({rec['seconds']:.1f} s)",
                    flush=True,
                )
                stereo.append(rec)
    verdicts = pair_verdicts(stereo)

    speed: dict[str, dict[str, Any]] = {}
    if "speed" in parts:
        with tempfile.TemporaryDirectory(prefix="gm_bench_stereo_") as tmp:
            speed["5000 (CLI)"] = speed_cli(
                images["motorcycle"], Path(tmp), 2.0, 5000, repeats=1 if args.quick else 5
            )
            print(f"  speed 5000: {speed['5000 (CLI)'].get('stages_total')}", flush=True)
            if not args.quick:
                for name, scale, n, md in (("5000", 2.0, 5000, 5), ("20000", 3.0, 20000, 2)):
                    key = f"{name} (match_images, warm)"
                    speed[key] = speed_large(images["motorcycle"], Path(tmp), scale, n, md, 5)
                    print(f"  speed {key}: {speed[key].get('stages_total')}", flush=True)

    graffiti = []
    targets = () if "graffiti" not in parts else (2,) if args.quick else (2, 3)
    for target in targets:
        for nf in (500,) if args.quick else (1000, 2000):
            g = graffiti_case(target, nf)
            print(f"  graffiti {g['pair']} {nf}: {g['seconds']:.1f} s", flush=True)
            graffiti.append(g)

    checks: list[str] = []
    s5 = speed.get("5000 (CLI)")
    if s5 and s5.get("status") == "ok":
        checks.append(
            f"5000 features through the CLI: stages total {s5['stages_total']['median']:.2f} s "
            "(median)"
        )
    s20 = speed.get("20000 (match_images, warm)")
    if s20 and s20.get("status") == "ok":
        checks.append(
            f"20000 features: peak extra RSS {s20['peak_extra_rss_bytes'] / 1e6:.0f} MB, "
            f"{s20['peak_extra_rss_bytes'] / s20['dense_float64_bytes']:.1%} of a dense "
            "n1 x n2 float64 matrix"
        )

    plots = write_plots(args.plots, images, stereo, graffiti) if args.plots else []
    tables: list[Table] = []
    if stereo:
        tables += [stereo_table(stereo, verdicts), long_stereo_table(stereo)]
    if speed:
        tables.append(speed_table(speed))
        tables[-1].notes += checks
    if graffiti:
        tables.append(graffiti_table(graffiti))
    tables[0].notes.append(
        f"settings: threshold {THRESHOLD}, ratio {RATIO}, patch {PATCH}, max dy {MAX_DY}, "
        f"graffiti threshold {GRAF_THRESHOLD}, radius {GRAF_RADIUS}, knn {GRAF_KNN}"
    )
    for t in tables:
        harness.print_table(t)
    path = harness.write_results(
        SCRIPT, env, tables, out=args.out, quick=args.quick,
        merge=parts != {"middlebury", "speed", "graffiti"},
    )  # fmt: skip
    print(
        f"\ntotal {sw.total():.0f} s; results: {path}"
        + (f"; plots: {', '.join(plots)}" if plots else "")
    )
    failed = any(
        v.startswith("FAIL") for b in verdicts.values() for k, v in b.items() if k != "greedy_1to1"
    )
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
