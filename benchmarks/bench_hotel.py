"""CMU Hotel: landmark matching across frame gaps, and Tomasi-Kanade factorization.

Run from the repository root::

    python benchmarks/bench_hotel.py             # every frame pair (f, f + gap), ~15 s
    python benchmarks/bench_hotel.py --quick     # every 5th first frame, ~5 s
    python benchmarks/bench_hotel.py --plots benchmarks/results

Data: ``$GLOBALMATCH_DATA/cmu_hotel`` or ``../shared/data/cmu_hotel`` (see its SOURCE.md): 101
frames ``images/hotel.seq{k}.png``, 480 x 512 gray; 30 hand-labelled landmarks per frame in
``labels/hotel{k+1}.txt`` (the label file ``j`` belongs to frame ``j - 1``), 1-based ``x y``
(1 is subtracted); row ``i`` is the same landmark in every frame; 60-bin shape-context
histograms ``shape_context/hotel{k+1:03d}.scf`` (one row per landmark).

**Matching.** For every gap ``g`` in 10, 20, ..., 90 and every first frame ``f = 0 .. 100 - g``
(``--quick``: ``f = 0, 5, 10, ...``), the 30 landmarks of frame ``f`` are matched to the 30 of
frame ``f + g``. The support is every pair (30 x 30); every method sees the same scores:

- ``global``: :func:`globalmatch.images.selection.select_matches` with ``k = 30`` (every row matched);
- ``greedy``: best-first greedy one-to-one matching (30 pairs) on the same scores;
- ``MNN+ratio``: mutual nearest neighbours on ``sqrt(2 - 2 NCC)``, ratio 0.8 (no ``F``);
- ``Torr``: greedy + LMedS on ``F`` (:func:`globalmatch.baselines.correlation.torr_matching`).

Scores: patch correlation (NCC of square patches normalised to zero mean and unit norm, size
7 -- the paper's -- and 21; the images are reflect-padded so that landmarks on the border keep
their patch); the proximity cost ``||p - q||^2`` (:func:`globalmatch.images.costs.squared_distance`);
the Euclidean distance of the shipped shape-context histograms
(:func:`globalmatch.images.costs.descriptor_distance`). **Accuracy** = the fraction of the 30
landmarks matched to the same row (an unmatched landmark counts as not correct); for the
methods that match fewer than 30, the precision is recorded too.

**Factorization.** ``W`` (2F x 30) from the labelled landmarks of 6-frame subsequences
(frames 0..5, frames 0, 10, .., 50, every window of 6 consecutive frames, every window of 6
frames 10 apart) and of all 101 frames; :func:`globalmatch.images.sequence.factorize`; residual RMS in
px (the RMS of ``W`` minus its rank-3 reconstruction).

**Pipeline.** :func:`globalmatch.images.sequence.match_sequence` on frames 0..5 with detected corners
(500 Shi-Tomasi corners per frame, 7x7 patches, pairs within 30 px, ``k="auto"`` with marginal
NCC > 0.8); the complete tracks give ``W``; :func:`globalmatch.images.sequence.reject_outlier_tracks`
(robust rank-3 rule, seed 0) removes outlier tracks; the inliers are factorized.

**Leordeanu cars** (``leordeanu_cars_motorbikes``, when present): see
:func:`leordeanu_experiment`.

Writes ``benchmarks/results/bench_hotel.json``.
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
    greedy_matching,
    mutual_nearest_neighbors,
    torr_matching,
)
from globalmatch.images.costs import descriptor_distance, patch_correlation, squared_distance
from globalmatch.images.features import extract_patches, to_gray
from globalmatch.images.selection import select_matches
from globalmatch.images.sequence import (
    factorize,
    match_sequence,
    reject_outlier_tracks,
    track_matrix,
)
from harness import Table, data_root

SCRIPT = "bench_hotel"

N_FRAMES = 101
N_LANDMARKS = 30
GAPS = tuple(range(10, 100, 10))
PATCHES = (7, 21)
RATIO = 0.8


def hotel_dir() -> Path:
    return data_root() / "cmu_hotel"


def load_image(k: int) -> np.ndarray:
    from skimage import io

    return to_gray(io.imread(hotel_dir() / "images" / f"hotel.seq{k}.png"))


def load_landmarks(k: int) -> np.ndarray:
    """The 30 landmarks of frame k as 0-based (x, y): file hotel{k+1}.txt holds 1-based ones."""
    return np.loadtxt(hotel_dir() / "labels" / f"hotel{k + 1}.txt", dtype=np.float64) - 1.0


def load_shape_context(k: int) -> np.ndarray:
    return np.loadtxt(hotel_dir() / "shape_context" / f"hotel{k + 1:03d}.scf", dtype=np.float64)


def landmark_patches(image: np.ndarray, points: np.ndarray, size: int) -> np.ndarray:
    """Patches of every point: the image is reflect-padded so border landmarks keep theirs."""
    h = size // 2
    padded = np.pad(image, h, mode="reflect")
    x, kept = extract_patches(padded, points + h, size)
    if len(kept) != len(points):
        raise RuntimeError(f"{len(points) - len(kept)} landmark patches are flat")
    return x


# --------------------------------------------------------------------------------------------
# matching


def method_names() -> list[str]:
    names = []
    for size in PATCHES:
        names += [f"NCC{size} global", f"NCC{size} greedy"]
    size = PATCHES[-1]
    names += [f"NCC{size} MNN+ratio", f"NCC{size} Torr"]
    names += ["proximity global", "proximity greedy", "shape ctx global", "shape ctx greedy"]
    return names


def match_pair(
    f: int, g: int, points, patches, descriptors
) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    n = N_LANDMARKS
    rows = np.repeat(np.arange(n, dtype=np.int64), n)
    cols = np.tile(np.arange(n, dtype=np.int64), n)
    out: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    for size in PATCHES:
        s = patch_correlation(patches[size][f], patches[size][g], rows, cols)
        opt = select_matches(s, rows, cols, (n, n), k=n)
        out[f"NCC{size} global"] = (opt.row_ind, opt.col_ind)
        gr = greedy_matching(s, rows, cols)
        out[f"NCC{size} greedy"] = (gr.row_ind, gr.col_ind)
        if size == PATCHES[-1]:
            dist = np.sqrt(np.maximum(2.0 - 2.0 * s, 0.0))
            mnn = mutual_nearest_neighbors(dist, rows, cols, ratio=RATIO)
            out[f"NCC{size} MNN+ratio"] = (mnn.row_ind, mnn.col_ind)
            torr = torr_matching(points[f], points[g], s, rows, cols)
            out[f"NCC{size} Torr"] = (torr.row_ind, torr.col_ind)
    for name, cost in (
        ("proximity", squared_distance(points[f], points[g], rows, cols)),
        ("shape ctx", descriptor_distance(descriptors[f], descriptors[g], rows, cols)),
    ):
        opt = select_matches(cost, rows, cols, (n, n), k=n, maximize=False)
        out[f"{name} global"] = (opt.row_ind, opt.col_ind)
        gr = greedy_matching(cost, rows, cols, maximize=False)
        out[f"{name} greedy"] = (gr.row_ind, gr.col_ind)
    return out


def matching_experiment(points, patches, descriptors, step: int) -> dict[str, Any]:
    names = method_names()
    per_gap: dict[str, Any] = {}
    for gap in GAPS:
        acc: dict[str, list[float]] = {m: [] for m in names}
        prec: dict[str, list[float]] = {m: [] for m in names}
        firsts = list(range(0, N_FRAMES - gap, step))
        for f in firsts:
            for m, (r, c) in match_pair(f, f + gap, points, patches, descriptors).items():
                correct = int(np.count_nonzero(r == c))
                acc[m].append(correct / N_LANDMARKS)
                prec[m].append(correct / r.size if r.size else float("nan"))
        per_gap[str(gap)] = {
            "n_pairs": len(firsts),
            "accuracy": {m: float(np.mean(v)) for m, v in acc.items()},
            "accuracy_min": {m: float(np.min(v)) for m, v in acc.items()},
            "precision": {m: float(np.nanmean(v)) for m, v in prec.items()},
        }
    return per_gap


# --------------------------------------------------------------------------------------------
# factorization


def factorization_experiment(points) -> dict[str, Any]:
    def residual(frames) -> tuple[float, bool]:
        W = np.vstack(
            [
                np.stack([points[k][:, 0] for k in frames]),
                np.stack([points[k][:, 1] for k in frames]),
            ]
        )
        fac = factorize(W)
        return fac.residual_rms, fac.metric_ok

    out: dict[str, Any] = {}
    for name, frames in (
        ("frames 0..5", list(range(6))),
        ("frames 0, 10, .., 50", list(range(0, 60, 10))),
        ("all 101 frames", list(range(N_FRAMES))),
    ):
        r, ok = residual(frames)
        out[name] = {"frames": frames, "residual_rms": r, "metric_ok": ok}
    for name, stride in (("windows of 6 consecutive", 1), ("windows of 6, 10 apart", 10)):
        starts = list(range(0, N_FRAMES - 5 * stride))
        res = [residual(list(range(s, s + 6 * stride, stride)))[0] for s in starts]
        out[name] = {
            "n_windows": len(starts),
            "residual_rms_mean": float(np.mean(res)),
            "residual_rms_median": float(np.median(res)),
            "residual_rms_max": float(np.max(res)),
            "worst_start": int(starts[int(np.argmax(res))]),
        }
    return out


def pipeline_experiment(images) -> dict[str, Any]:
    frames = images[:6]
    seq, t_match = harness.timed(
        lambda: match_sequence(
            frames, max_disparity=30.0, k="auto", min_correlation=0.8, n_points=500
        )
    )
    tracks = seq.tracks
    W = track_matrix(tracks, seq.points)
    keep, resid = reject_outlier_tracks(W, rng=0)
    fac_all = factorize(W)
    fac_in = factorize(W[:, keep])
    return {
        "frames": list(range(6)),
        "n_features": [len(p) for p in seq.points],
        "matches_per_pair": [int(s.k) for s in seq.matches],
        "n_tracks": tracks.n_tracks,
        "n_complete": int(np.count_nonzero(tracks.is_complete)),
        "n_outliers": int(np.count_nonzero(~keep)),
        "n_inliers": int(np.count_nonzero(keep)),
        "residual_rms_all": fac_all.residual_rms,
        "residual_rms_inliers": fac_in.residual_rms,
        "metric_ok_inliers": fac_in.metric_ok,
        "outlier_residual_min": float(resid[~keep].min()) if (~keep).any() else None,
        "inlier_residual_max": float(resid[keep].max()),
        "seconds": t_match,
    }


def leordeanu_experiment() -> dict[str, Any]:
    """Cars pairs of Leordeanu et al.: rows 0..nF-1 match in order, the rest are outliers.

    The 73 extra columns of the features are undocumented, so the cost is the correlation of
    21 x 21 patches cut from the images (reflect-padded) at the feature points; every pair is a
    candidate. Global with k = nF and k="auto" (marginal NCC > 0.8), greedy with k = nF, MNN +
    ratio 0.8. Precision = correct / matched, recall = correct / nF.
    """
    from scipy.io import loadmat

    root = data_root() / "leordeanu_cars_motorbikes"
    out: dict[str, Any] = {}
    for path in sorted(root.glob("*/pair_*.mat")):
        m = loadmat(path)
        nf = int(m["nF1"][0, 0])
        p1 = m["features1"][:, [1, 0]] - 1.0  # columns 1, 2 are 1-based y, x
        p2 = m["features2"][:, [1, 0]] - 1.0
        x1 = landmark_patches(to_gray(m["I1"]), p1, 21)
        x2 = landmark_patches(to_gray(m["I2"]), p2, 21)
        n1, n2 = len(p1), len(p2)
        rows = np.repeat(np.arange(n1, dtype=np.int64), n2)
        cols = np.tile(np.arange(n2, dtype=np.int64), n1)
        s = patch_correlation(x1, x2, rows, cols)
        res = {
            "global k=nF": select_matches(s, rows, cols, (n1, n2), k=nf),
            "global auto": select_matches(s, rows, cols, (n1, n2), k="auto", threshold=0.8),
            "greedy k=nF": greedy_matching(s, rows, cols, k=nf),
            "MNN+ratio": mutual_nearest_neighbors(
                np.sqrt(np.maximum(2.0 - 2.0 * s, 0.0)), rows, cols, ratio=RATIO
            ),
        }
        entry: dict[str, Any] = {"n1": n1, "n2": n2, "n_inliers": nf}
        for name, r in res.items():
            c = int(np.count_nonzero((r.row_ind == r.col_ind) & (r.row_ind < nf)))
            k = int(r.row_ind.size)
            entry[name] = {
                "matches": k,
                "correct": c,
                "precision": c / k if k else float("nan"),
                "recall": c / nf,
            }
        out[f"{path.parent.name}/{path.stem}"] = entry
    return out


# --------------------------------------------------------------------------------------------
# output


def accuracy_table(per_gap: dict[str, Any], names: list[str], title: str) -> Table:
    t = Table(title, ["gap", "pairs", *names])
    for gap in GAPS:
        row = per_gap[str(gap)]
        t.add(gap, row["n_pairs"], *(float(row["accuracy"][m]) for m in names))
    means = [float(np.mean([per_gap[str(g)]["accuracy"][m] for g in GAPS])) for m in names]
    t.add("mean", None, *means)
    return t


def plot_accuracy(per_gap: dict[str, Any], names: list[str], path: Path) -> None:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(7.5, 4.5), dpi=100)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    for m in names:
        y = [per_gap[str(g)]["accuracy"][m] for g in GAPS]
        style = "o-" if "global" in m else "s--"
        ax.plot(GAPS, y, style, ms=3, lw=1.2, label=m)
    ax.set_xlabel("frame gap")
    ax.set_ylabel("accuracy (fraction of the 30 landmarks)")
    ax.set_title("CMU Hotel, 30 labelled landmarks, every pair (f, f + gap)", fontsize=10)
    ax.set_ylim(0, 1.02)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    fig.savefig(str(path))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="every 5th first frame (< 15 s)")
    ap.add_argument("--out", type=Path, default=None, help="results file")
    ap.add_argument("--plots", type=Path, default=None, help="directory for the PNG figures")
    args = ap.parse_args(argv)
    if not hotel_dir().is_dir():
        print(f"data not found: {hotel_dir()}", file=sys.stderr)
        return 2
    step = 5 if args.quick else 1
    env = harness.env_info(peers.PACKAGES["hotel"])
    sw = harness.Stopwatch()
    with sw("load"):
        images = [load_image(k) for k in range(N_FRAMES)]
        points = [load_landmarks(k) for k in range(N_FRAMES)]
        descriptors = [load_shape_context(k) for k in range(N_FRAMES)]
        patches = {
            s: [landmark_patches(images[k], points[k], s) for k in range(N_FRAMES)] for s in PATCHES
        }
    names = method_names()
    with sw("matching"):
        per_gap = matching_experiment(points, patches, descriptors, step)
    fact = factorization_experiment(points)
    pipe = pipeline_experiment(images)
    leo = leordeanu_experiment() if (data_root() / "leordeanu_cars_motorbikes").is_dir() else {}
    corr = [m for m in names if m.startswith("NCC")]
    other = [m for m in names if not m.startswith("NCC")]
    sub = f"first frames every {step}" if step > 1 else "every pair (f, f + gap)"
    tables = [
        accuracy_table(
            per_gap, corr, f"Landmark accuracy per frame gap, patch correlation ({sub})"
        ),
        accuracy_table(
            per_gap, other, f"Landmark accuracy per frame gap, proximity and shape context ({sub})"
        ),
    ]
    size = PATCHES[-1]
    tables[0].notes.append(
        f"precision (correct / matched), mean over gaps: NCC{size} MNN+ratio "
        + f"{np.mean([per_gap[str(g)]['precision'][f'NCC{size} MNN+ratio'] for g in GAPS]):.3f}"
        + f", NCC{size} Torr "
        + f"{np.mean([per_gap[str(g)]['precision'][f'NCC{size} Torr'] for g in GAPS]):.3f}"
    )
    means = {m: np.mean([per_gap[str(g)]["accuracy"][m] for g in GAPS]) for m in names}
    for cost in ("NCC7", "NCC21"):
        ours = means.get(f"{cost} global")
        for m, v in means.items():
            if m.startswith(cost) and "global" not in m and ours is not None and v > ours:
                tables[0].notes.append(f"{m} is more accurate than {cost} global ({v:.3f})")
    ft = Table("Factorization of the labelled landmarks", ["case", "residual RMS px", "detail"])
    for name, v in fact.items():
        if "residual_rms" in v:
            ft.add(name, v["residual_rms"], f"metric_ok={v['metric_ok']}")
        else:
            ft.add(name, v["residual_rms_mean"],
                   f"mean; median {v['residual_rms_median']:.3f}, max {v['residual_rms_max']:.3f}"
                   f" (start {v['worst_start']}; {v['n_windows']} windows)")  # fmt: skip
    ft.notes.append(
        f"match_sequence on frames 0..5: features {pipe['n_features']}, matches "
        f"{pipe['matches_per_pair']}, {pipe['n_tracks']} tracks, {pipe['n_complete']} complete, "
        f"{pipe['n_outliers']} rejected as outliers; residual RMS {pipe['residual_rms_all']:.3f}"
        f" px (all complete), {pipe['residual_rms_inliers']:.3f} px (inliers); "
        f"{pipe['seconds']:.1f} s"
    )
    tables.append(ft)
    if leo:
        lt = Table(
            "Leordeanu cars and motorbikes (NCC of 21 x 21 patches, every pair a candidate): "
            "correct / matched (precision, recall)",
            ["pair", "features", "inliers", "global k=nF", "global auto", "greedy k=nF",
             "MNN+ratio"],
        )  # fmt: skip
        for pair, e in leo.items():
            cells = [
                f"{v['correct']}/{v['matches']} ({v['precision']:.2f}, {v['recall']:.2f})"
                for name, v in e.items()
                if isinstance(v, dict)
            ]
            lt.add(pair, f"{e['n1']} x {e['n2']}", e["n_inliers"], *cells)
        tables.append(lt)
    tables[0].notes.append("seconds: " + ", ".join(f"{k} {v:.1f}" for k, v in sw.times.items()))
    if args.plots is not None:
        args.plots.mkdir(parents=True, exist_ok=True)
        plot_accuracy(per_gap, names, args.plots / "hotel_accuracy_vs_gap.png")
        print(f"plots in {args.plots}")
    for t in tables:
        harness.print_table(t)
    path = harness.write_results(SCRIPT, env, tables, out=args.out, quick=args.quick)
    print(f"\nresults: {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
