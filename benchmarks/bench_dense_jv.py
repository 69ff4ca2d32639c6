"""Dense full assignment (every row matched) against lapjv and scipy, in the same process.

Seeded uniform costs from ``globalmatch.datasets.dense_uniform`` (integers / 1e6), median and
spread of 5 runs after a warm-up, the same matrix for every solver; every optimum is checked
against scipy's. ``globalmatch`` is timed with ``curve=False`` (the Jonker-Volgenant path)
and with the default call (which computes the cost curve).

    python benchmarks/bench_dense_jv.py [--sizes 1000 3000] [--repeats 5]
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

import numpy as np
from scipy.optimize import linear_sum_assignment

import globalmatch as gm
from globalmatch.datasets import dense_uniform


def _peers():
    import lap

    peers = {f"lap.lapjv ({lap.__name__} {getattr(lap, '__version__', '?')})": lambda c: _lapjv(lap, c)}
    try:  # lapx's extra solvers, when its modules sit in the same `lap` directory
        from lap._lapjvs_wp import lapjvs

        def _lapjvs(c):
            _, r, k = lapjvs(c, return_cost=True, jvx_like=True, prefer_float32=False)
            return c[r, k].sum()

        peers["lapx 0.11 lapjvs (float64)"] = _lapjvs
    except Exception:  # noqa: BLE001 - optional peer
        pass
    peers["scipy linear_sum_assignment"] = lambda c: c[linear_sum_assignment(c)].sum()
    return peers


def _lapjv(lap, c):
    total, x, _ = lap.lapjv(c)
    return c[np.arange(len(c)), x].sum()


def _instance(family: str, n: int) -> np.ndarray:
    c = dense_uniform(n, seed=n)
    if family == "sum":
        a, b = c[0], c[1]
        return np.ascontiguousarray(a[:, None] + b[None, :])
    if family == "ties":
        return np.floor(c * 3.0)
    if family == "copies":
        c[: n // 8] = c[0]
        return c
    if family == "monge":
        i = np.arange(n, dtype=np.float64)
        return np.outer(i, i) / float(n * n)
    return c


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--sizes", type=int, nargs="+", default=[1000, 3000])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument(
        "--family",
        choices=["uniform", "sum", "ties", "copies", "monge"],
        default="uniform",
        help="uniform: dense_uniform; sum: a_i + b_j (every matching optimal); ties: integers "
        "0..2; copies: the first n/8 rows equal; monge: i * j / n^2 (anti-diagonal optimal)",
    )
    ap.add_argument("--no-default", action="store_true", help="skip the default (curve) call")
    args = ap.parse_args()
    import lap

    print(f"# lap imported from {lap.__file__}")
    solvers = {
        "globalmatch curve=False": lambda c: gm.solve_assignment(c, curve=False).cost,
        "globalmatch default": lambda c: gm.solve_assignment(c).cost,
        **_peers(),
    }
    if args.no_default:
        del solvers["globalmatch default"]
    for n in args.sizes:
        c = _instance(args.family, n)
        ref = c[linear_sum_assignment(c)].sum()
        rows = {}
        for name, f in solvers.items():
            f(c)  # warm-up
            times = []
            for _ in range(args.repeats):
                t = time.perf_counter()
                value = f(c)
                times.append(time.perf_counter() - t)
            assert abs(value - ref) <= 1e-9 * n, (name, value, ref)
            rows[name] = times
        base = statistics.median(rows[next(k for k in rows if k.startswith("lap.lapjv"))])
        for name, times in rows.items():
            med = statistics.median(times)
            print(
                json.dumps(
                    {
                        "family": args.family,
                        "n": n,
                        "solver": name,
                        "median_s": round(med, 5),
                        "min_s": round(min(times), 5),
                        "max_s": round(max(times), 5),
                        "lapjv_over_this": round(base / med, 3),
                    }
                )
            )


if __name__ == "__main__":
    main()
