"""Benchmark globalmatch's k-cardinality assignment against peer solvers.

Run from the repository root::

    python benchmarks/bench_assignment.py            # full grid, ~25 min on 2 cores
    python benchmarks/bench_assignment.py --quick    # smoke run, < 1 min
    python benchmarks/bench_assignment.py --only stereo5k --repeats 7

Every peer is rerun in the same run (and, except where a time-out is needed, the
same process) on the same arrays. Each peer is an adapter that performs the
reduction it needs (flow network, padded square matrix, transport problem,
explicit LP) inside the timed region and returns an :class:`Outcome`: its own
objective and number of pairs, plus the pairs, which are checked outside the
timed region (a valid partial matching on the support, the right number of
pairs, and the exact objective ``sum(round(c * 1e6))`` equal to globalmatch's).

See benchmarks/README.md for the columns of the JSON lines and of the table.
"""

from __future__ import annotations

import argparse
import fnmatch
import gc
import importlib.util
import json
import math
import multiprocessing as mp
import os
import platform
import subprocess
import sys
import tempfile
import time
import traceback
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np

HERE = Path(__file__).resolve().parent
DEFAULT_OUT = HERE / "results" / "assignment.jsonl"
SCALE = 1e6  # every cost is an integer / SCALE

# Timing policy (see README): a warm-up, then `repeats` timed runs; when the warm-up
# takes longer than LONG_RUN_S the warm-up counts as a sample and only as many more
# runs are made as fit in LONG_RUN_BUDGET_S.
LONG_RUN_S = 10.0
LONG_RUN_BUDGET_S = 40.0
# Time-outs (seconds) of the peers run in a forked child; --quick shortens them.
TIMEOUTS = {"mwfbm_band": 60.0, "padded": 180.0, "ortools_huge": 420.0, "memory_child": 900.0}


# --------------------------------------------------------------------------------------
# Instances
# --------------------------------------------------------------------------------------


def _load_datasets() -> Any:
    """``globalmatch.datasets``, or the same file loaded by path if the package is not built."""
    try:
        from globalmatch import datasets

        return datasets
    except Exception:
        path = HERE.parent / "python" / "globalmatch" / "datasets.py"
        spec = importlib.util.spec_from_file_location("_globalmatch_datasets", path)
        assert spec is not None and spec.loader is not None
        module = importlib.util.module_from_spec(spec)
        sys.modules[spec.name] = module
        spec.loader.exec_module(module)
        return module


