"""Benchmark the drop-in facades of globalmatch.compat against the originals they replace.

Run from the repository root::

    python benchmarks/bench_compat.py             # full grid, ~6 min on 2 cores
    python benchmarks/bench_compat.py --quick     # smoke run, < 1 min
    python benchmarks/bench_compat.py --only 'dense*' --repeats 7

Each case calls the facade and the original (``scipy.optimize.linear_sum_assignment``,
``lap.lapjv``), and the native JV solvers ``lapcpp`` / ``laprust`` where they take the same
call, in the same process on the same arrays, built outside the timed region. Every timing is
the median of ``--repeats`` runs after one warm-up (``harness.measure``). Outside the timed
region the results are checked: the same total cost (relative 1e-9) and, on these random real
costs (one optimum), the same assignment.

Cases:

- ``dense<n>``: square n x n, uniform costs in [0, 1) (seeded), every row matched;
  ``linear_sum_assignment(C)`` and ``lapjv(C)``.
- ``rect<n>x<m>``: rectangular uniform costs; ``linear_sum_assignment(C)`` and
  ``lapjv(C, extend_cost=True)``.
- ``tracking<n>`` (n = 50, 200, 500): the gated association of multi-object trackers (SORT,
  ByteTrack): a loop over 1000 frames of about n x n costs ``1 - IoU`` between predicted track boxes and
  detections (missed and spurious detections, boxes entering and leaving), each solved by
  ``lapjv(cost, extend_cost=True, cost_limit=0.8)``; the time is that of the whole loop.
- ``sparse<n>``: n x n CSR with 10 pairs per row (random columns and a planted perfect
  matching), uniform costs; ``lapmod(n, cc, ii, kk)``.
- ``overhead<n>``: per-call time on small square matrices (n = 10, 200), the median over
  many calls, with ``solve_assignment(C, constraint="rows", curve=False)`` itself as a row.

Writes benchmarks/results/bench_compat.json (one table per kind of case) with the ratio of
each original's time to the facade's (> 1: the facade is faster).
"""

from __future__ import annotations

import argparse
import fnmatch
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

import harness
import peers

SCRIPT = "bench_compat"
GATE = 0.8  # cost_limit of the tracking loop: pairs with IoU > 0.2


# --------------------------------------------------------------------------------------------
# instances


def uniform(n_rows: int, n_cols: int, seed: int) -> np.ndarray:
    return np.random.default_rng(seed).random((n_rows, n_cols))


def iou_cost(tracks: np.ndarray, dets: np.ndarray) -> np.ndarray:
    """``1 - IoU`` of boxes ``(x1, y1, x2, y2)``: rows tracks, columns detections."""
    x1 = np.maximum(tracks[:, None, 0], dets[None, :, 0])
    y1 = np.maximum(tracks[:, None, 1], dets[None, :, 1])
    x2 = np.minimum(tracks[:, None, 2], dets[None, :, 2])
    y2 = np.minimum(tracks[:, None, 3], dets[None, :, 3])
    inter = np.clip(x2 - x1, 0, None) * np.clip(y2 - y1, 0, None)
    area_t = (tracks[:, 2] - tracks[:, 0]) * (tracks[:, 3] - tracks[:, 1])
    area_d = (dets[:, 2] - dets[:, 0]) * (dets[:, 3] - dets[:, 1])
    return 1.0 - inter / (area_t[:, None] + area_d[None, :] - inter)


def random_csr(n: int, per_row: int, seed: int) -> tuple[np.ndarray, ...]:
    """``indptr, indices, values`` of n rows with up to ``per_row`` sorted distinct columns,
    one of them from a random permutation (so every row can be matched)."""
    rng = np.random.default_rng(seed)
    cols = np.column_stack([rng.permutation(n), rng.integers(0, n, (n, per_row - 1))])
    cols.sort(axis=1)
    keep = np.ones(cols.shape, dtype=bool)
    keep[:, 1:] = cols[:, 1:] != cols[:, :-1]
    indptr = np.r_[0, np.cumsum(keep.sum(axis=1))]
    indices = cols[keep]
    return indptr, indices, rng.random(indices.shape[0])


