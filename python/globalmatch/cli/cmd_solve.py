"""``globalmatch solve``: a linear assignment problem from an ``.npz`` file."""

from __future__ import annotations

import argparse
import json
import time
import zipfile
from typing import Any

import numpy as np
from numpy.typing import NDArray

from globalmatch.solvers import AssignmentResult, SparseCost, solve_assignment

__all__ = ["add_parser"]

_SPARSE_KEYS = ("shape", "rows", "cols", "values")


def add_parser(commands: Any) -> None:
    """Add ``solve`` to an argparse subparsers object."""
    solve = commands.add_parser(
        "solve",
        help="solve a linear assignment problem stored in an .npz file",
        description=(
            "Solve min (or max) sum c_ij P_ij over partial permutations P on the support. "
            "The .npz holds either a dense `cost` (and optionally a boolean `support`), or "
            "`shape`, `rows`, `cols`, `values`."
        ),
    )
    solve.add_argument("problem", help="the problem, an .npz archive")
    solve.add_argument(
        "--k",
        type=int,
        default=None,
        help="number of pairs (constraint k; default: as many as the support admits)",
    )
    solve.add_argument(
        "--constraint",
        choices=("k", "rows", "free"),
        default="k",
        help="k: exactly k pairs; rows: every row matched; free: any number (default: k)",
    )
    solve.add_argument("--maximize", action="store_true", help="maximise the total instead")
    solve.add_argument(
        "--out",
        metavar="CSV",
        help="write the pairs (row,col,cost) to this file (default: print them to stdout)",
    )
    solve.add_argument(
        "--json",
        action="store_true",
        help="print one JSON object (with the pairs, unless --out is given) to stdout",
    )
    solve.set_defaults(func=_cmd_solve)


def _load_problem(path: str) -> tuple[NDArray[Any] | SparseCost, NDArray[Any] | None]:
    """Read ``(cost, support)`` from an .npz archive; cost is dense or a SparseCost."""
    if not zipfile.is_zipfile(path):  # OSError if it cannot be read at all
        with open(path, "rb") as handle:
            is_npy = handle.read(6) == b"\x93NUMPY"
        kind = "a single .npy array" if is_npy else "a file that is not a zip archive"
        raise ValueError(f"{path}: expected an .npz archive, got {kind}")
    try:
        archive = np.load(path, allow_pickle=False)
    except (ValueError, EOFError, zipfile.BadZipFile) as exc:
        raise ValueError(f"{path}: not a readable .npz archive ({exc})") from None
    with archive:
        keys = set(archive.files)
        sparse_keys = keys.intersection(_SPARSE_KEYS)
        wanted = "either `cost` (and optionally `support`) or `shape`, `rows`, `cols`, `values`"
        found = ", ".join(f"`{key}`" for key in sorted(keys)) or "none"
        try:
            if "cost" in keys and not sparse_keys:
                support = archive["support"] if "support" in keys else None
                return archive["cost"], support
            if "cost" not in keys and "support" not in keys and len(sparse_keys) == 4:
                return (
                    SparseCost(
                        tuple(archive["shape"].tolist()),
                        archive["rows"],
                        archive["cols"],
                        archive["values"],
                    ),
                    None,
                )
        except ValueError as exc:
            # np.load refuses object arrays without pickling; say which file.
            raise ValueError(f"{path}: {exc}") from None
        raise ValueError(f"{path}: expected {wanted}; found {found}")


def _pair_costs(cost: NDArray[Any] | SparseCost, result: AssignmentResult) -> NDArray[np.float64]:
    """The cost value of each matched pair, in the order of ``result.row_ind``."""
    if not isinstance(cost, SparseCost):
        dense = np.asarray(cost, dtype=np.float64)
        return dense[result.row_ind, result.col_ind]
    # Column matched to each row (-1 if none); the support entries of matched pairs are the
    # ones whose column agrees. Duplicates were rejected by the solver, so each occurs once.
    match = np.full(cost.shape[0], -1, dtype=np.int64)
    match[result.row_ind] = result.col_ind
    hit = np.flatnonzero(match[cost.rows] == cost.cols)
    by_row = np.empty(cost.shape[0], dtype=np.float64)
    by_row[cost.rows[hit]] = cost.values[hit]
    return by_row[result.row_ind]


def _csv_lines(result: AssignmentResult, pair_costs: NDArray[np.float64]) -> list[str]:
    """The header ``row,col,cost`` and one line per matched pair."""
    rows = zip(result.row_ind.tolist(), result.col_ind.tolist(), pair_costs.tolist())
    return ["row,col,cost", *(f"{row},{col},{value!r}" for row, col, value in rows)]


def _write_csv(path: str, lines: list[str]) -> None:
    with open(path, "w", encoding="utf-8", newline="\n") as out:
        out.write("".join(line + "\n" for line in lines))


def _cmd_solve(args: argparse.Namespace) -> int:
    cost, support = _load_problem(args.problem)
    start = time.perf_counter()
    result = solve_assignment(
        cost, support=support, k=args.k, constraint=args.constraint, maximize=args.maximize
    )
    elapsed = time.perf_counter() - start
    pair_costs = _pair_costs(cost, result)
    lines = _csv_lines(result, pair_costs)
    if args.out:
        _write_csv(args.out, lines)
    shape = [int(result.row_dual.shape[0]), int(result.col_dual.shape[0])]
    if args.json:
        summary: dict[str, Any] = {
            "k": result.k,
            "objective": result.cost,
            "cost": result.cost,
            "status": result.status,
            "success": result.success,
            "nit": result.nit,
            "k_dual": result.k_dual,
            "dual_objective": result.dual_objective,
            "time": elapsed,
            "shape": shape,
            "constraint": result.constraint,
            "maximize": result.maximize,
        }
        if args.out:
            summary["out"] = args.out
        else:
            summary["pairs"] = result.pairs.tolist()
            summary["pair_costs"] = pair_costs.tolist()
        print(json.dumps(summary))
        return 0
    goal = "maximum" if result.maximize else "minimum"
    print(
        f"{result.status}: {result.k} pairs, {goal} cost {result.cost:.10g} "
        f"(constraint {result.constraint!r}, {shape[0]} x {shape[1]}, "
        f"{result.nit} searches, {elapsed * 1e3:.3g} ms)"
    )
    if args.out:
        print(f"wrote {args.out}")
    else:
        print("\n".join(lines))
    return 0
