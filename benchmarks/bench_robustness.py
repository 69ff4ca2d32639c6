"""Robustness to image noise and spurious features (paper Figs. 10-11) and sensitivity to k (Fig. 13).

Run from the repository root::

    python benchmarks/bench_robustness.py            # 20 trials per noise level, ~20 s
    python benchmarks/bench_robustness.py --quick    # 3 trials, ~10 s
    python benchmarks/bench_robustness.py --trials 50 --plots benchmarks/results

The pair is the Middlebury 2014 *Motorcycle* pair with ground-truth disparity
(``$GLOBALMATCH_DATA/stereo_motorcycle`` or ``../shared/data/stereo_motorcycle``; see its
SOURCE.md): left pixel ``(x, y)`` corresponds to right pixel ``(x - d[y, x], y)``.

Features (built once from the noise-free images; 2000 Shi-Tomasi corners per image):

- **true features**: left corners with finite disparity whose 7x7 patch correlates at least
  0.9 with the right patch at ``(x - d, y)`` (well-matchable, like the paper's hand-picked
  points); each trial draws ``N_TRUE = 75`` of them; their right points are the true positions
  ``(x - d, y)`` (not detected corners). Index ``t < 75`` in both images is true pair ``t``.
- **spurious features**: ``N_SPURIOUS = 150`` per image with no true partner. Right: detected
  right corners more than 3 px from the true right position of *every* left corner with known
  disparity. Left: left corners with known disparity, not drawn as true, whose true right
  position is more than 3 px from every right point of the trial (true and spurious). So no
  spurious point has a physical partner in the other set, and every match that is not one of
  the 75 true pairs is physically wrong.

Each trial (seeded, ``np.random.default_rng((seed, trial))``) draws the features once and then,
for every noise level ``sigma``, adds zero-mean Gaussian noise of standard deviation ``sigma``
to both images (on ``[0, 1]`` gray images, not clipped; independent noise per level), extracts
7x7 patches normalised to zero mean and unit norm, builds the support and the correlations on
it, and runs every method on the same scored support.

Supports (both are reported):

- ``window``: the paper's search window, here the disc ``|x2 - x1| <= 64`` px (the disparity
  range of the pair; no epipolar knowledge), ~7-8 candidates per point;
- ``band``: the rectified epipolar band ``|y2 - y1| <= 2``, ``0 <= x1 - x2 <= 64``, ~0.5
  candidates per point.

Methods:

- ``optimal k=75``: :func:`globalmatch.images.selection.select_matches` with ``k = 75`` (the paper fixes
  ``k`` to the number of true features);
- ``optimal auto``: ``k="auto"``, marginal correlation > 0.8;
- ``optimal+LMedS``: the optimum at ``k = 75``, then LMedS on ``F`` (the paper's variant);
- ``Torr``: greedy one-to-one correlation matching of the whole support (no threshold), then
  LMedS on ``F`` (:func:`globalmatch.baselines.correlation.torr_matching`);
- ``greedy k=75``: greedy one-to-one matching stopped at 75 pairs (the local method at the same
  ``k`` as the optimum);
- ``MNN+ratio``: mutual nearest neighbours on the patch distance ``sqrt(2 - 2 NCC)``, ratio 0.8,
  then RANSAC on ``F`` with 1 px (:func:`~globalmatch.baselines.correlation.mnn_ratio_ransac`).

**Wrong match** = any returned match that is not one of the 75 true pairs (a match of a
spurious point is wrong; matches between two spurious points, which
:func:`globalmatch.evaluation.label_by_identity` calls *unknown*, are counted as wrong and also
reported separately as ``spurious_pairs``).

Sensitivity (Fig. 13): on trial 0 with the window support, for ``sigma`` in ``SENS_SIGMAS``,
the optimum with each exact ``k = 5 .. k_max`` (one solve per ``k``) and its percentage of wrong
matches, plus the optimal value curve of one ``k="max"`` solve (checked against the exact-k
solves), with the ``k`` chosen by ``"auto"`` and by ``"knee"`` marked.

The comparison: at every noise level, whether ``optimal k=75`` makes fewer wrong matches
(mean over trials) than ``Torr``, per support, and beside it whether the paper's variant
``optimal+LMedS`` does. Writes ``benchmarks/results/bench_robustness.json``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

import numpy as np

import harness
import peers
from globalmatch.baselines.correlation import (
    Matches,
    fundamental_filter,
    greedy_matching,
    mnn_ratio_ransac,
    torr_matching,
)
from globalmatch.evaluation import label_by_identity
from globalmatch.images.costs import patch_correlation
from globalmatch.images.features import detect_corners, extract_patches, to_gray
from globalmatch.images.selection import choose_k, select_matches
from globalmatch.images.support import Support, radius_support, rectified_band
from harness import Table, data_root

SCRIPT = "bench_robustness"

N_TRUE = 75
N_SPURIOUS = 150
N_CORNERS = 2000
PATCH = 7
MIN_TRUE_NCC = 0.9  # noise-free correlation a true feature must have with its true partner
CLEARANCE = 3.0  # px: a spurious point is this far from any physical partner
MAX_DISPARITY = 64.0
BAND_DY = 2.0
AUTO_THRESHOLD = 0.8
SIGMAS = (0.0, 0.01, 0.02, 0.05, 0.1, 0.15, 0.2)
QUICK_SIGMAS = (0.0, 0.02, 0.05, 0.1, 0.2)
SENS_SIGMAS = (0.0, 0.05)
SENS_K_MIN = 5
METHODS = (
    "optimal k=75",
    "optimal auto",
    "optimal+LMedS",
    "Torr",
    "greedy k=75",
    "MNN+ratio",
)
SUPPORTS = ("window", "band")


# --------------------------------------------------------------------------------------------
# data


def load_pair() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Left, right (gray float64 in [0, 1]) and the disparity of the left image (inf unknown)."""
    from skimage import io

    d = data_root() / "stereo_motorcycle"
    left = to_gray(io.imread(d / "motorcycle_left.png"))
    right = to_gray(io.imread(d / "motorcycle_right.png"))
    disp = np.load(d / "motorcycle_disp.npz")["arr_0"].astype(np.float64)
    return left, right, disp