@dataclass
class Instance:
    """One benchmark problem: a dense matrix or a sparse COO support, a constraint and k."""

    name: str
    family: str  # "dense" | "stereo"
    constraint: str  # "k" | "rows" | "free"
    k: int | None  # number of pairs (mode "k"); None otherwise
    shape: tuple[int, int]
    dense: np.ndarray | None = None
    rows: np.ndarray | None = None
    cols: np.ndarray | None = None
    values: np.ndarray | None = None
    _key: np.ndarray | None = field(default=None, repr=False)

    @property
    def is_dense(self) -> bool:
        return self.dense is not None

    @property
    def nnz(self) -> int:
        return self.shape[0] * self.shape[1] if self.is_dense else int(self.rows.shape[0])

    @property
    def input_bytes(self) -> int:
        if self.is_dense:
            return int(self.dense.nbytes)
        return int(self.rows.nbytes + self.cols.nbytes + self.values.nbytes)

    def coo(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(rows, cols, values) of the support; for a dense matrix, all entries (row-major)."""
        if self.is_dense:
            p1, p2 = self.shape
            r = np.repeat(np.arange(p1, dtype=np.int64), p2)
            c = np.tile(np.arange(p2, dtype=np.int64), p1)
            return r, c, self.dense.ravel()
        return self.rows, self.cols, self.values

    def key(self) -> np.ndarray:
        if self._key is None:
            self._key = self.rows * self.shape[1] + self.cols  # sorted: rows, then cols
        return self._key

    def expected_pairs(self) -> int | None:
        if self.constraint == "k":
            return self.k
        if self.constraint == "rows":
            return self.shape[0]
        return None

    def release(self) -> None:
        self.dense = self.rows = self.cols = self.values = self._key = None


@dataclass
class InstanceSpec:
    name: str
    family: str
    n: int
    constraint: str
    k_fraction: float | None  # k = round(k_fraction * n) for mode "k"
    solvers: tuple[str, ...] | None = None  # None = every applicable peer
    curve: bool = False  # also time the curve to the maximum cardinality (k=None), spot-checked
    memory: bool = False  # also measure the RSS high-water of the solve in a subprocess
    seed: int = 0
    gen_kwargs: tuple[tuple[str, Any], ...] = ()  # extra generator arguments


def full_grid() -> list[InstanceSpec]:
    return [
        InstanceSpec("dense1000-k0.6", "dense", 1000, "k", 0.6),
        InstanceSpec("dense1000-kn", "dense", 1000, "k", 1.0),
        InstanceSpec("dense3000-k0.6", "dense", 3000, "k", 0.6),
        InstanceSpec("dense3000-kn", "dense", 3000, "k", 1.0),
        InstanceSpec("stereo5k", "stereo", 5000, "k", 0.6, curve=True),
        InstanceSpec("stereo5k-rows", "stereo", 5000, "rows", None),
        InstanceSpec("stereo5k-free", "stereo", 5000, "free", None),
        # k=None on 20k takes ~50 s (the late searches are global): measured on 5k only.
        InstanceSpec("stereo20k", "stereo", 20_000, "k", 0.6),
        InstanceSpec(
            "stereo100k", "stereo", 100_000, "k", 0.6, solvers=("ortools_mcf",), memory=True
        ),
    ]


def quick_grid() -> list[InstanceSpec]:
    return [
        InstanceSpec("dense200-k0.6", "dense", 200, "k", 0.6),
        InstanceSpec("dense200-kn", "dense", 200, "k", 1.0),
        InstanceSpec("stereo1k", "stereo", 1000, "k", 0.6, curve=True),
        # At n = 1000 the default band cannot match every row (966 at most): widen it.
        InstanceSpec(
            "stereo1.5k-dy15-rows", "stereo", 1500, "rows", None, gen_kwargs=(("band_dy", 15),)
        ),
        InstanceSpec("stereo1k-free", "stereo", 1000, "free", None),
        InstanceSpec("stereo3k", "stereo", 3000, "k", 0.6, solvers=("ortools_mcf",), memory=True),
    ]


_DATA_CACHE: dict[tuple[Any, ...], Any] = {}


def build_instance(spec: InstanceSpec) -> Instance:
    """Build the arrays (outside every timed region); dense/stereo data shared between variants."""
    ds = _load_datasets()
    cache_key = (spec.family, spec.n, spec.seed, spec.gen_kwargs)
    if cache_key not in _DATA_CACHE:
        _DATA_CACHE.clear()  # keep one data set alive at a time
        gc.collect()
        if spec.family == "dense":
            _DATA_CACHE[cache_key] = ds.dense_uniform(spec.n, seed=spec.seed, integer_scale=SCALE)
        else:
            _DATA_CACHE[cache_key] = ds.stereo_assignment(
                spec.n, seed=spec.seed, integer_scale=SCALE, **dict(spec.gen_kwargs)
            )
    data = _DATA_CACHE[cache_key]
    k = round(spec.k_fraction * spec.n) if spec.constraint == "k" else None
    if spec.family == "dense":
        return Instance(spec.name, "dense", spec.constraint, k, data.shape, dense=data)
    return Instance(
        spec.name,
        "stereo",
        spec.constraint,
        k,
        tuple(data.shape),
        rows=data.rows,
        cols=data.cols,
        values=data.values,
    )


# --------------------------------------------------------------------------------------
# Solver adapters: each does its own reduction and returns an Outcome
# --------------------------------------------------------------------------------------


class Skip(Exception):
    """The solver cannot express the instance, or would exceed the time/memory limits."""


@dataclass
class Outcome:
    objective: float  # the solver's own objective (in original cost units)
    n_pairs: int
    row_ind: np.ndarray
    col_ind: np.ndarray
    info: dict[str, Any] = field(default_factory=dict)


def _int32(a: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(a, dtype=np.int32)


def _scaled_int64(v: np.ndarray) -> np.ndarray:
    return np.rint(v * SCALE).astype(np.int64)


def globalmatch_available() -> bool:
    try:
        import globalmatch

        return hasattr(globalmatch, "solve_assignment") and hasattr(globalmatch, "SparseCost")
    except Exception:
        return False


def run_globalmatch(inst: Instance, *, k: Any = "inst", curve: bool = True) -> Outcome:
    """globalmatch end to end from numpy arrays (``k="inst"``: the instance's k).

    ``curve=False`` is the single solve: the same run as with the curve when ``k`` is below
    the number of rows, the one-row-at-a-time method when every row is matched.
    """
    import globalmatch as gm

    cost = (
        inst.dense
        if inst.is_dense
        else gm.SparseCost(inst.shape, inst.rows, inst.cols, inst.values)
    )
    kwargs: dict[str, Any] = {"constraint": inst.constraint}
    if inst.constraint == "k":
        kwargs["k"] = inst.k if k == "inst" else k
    res = gm.solve_assignment(cost, curve=curve, **kwargs)
    return Outcome(
        float(res.cost),
        int(res.k),
        np.asarray(res.row_ind),
        np.asarray(res.col_ind),
        {
            "nit": int(res.nit),
            "curve": None if res.curve is None else np.asarray(res.curve),
            "status": res.status,
        },
    )


def run_ortools_mcf(inst: Instance, *, k: int | None = None) -> Outcome:
    """OR-tools SimpleMinCostFlow: source -> rows -> cols -> sink, unit capacities.

    Mode "k": supply k. Mode "rows": supply p1 (every source arc saturated).
    Mode "free": supply min(p1, p2) plus a zero-cost source -> sink bypass.
    """
    from ortools.graph.python import min_cost_flow

    p1, p2 = inst.shape
    r, c, v = inst.coo()
    m = r.shape[0]
    src, snk = p1 + p2, p1 + p2 + 1
    tails = [np.full(p1, src, np.int32), _int32(r), np.arange(p1, p1 + p2, dtype=np.int32)]
    heads = [np.arange(p1, dtype=np.int32), _int32(c + p1), np.full(p2, snk, np.int32)]
    costs = [np.zeros(p1, np.int64), _scaled_int64(v), np.zeros(p2, np.int64)]
    if inst.constraint == "k":
        supply = inst.k if k is None else k
    elif inst.constraint == "rows":
        supply = p1
    else:
        supply = min(p1, p2)
        tails.append(np.array([src], np.int32))
        heads.append(np.array([snk], np.int32))
        costs.append(np.zeros(1, np.int64))
    tails_a, heads_a, costs_a = np.concatenate(tails), np.concatenate(heads), np.concatenate(costs)
    del tails, heads, costs
    caps = np.ones(tails_a.shape[0], np.int64)
    if inst.constraint == "free":
        caps[-1] = supply
    smcf = min_cost_flow.SimpleMinCostFlow()
    smcf.add_arcs_with_capacity_and_unit_cost(tails_a, heads_a, caps, costs_a)
    del tails_a, heads_a, caps, costs_a
    smcf.set_nodes_supplies(np.array([src, snk], np.int32), np.array([supply, -supply], np.int64))
    status = smcf.solve()
    if status != smcf.OPTIMAL:
        raise RuntimeError(f"OR-tools min cost flow status {status}")
    flows = smcf.flows(np.arange(p1, p1 + m, dtype=np.int32))
    sel = np.flatnonzero(flows > 0)
    return Outcome(smcf.optimal_cost() / SCALE, int(sel.shape[0]), r[sel], c[sel])


def run_ortools_lsa(inst: Instance) -> Outcome:
    """OR-tools SimpleLinearSumAssignment (perfect matching of a square support)."""
    from ortools.graph.python import linear_sum_assignment

    p1, p2 = inst.shape
    perfect = inst.constraint == "rows" or (inst.constraint == "k" and inst.k == p1)
    if p1 != p2 or not perfect:
        raise Skip("needs a square problem with every row matched")
    r, c, v = inst.coo()
    lsa = linear_sum_assignment.SimpleLinearSumAssignment()
    lsa.add_arcs_with_cost(_int32(r), _int32(c), _scaled_int64(v))
    status = lsa.solve()
    if status != lsa.OPTIMAL:
        raise RuntimeError(f"OR-tools linear sum assignment status {status}")
    mates = np.fromiter((lsa.right_mate(i) for i in range(p1)), np.int64, p1)
    return Outcome(lsa.optimal_cost() / SCALE, p1, np.arange(p1, dtype=np.int64), mates)


def run_pot_emd(inst: Instance) -> Outcome:
    """POT ``ot.emd`` with a sparse COO cost: transport with one dummy row and column.

    Real cells have mass <= 1 per row/column. Mode "k": dummy row mass p2 - k (to real
    columns), dummy column mass p1 - k (from real rows), no dummy-dummy cell, so exactly k
    real cells carry mass. Mode "rows": dummy row only (mass p2 - p1). Mode "free":
    dummy masses p2 and p1 and a zero-cost dummy-dummy cell.
    """
    import ot
    from scipy.sparse import coo_array

    p1, p2 = inst.shape
    r, c, v = inst.coo()
    if inst.constraint == "k":
        dr, dc, dd = p2 - inst.k, p1 - inst.k, False
    elif inst.constraint == "rows":
        dr, dc, dd = p2 - p1, 0, False
    else:
        dr, dc, dd = p2, p1, True
    R, C, V = [r], [c], [v]
    if dr > 0:
        R.append(np.full(p2, p1, np.int64))
        C.append(np.arange(p2, dtype=np.int64))
        V.append(np.zeros(p2))
    if dc > 0:
        R.append(np.arange(p1, dtype=np.int64))
        C.append(np.full(p1, p2, np.int64))
        V.append(np.zeros(p1))
    if dd:
        R.append(np.array([p1], np.int64))
        C.append(np.array([p2], np.int64))
        V.append(np.zeros(1))
    M = coo_array(
        (np.concatenate(V), (np.concatenate(R), np.concatenate(C))), shape=(p1 + 1, p2 + 1)
    )
    a = np.concatenate([np.ones(p1), [float(dr)]])
    b = np.concatenate([np.ones(p2), [float(dc)]])
    G, log = ot.emd(a, b, M, numItermax=10**9, log=True)
    if log.get("result_code", 1) != 1:
        raise RuntimeError(f"ot.emd did not converge: {log.get('warning')}")
    G = G.tocoo()
    real = (G.row < p1) & (G.col < p2)
    sel = real & (G.data > 0.5)
    g = G.data[real]
    frac = float(np.max(np.minimum(g, np.abs(1 - g)), initial=0.0))
    return Outcome(
        float(log["cost"]),
        int(sel.sum()),
        np.asarray(G.row[sel], np.int64),
        np.asarray(G.col[sel], np.int64),
        {"max_fractional_part": frac},
    )


def run_pot_partial(inst: Instance) -> Outcome:
    """POT ``ot.partial.partial_wasserstein`` (dense only), mass k, costs shifted to >= 0."""
    import ot.partial

    if not inst.is_dense or inst.constraint != "k":
        raise Skip("dense cost and a fixed k only")
    p1, p2 = inst.shape
    C = inst.dense
    shift = min(0.0, float(C.min()))
    M = C - shift if shift < 0 else C  # wrong answers for negative costs otherwise
    G = ot.partial.partial_wasserstein(
        np.ones(p1), np.ones(p2), M, m=float(inst.k), numItermax=10**9
    )
    ri, ci = np.nonzero(G > 0.5)
    nz = G[G > 1e-12]
    frac = float(np.max(np.minimum(nz, np.abs(1 - nz)), initial=0.0))
    return Outcome(
        float(C[ri, ci].sum()),
        int(ri.shape[0]),
        ri.astype(np.int64),
        ci.astype(np.int64),
        {"max_fractional_part": frac, "mass": float(G.sum())},
    )


def padded_size(inst: Instance) -> int:
    p1, p2 = inst.shape
    if inst.constraint == "k":
        return p1 + p2 - inst.k
    if inst.constraint == "rows":
        return p2
    return p1 + p2


def _padded_matrix(inst: Instance, forbidden: float) -> np.ndarray:
    """Square matrix whose perfect matchings are the feasible solutions.

    Mode "k" (N = p1 + p2 - k): [[C, 0], [0, F]] with F forbidden; the p1 - k extra columns
    absorb unmatched rows, the p2 - k extra rows unmatched columns, so exactly k real
    cells are used. Mode "rows" (N = p2): C plus p2 - p1 zero rows. Mode "free"
    (N = p1 + p2): [[C, 0], [0, 0]]. Cells outside the support are `forbidden`.
    """
    p1, p2 = inst.shape
    N = padded_size(inst)
    big = np.zeros((N, N))
    if inst.is_dense:
        big[:p1, :p2] = inst.dense
    else:
        big[:p1, :p2] = forbidden
        big[inst.rows, inst.cols] = inst.values
    if inst.constraint == "k":
        big[p1:, p2:] = forbidden
    return big


def _padded_check(N: int, name: str, seconds_at_7000: float, limit_s: float = 120.0) -> None:
    if N * N * 8 > 3e9:
        raise Skip(f"padded matrix {N}x{N} needs {N * N * 8 / 1e9:.1f} GB")
    predicted = seconds_at_7000 * (N / 7000) ** 3
    if predicted > limit_s:
        raise Skip(
            f"padded N={N}: predicted ~{predicted:.0f} s > {limit_s:.0f} s "
            f"({name} took {seconds_at_7000:.0f} s at N=7000 in PEERS.md, ~N^3)"
        )


def run_scipy_lsa(inst: Instance) -> Outcome:
    """scipy ``linear_sum_assignment`` on the padded square matrix (inf = forbidden)."""
    from scipy.optimize import linear_sum_assignment

    p1, p2 = inst.shape
    if inst.is_dense and inst.constraint == "k" and inst.k == min(p1, p2):
        ri, ci = linear_sum_assignment(inst.dense)
        return Outcome(float(inst.dense[ri, ci].sum()), int(ri.shape[0]), ri, ci)
    big = _padded_matrix(inst, np.inf)
    ri, ci = linear_sum_assignment(big)
    sel = (ri < p1) & (ci < p2)
    ri, ci = ri[sel], ci[sel]
    return Outcome(float(big[ri, ci].sum()), int(ri.shape[0]), ri, ci, {"padded_n": big.shape[0]})


def run_lapjv(inst: Instance) -> Outcome:
    """``lap.lapjv`` on the padded square matrix (a large finite cost = forbidden)."""
    import lap

    p1, p2 = inst.shape
    if inst.is_dense and inst.constraint == "k" and inst.k == p1 == p2:
        _, x, _ = lap.lapjv(inst.dense)
        ri = np.arange(p1, dtype=np.int64)
        ci = np.asarray(x, np.int64)
        return Outcome(float(inst.dense[ri, ci].sum()), p1, ri, ci)
    N = padded_size(inst)
    vmax = float(np.abs(inst.dense if inst.is_dense else inst.values).max(initial=0.0))
    forbidden = 2.0 * N * (vmax + 1.0)
    big = _padded_matrix(inst, forbidden)
    _, x, _ = lap.lapjv(big)
    ri = np.arange(N, dtype=np.int64)
    ci = np.asarray(x, np.int64)
    if np.any(big[ri, ci] >= forbidden):
        raise RuntimeError("lapjv used a forbidden cell (infeasible)")
    sel = (ri < p1) & (ci < p2)
    ri, ci = ri[sel], ci[sel]
    return Outcome(float(big[ri, ci].sum()), int(ri.shape[0]), ri, ci, {"padded_n": N})


def run_scipy_mwfbm(inst: Instance) -> Outcome:
    """scipy ``min_weight_full_bipartite_matching``; weights shifted to be > 0 (zeros are dropped)."""
    from scipy.sparse import csr_array
    from scipy.sparse.csgraph import min_weight_full_bipartite_matching

    p1, p2 = inst.shape
    full = inst.constraint == "rows" or (inst.constraint == "k" and inst.k == min(p1, p2))
    if not full or p1 > p2:
        raise Skip("full matchings only (every row matched, p1 <= p2)")
    r, c, v = inst.coo()
    shift = 1.0 - float(v.min())  # all weights >= 1: explicit zeros would be dropped
    W = csr_array((v + shift, (r, c)), shape=inst.shape)
    ri, ci = min_weight_full_bipartite_matching(W)
    ri, ci = np.asarray(ri, np.int64), np.asarray(ci, np.int64)
    obj = float(W[ri, ci].sum()) - shift * ri.shape[0]
    return Outcome(obj, int(ri.shape[0]), ri, ci)


def run_linprog(inst: Instance, *, time_limit: float = 180.0) -> Outcome:
    """scipy ``linprog(method="highs-ds")`` on the explicit LP over the support variables."""
    from scipy.optimize import linprog
    from scipy.sparse import coo_array, vstack

    p1, p2 = inst.shape
    r, c, v = inst.coo()
    m = r.shape[0]
    if not inst.is_dense and m > 1_000_000:
        raise Skip(f"{m} variables: > 150 s in PEERS.md at 4.0M pairs")
    j = np.arange(m)
    ones = np.ones(m)
    A_rows = coo_array((ones, (r, j)), shape=(p1, m)).tocsr()
    A_cols = coo_array((ones, (c, j)), shape=(p2, m)).tocsr()
    kw: dict[str, Any] = {}
    if inst.constraint == "k":
        kw.update(
            A_ub=vstack([A_rows, A_cols]).tocsr(),
            b_ub=np.ones(p1 + p2),
            A_eq=coo_array(np.ones((1, m))).tocsr(),
            b_eq=[float(inst.k)],
        )
    elif inst.constraint == "rows":
        kw.update(A_ub=A_cols, b_ub=np.ones(p2), A_eq=A_rows, b_eq=np.ones(p1))
    else:
        kw.update(A_ub=vstack([A_rows, A_cols]).tocsr(), b_ub=np.ones(p1 + p2))
    # Explicit 0 <= x <= 1 bounds (implied by the rows) make the dual simplex ~4x faster.
    res = linprog(v, bounds=(0, 1), method="highs-ds", options={"time_limit": time_limit}, **kw)
    if res.status == 1:
        raise TimeoutError(f"HiGHS time limit {time_limit:.0f} s reached")
    if res.status != 0:
        raise RuntimeError(f"linprog status {res.status}: {res.message}")
    x = res.x
    sel = x > 0.5
    frac = float(np.max(np.minimum(x, np.abs(1 - x)), initial=0.0))
    return Outcome(float(res.fun), int(sel.sum()), r[sel], c[sel], {"max_fractional_part": frac})


# name -> (adapter, formulation, guard) ; guard(inst) -> timeout seconds for a forked run or None
@dataclass(frozen=True)
class Peer:
    name: str
    run: Callable[[Instance], Outcome]
    formulation: str
    guard: Callable[[Instance], float | None] = lambda inst: None
    precheck: Callable[[Instance], None] = lambda inst: None


def _lapjv_pre(inst: Instance) -> None:
    if not (inst.is_dense and inst.constraint == "k" and inst.k == inst.shape[0] == inst.shape[1]):
        _padded_check(padded_size(inst), "lapjv", 24.0, limit_s=120.0)


def _lsa_pre(inst: Instance) -> None:
    if not (inst.is_dense and inst.constraint == "k" and inst.k == min(inst.shape)):
        _padded_check(padded_size(inst), "scipy linear_sum_assignment", 93.0, limit_s=120.0)


def _big_padded_guard(inst: Instance) -> float | None:
    return TIMEOUTS["padded"] if padded_size(inst) > 5000 else None


def _mwfbm_pre(inst: Instance) -> None:
    p1, p2 = inst.shape
    full = inst.constraint == "rows" or (inst.constraint == "k" and inst.k == min(p1, p2))
    if not full or p1 > p2:
        raise Skip("full matchings only (every row matched, p1 <= p2)")


def _ortools_guard(inst: Instance) -> float | None:
    return TIMEOUTS["ortools_huge"] if inst.nnz > 20_000_000 else None


PEERS: dict[str, Peer] = {
    p.name: p
    for p in [
        Peer("ortools_mcf", run_ortools_mcf, "min-cost flow, int64 costs x1e6", _ortools_guard),
        Peer("ortools_lsa", run_ortools_lsa, "linear sum assignment (square, all rows)"),
        Peer("pot_emd", run_pot_emd, "transport, sparse COO + 1 dummy row/col"),
        Peer("pot_partial", run_pot_partial, "partial_wasserstein, dense, costs >= 0"),
        Peer("lapjv", run_lapjv, "dense padded to p1+p2-k", _big_padded_guard, _lapjv_pre),
        Peer(
            "scipy_lsa",
            run_scipy_lsa,
            "dense padded to p1+p2-k, inf = forbidden",
            _big_padded_guard,
            _lsa_pre,
        ),
        Peer(
            "scipy_mwfbm",
            run_scipy_mwfbm,
            "sparse full matching, weights shifted > 0",
            # Hopcroft-Karp can hang on band supports (scipy #26147): time-out there.
            lambda inst: None if inst.is_dense else TIMEOUTS["mwfbm_band"],
            _mwfbm_pre,
        ),
        Peer("linprog_highs_ds", run_linprog, "explicit LP, HiGHS dual simplex"),
    ]
}
# Reference when globalmatch is not available (stub mode): the first that succeeds.
REFERENCE_ORDER = ("scipy_lsa", "ortools_mcf", "pot_emd", "lapjv", "linprog_highs_ds")


# --------------------------------------------------------------------------------------
# Timing, checking, running
# --------------------------------------------------------------------------------------


def time_runs(fn: Callable[[], Outcome], repeats: int) -> tuple[Outcome, dict[str, Any]]:
    """Warm-up, then `repeats` timed runs (fewer, stated, when a run takes > LONG_RUN_S)."""
    gc.collect()
    t0 = time.perf_counter()
    out = fn()
    warm = time.perf_counter() - t0
    samples: list[float] = []
    warm_included = warm > LONG_RUN_S
    if warm_included:
        samples.append(warm)
        n_more = max(0, min(repeats, int(LONG_RUN_BUDGET_S // warm) - 1))
    else:
        n_more = repeats
    for _ in range(n_more):
        del out
        gc.collect()
        t0 = time.perf_counter()
        out = fn()
        samples.append(time.perf_counter() - t0)
    timing = {
        "median_s": float(np.median(samples)),
        "min_s": float(np.min(samples)),
        "max_s": float(np.max(samples)),
        "n_runs": len(samples),
        "warmup_s": warm,
        "warmup_included": warm_included,
    }
    return out, timing


def check_outcome(inst: Instance, out: Outcome) -> dict[str, Any]:
    """Validate the pairs (outside the timed region) and compute the exact scaled objective."""
    ri = np.asarray(out.row_ind, np.int64)
    ci = np.asarray(out.col_ind, np.int64)
    p1, p2 = inst.shape
    problems = []
    if ri.shape != ci.shape:
        return {"valid": False, "problems": ["row_ind/col_ind lengths differ"]}
    if ri.size and (ri.min() < 0 or ri.max() >= p1 or ci.min() < 0 or ci.max() >= p2):
        return {"valid": False, "problems": ["index out of range"]}
    if np.unique(ri).size != ri.size:
        problems.append("a row is matched twice")
    if np.unique(ci).size != ci.size:
        problems.append("a column is matched twice")
    if inst.is_dense:
        vals = inst.dense[ri, ci]
    else:
        key = inst.key()
        q = ri * p2 + ci
        pos = np.minimum(np.searchsorted(key, q), key.shape[0] - 1)
        if not np.array_equal(key[pos], q):
            problems.append("a pair outside the support")
        vals = inst.values[pos]
    scaled = int(np.rint(vals * SCALE).astype(np.int64).sum())
    expected = inst.expected_pairs()
    if expected is not None and ri.size != expected:
        problems.append(f"{ri.size} pairs, expected {expected}")
    if out.n_pairs != ri.size:
        problems.append(f"reported n_pairs {out.n_pairs} != {ri.size} pairs returned")
    if abs(out.objective * SCALE - scaled) > 0.5:
        problems.append(
            f"reported objective {out.objective!r} != sum over its pairs {scaled / SCALE!r}"
        )
    return {"valid": not problems, "problems": problems, "objective_scaled": scaled}


def _child_entry(conn: Any, fn: Callable[[], Outcome], repeats: int) -> None:
    try:
        out, timing = time_runs(fn, repeats)
        conn.send(("ok", out, timing))
    except Skip as e:
        conn.send(("skipped", str(e), None))
    except BaseException as e:  # report everything to the parent
        conn.send(("error", f"{type(e).__name__}: {e}", None))
    finally:
        conn.close()


def run_forked(fn: Callable[[], Outcome], repeats: int, timeout: float) -> tuple[str, Any, Any]:
    """Run `time_runs` in a forked child (shares the arrays copy-on-write) with a time-out."""
    ctx = mp.get_context("fork")
    parent, child = ctx.Pipe(duplex=False)
    proc = ctx.Process(target=_child_entry, args=(child, fn, repeats), daemon=True)
    proc.start()
    child.close()
    try:
        if parent.poll(timeout):
            try:
                return parent.recv()
            except EOFError:
                pass
            proc.join()
            return "error", f"child died (exit code {proc.exitcode}; out of memory?)", None
        return "timeout", f"no answer within {timeout:.0f} s (time-out, killed)", None
    finally:
        if proc.is_alive():
            proc.kill()
        proc.join()
        parent.close()


def base_record(inst: Instance, solver: str, formulation: str) -> dict[str, Any]:
    return {
        "instance": inst.name,
        "family": inst.family,
        "shape": list(inst.shape),
        "nnz": inst.nnz,
        "constraint": inst.constraint,
        "k": inst.k,
        "solver": solver,
        "formulation": formulation,
    }


def env_info() -> dict[str, Any]:
    info: dict[str, Any] = {
        "python": platform.python_version(),
        "machine": platform.machine(),
        "cpus": os.cpu_count(),
        "numpy": np.__version__,
    }
    for mod in ("scipy", "ortools", "ot", "lap", "globalmatch"):
        try:
            info[mod] = getattr(__import__(mod), "__version__", "?")
        except Exception:
            info[mod] = None
    return info


def solve_record(
    inst: Instance,
    solver: str,
    formulation: str,
    fn: Callable[[], Outcome],
    repeats: int,
    timeout: float | None,
    precheck: Callable[[Instance], None] | None = None,
) -> tuple[dict[str, Any], Outcome | None]:
    rec = base_record(inst, solver, formulation)
    rec["process"] = "main" if timeout is None else f"forked child, time-out {timeout:.0f} s"
    out = None
    try:
        if precheck is not None:
            precheck(inst)
        if timeout is None:
            out, timing = time_runs(fn, repeats)
            status = "ok"
        else:
            status, payload, timing = run_forked(fn, repeats, timeout)
            if status == "ok":
                out = payload
            else:
                rec["reason"] = payload
    except Skip as e:
        status, rec["reason"] = "skipped", str(e)
    except TimeoutError as e:
        status, rec["reason"] = "timeout", str(e)
    except Exception as e:
        status, rec["reason"] = "error", f"{type(e).__name__}: {e}"
        rec["traceback"] = traceback.format_exc(limit=3)
    rec["status"] = status
    if out is not None:
        rec.update(timing)
        rec["objective"] = out.objective
        rec["n_pairs"] = out.n_pairs
        check = check_outcome(inst, out)
        rec["pairs_valid"] = check["valid"]
        rec["problems"] = check["problems"]
        rec["objective_scaled"] = check.get("objective_scaled")
        rec["info"] = {k: v for k, v in out.info.items() if k != "curve"}
    return rec, out


def run_same_k_curve(
    inst: Instance, single: dict[str, Any], repeats: int
) -> tuple[dict[str, Any], Outcome | None]:
    """globalmatch with the cost curve 0..k at the instance's k vs the single solve."""
    rec = base_record(inst, "globalmatch/curve", "curve=True: optimum for every t <= k")
    try:
        out, timing = time_runs(lambda: run_globalmatch(inst, curve=True), repeats)
    except Exception as e:
        rec.update(status="error", reason=f"{type(e).__name__}: {e}")
        return rec, None
    rec.update(timing)
    rec["status"] = "ok"
    rec["ratio_to_single_solve"] = timing["median_s"] / single["median_s"]
    curve = np.asarray(out.info["curve"])
    d = np.diff(curve)
    rec["objective_ok"] = bool(
        round(out.objective * SCALE) == single["objective_scaled"]
        and abs(curve[-1] - out.objective) * SCALE <= 0.5
        and (np.all(np.diff(d) >= -1e-6) if d.size > 1 else True)
    )
    return rec, out


def run_curve(inst: Instance, single: dict[str, Any], single_out: Outcome, repeats: int) -> dict:
    """globalmatch with k=None (the full cost curve up to the maximum cardinality) vs one k."""
    rec = base_record(inst, "globalmatch/k=max", "k=None: curve to the maximum, one run")
    try:
        out, timing = time_runs(lambda: run_globalmatch(inst, k=None), repeats)
    except Exception as e:
        rec.update(status="error", reason=f"{type(e).__name__}: {e}")
        return rec
    rec.update(timing)
    rec["status"] = "ok"
    rec["k_max"] = out.n_pairs
    rec["ratio_to_single_solve"] = timing["median_s"] / single["median_s"]
    curve = np.asarray(out.info["curve"])
    rec["curve_len"] = int(curve.shape[0])
    # Quality: curve[t] against independent OR-tools solves at a few t; the single solve's
    # curve must be the prefix of the full one; convexity.
    k_max = out.n_pairs
    ts = sorted({0, 1, inst.k // 4, inst.k // 2, inst.k, (inst.k + k_max) // 2, k_max})
    checks = []
    for t in ts:
        t0 = time.perf_counter()
        ref = run_ortools_mcf(inst, k=t).objective if t > 0 else 0.0
        checks.append(
            {
                "t": t,
                "curve": float(curve[t]),
                "ortools": ref,
                "ortools_s": time.perf_counter() - t0,
                "ok": bool(abs(curve[t] - ref) * SCALE <= 0.5),
            }
        )
    single_curve = np.asarray(single_out.info["curve"])  # the same-k curve run
    prefix_ok = bool(np.allclose(single_curve, curve[: single_curve.shape[0]], atol=1e-6))
    d = np.diff(curve)
    convex_ok = bool(np.all(np.diff(d) >= -1e-6)) if d.size > 1 else True
    rec["curve_checks"] = checks
    rec["prefix_of_single_ok"] = prefix_ok
    rec["convex_ok"] = convex_ok
    rec["objective_ok"] = all(c["ok"] for c in checks) and prefix_ok and convex_ok
    return rec


MEMORY_CHILD = r"""
import json, resource, sys, time
import numpy as np
d = sys.argv[1]
meta = json.load(open(d + "/meta.json"))
rows = np.load(d + "/rows.npy"); cols = np.load(d + "/cols.npy"); values = np.load(d + "/values.npy")
import globalmatch as gm

def status(field):
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith(field + ":"):
                return int(line.split()[1]) * 1024

cost = gm.SparseCost(tuple(meta["shape"]), rows, cols, values)
rss0, hwm0 = status("VmRSS"), status("VmHWM")
try:  # reset the high-water mark to the current RSS (Linux >= 4.0)
    with open("/proc/self/clear_refs", "w") as f:
        f.write("5")
    reset = True
except OSError:
    reset = False
hwm_reset = status("VmHWM")
t = time.perf_counter()
res = gm.solve_assignment(cost, k=meta["k"])
t = time.perf_counter() - t
print(json.dumps({"rss_before": rss0, "hwm_before": hwm0, "hwm_reset": reset,
                  "hwm_after_reset": hwm_reset, "hwm_after": status("VmHWM"),
                  "ru_maxrss": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024,
                  "solve_s": t, "cost": float(res.cost), "k": int(res.k)}))
"""


def run_memory(inst: Instance, timeout: float) -> dict[str, Any]:
    """RSS high-water of one globalmatch solve in a fresh subprocess, minus the baseline."""
    rec = base_record(inst, "globalmatch/memory", "RSS high-water of one solve, fresh process")
    rec["input_bytes"] = inst.input_bytes
    with tempfile.TemporaryDirectory(prefix="gm_bench_mem_") as d:
        np.save(f"{d}/rows.npy", inst.rows)
        np.save(f"{d}/cols.npy", inst.cols)
        np.save(f"{d}/values.npy", inst.values)
        Path(f"{d}/meta.json").write_text(json.dumps({"shape": list(inst.shape), "k": inst.k}))
        try:
            proc = subprocess.run(
                [sys.executable, "-c", MEMORY_CHILD, d],
                capture_output=True,
                text=True,
                timeout=timeout,
            )
        except subprocess.TimeoutExpired:
            rec.update(status="timeout", reason=f"no answer within {timeout:.0f} s")
            return rec
    if proc.returncode != 0:
        rec.update(status="error", reason=proc.stderr.strip().splitlines()[-1:])
        return rec
    m = json.loads(proc.stdout.strip().splitlines()[-1])
    # VmHWM, not getrusage's ru_maxrss: on Linux ru_maxrss survives exec, so a child of a big
    # process starts with its parent's high-water mark and would hide the solve's peak.
    base = m["rss_before"] if m["hwm_reset"] else max(m["rss_before"], m["hwm_before"])
    delta = m["hwm_after"] - base
    rec.update(
        status="ok",
        baseline_rss_bytes=m["rss_before"],
        highwater_reset=m["hwm_reset"],
        peak_rss_bytes=m["hwm_after"],
        solve_extra_bytes=delta,
        extra_over_input=delta / inst.input_bytes,
        ru_maxrss_bytes=m["ru_maxrss"],
        median_s=m["solve_s"],
        n_runs=1,
        objective=m["cost"],
        n_pairs=m["k"],
    )
    return rec


def run_instance(
    spec: InstanceSpec,
    repeats: int,
    solver_filter: Callable[[str], bool],
    emit: Callable[[dict[str, Any]], None],
) -> None:
    t_build = time.perf_counter()
    inst = build_instance(spec)
    t_build = time.perf_counter() - t_build
    print(
        f"\n== {inst.name}: shape {inst.shape}, nnz {inst.nnz:,}, constraint {inst.constraint}, "
        f"k {inst.k} (built in {t_build:.1f} s)",
        flush=True,
    )
    have_gm = globalmatch_available()
    records: list[dict[str, Any]] = []

    # globalmatch first (it is the reference); memory child before the in-process runs so that
    # a pathologically slow solve is caught by the child's time-out.
    gm_rec: dict[str, Any] | None = None
    gm_out: Outcome | None = None
    if spec.memory and have_gm and not inst.is_dense:
        mem = run_memory(inst, timeout=TIMEOUTS["memory_child"])
        print(f"  globalmatch/memory: {mem.get('status')} {mem.get('reason', '')}", flush=True)
        records.append(mem)
        if mem["status"] != "ok":
            gm_rec = base_record(inst, "globalmatch", "solve_assignment")
            gm_rec.update(status="skipped", reason=f"memory child: {mem.get('reason')}")
    if gm_rec is None:
        if have_gm:
            gm_rec, gm_out = solve_record(
                inst,
                "globalmatch",
                "solve_assignment (SSP, Rust), curve=False",
                lambda: run_globalmatch(inst, curve=False),
                repeats,
                None,
            )
            if gm_out is not None:
                gm_rec["info"]["nit"] = gm_out.info.get("nit")
        else:
            gm_rec = base_record(inst, "globalmatch", "solve_assignment")
            gm_rec.update(status="unavailable", reason="import globalmatch failed (not built)")
    records.insert(0, gm_rec)
    _progress(gm_rec)

    names = spec.solvers if spec.solvers is not None else tuple(PEERS)
    for name in PEERS:
        if not solver_filter(name):
            continue
        peer = PEERS[name]
        if name not in names:
            rec = base_record(inst, name, peer.formulation)
            rec.update(status="skipped", reason="not in this instance's solver list (size)")
            records.append(rec)
            continue
        rec, _ = solve_record(
            inst,
            name,
            peer.formulation,
            (lambda p=peer: p.run(inst)),
            repeats,
            peer.guard(inst),
            peer.precheck,
        )
        records.append(rec)
        _progress(rec)

    # Reference objective: globalmatch's (exact, from its pairs), else a trusted peer.
    ref_name, ref_val = None, None
    if gm_rec.get("status") == "ok" and gm_rec.get("pairs_valid"):
        ref_name, ref_val = "globalmatch", gm_rec["objective_scaled"]
    else:
        for cand in REFERENCE_ORDER:
            r = next((x for x in records if x["solver"] == cand), None)
            if r and r.get("status") == "ok" and r.get("pairs_valid"):
                ref_name, ref_val = cand, r["objective_scaled"]
                break
    gm_time = gm_rec.get("median_s") if gm_rec.get("status") == "ok" else None
    for r in records:
        if r["solver"].startswith("globalmatch/"):
            continue
        r["reference"] = ref_name
        if r.get("status") == "ok":
            same = ref_val is not None and r["objective_scaled"] == ref_val
            r["objective_ok"] = bool(same and r["pairs_valid"])
            if ref_val is not None:
                r["objective_diff"] = (r["objective_scaled"] - ref_val) / SCALE
            if gm_time:
                r["ratio_to_globalmatch"] = r["median_s"] / gm_time
    if gm_out is not None:
        same_k, same_k_out = run_same_k_curve(inst, gm_rec, repeats)
        _progress(same_k)
        records.append(same_k)
        if spec.curve and same_k_out is not None and inst.constraint == "k":
            curve = run_curve(inst, gm_rec, same_k_out, repeats)
            _progress(curve)
            records.append(curve)
    for r in records:
        r["build_s"] = t_build
        emit(r)
    inst.release()


def _progress(rec: dict[str, Any]) -> None:
    if rec.get("status") == "ok":
        print(
            f"  {rec['solver']:<18} {rec['median_s']:9.4f} s  (n={rec['n_runs']}) "
            f"obj {rec.get('objective', float('nan')):.6f}",
            flush=True,
        )
    else:
        print(f"  {rec['solver']:<18} {rec['status']}: {rec.get('reason', '')}", flush=True)


# --------------------------------------------------------------------------------------
# Output
# --------------------------------------------------------------------------------------


def _fmt_s(x: float | None) -> str:
    if x is None:
        return ""
    return f"{x:.4f}" if x < 1 else f"{x:.3g}" if x < 100 else f"{x:.0f}"


def markdown_table(records: list[dict[str, Any]]) -> str:
    lines = [
        "| instance | solver | median s | min-max s | runs | ratio to globalmatch | objective ok | note |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in records:
        st = r.get("status")
        note = ""
        ok = ""
        ratio = ""
        if st == "ok":
            med = _fmt_s(r.get("median_s"))
            spread = f"{_fmt_s(r['min_s'])}-{_fmt_s(r['max_s'])}" if "min_s" in r else ""
            runs = str(r.get("n_runs", ""))
            if r.get("warmup_included"):
                runs += " (incl. warm-up)"
            if "ratio_to_globalmatch" in r:
                ratio = f"{r['ratio_to_globalmatch']:.2f}"
            if r["solver"] == "globalmatch":
                ratio = "1"
                ok = "yes" if r.get("pairs_valid") else "**NO: " + "; ".join(r["problems"]) + "**"
                note = f"nit {r.get('info', {}).get('nit')}"
            elif r["solver"] == "globalmatch/curve":
                ok = "yes" if r.get("objective_ok") else "**NO**"
                note = f"same k with the curve: {r['ratio_to_single_solve']:.2f}x the single solve"
            elif r["solver"] == "globalmatch/k=max":
                ok = "yes" if r.get("objective_ok") else "**NO**"
                last = r["curve_checks"][-1]
                note = (
                    f"k=None -> {r['k_max']} pairs; {r['ratio_to_single_solve']:.1f}x the "
                    f"single solve (OR-tools at t={last['t']}: {last['ortools_s']:.3g} s, one run); "
                    f"curve checked at t={[c['t'] for c in r['curve_checks']]}"
                )
            elif r["solver"] == "globalmatch/memory":
                note = (
                    f"extra RSS {r['solve_extra_bytes'] / 1e9:.2f} GB = "
                    f"{r['extra_over_input']:.2f}x input ({r['input_bytes'] / 1e9:.2f} GB)"
                )
            else:
                if r.get("objective_ok"):
                    ok = "yes"
                else:
                    why = list(r.get("problems", []))
                    if r.get("objective_diff"):
                        why.append(f"diff {r['objective_diff']:+.6f} vs {r.get('reference')}")
                    ok = "**NO: " + "; ".join(why) + "**"
                if r.get("reference") not in (None, "globalmatch"):
                    note = f"ref {r['reference']}"
                frac = r.get("info", {}).get("max_fractional_part")
                if frac:
                    note += f" frac {frac:.2g}"
        else:
            med = spread = runs = ""
            note = f"{st}: {r.get('reason', '')}"
        lines.append(
            f"| {r['instance']} | {r['solver']} | {med} | {spread} | {runs} | {ratio} | {ok} | {note} |"
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="small sizes only (smoke run, < 1 min)")
    ap.add_argument(
        "--only",
        default=None,
        help="comma-separated fnmatch patterns of instance and/or solver names "
        "(globalmatch always runs: it is the reference)",
    )
    ap.add_argument(
        "--repeats", type=int, default=None, help="timed runs after the warm-up (5; 3 with --quick)"
    )
    ap.add_argument("--out", type=Path, default=DEFAULT_OUT, help="JSON lines output file")
    ap.add_argument("--table", type=Path, default=None, help="also write the markdown table here")
    args = ap.parse_args(argv)
    if args.repeats is None:
        args.repeats = 3 if args.quick else 5
    if args.repeats < 1:
        ap.error("--repeats must be >= 1")
    if args.quick:
        TIMEOUTS.update(mwfbm_band=5.0, padded=60.0, ortools_huge=60.0, memory_child=60.0)

    grid = quick_grid() if args.quick else full_grid()
    pats = [p.strip() for p in args.only.split(",")] if args.only else []
    inst_pats = [p for p in pats if any(fnmatch.fnmatch(s.name, p) for s in grid)]
    solver_pats = [p for p in pats if any(fnmatch.fnmatch(n, p) for n in PEERS)]
    unknown = set(pats) - set(inst_pats) - set(solver_pats)
    if unknown:
        names = [s.name for s in grid] + list(PEERS)
        ap.error(f"--only: {sorted(unknown)} match nothing; names: {', '.join(names)}")
    if inst_pats:
        grid = [s for s in grid if any(fnmatch.fnmatch(s.name, p) for p in inst_pats)]

    def solver_filter(name: str) -> bool:
        return not solver_pats or any(fnmatch.fnmatch(name, p) for p in solver_pats)

    env = env_info()
    run_id = time.strftime("%Y-%m-%dT%H:%M:%S")
    print(f"environment: {json.dumps(env)}")
    if not globalmatch_available():
        print("WARNING: globalmatch is not importable; peers are compared among themselves.")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    records: list[dict[str, Any]] = []
    t_all = time.perf_counter()
    with open(args.out, "a") as fh:

        def emit(rec: dict[str, Any]) -> None:
            rec = {"run": run_id, **rec, "env": env}
            fh.write(json.dumps(rec, default=_json_default) + "\n")
            fh.flush()
            records.append(rec)

        for spec in grid:
            run_instance(spec, args.repeats, solver_filter, emit)
    total = time.perf_counter() - t_all

    table = markdown_table(records)
    print(f"\n{table}\n\ntotal {total:.0f} s; JSON lines appended to {args.out}")
    if args.table:
        args.table.write_text(table + "\n")
    bad = [
        r
        for r in records
        if r.get("status") == "ok"
        and not (
            r.get("objective_ok")
            or (r["solver"] == "globalmatch" and r.get("pairs_valid"))
            or r["solver"] == "globalmatch/memory"
        )
    ]
    if bad:
        print("\n!!! OBJECTIVE DISAGREEMENT OR INVALID MATCHING:", file=sys.stderr)
        for r in bad:
            print(
                f"!!!   {r['instance']} / {r['solver']}: objective {r.get('objective')} "
                f"(scaled {r.get('objective_scaled')}), reference {r.get('reference')}, "
                f"diff {r.get('objective_diff')}, problems {r.get('problems')}",
                file=sys.stderr,
            )
        return 1
    return 0


def _json_default(o: Any) -> Any:
    if isinstance(o, np.bool_):
        return bool(o)
    if isinstance(o, np.integer):
        return int(o)
    if isinstance(o, np.floating):
        return float(o)
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, float) and math.isnan(o):
        return None
    raise TypeError(type(o).__name__)


if __name__ == "__main__":
    sys.exit(main())
