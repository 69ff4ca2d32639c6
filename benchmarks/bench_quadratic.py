"""Quadratic matching benchmark: globalmatch's exact and heuristic solvers against peers.

Two parts, every peer in the same run (SCIP in a child process with a time-out):

- ``qaplib``: the staged QAPLIB instances (``qaplib_small``, proven optima). globalmatch
  branch-and-bound (time to proven optimality, or the gap at the time limit), extreme-point
  ranking (shorter limit), the Frank-Wolfe heuristic; scipy ``quadratic_assignment`` FAQ (one
  run, and the best of as many randomised restarts as fit in the heuristic's time) and 2-opt;
  SCIP (pyscipopt) on the RLT-1 linearisation (Adams-Johnson) with the same time limit.
- ``hotel``: CMU hotel landmarks, frames ``f`` and ``f + gap``; the quadratic term is the
  squared difference of the pairwise landmark distances; accuracy against the identity ground
  truth, proven optimality, against FAQ and pygmtools RRWM / IPFP.

Usage::

    python benchmarks/bench_quadratic.py --quick          # < 1 minute
    python benchmarks/bench_quadratic.py                  # full: about 25 minutes on 2 cores
    python benchmarks/bench_quadratic.py --part hotel --table hotel.md
    python benchmarks/bench_quadratic.py --part qaplib --extra-dir DIR   # more instances

The exact solvers run once per instance with their time limit; the heuristics are the median
of ``--repeats`` runs after a warm-up. Writes ``benchmarks/results/bench_quadratic.json``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

import numpy as np
import scipy.sparse as sp
from scipy.optimize import quadratic_assignment

import globalmatch as gm
import harness
import peers
from globalmatch.io import qaplib as io_qaplib
from harness import Table, data_root

SCRIPT = "bench_quadratic"


def timed(fn, repeats: int = 1) -> tuple[Any, float, float, float]:
    """``fn`` ``repeats`` times after a warm-up; (last result, median, min, max) seconds."""
    m = harness.measure(fn, repeats)
    return m.value, m.median_s, m.min_s, m.max_s


once = harness.timed


def qaplib_rows(args) -> list[dict[str, Any]]:
    roots = [data_root() / "qaplib_small"]
    if args.extra_dir:
        roots.append(Path(args.extra_dir))
    insts = []
    seen = set()
    for root in roots:
        for name in sorted(p.stem for p in (root / "qapdata").glob("*.dat")):
            if name in seen:
                continue
            seen.add(name)
            inst = io_qaplib.read_instance(
                root / "qapdata" / f"{name}.dat", root / "qapsoln" / f"{name}.sln"
            )
            insts.append(inst)
    insts.sort(key=lambda i: (i.n, i.name))
    if args.quick:
        insts = [i for i in insts if i.n <= 14][:4]
    if args.only:
        insts = [i for i in insts if i.name in args.only.split(",")]
    return [qaplib_instance(inst, args) for inst in insts]


def qaplib_instance(inst, args) -> dict[str, Any]:
    """Every solver on one QAPLIB instance."""
    limit = args.time_limit if inst.n <= 15 else args.large_time_limit
    p = inst.problem()  # built outside the timed region
    opt = inst.optimum
    print(f"== {inst.name} (n={inst.n}, optimum {opt:g}, limit {limit:g} s)", flush=True)
    rec: dict[str, Any] = {"instance": inst.name, "n": inst.n, "optimum": opt}

    res, t = once(lambda: gm.solve_quadratic(p, method="bnb", time_limit=limit))
    rec["bnb"] = {
        "status": res.status,
        "objective": res.objective,
        "lower_bound": res.lower_bound,
        "gap": res.gap,
        "seconds": t,
        "nodes": res.nodes,
        "root_bound": res.root_bound,
        "solved_by": res.solved_by,
    }
    print(
        f"   bnb      {res.status:<10} obj {res.objective:g} lb {res.lower_bound:g} "
        f"{t:.2f} s nodes {res.nodes} ({res.nodes / max(t, 1e-9):.0f}/s, {res.solved_by})",
        flush=True,
    )

    rl = min(limit, args.ranking_limit)
    res, t = once(lambda: gm.solve_quadratic(p, method="ranking", time_limit=rl))
    rec["ranking"] = {
        "status": res.status,
        "objective": res.objective,
        "lower_bound": res.lower_bound,
        "gap": res.gap,
        "seconds": t,
        "vertices": res.nit,
        "limit": rl,
    }
    print(
        f"   ranking  {res.status:<10} obj {res.objective:g} lb {res.lower_bound:g} "
        f"{t:.2f} s vertices {res.nit}",
        flush=True,
    )

    res, med, lo, hi = timed(lambda: gm.solve_quadratic(p, method="frank_wolfe"), args.repeats)
    rec["frank_wolfe"] = {"objective": res.objective, "seconds": med, "min_s": lo, "max_s": hi}
    fw_time = med

    res, med, lo, hi = timed(
        lambda: quadratic_assignment(inst.A, inst.B, method="faq"), args.repeats
    )
    rec["faq"] = {"objective": float(res.fun), "seconds": med, "min_s": lo, "max_s": hi}

    # FAQ restarted from random doubly stochastic points, as many as fit in FW's time.
    rng = np.random.default_rng(0)
    best = np.inf
    sw = harness.Stopwatch()
    runs = 0
    while runs == 0 or sw.total() < fw_time:
        r = quadratic_assignment(
            inst.A, inst.B, method="faq", options={"P0": "randomized", "rng": rng}
        )
        best = min(best, float(r.fun))
        runs += 1
    rec["faq_restarts"] = {"objective": best, "seconds": sw.total(), "runs": runs}

    res, med, lo, hi = timed(
        lambda: quadratic_assignment(
            inst.A, inst.B, method="2opt", options={"rng": np.random.default_rng(0)}
        ),
        args.repeats,
    )
    rec["2opt"] = {"objective": float(res.fun), "seconds": med, "min_s": lo, "max_s": hi}
    print(
        f"   fw {rec['frank_wolfe']['objective']:g} ({fw_time:.3f} s)  faq "
        f"{rec['faq']['objective']:g}  faq x{runs} {best:g}  2opt "
        f"{rec['2opt']['objective']:g}",
        flush=True,
    )

    if args.scip and inst.n <= args.scip_max_n:
        done = harness.run_in_child(peers.scip_rlt1, inst.A, inst.B, limit, timeout=3 * limit + 60)
        if done.ok:
            rec["scip"] = done.value
            s = rec["scip"]
            print(
                f"   scip     {s['status']:<10} obj {s['objective']:g} lb "
                f"{s['lower_bound']:g} {s['seconds']:.2f} s",
                flush=True,
            )
        else:
            rec["scip"] = {"status": f"{done.status}: {done.reason}"}
    else:
        rec["scip"] = {"status": f"skipped: n > {args.scip_max_n} (RLT-1 has n^4/2 variables)"}
    return rec


def qaplib_table(rows) -> Table:
    t = Table(
        "QAPLIB: exact solvers to proven optimality (or the gap at the time limit), "
        "heuristics' values",
        ["instance", "n", "optimum", "bnb status", "bnb s", "bnb lower bound (gap)",
         "ranking (limit)", "FW value", "FW s", "FAQ value", "FAQ s",
         "FAQ restarts in FW time", "2-opt value", "2-opt s", "SCIP RLT-1"],
    )  # fmt: skip
    for r in rows:
        b, k, f = r["bnb"], r["ranking"], r["frank_wolfe"]
        gap = "" if b["status"] == "optimal" else f" ({b['gap']:.1%})"
        ok = "" if b["objective"] == r["optimum"] else f", found {b['objective']:g}"
        rank = (
            f"optimal {k['seconds']:.2f} s"
            if k["status"] == "optimal"
            else f"{k['status']} {k['limit']:g} s, gap {k['gap']:.1%}"
        )
        s = r["scip"]
        if "objective" in s:
            if s["status"] == "optimal":
                scip = f"optimal {s['seconds']:.1f} s"
                if b["status"] == "optimal" and s["seconds"] < b["seconds"]:
                    t.notes.append(
                        f"{r['instance']}: SCIP proves the optimum faster than bnb "
                        f"({s['seconds']:.2f} s against {b['seconds']:.2f} s)"
                    )
            else:
                g = (s["objective"] - s["lower_bound"]) / max(1.0, abs(s["objective"]))
                scip = f"{s['status']}, obj {s['objective']:g}, gap {g:.1%}"
        else:
            scip = s["status"]
        if b["status"] != "optimal":
            t.notes.append(
                f"{r['instance']}: bnb not proven optimal within {b['seconds']:.0f} s "
                f"(gap {b['gap']:.1%})"
            )
        for key, name in (("faq", "FAQ"), ("faq_restarts", "FAQ restarts"), ("2opt", "2-opt")):
            if r[key]["objective"] < f["objective"]:
                t.notes.append(f"{r['instance']}: {name} finds a better value than Frank-Wolfe")
        t.add(r["instance"], r["n"], r["optimum"], f"{b['status']}{ok}", b["seconds"],
              f"{b['lower_bound']:g}{gap}", rank, f["objective"], f["seconds"],
              r["faq"]["objective"], r["faq"]["seconds"],
              f"{r['faq_restarts']['objective']:g} (x{r['faq_restarts']['runs']})",
              r["2opt"]["objective"], r["2opt"]["seconds"], scip)  # fmt: skip
    if rows:

        def excess(key):
            return 100 * np.mean(
                [(r[key]["objective"] - r["optimum"]) / max(1.0, abs(r["optimum"])) for r in rows]
            )

        t.notes.append(
            f"Mean excess over the optimum: Frank-Wolfe {excess('frank_wolfe'):.2f} %, FAQ "
            f"{excess('faq'):.2f} %, FAQ restarts {excess('faq_restarts'):.2f} %, 2-opt "
            f"{excess('2opt'):.2f} %; mean time FW "
            f"{np.mean([r['frank_wolfe']['seconds'] for r in rows]):.3f} s, FAQ "
            f"{np.mean([r['faq']['seconds'] for r in rows]):.3f} s."
        )
    return t


# --------------------------------------------------------------------------------------------
# CMU hotel


def hotel_points(frame: int) -> np.ndarray:
    path = data_root() / "cmu_hotel" / "labels" / f"hotel{frame + 1}.txt"
    return np.loadtxt(path) - 1.0  # 1-based pixels -> 0-based


def hotel_q(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Q_{(i,k),(j,l)} = (|a_i - a_j| - |b_k - b_l|)^2 for i != j, k != l (dense n^2 x n^2)."""
    n = len(a)
    d1 = np.linalg.norm(a[:, None] - a[None], axis=2)
    d2 = np.linalg.norm(b[:, None] - b[None], axis=2)
    q4 = (d1[:, None, :, None] - d2[None, :, None, :]) ** 2
    eye = np.eye(n, dtype=bool)
    q4[eye[:, None, :, None] | eye[None, :, None, :]] = 0.0
    return q4.reshape(n * n, n * n)