class Pools:
    """Candidate true and spurious features, from the noise-free images (built once)."""

    def __init__(self, left: np.ndarray, right: np.ndarray, disp: np.ndarray) -> None:
        from scipy.spatial import cKDTree

        cl = detect_corners(left, N_CORNERS)
        cr = detect_corners(right, N_CORNERS)
        d = disp[np.rint(cl[:, 1]).astype(np.int64), np.rint(cl[:, 0]).astype(np.int64)]
        known = np.isfinite(d)
        proj = np.column_stack([cl[:, 0] - np.where(known, d, 0.0), cl[:, 1]])
        x1, k1 = extract_patches(left, cl, PATCH)
        x2, k2 = extract_patches(right, proj, PATCH)
        both, i1, i2 = np.intersect1d(k1, k2, return_indices=True)
        ncc = np.einsum("ij,ij->i", x1[i1], x2[i2])
        good = known[both] & (ncc >= MIN_TRUE_NCC)
        self.left_corners = cl
        self.right_corners = cr
        self.projection = proj  # true right position of every left corner (where known)
        self.known = known
        self.true_pool = both[good]
        far = cKDTree(proj[known]).query(cr)[0] > CLEARANCE
        self.right_spurious_pool = np.flatnonzero(far)
        self.n_corners = (len(cl), len(cr))

    def draw(self, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        """Points of one trial: rows 0..74 true (same index in both images), then spurious."""
        from scipy.spatial import cKDTree

        ti = rng.choice(self.true_pool, N_TRUE, replace=False)
        sr = rng.choice(self.right_spurious_pool, N_SPURIOUS, replace=False)
        p2 = np.vstack([self.projection[ti], self.right_corners[sr]])
        cand = np.setdiff1d(np.flatnonzero(self.known), ti)
        cand = cand[cKDTree(p2).query(self.projection[cand])[0] > CLEARANCE]
        sl = rng.choice(cand, N_SPURIOUS, replace=False)
        p1 = np.vstack([self.left_corners[ti], self.left_corners[sl]])
        return p1, p2


# --------------------------------------------------------------------------------------------
# one trial


def support_of(name: str, p1: np.ndarray, p2: np.ndarray) -> Support:
    if name == "window":
        return radius_support(p1, p2, MAX_DISPARITY)
    return rectified_band(p1, p2, max_dy=BAND_DY, min_disparity=0.0, max_disparity=MAX_DISPARITY)


def scored_support(
    left: np.ndarray, right: np.ndarray, p1: np.ndarray, p2: np.ndarray, support: str
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    x1, k1 = extract_patches(left, p1, PATCH)
    x2, k2 = extract_patches(right, p2, PATCH)
    if len(k1) != len(p1) or len(k2) != len(p2):  # noise never makes a patch flat in practice
        raise RuntimeError("a feature lost its patch (border or flat patch)")
    supp = support_of(support, p1, p2)
    return patch_correlation(x1, x2, supp), supp.rows, supp.cols


def run_methods(
    p1: np.ndarray, p2: np.ndarray, s: np.ndarray, rows: np.ndarray, cols: np.ndarray
) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    shape = (len(p1), len(p2))
    out: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    opt = select_matches(s, rows, cols, shape, k=N_TRUE)
    out["optimal k=75"] = (opt.row_ind, opt.col_ind)
    auto = select_matches(s, rows, cols, shape, k="auto", threshold=AUTO_THRESHOLD)
    out["optimal auto"] = (auto.row_ind, auto.col_ind)
    filt = fundamental_filter(
        p1, p2, Matches(opt.row_ind, opt.col_ind, opt.pair_scores), method="lmeds"
    )
    out["optimal+LMedS"] = (filt.row_ind, filt.col_ind)
    torr = torr_matching(p1, p2, s, rows, cols)
    out["Torr"] = (torr.row_ind, torr.col_ind)
    greedy = greedy_matching(s, rows, cols, k=N_TRUE)
    out["greedy k=75"] = (greedy.row_ind, greedy.col_ind)
    dist = np.sqrt(np.maximum(2.0 - 2.0 * s, 0.0))
    mnn = mnn_ratio_ransac(p1, p2, dist, rows, cols, ratio=0.8, threshold=1.0)
    out["MNN+ratio"] = (mnn.row_ind, mnn.col_ind)
    return out


def score(rows: np.ndarray, cols: np.ndarray) -> dict[str, int]:
    truth = np.arange(N_TRUE)
    correct, unknown = label_by_identity(rows, cols, truth, truth)
    n = int(rows.size)
    c = int(correct.sum())
    return {"matches": n, "correct": c, "wrong": n - c, "spurious_pairs": int(unknown.sum())}


def add_noise(image: np.ndarray, sigma: float, rng: np.random.Generator) -> np.ndarray:
    if sigma == 0:
        return image
    return image + rng.normal(0.0, sigma, image.shape)


# --------------------------------------------------------------------------------------------
# experiments


def robustness(
    left, right, pools: Pools, sigmas, trials: int, seed: int
) -> tuple[list[dict[str, Any]], dict[str, Any]]:
    records: list[dict[str, Any]] = []
    n_support: dict[str, list[int]] = {s: [] for s in SUPPORTS}
    for trial in range(trials):
        p1, p2 = pools.draw(np.random.default_rng((seed, trial)))
        for li, sigma in enumerate(sigmas):
            noise = np.random.default_rng((seed, trial, 1000 + li))
            ln, rn = add_noise(left, sigma, noise), add_noise(right, sigma, noise)
            for sup in SUPPORTS:
                s, rows, cols = scored_support(ln, rn, p1, p2, sup)
                n_support[sup].append(int(rows.size))
                for method, (r, c) in run_methods(p1, p2, s, rows, cols).items():
                    rec = {"support": sup, "sigma": sigma, "trial": trial, "method": method}
                    rec.update(score(r, c))
                    records.append(rec)
    info = {sup: float(np.mean(v)) for sup, v in n_support.items()}
    return records, info


def aggregate(records: list[dict[str, Any]], sigmas) -> dict[str, Any]:
    """Per support, sigma and method: mean/sd/min/max of wrong, mean matches and correct."""
    agg: dict[str, Any] = {}
    for sup in SUPPORTS:
        agg[sup] = {}
        for sigma in sigmas:
            row = {}
            for method in METHODS:
                sel = [
                    r
                    for r in records
                    if r["support"] == sup and r["sigma"] == sigma and r["method"] == method
                ]
                w = np.array([r["wrong"] for r in sel], dtype=float)
                row[method] = {
                    "wrong_mean": float(w.mean()),
                    "wrong_sd": float(w.std(ddof=1)) if w.size > 1 else 0.0,
                    "wrong_min": int(w.min()),
                    "wrong_max": int(w.max()),
                    "matches_mean": float(np.mean([r["matches"] for r in sel])),
                    "correct_mean": float(np.mean([r["correct"] for r in sel])),
                    "spurious_pairs_mean": float(np.mean([r["spurious_pairs"] for r in sel])),
                }
            row["fewer_than_torr"] = row["optimal k=75"]["wrong_mean"] < row["Torr"]["wrong_mean"]
            row["lmeds_fewer_than_torr"] = (
                row["optimal+LMedS"]["wrong_mean"] < row["Torr"]["wrong_mean"]
            )
            agg[sup][str(sigma)] = row
    return agg


def sensitivity(left, right, pools: Pools, sigma: float, seed: int) -> dict[str, Any]:
    p1, p2 = pools.draw(np.random.default_rng((seed, 0)))
    noise = np.random.default_rng((seed, 0, 2000 + round(sigma * 1000)))
    ln, rn = add_noise(left, sigma, noise), add_noise(right, sigma, noise)
    s, rows, cols = scored_support(ln, rn, p1, p2, "window")
    shape = (len(p1), len(p2))
    full = select_matches(s, rows, cols, shape, k="max")
    curve = np.asarray(full.curve)
    k_max = full.k
    ks, pct, wrong, mismatch = [], [], [], 0.0
    for k in range(SENS_K_MIN, k_max + 1):
        sel = select_matches(s, rows, cols, shape, k=k)
        sc = score(sel.row_ind, sel.col_ind)
        ks.append(k)
        wrong.append(sc["wrong"])
        pct.append(100.0 * sc["wrong"] / k)
        mismatch = max(mismatch, abs(float(sel.pair_scores.sum()) - float(curve[k])))
    k_auto = select_matches(s, rows, cols, shape, k="auto", threshold=AUTO_THRESHOLD).k
    k_knee = choose_k(curve, rule="knee")
    torr = score(*(lambda m: (m.row_ind, m.col_ind))(torr_matching(p1, p2, s, rows, cols)))
    return {
        "sigma": sigma,
        "support": "window",
        "n_support": int(rows.size),
        "k_max": k_max,
        "ks": ks,
        "wrong": wrong,
        "wrong_percent": pct,
        "curve": curve.tolist(),
        "k_auto": int(k_auto),
        "k_knee": int(k_knee),
        "curve_vs_exact_k_max_abs_diff": mismatch,
        "torr": torr,
    }


# --------------------------------------------------------------------------------------------
# output


def robustness_table(agg: dict[str, Any], sup: str, sigmas, trials: int) -> Table:
    label = "search window |x2 - x1| <= 64" if sup == "window" else "rectified band"
    t = Table(
        f"Wrong matches, mean ± sd over {trials} trials (mean matches), support {sup} "
        f"({label}), {N_TRUE} true + {N_SPURIOUS} spurious features",
        ["sigma", *METHODS, "optimal k=75 below Torr", "optimal+LMedS below Torr"],
    )
    for sigma in sigmas:
        row = agg[sup][str(sigma)]
        cells = []
        for m in METHODS:
            a = row[m]
            cells.append(f"{a['wrong_mean']:.1f} ± {a['wrong_sd']:.1f} ({a['matches_mean']:.0f})")
        t.add(sigma, *cells, bool(row["fewer_than_torr"]), bool(row["lmeds_fewer_than_torr"]))
        if not row["fewer_than_torr"]:
            t.notes.append(
                f"sigma {sigma:g}: the optimum at k=75 has no fewer wrong matches than Torr"
            )
    return t


def sensitivity_table(sens: list[dict[str, Any]]) -> Table:
    marks = (5, 10, 20, 30, 50, 60, 70, 75, 80, 90, 100, 125, 150, 175, 200)
    t = Table(
        "Sensitivity to k (window support, trial 0): wrong % (wrong count) of the optimum at k",
        ["k", *(f"sigma {s['sigma']:g}" for s in sens)],
    )
    ks_all = sorted({k for s in sens for k in s["ks"] if k in marks or k == s["k_max"]})
    for k in ks_all:
        cells = []
        for s in sens:
            if k in s["ks"]:
                i = s["ks"].index(k)
                cells.append(f"{s['wrong_percent'][i]:.1f} % ({s['wrong'][i]})")
            else:
                cells.append(None)
        t.add(k, *cells)
    for s in sens:
        t.notes.append(
            f"sigma {s['sigma']:g}: k_max {s['k_max']}, auto k {s['k_auto']}, knee k "
            f"{s['k_knee']}, Torr {s['torr']['wrong']} wrong of {s['torr']['matches']}; "
            f"|curve - exact-k sums| <= {s['curve_vs_exact_k_max_abs_diff']:.2e}"
        )
    return t


def plot_robustness(agg: dict[str, Any], sigmas, path: Path) -> None:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(11, 4.2), dpi=100)
    FigureCanvasAgg(fig)
    x = np.asarray(sigmas, dtype=float)
    for i, sup in enumerate(SUPPORTS):
        ax = fig.add_subplot(1, len(SUPPORTS), i + 1)
        for m in METHODS:
            mean = np.array([agg[sup][str(s)][m]["wrong_mean"] for s in sigmas])
            sd = np.array([agg[sup][str(s)][m]["wrong_sd"] for s in sigmas])
            (line,) = ax.plot(x, mean, "o-", ms=3, lw=1.5, label=m)
            ax.fill_between(x, mean - sd, mean + sd, color=line.get_color(), alpha=0.15)
        ax.set_xlabel("noise sigma (images in [0, 1])")
        ax.set_ylabel("wrong matches (mean ± sd over trials)")
        label = (
            "search window |x2 - x1| <= 64"
            if sup == "window"
            else "rectified band |dy| <= 2, 0 <= d <= 64"
        )
        ax.set_title(f"{N_TRUE} true + {N_SPURIOUS} spurious, {label}", fontsize=9)
        ax.grid(alpha=0.3)
        if i == 0:
            ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(str(path))


def plot_sensitivity(sens: dict[str, Any], path: Path) -> None:
    from globalmatch.plotting import plot_curve

    fig = plot_curve(sens["curve"], k=sens["k_auto"], wrong=(sens["ks"], sens["wrong_percent"]))
    ax = fig.axes[0]
    kk = sens["k_knee"]
    ax.axvline(kk, color="tab:green", ls=":", lw=1)
    ax.annotate(
        f"knee {kk}",
        (kk, sens["curve"][kk]),
        textcoords="offset points",
        xytext=(6, 6),
        color="tab:green",
    )
    ax.axvline(N_TRUE, color="0.7", ls="-", lw=0.8)
    ax.set_title(
        f"sigma {sens['sigma']:g}: optimal value (auto k dashed, knee dotted, {N_TRUE} true: grey)",
        fontsize=9,
    )
    fig.tight_layout()
    fig.savefig(str(path))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="3 trials, 5 noise levels (< 30 s)")
    ap.add_argument("--trials", type=int, default=None, help="trials per noise level (20)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", type=Path, default=None, help="results file")
    ap.add_argument("--plots", type=Path, default=None, help="directory for the PNG figures")
    args = ap.parse_args(argv)
    trials = args.trials if args.trials is not None else (3 if args.quick else 20)
    sigmas = QUICK_SIGMAS if args.quick else SIGMAS
    if not (data_root() / "stereo_motorcycle").is_dir():
        print(f"data not found: {data_root() / 'stereo_motorcycle'}", file=sys.stderr)
        return 2

    env = harness.env_info(peers.PACKAGES["robustness"])
    sw = harness.Stopwatch()
    with sw("pools"):
        left, right, disp = load_pair()
        pools = Pools(left, right, disp)
    with sw("robustness"):
        records, n_support = robustness(left, right, pools, sigmas, trials, args.seed)
        agg = aggregate(records, sigmas)
    with sw("sensitivity"):
        sens = [sensitivity(left, right, pools, s, args.seed) for s in SENS_SIGMAS]
    print(
        f"Motorcycle {left.shape[1]} x {left.shape[0]}: {pools.n_corners[0]} / "
        f"{pools.n_corners[1]} corners, {pools.true_pool.size} true candidates "
        f"(NCC >= {MIN_TRUE_NCC}), {pools.right_spurious_pool.size} right spurious candidates; "
        f"{N_TRUE} true + {N_SPURIOUS} spurious per image; {trials} trials; "
        f"{PATCH}x{PATCH} patches"
    )
    tables = [robustness_table(agg, sup, sigmas, trials) for sup in SUPPORTS]
    tables[0].notes.append(
        "mean support pairs: " + ", ".join(f"{k} {v:.0f}" for k, v in n_support.items())
        + "; seconds: " + ", ".join(f"{k} {v:.1f}" for k, v in sw.times.items())
    )  # fmt: skip
    tables.append(sensitivity_table(sens))
    ok = True
    for s in sens:
        if s["curve_vs_exact_k_max_abs_diff"] > 1e-6:
            print("!!! the k='max' curve disagrees with the exact-k solves", file=sys.stderr)
            ok = False
    if args.plots is not None:
        args.plots.mkdir(parents=True, exist_ok=True)
        plot_robustness(agg, sigmas, args.plots / "robustness_wrong_vs_noise.png")
        for s in sens:
            plot_sensitivity(s, args.plots / f"sensitivity_sigma{s['sigma']:g}.png")
        print(f"plots in {args.plots}")
    for t in tables:
        harness.print_table(t)
    path = harness.write_results(SCRIPT, env, tables, out=args.out, quick=args.quick)
    print(f"\nresults: {path}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