def tracking_frames(n: int, n_frames: int, seed: int) -> list[np.ndarray]:
    """Cost matrices of a synthetic sequence: about n objects in a 1920 x 1080 image, moving
    at constant velocity; detections jittered, 10 % missed, 5 % spurious; 1 % of the objects
    are replaced each frame (tracks end, new ones start)."""
    rng = np.random.default_rng(seed)
    width, height = 1920.0, 1080.0

    def spawn(k: int) -> tuple[np.ndarray, np.ndarray]:
        centre = rng.random((k, 2)) * [width, height]
        size = rng.uniform(20, 60, (k, 2))
        return np.hstack([centre - size / 2, centre + size / 2]), rng.normal(0, 3, (k, 2))

    boxes, vel = spawn(n)
    frames = []
    for _ in range(n_frames):
        replace = rng.random(n) < 0.01
        new_boxes, new_vel = spawn(int(replace.sum()))
        boxes[replace], vel[replace] = new_boxes, new_vel
        predicted = boxes + np.hstack([vel, vel])  # the tracker's prediction
        boxes = predicted + rng.normal(0, 1.0, boxes.shape)  # where the objects really are
        seen = rng.random(n) > 0.10
        dets = boxes[seen] + rng.normal(0, 2.0, (int(seen.sum()), 4))
        spurious, _ = spawn(int(0.05 * n))
        dets = np.vstack([dets, spurious])
        frames.append(iou_cost(predicted, dets[rng.permutation(len(dets))]))
    return frames


# --------------------------------------------------------------------------------------------
# timing


def timed(fn: Callable[[], Any], repeats: int) -> tuple[list[float], Any]:
    m = harness.measure(fn, repeats)
    return list(m.samples), m.value


def per_call(fn: Callable[[], Any], repeats: int, min_time: float = 0.2) -> list[float]:
    """Per-call seconds: ``repeats`` timings of batches of calls lasting about min_time."""
    one = harness.measure(fn, 3).min_s
    batch = max(1, int(min_time / max(one, 1e-7)))

    def many() -> None:
        for _ in range(batch):
            fn()

    return [t / batch for t in harness.measure(many, repeats).samples]


def summary(samples: list[float]) -> dict[str, float]:
    m = harness.Measurement(tuple(samples), None)
    return {"median_s": m.median_s, "min_s": m.min_s, "max_s": m.max_s, "n_runs": m.n_runs}


def lap_cost(out: tuple[Any, ...]) -> float:
    return float(out[0])


# --------------------------------------------------------------------------------------------
# cases


def solvers() -> dict[str, Callable[..., Any]]:
    import lap
    import scipy.optimize

    import globalmatch as gm
    from globalmatch import compat

    return {
        "gm": gm,
        "compat": compat,
        "scipy_lsa": scipy.optimize.linear_sum_assignment,
        "lap": lap,
        **peers.native_lapjv(),
    }


def case_dense(name: str, cost: np.ndarray, repeats: int, extend: bool) -> list[dict[str, Any]]:
    s = solvers()
    compat, lap = s["compat"], s["lap"]
    kw = {"extend_cost": True} if extend else {}
    runs = {
        "compat.linear_sum_assignment": lambda: compat.linear_sum_assignment(cost),
        "scipy.linear_sum_assignment": lambda: s["scipy_lsa"](cost),
        "compat.lapjv": lambda: compat.lapjv(cost, **kw),
        "lap.lapjv": lambda: lap.lapjv(cost, **kw),
    }
    for peer in ("lapcpp", "laprust"):
        if peer in s:
            runs[f"{peer}.lapjv"] = lambda f=s[peer]: f(cost, **kw)
    rows, outs = [], {}
    for solver, fn in runs.items():
        samples, outs[solver] = timed(fn, repeats)
        rows.append({"case": name, "solver": solver, **summary(samples)})
    # checks: same cost and same assignment
    ref_r, ref_c = outs["scipy.linear_sum_assignment"]
    got_r, got_c = outs["compat.linear_sum_assignment"]
    ref_cost = float(cost[ref_r, ref_c].sum())
    same = np.array_equal(ref_r, got_r) and np.array_equal(ref_c, got_c)
    for row in rows:
        if row["solver"].endswith("linear_sum_assignment"):
            r, c = outs[row["solver"]]
            row["cost"] = float(cost[r, c].sum())
            row["same_assignment"] = bool(same)
        elif row["solver"].startswith(("lapcpp", "laprust")):
            total, r, c = outs[row["solver"]]
            row["cost"] = float(total)
            x = np.full(cost.shape[0], -1, np.int64)
            x[np.asarray(r, np.int64)] = c
            row["same_assignment"] = bool(np.array_equal(x, outs["lap.lapjv"][1]))
        else:
            row["cost"] = lap_cost(outs[row["solver"]])
            row["same_assignment"] = bool(
                np.array_equal(outs["compat.lapjv"][1], outs["lap.lapjv"][1])
            )
        row["cost_ok"] = bool(abs(row["cost"] - ref_cost) <= 1e-9 * max(1.0, abs(ref_cost)))
    return rows


