"""Quadratic matching benchmark: globalmatch's exact and heuristic solvers against peers.

Two parts, every peer in the same run and process:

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
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import scipy
import scipy.sparse as sp
from scipy.optimize import quadratic_assignment

import globalmatch as gm
from globalmatch.io import qaplib as io_qaplib

HERE = Path(__file__).resolve().parent


def data_root() -> Path:
    env = os.environ.get("GLOBALMATCH_DATA")
    if env:
        return Path(env)
    return HERE.parents[1] / "shared" / "data"


def timed(fn, repeats: int = 1) -> tuple[Any, float, float, float]:
    """Runs ``fn`` ``repeats`` times after a warm-up; (last result, median, min, max) seconds."""
    out = fn()
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return out, float(np.median(times)), float(min(times)), float(max(times))


def once(fn) -> tuple[Any, float]:
    t0 = time.perf_counter()
    out = fn()
    return out, time.perf_counter() - t0


# --------------------------------------------------------------------------------------------
# QAPLIB peers


def scip_rlt1(a: np.ndarray, b: np.ndarray, time_limit: float) -> dict[str, Any]:
    """SCIP on the RLT-1 linearisation: y_{ik,jl} = x_ik x_jl for i < j, k != l, with
    sum_l y = x_ik and sum_j y = x_ik (Adams & Johnson 1994)."""
    from pyscipopt import Model, quicksum

    n = a.shape[0]
    t0 = time.perf_counter()
    m = Model()
    m.hideOutput()
    m.setParam("limits/time", time_limit)
    m.setParam("parallel/maxnthreads", 1)
    x = {(i, k): m.addVar(vtype="B") for i in range(n) for k in range(n)}
    y = {}
    obj = []
    for i in range(n):
        for j in range(i + 1, n):
            for k in range(n):
                for ll in range(n):
                    if k == ll:
                        continue
                    v = m.addVar(lb=0.0, ub=1.0)
                    y[i, k, j, ll] = v
                    w = a[i, j] * b[k, ll] + a[j, i] * b[ll, k]
                    if w:
                        obj.append(w * v)

    def yy(i, k, j, ll):
        return y[i, k, j, ll] if i < j else y[j, ll, i, k]

    for i in range(n):
        m.addCons(quicksum(x[i, k] for k in range(n)) == 1)
        m.addCons(quicksum(x[k, i] for k in range(n)) == 1)
    for i in range(n):
        for k in range(n):
            for j in range(n):
                if j != i:
                    m.addCons(quicksum(yy(i, k, j, ll) for ll in range(n) if ll != k) == x[i, k])
            for ll in range(n):
                if ll != k:
                    m.addCons(quicksum(yy(i, k, j, ll) for j in range(n) if j != i) == x[i, k])
    lin = [a[i, i] * b[k, k] * x[i, k] for i in range(n) for k in range(n) if a[i, i] * b[k, k]]
    m.setObjective(quicksum(obj) + quicksum(lin), "minimize")
    build = time.perf_counter() - t0
    m.optimize()
    status = m.getStatus()
    best = m.getObjVal() if m.getNSols() else float("nan")
    return {
        "status": status,
        "objective": best,
        "lower_bound": m.getDualbound(),
        "seconds": m.getSolvingTime(),
        "build_s": build,
        "nodes": m.getNNodes(),
    }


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
        "nodes": res.nodes,
        "limit": rl,
    }
    print(
        f"   ranking  {res.status:<10} obj {res.objective:g} lb {res.lower_bound:g} "
        f"{t:.2f} s vertices {res.nodes}",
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
    t0 = time.perf_counter()
    runs = 0
    while runs == 0 or time.perf_counter() - t0 < fw_time:
        r = quadratic_assignment(
            inst.A, inst.B, method="faq", options={"P0": "randomized", "rng": rng}
        )
        best = min(best, float(r.fun))
        runs += 1
    rec["faq_restarts"] = {
        "objective": best,
        "seconds": time.perf_counter() - t0,
        "runs": runs,
    }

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
        try:
            rec["scip"] = scip_rlt1(inst.A, inst.B, limit)
            s = rec["scip"]
            print(
                f"   scip     {s['status']:<10} obj {s['objective']:g} lb "
                f"{s['lower_bound']:g} {s['seconds']:.2f} s",
                flush=True,
            )
        except ImportError:
            rec["scip"] = {"status": "skipped: pyscipopt not installed"}
    else:
        rec["scip"] = {"status": f"skipped: n > {args.scip_max_n} (RLT-1 has n^4/2 variables)"}
    return rec


def qaplib_table(rows) -> str:
    lines = [
        "| instance | n | optimum | bnb status | bnb s | bnb lower bound (gap) | ranking (limit) | "
        "FW value (s) | FAQ value (s) | FAQ restarts in FW time | 2-opt value (s) | SCIP RLT-1 |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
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
            else:
                g = (s["objective"] - s["lower_bound"]) / max(1.0, abs(s["objective"]))
                scip = f"{s['status']}, obj {s['objective']:g}, gap {g:.1%}"
        else:
            scip = s["status"]
        lines.append(
            f"| {r['instance']} | {r['n']} | {r['optimum']:g} | {b['status']}{ok} | "
            f"{b['seconds']:.2f} | {b['lower_bound']:g}{gap} | {rank} | "
            f"{f['objective']:g} ({f['seconds']:.3f}) | {r['faq']['objective']:g} "
            f"({r['faq']['seconds']:.3f}) | {r['faq_restarts']['objective']:g} "
            f"(x{r['faq_restarts']['runs']}) | {r['2opt']['objective']:g} "
            f"({r['2opt']['seconds']:.3f}) | {scip} |"
        )
    # Heuristic quality relative to the optimum, averaged.
    if rows:

        def excess(key):
            return 100 * np.mean(
                [(r[key]["objective"] - r["optimum"]) / max(1.0, abs(r["optimum"])) for r in rows]
            )

        lines.append("")
        lines.append(
            f"Mean excess over the optimum: Frank-Wolfe {excess('frank_wolfe'):.2f} %, FAQ "
            f"{excess('faq'):.2f} %, FAQ restarts {excess('faq_restarts'):.2f} %, 2-opt "
            f"{excess('2opt'):.2f} %; mean time FW "
            f"{np.mean([r['frank_wolfe']['seconds'] for r in rows]):.3f} s, FAQ "
            f"{np.mean([r['faq']['seconds'] for r in rows]):.3f} s."
        )
    return "\n".join(lines)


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
        "accuracy": float(np.mean(res.pairs[0][:, 1] == truth)),
    }

    def value(perm):
        return p.value(p.indicator([np.column_stack([truth, perm])]))

    rec["truth_objective"] = value(truth)
    res, med, _, _ = timed(lambda: gm.solve_quadratic(p, method="frank_wolfe"), 3)
    rec["frank_wolfe"] = {
        "objective": res.objective,
        "seconds": med,
        "accuracy": float(np.mean(res.pairs[0][:, 1] == truth)),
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


def hotel_table(rows) -> str:
    peers = [k for k in ("frank_wolfe", "faq", "rrwm", "ipfp") if rows and k in rows[0]]
    head = "| frame gap | pairs | bnb optimal | bnb median s (max) | bnb accuracy | mean gap | "
    head += " | ".join(f"{k} accuracy (obj. excess)" for k in peers) + " |"
    lines = [head, "|" + "---|" * (6 + len(peers))]
    for gap in sorted({r["gap"] for r in rows}):
        rs = [r for r in rows if r["gap"] == gap]
        opt = sum(r["bnb"]["status"] == "optimal" for r in rs)
        ts = [r["bnb"]["seconds"] for r in rs]
        cells = []
        for k in peers:
            acc = np.mean([r[k]["accuracy"] for r in rs])
            exc = np.mean(
                [
                    (r[k]["objective"] - r["bnb"]["objective"]) / abs(r["bnb"]["objective"])
                    for r in rs
                ]
            )
            cells.append(f"{acc:.3f} ({exc:+.1%})")
        lines.append(
            f"| {gap} | {len(rs)} | {opt}/{len(rs)} | {np.median(ts):.2f} ({max(ts):.2f}) | "
            f"{np.mean([r['bnb']['accuracy'] for r in rs]):.3f} | "
            f"{np.mean([r['bnb']['gap'] for r in rs]):.2%} | " + " | ".join(cells) + " |"
        )
    return "\n".join(lines)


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
    ap.add_argument("--out", default=str(HERE / "results" / "quadratic.jsonl"))
    ap.add_argument("--table", default="", help="also write the markdown tables here")
    args = ap.parse_args(argv)
    if args.quick:
        args.time_limit = args.large_time_limit = 5.0
        args.ranking_limit = 2.0
        args.repeats = 3
        args.hotel_limit = 5.0
        args.scip_max_n = 12
    env = {
        "date": time.strftime("%Y-%m-%d"),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "scipy": scipy.__version__,
        "globalmatch": gm.__version__,
        "machine": platform.machine(),
        "cpus": os.cpu_count(),
    }
    tables = []
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    with out.open("a") as fh:
        if args.part in ("qaplib", "all"):
            rows = qaplib_rows(args)
            for r in rows:
                fh.write(json.dumps({"part": "qaplib", **env, **r}) + "\n")
            tables.append(qaplib_table(rows))
        if args.part in ("hotel", "all"):
            rows = hotel_rows(args)
            for r in rows:
                fh.write(json.dumps({"part": "hotel", **env, **r}, default=list) + "\n")
            tables.append(hotel_table(rows))
    text = "\n\n".join(tables)
    print(text)
    if args.table:
        Path(args.table).write_text(text + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