def hotel_pair(f: int, gap: int, args, pygm) -> dict[str, Any]:
    """Every solver on the hotel frames f and f + gap."""
    a, b = hotel_points(f), hotel_points(f + gap)
    n = len(a)
    q = hotel_q(a, b)
    p = gm.QuadraticProblem([gm.Block.full(n, n, constraint="rows")], sp.coo_array(q))
    truth = np.arange(n)
    rec: dict[str, Any] = {"frames": (f, f + gap), "gap": gap}
    res, t = once(lambda: gm.solve_quadratic(p, time_limit=args.hotel_limit))
    rec["bnb"] = {
        "status": res.status,
        "objective": res.objective,
        "lower_bound": res.lower_bound,
        "gap": res.gap,
        "seconds": t,
        "nodes": res.nodes,
        "accuracy": float(np.mean(res.blocks[0][:, 1] == truth)),
    }

    def value(perm):
        return p.value(p.indicator([np.column_stack([truth, perm])]))

    rec["truth_objective"] = value(truth)
    res, med, _, _ = timed(lambda: gm.solve_quadratic(p, method="frank_wolfe"), 3)
    rec["frank_wolfe"] = {
        "objective": res.objective,
        "seconds": med,
        "accuracy": float(np.mean(res.blocks[0][:, 1] == truth)),
    }
    # FAQ on the same objective: min trace(A P B^T P^T) does not express (d1 - d2)^2
    # directly, but expanding it, the cross term -2 sum d1_ij d2_kl is the only part
    # that depends on the permutation: FAQ minimises -sum d1 d2 (A = -d1, B = d2).
    d1 = np.linalg.norm(a[:, None] - a[None], axis=2)
    d2 = np.linalg.norm(b[:, None] - b[None], axis=2)
    r, med, _, _ = timed(lambda: quadratic_assignment(-d1, d2, method="faq"), 3)
    rec["faq"] = {
        "objective": value(r.col_ind),
        "seconds": med,
        "accuracy": float(np.mean(r.col_ind == truth)),
    }
    if pygm is not None:
        # pygmtools maximises vec(X)^T K vec(X), vec column-wise: K = max(Q) - Q on the
        # compatible pairs is the same problem.
        k4 = q.reshape(n, n, n, n)  # (i, k, j, l)
        eye = np.eye(n, dtype=bool)
        compatible = ~(eye[:, None, :, None] | eye[None, :, None, :])
        kk = np.where(compatible, k4.max() - k4, 0.0)
        kk = kk.transpose(1, 0, 3, 2).reshape(n * n, n * n)  # -> (k, i, l, j)
        for name, solver in (("rrwm", pygm.rrwm), ("ipfp", pygm.ipfp)):

            def run(solver=solver):
                x = solver(kk, n, n)
                return pygm.hungarian(x)

            x, med, _, _ = timed(run, 3)
            perm = np.argmax(x, axis=1)
            rec[name] = {
                "objective": value(perm),
                "seconds": med,
                "accuracy": float(np.mean(perm == truth)),
            }
    print(
        f"== hotel {f}-{f + gap}: bnb {rec['bnb']['status']} {rec['bnb']['seconds']:.2f} s "
        f"acc {rec['bnb']['accuracy']:.2f} gap {rec['bnb']['gap']:.2%}; faq acc "
        f"{rec['faq']['accuracy']:.2f}",
        flush=True,
    )
    return rec