def case_tracking(name: str, n: int, n_frames: int, repeats: int) -> list[dict[str, Any]]:
    s = solvers()
    compat, lap = s["compat"], s["lap"]
    frames = tracking_frames(n, n_frames, seed=n)

    def loop(fn: Callable[..., Any]) -> list[Any]:
        return [fn(c, extend_cost=True, cost_limit=GATE) for c in frames]

    rows, outs = [], {}
    loops = [("compat.lapjv", compat.lapjv), ("lap.lapjv", lap.lapjv)]
    loops += [(f"{p}.lapjv", peers.as_lap_call(s[p])) for p in ("lapcpp", "laprust") if p in s]
    for solver, fn in loops:
        samples, outs[solver] = timed(lambda fn=fn: loop(fn), repeats)
        rows.append({"case": name, "solver": solver, "frames": n_frames, **summary(samples)})
    theirs = outs["lap.lapjv"]
    shape = np.mean([f.shape for f in frames], axis=0).round(1).tolist()
    for row in rows:
        ours = outs[row["solver"]]
        same = sum(np.array_equal(a[1], b[1]) for a, b in zip(ours, theirs))
        cost_ok = all(abs(a[0] - b[0]) <= 1e-9 * max(1.0, abs(b[0])) for a, b in zip(ours, theirs))
        matched = float(np.mean([np.count_nonzero(o[1] >= 0) for o in ours]))
        row.update(
            {"frames_same": int(same), "cost_ok": cost_ok, "shape": shape, "matched": matched}
        )
    return rows


def case_sparse(name: str, n: int, repeats: int) -> list[dict[str, Any]]:
    s = solvers()
    indptr, indices, values = random_csr(n, 10, seed=n)
    rows, outs = [], {}
    for solver, fn in (("compat.lapmod", s["compat"].lapmod), ("lap.lapmod", s["lap"].lapmod)):
        samples, outs[solver] = timed(lambda fn=fn: fn(n, values, indptr, indices), repeats)
        rows.append({"case": name, "solver": solver, **summary(samples)})
    ref = float(outs["lap.lapmod"][0])
    same = bool(np.array_equal(outs["compat.lapmod"][1], outs["lap.lapmod"][1]))
    for row in rows:
        row["cost"] = float(outs[row["solver"]][0])
        row["cost_ok"] = bool(abs(row["cost"] - ref) <= 1e-9 * max(1.0, abs(ref)))
        row["same_assignment"] = same
    return rows


def case_overhead(name: str, n: int, repeats: int) -> list[dict[str, Any]]:
    s = solvers()
    gm, compat, lap = s["gm"], s["compat"], s["lap"]
    cost = uniform(n, n, seed=n)
    runs = {
        "solve_assignment(rows, curve=False)": lambda: gm.solve_assignment(
            cost, constraint="rows", curve=False
        ),
        "compat.linear_sum_assignment": lambda: compat.linear_sum_assignment(cost),
        "scipy.linear_sum_assignment": lambda: s["scipy_lsa"](cost),
        "compat.lapjv": lambda: compat.lapjv(cost),
        "lap.lapjv": lambda: lap.lapjv(cost),
        "compat.lapjv(cost_limit)": lambda: compat.lapjv(cost, cost_limit=0.1),
        "lap.lapjv(cost_limit)": lambda: lap.lapjv(cost, cost_limit=0.1),
    }
    return [
        {"case": name, "solver": solver, **summary(per_call(fn, repeats))}
        for solver, fn in runs.items()
    ]


