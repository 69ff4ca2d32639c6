"""Calibrated trinocular matching on Oxford VGG "Merton College I" (paper Sec. 4.2).

Three real views with cameras and ground-truth tracks (643, 669 and 515 Harris corners; 241
tracks seen in all three views). For each setting (band half-width ``delta`` px, correlation
weight ``lambda``), every method sees the same costs
(:func:`globalmatch.images.three_view.trinocular_problem`: epipolar distance / delta +
lambda (1 - NCC of 11 x 11 patches) - 1 per pair, the pairs of P12, P23 and the implied P13):

- ``trinocular``: :func:`globalmatch.solve_trinocular` (Lagrangian bound + branch-and-bound),
  time to proven optimality;
- ``pairwise``: the same pair costs, views 1-2 and 2-3 matched separately (exact free
  assignments): epipolar matching without the third view;
- ``HiGHS MIP``: highspy on the option formulation (one 0-1 variable per view-2 point and
  choice of pair12-or-none x pair23-or-none; the three-index assignment model), same run;
- ``generic B&B``: :func:`globalmatch.solve_quadratic` on the equivalent two-block quadratic
  problem with ``structured=False`` (Gilmore-Lawler bounds; by default it would recognise the
  chained structure and call the trinocular solver), with a time limit (``--generic-limit``).

Correct-match rate = precision against the tracks (a returned pair is correct when a track
holds both points); recall = correct / ground-truth pairs. The trinocular time is the median
of ``--repeats`` solves after a warm-up (``harness.measure``); HiGHS runs once, in a child
process with a time-out. Writes ``benchmarks/results/bench_trinocular.json``. Usage::

    python benchmarks/bench_trinocular.py [--quick] [--generic-limit 30] [--out PATH]
        [--plot PNG]
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

import numpy as np

import globalmatch as gm
import harness
import peers
from globalmatch.images.three_view import pairwise_matches, trinocular_problem
from globalmatch.io import read_vgg_views
from harness import Table, data_root

SCRIPT = "bench_trinocular"


def conflicts(pairs: np.ndarray, truth: np.ndarray) -> np.ndarray:
    """Returned pairs that contradict a ground-truth pair (a point matched elsewhere)."""
    fwd = dict(truth.tolist())
    back = {j: i for i, j in truth.tolist()}
    return np.array(
        [fwd.get(i, j) != j or back.get(j, i) != i for i, j in pairs.tolist()], dtype=bool
    )


def scores(pairs: np.ndarray, truth: np.ndarray, views=None) -> dict[str, float]:
    """Precision, recall and conflicts; for triplets, ``views`` = the ground-truth pairs of
    views (1, 2), (2, 3), (1, 3), and a triplet conflicts when one of its pairs does."""
    t = set(map(tuple, truth.tolist()))
    ok = sum(tuple(x) in t for x in pairs.tolist())
    if views is None:
        bad = conflicts(pairs, truth)
    else:
        bad = np.zeros(len(pairs), dtype=bool)
        for (u, v), g in zip(((0, 1), (1, 2), (0, 2)), views):
            bad |= conflicts(pairs[:, [u, v]], g)
    return {
        "n": len(pairs),
        "correct": ok,
        "conflicts": int(bad.sum()),
        "precision": ok / max(1, len(pairs)),
        "recall": ok / max(1, len(t)),
    }


def run_setting(mv, images, delta: float, lam: float, args) -> dict[str, Any]:
    p, build = harness.timed(
        lambda: trinocular_problem(
            mv.points, cameras=mv.cameras, images=images, max_distance=delta, weight=lam
        )
    )
    # A warm-up, then the median of the repeats (long solves: as many as fit in 20 s).
    m = harness.measure(
        lambda: gm.solve_trinocular(p, time_limit=args.time_limit), args.repeats, max_total_s=20
    )
    res = m.value
    g12, g23, g13 = mv.true_pairs(0, 1), mv.true_pairs(1, 2), mv.true_pairs(0, 2)
    tracks3 = mv.tracks[(mv.tracks >= 0).all(1)]
    p12, p23 = pairwise_matches(p)
    rec: dict[str, Any] = {
        "delta": delta,
        "lambda": lam,
        "candidates": [len(p.cost12), len(p.cost23)],
        "chains": len(p.triplet_cost),
        "build_s": build,
        "trinocular": {
            "status": res.status,
            "seconds": m.median_s,
            "min_s": m.min_s,
            "max_s": m.max_s,
            "runs": m.n_runs,
            "nodes": res.nodes,
            "objective": res.objective,
            "lower_bound": res.lower_bound,
            "root_bound": res.root_bound,
            "gap": res.gap,
            "p12": scores(res.pairs12, g12),
            "p23": scores(res.pairs23, g23),
            "p13": scores(res.triplets[:, [0, 2]], g13),
            "triplets": scores(res.triplets, tracks3, views=(g12, g23, g13)),
        },
        "pairwise": {"p12": scores(p12, g12), "p23": scores(p23, g23)},
    }
    if args.highs:
        h = harness.run_in_child(
            peers.highs_trinocular, p, args.highs_limit, timeout=args.highs_limit + 60
        )
        rec["highs"] = h.value if h.ok else {"status": h.status, "time": None}
    if lam == args.generic_lambda and delta == args.generic_delta and args.generic_limit > 0:
        g = gm.solve_quadratic(p.to_quadratic(), time_limit=args.generic_limit, structured=False)
        rec["generic"] = {
            "status": g.status,
            "seconds": g.time,
            "objective": g.objective,
            "lower_bound": g.lower_bound,
            "gap": g.gap,
            "nodes": g.nodes,
        }
    tr = rec["trinocular"]
    print(
        f"== delta {delta} lambda {lam}: {tr['status']} in {tr['seconds'] * 1e3:.1f} ms "
        f"({tr['nodes']} nodes); P12 {tr['p12']['precision']:.3f} vs pairwise "
        f"{rec['pairwise']['p12']['precision']:.3f}; P23 {tr['p23']['precision']:.3f} vs "
        f"{rec['pairwise']['p23']['precision']:.3f}; triplets {tr['triplets']['correct']}/241"
        + (f"; HiGHS {rec['highs']['time']} s" if "highs" in rec else ""),
        flush=True,
    )
    return rec


def table(rows) -> Table:
    t = Table(
        "Merton College I, three views: trinocular against pairwise matching and HiGHS",
        ["delta px", "lambda", "candidates 12 / 23 (chains)", "trinocular status",
         "trinocular median s", "min-max s", "nodes",
         "P12 precision (recall): trinocular / pairwise",
         "P23 precision (recall): trinocular / pairwise", "P13 precision (recall)",
         "triplets: in tracks / contradicting a track / found (241 tracks)",
         "HiGHS MIP s (status)", "HiGHS / trinocular time"],
    )  # fmt: skip

    def pr(s):
        return f"{s['precision']:.3f} ({s['recall']:.3f})"

    for r in rows:
        tr, pw = r["trinocular"], r["pairwise"]
        h = r.get("highs")
        hs = f"{h['time']:.2f} ({h['status']})" if h and h.get("time") else None
        if h and not h.get("time"):
            hs = str(h["status"])
        ratio = harness.ratio(h.get("time") if h else None, tr["seconds"])
        t.add(r["delta"], r["lambda"], f"{r['candidates'][0]} / {r['candidates'][1]} "
              f"({r['chains']})", tr["status"], tr["seconds"],
              f"{harness.fmt(tr['min_s'])}-{harness.fmt(tr['max_s'])}", tr["nodes"],
              f"{pr(tr['p12'])} / {pr(pw['p12'])}", f"{pr(tr['p23'])} / {pr(pw['p23'])}",
              pr(tr["p13"]), f"{tr['triplets']['correct']} / {tr['triplets']['conflicts']} / "
              f"{tr['triplets']['n']}", hs, ratio)  # fmt: skip
        if ratio is not None and ratio < 1:
            t.notes.append(
                f"delta {r['delta']:g}, lambda {r['lambda']:g}: HiGHS is faster than the "
                f"trinocular solver ({1 / ratio:.1f}x its time)"
            )
        if tr["p12"]["precision"] < pw["p12"]["precision"]:
            t.notes.append(
                f"delta {r['delta']:g}, lambda {r['lambda']:g}: P12 precision below pairwise"
            )
    for r in rows:
        if "generic" in r:
            g = r["generic"]
            t.notes.append(
                f"generic quadratic B&B (delta {r['delta']:g}, lambda {r['lambda']:g}, "
                f"structured=False): {g['status']} after {g['seconds']:.1f} s, objective "
                f"{g['objective']:.4f}, lower bound {g['lower_bound']:.4f} (gap {g['gap']:.2%}); "
                f"trinocular optimum {r['trinocular']['objective']:.4f}"
            )
    return t


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="default setting only, no repeats")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--time-limit", type=float, default=60.0, help="s per trinocular solve")
    ap.add_argument("--no-highs", dest="highs", action="store_false")
    ap.add_argument("--highs-limit", type=float, default=120.0)
    ap.add_argument("--generic-limit", type=float, default=30.0, help="s; 0 to skip")
    ap.add_argument("--generic-delta", type=float, default=1.0)
    ap.add_argument("--generic-lambda", type=float, default=1.0)
    ap.add_argument("--out", type=Path, default=None, help="results file")
    ap.add_argument("--plot", default="", help="PNG of the default setting's triplets")
    args = ap.parse_args(argv)
    import imageio.v3 as iio

    mv = read_vgg_views(data_root() / "vgg_merton_college1")
    images = [iio.imread(p) for p in mv.images]
    settings = [(1.0, 1.0)] if args.quick else [
        (1.0, 1.0), (2.0, 1.0), (3.0, 1.0), (1.0, 0.0), (2.0, 0.0), (3.0, 0.0), (5.0, 0.0),
    ]  # fmt: skip
    if args.quick:
        args.repeats = 1
    env = harness.env_info(peers.PACKAGES["trinocular"])
    rows = [run_setting(mv, images, d, lam, args) for d, lam in settings]
    result = table(rows)
    harness.print_table(result)
    path = harness.write_results(SCRIPT, env, [result], out=args.out, quick=args.quick)
    print(f"\nresults: {path}")
    if args.plot:
        from globalmatch.plotting import plot_trinocular
        from globalmatch.solvers.trinocular import solve_trinocular

        p = trinocular_problem(mv.points, cameras=mv.cameras, images=images)
        res = solve_trinocular(p)
        tracks3 = set(map(tuple, mv.tracks[(mv.tracks >= 0).all(1)].tolist()))
        ok = np.array([tuple(t) in tracks3 for t in res.triplets.tolist()], dtype=bool)
        plot_trinocular(
            images,
            mv.points,
            res.triplets,
            correct=ok,
            title=f"Merton College I: {ok.sum()} of {len(ok)} triplets in the ground-truth "
            f"tracks (green), optimal in {res.time * 1e3:.0f} ms",
            path=args.plot,
        )
        print(f"picture: {args.plot}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