def hotel_rows(args) -> list[dict[str, Any]]:
    gaps = [10, 50] if args.quick else list(range(10, 100, 10))
    starts = [0] if args.quick else list(range(0, 101, 10))[: args.hotel_pairs]
    try:
        import pygmtools as pygm

        pygm.set_backend("numpy")
    except ImportError:
        pygm = None
    rows = []
    for gap in gaps:
        for f in starts:
            if f + gap > 100:
                continue
            rows.append(hotel_pair(f, gap, args, pygm))
    return rows


def hotel_table(rows) -> Table:
    names = [k for k in ("frank_wolfe", "faq", "rrwm", "ipfp") if rows and k in rows[0]]
    t = Table(
        "CMU hotel landmarks: the quadratic distance-preservation problem, by frame gap",
        ["frame gap", "pairs", "bnb optimal", "bnb median s", "bnb max s", "bnb accuracy",
         "mean gap", *(f"{k} accuracy (obj. excess)" for k in names)],
    )  # fmt: skip
    for gap in sorted({r["gap"] for r in rows}):
        rs = [r for r in rows if r["gap"] == gap]
        opt = sum(r["bnb"]["status"] == "optimal" for r in rs)
        ts = [r["bnb"]["seconds"] for r in rs]
        cells = []
        bnb_acc = float(np.mean([r["bnb"]["accuracy"] for r in rs]))
        for k in names:
            acc = np.mean([r[k]["accuracy"] for r in rs])
            exc = np.mean(
                [
                    (r[k]["objective"] - r["bnb"]["objective"]) / abs(r["bnb"]["objective"])
                    for r in rs
                ]
            )
            cells.append(f"{acc:.3f} ({exc:+.1%})")
            if acc > bnb_acc:
                t.notes.append(f"gap {gap}: {k} is more accurate than bnb ({acc:.3f})")
        t.add(gap, len(rs), f"{opt}/{len(rs)}", float(np.median(ts)), float(max(ts)), bnb_acc,
              f"{np.mean([r['bnb']['gap'] for r in rs]):.2%}", *cells)  # fmt: skip
    return t


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="small subset, short limits (< 1 min)")
    ap.add_argument("--part", choices=("qaplib", "hotel", "all"), default="all")
    ap.add_argument("--only", default="", help="comma-separated QAPLIB instance names")
    ap.add_argument(
        "--extra-dir",
        default="",
        help="more QAPLIB instances (qapdata/*.dat with qapsoln/*.sln), e.g. held-out ones",
    )
    ap.add_argument("--time-limit", type=float, default=60.0, help="s, instances with n <= 15")
    ap.add_argument("--large-time-limit", type=float, default=30.0, help="s, instances n > 15")
    ap.add_argument("--ranking-limit", type=float, default=5.0)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--no-scip", dest="scip", action="store_false")
    ap.add_argument("--scip-max-n", type=int, default=15)
    ap.add_argument("--hotel-limit", type=float, default=10.0)
    ap.add_argument("--hotel-pairs", type=int, default=3, help="frame pairs per gap")
    ap.add_argument("--out", type=Path, default=None, help="results file")
    args = ap.parse_args(argv)
    if args.quick:
        args.time_limit = args.large_time_limit = 5.0
        args.ranking_limit = 2.0
        args.repeats = 3
        args.hotel_limit = 5.0
        args.scip_max_n = 12
    env = harness.env_info(peers.PACKAGES["quadratic"])
    tables = []
    if args.part in ("qaplib", "all"):
        tables.append(qaplib_table(qaplib_rows(args)))
        if args.quick or args.only:
            tables[-1].title += f" (subset: {args.only or 'n <= 14, four instances'})"
        if args.time_limit != 60.0 or args.large_time_limit != 30.0:
            tables[-1].notes.append(
                f"time limits {args.time_limit:g} s (n <= 15) and {args.large_time_limit:g} s"
            )
    if args.part in ("hotel", "all"):
        tables.append(hotel_table(hotel_rows(args)))
    for t in tables:
        harness.print_table(t)
    path = harness.write_results(
        SCRIPT, env, tables, out=args.out, quick=args.quick, merge=args.part != "all"
    )
    print(f"\nresults: {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