def grid(quick: bool) -> dict[str, Callable[[int], list[dict[str, Any]]]]:
    dense = (300, 600) if quick else (1000, 3000)
    rect = ((200, 500), (500, 200)) if quick else ((1000, 3000), (3000, 1000))
    frames = 50 if quick else 1000
    cases: dict[str, Callable[[int], list[dict[str, Any]]]] = {}
    for n in dense:
        cases[f"dense{n}"] = lambda r, n=n: case_dense(f"dense{n}", uniform(n, n, n), r, False)
    for p, q in rect:
        cases[f"rect{p}x{q}"] = lambda r, p=p, q=q: case_dense(
            f"rect{p}x{q}", uniform(p, q, p + q), r, True
        )
    for n in (50, 200, 500):  # boxes per frame
        cases[f"tracking{n}"] = lambda r, n=n: case_tracking(f"tracking{n}", n, frames, r)
    n_sparse = 2000 if quick else 20000
    cases[f"sparse{n_sparse}"] = lambda r: case_sparse(f"sparse{n_sparse}", n_sparse, r)
    for n in (10, 200):
        cases[f"overhead{n}"] = lambda r, n=n: case_overhead(f"overhead{n}", n, r)
    return cases


# --------------------------------------------------------------------------------------------
# report


PEER_OF = {
    "compat.linear_sum_assignment": "scipy.linear_sum_assignment",
    "compat.lapjv": "lap.lapjv",
    "compat.lapjv(cost_limit)": "lap.lapjv(cost_limit)",
    "compat.lapmod": "lap.lapmod",
}
KINDS = {
    "dense": "Dense square, every row matched",
    "rect": "Rectangular, the smaller side matched",
    "tracking": f"Gated tracking loops (lapjv(cost, extend_cost=True, cost_limit={GATE}))",
    "sparse": "Sparse CSR, 10 pairs per row (lapmod)",
    "overhead": "Per-call overhead on small matrices",
}


def tables(rows: list[dict[str, Any]]) -> list[harness.Table]:
    """One table per kind of case; the ratio is the original's time over the facade's."""
    out: dict[str, harness.Table] = {}
    by_case: dict[str, dict[str, dict[str, Any]]] = {}
    for row in rows:
        by_case.setdefault(row["case"], {})[row["solver"]] = row
    cols = ["case", "solver", "median s", "min s", "max s", "runs", "original / facade", "check"]
    for case, runs in by_case.items():
        kind = case.rstrip("0123456789x")
        t = out.setdefault(kind, harness.Table(KINDS.get(kind, kind), cols))
        facade_times = {k: r["median_s"] for k, r in runs.items() if k.startswith("compat.")}
        for solver, row in runs.items():
            med = row["median_s"]
            peer = PEER_OF.get(solver)
            ratio = runs[peer]["median_s"] / med if peer in runs else None
            if solver.startswith(("lapcpp", "laprust")) and "compat.lapjv" in facade_times:
                ratio = med / facade_times["compat.lapjv"]
            check = ""
            if "cost_ok" in row:
                check = "cost ok" if row["cost_ok"] else "COST DIFFERS"
                if "frames_same" in row:
                    check += f", same x as lap in {row['frames_same']}/{row['frames']} frames"
                elif row.get("same_assignment"):
                    check += ", same assignment"
            t.add(case, solver, med, row["min_s"], row["max_s"], row["n_runs"], ratio, check)
            if ratio is not None and ratio < 1:
                other = solver if solver.startswith(("lapcpp", "laprust")) else peer
                t.notes.append(
                    f"{case}: the facade is slower than {other}: {1 / ratio:.2f}x its time"
                )
    for t in out.values():
        t.notes.insert(
            0,
            "original / facade: the original's (or lapcpp's, laprust's) median time over "
            "the facade's; > 1: the facade is faster",
        )
    return list(out.values())


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="small sizes, 3 repeats")
    parser.add_argument("--repeats", type=int, default=None, help="timed runs (default 5)")
    parser.add_argument("--only", default="*", help="glob over case names")
    parser.add_argument("--out", type=Path, default=None, help="results file")
    args = parser.parse_args(argv)
    repeats = args.repeats or (3 if args.quick else 5)
    env = harness.env_info(peers.PACKAGES["compat"])
    rows: list[dict[str, Any]] = []
    for name, run in grid(args.quick).items():
        if not fnmatch.fnmatch(name, args.only):
            continue
        print(f"-- {name}", flush=True)
        for row in run(repeats):
            rows.append(row)
            print(f"   {row['solver']:38s} {row['median_s']:.6f} s", flush=True)
    result = tables(rows)
    for t in result:
        harness.print_table(t)
    path = harness.write_results(
        SCRIPT, env, result, out=args.out, quick=args.quick, merge=args.only != "*"
    )
    print(f"\nresults: {path}")


if __name__ == "__main__":
    main()
