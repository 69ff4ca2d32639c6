"""The one harness every benchmark script imports.

- where the data is (:func:`data_root`) and what machine ran (:func:`env_info`);
- timing (:func:`measure`): a warm-up, then the median and spread of ``repeats`` timed runs;
  :class:`Stopwatch` for the stages of a single run;
- child processes with a time-out (:func:`run_in_child`, :func:`run_command`): a slow or
  hanging peer is recorded as ``"timeout"`` and killed, the run goes on;
- results (:class:`Table`, :func:`write_results`, :func:`read_results`): one JSON schema,
  ``{"script", "command", "env", "tables": [{"title", "columns", "rows", "notes"}]}``, written
  to ``benchmarks/results/<script>.json`` (``--quick`` runs to ``results/quick/``), never into
  the working directory. ``docs/_ext/gm_bench.py`` renders these files into the docs.
"""

from __future__ import annotations

import gc
import json
import math
import multiprocessing as mp
import os
import platform
import subprocess
import sys
import time
import traceback
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from datetime import datetime, timezone
from importlib import metadata
from pathlib import Path
from typing import Any

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
RESULTS = HERE / "results"
SCHEMA = 1

Clock = Callable[[], float]


# --------------------------------------------------------------------------------------
# Data and environment
# --------------------------------------------------------------------------------------


def data_root() -> Path:
    """The shared data: ``$GLOBALMATCH_DATA``, else ``../shared/data`` beside the checkout."""
    env = os.environ.get("GLOBALMATCH_DATA")
    return Path(env) if env else REPO.parent / "shared" / "data"


def dataset(name: str) -> Path:
    """One data set's folder under :func:`data_root`; a clear error when it is missing."""
    path = data_root() / name
    if not path.is_dir():
        raise FileNotFoundError(
            f"data set {name!r} not found at {path}: set GLOBALMATCH_DATA to the shared data folder"
        )
    return path


def _cpu_model() -> str:
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def _git_commit() -> str | None:
    try:
        out = subprocess.run(
            ["git", "-C", str(REPO), "rev-parse", "--short=12", "HEAD"],
            capture_output=True,
            text=True,
            timeout=10,
        )
        if out.returncode != 0:
            return None
        dirty = subprocess.run(
            ["git", "-C", str(REPO), "status", "--porcelain", "--untracked-files=no"],
            capture_output=True,
            text=True,
            timeout=10,
        ).stdout.strip()
        return out.stdout.strip() + ("+dirty" if dirty else "")
    except (OSError, subprocess.SubprocessError):
        return None


def package_version(dist: str) -> str | None:
    """The installed version of a distribution (``None`` when it is not installed)."""
    try:
        return metadata.version(dist)
    except metadata.PackageNotFoundError:
        return None


def _globalmatch_version() -> str | None:
    try:
        import globalmatch

        return str(getattr(globalmatch, "__version__", "?"))
    except Exception:
        return None


def env_info(peers: Iterable[str] = ()) -> dict[str, Any]:
    """Machine, cores, load average at start, date, Python, numpy, peers' versions, commit.

    ``peers`` are distribution names (``"ortools"``, ``"opencv-python-headless"``); each is
    recorded with its installed version, ``None`` when it is missing.
    """
    try:
        load = [round(x, 2) for x in os.getloadavg()]
    except OSError:
        load = None
    versions = {"numpy": package_version("numpy"), "globalmatch": _globalmatch_version()}
    versions.update({p: package_version(p) for p in peers})
    return {
        "date": datetime.now(timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ"),
        "machine": f"{platform.machine()}, {_cpu_model()}",
        "system": f"{platform.system()} {platform.release()}",
        "cores": os.cpu_count(),
        "load_average": load,
        "python": platform.python_version(),
        "commit": _git_commit(),
        "versions": versions,
    }


# --------------------------------------------------------------------------------------
# Timing
# --------------------------------------------------------------------------------------


def _quantile(sorted_xs: Sequence[float], q: float) -> float:
    """Linear-interpolation quantile of sorted values (numpy's default method)."""
    if not sorted_xs:
        return math.nan
    pos = q * (len(sorted_xs) - 1)
    lo = math.floor(pos)
    hi = min(lo + 1, len(sorted_xs) - 1)
    return sorted_xs[lo] + (sorted_xs[hi] - sorted_xs[lo]) * (pos - lo)


@dataclass(frozen=True)
class Measurement:
    """The timing of one benchmarked call: median and spread of the timed runs (seconds).

    ``value`` is what the last run returned (checked outside the timed region); the warm-up
    is never one of ``samples`` unless ``warmup_included`` says so (a run too long to repeat).
    """

    samples: tuple[float, ...]
    warmup_s: float | None
    warmup_included: bool = False
    value: Any = field(default=None, repr=False, compare=False)

    @property
    def n_runs(self) -> int:
        return len(self.samples)

    @property
    def median_s(self) -> float:
        return _quantile(sorted(self.samples), 0.5)

    @property
    def min_s(self) -> float:
        return min(self.samples)

    @property
    def max_s(self) -> float:
        return max(self.samples)

    @property
    def iqr_s(self) -> tuple[float, float]:
        xs = sorted(self.samples)
        return _quantile(xs, 0.25), _quantile(xs, 0.75)

    def to_dict(self) -> dict[str, Any]:
        q1, q3 = self.iqr_s
        return {
            "median_s": self.median_s,
            "min_s": self.min_s,
            "max_s": self.max_s,
            "q1_s": q1,
            "q3_s": q3,
            "n_runs": self.n_runs,
            "warmup_s": self.warmup_s,
            "warmup_included": self.warmup_included,
        }


def measure(
    fn: Callable[[], Any],
    repeats: int = 5,
    *,
    warmup: bool = True,
    max_total_s: float | None = None,
    min_repeats: int = 3,
    setup: Callable[[], Any] | None = None,
    clock: Clock = time.perf_counter,
) -> Measurement:
    """Call ``fn`` once to warm up, then ``repeats`` timed times; the median and spread.

    ``max_total_s`` bounds the time spent on timed runs for slow calls: when the warm-up
    says that ``repeats`` runs would exceed it, only ``max(min_repeats, budget / warm-up)``
    runs are made (the record's ``n_runs`` says how many); when the warm-up alone exceeds
    the budget it counts as the one sample. ``setup`` runs, untimed, before every call
    (e.g. to restore a solver's state). ``clock`` is the time source (a fake in tests).
    """
    if repeats < 1:
        raise ValueError(f"`repeats` must be >= 1, got {repeats}")
    warm_s: float | None = None
    out: Any = None
    n = repeats
    samples: list[float] = []
    included = False
    if warmup:
        gc.collect()
        if setup is not None:
            setup()
        t0 = clock()
        out = fn()
        warm_s = clock() - t0
        if max_total_s is not None and warm_s * repeats > max_total_s:
            if warm_s >= max_total_s:
                samples.append(warm_s)
                included = True
                n = 0
            else:
                n = max(min(min_repeats, repeats), int(max_total_s // warm_s))
                n = min(n, repeats)
    for _ in range(n):
        out = None
        gc.collect()
        if setup is not None:
            setup()
        t0 = clock()
        out = fn()
        samples.append(clock() - t0)
    return Measurement(tuple(samples), warm_s, included, out)


class Stopwatch:
    """Seconds of the named stages of one run: ``with sw("match"): ...``; ``sw.times``."""

    def __init__(self, clock: Clock = time.perf_counter) -> None:
        self.clock = clock
        self.times: dict[str, float] = {}
        self._start = clock()

    def __call__(self, stage: str) -> _Stage:
        return _Stage(self, stage)

    def total(self) -> float:
        return self.clock() - self._start


class _Stage:
    def __init__(self, sw: Stopwatch, name: str) -> None:
        self.sw, self.name = sw, name
        self.t0 = 0.0

    def __enter__(self) -> _Stage:
        self.t0 = self.sw.clock()
        return self

    def __exit__(self, *exc: object) -> None:
        self.sw.times[self.name] = self.sw.times.get(self.name, 0.0) + self.sw.clock() - self.t0


def timed(fn: Callable[[], Any], clock: Clock = time.perf_counter) -> tuple[Any, float]:
    """One call and its seconds (for runs that are a measurement of quality, not of speed)."""
    t0 = clock()
    out = fn()
    return out, clock() - t0


# --------------------------------------------------------------------------------------
# Child processes
# --------------------------------------------------------------------------------------


class Skip(Exception):
    """A solver cannot express an instance, or would exceed the time budget: not run."""


@dataclass(frozen=True)
class ChildResult:
    """``status``: "ok", "timeout", "error" or "skipped"; ``value`` on "ok", else ``reason``."""

    status: str
    value: Any = None
    reason: str = ""

    @property
    def ok(self) -> bool:
        return self.status == "ok"


def _child_entry(conn: Any, fn: Callable[..., Any], args: tuple[Any, ...]) -> None:
    try:
        conn.send(ChildResult("ok", fn(*args)))
    except Skip as e:
        conn.send(ChildResult("skipped", reason=str(e)))
    except BaseException as e:  # everything goes back to the parent
        tb = traceback.format_exc(limit=2).strip().splitlines()[-1]
        conn.send(ChildResult("error", reason=f"{type(e).__name__}: {e} ({tb})"))
    finally:
        conn.close()


def run_in_child(
    fn: Callable[..., Any], *args: Any, timeout: float, method: str = "fork"
) -> ChildResult:
    """``fn(*args)`` in a child process, killed after ``timeout`` seconds.

    ``method="fork"`` shares the parent's arrays copy-on-write (peers); ``"spawn"`` starts a
    fresh interpreter (for code that keeps a thread pool, such as globalmatch's core), and
    then ``fn`` and ``args`` must be picklable. The value must be picklable too.
    """
    ctx = mp.get_context(method)
    parent, child = ctx.Pipe(duplex=False)
    proc = ctx.Process(target=_child_entry, args=(child, fn, args), daemon=True)
    proc.start()
    child.close()
    try:
        if parent.poll(timeout):
            try:
                result: ChildResult = parent.recv()
                return result
            except EOFError:
                proc.join(5)
                return ChildResult("error", reason=f"child died (exit code {proc.exitcode})")
        return ChildResult("timeout", reason=f"no answer within {timeout:g} s (killed)")
    finally:
        if proc.is_alive():
            proc.kill()
        proc.join()
        parent.close()


def run_command(
    cmd: Sequence[str], *, timeout: float, env: dict[str, str] | None = None
) -> ChildResult:
    """A command with a time-out; ``value`` is the ``CompletedProcess`` on exit status 0."""
    try:
        proc = subprocess.run(
            list(cmd), capture_output=True, text=True, timeout=timeout, env=env, check=False
        )
    except subprocess.TimeoutExpired:
        return ChildResult("timeout", reason=f"no answer within {timeout:g} s (killed)")
    if proc.returncode != 0:
        tail = " | ".join(proc.stderr.strip().splitlines()[-2:])
        return ChildResult("error", proc, f"exit {proc.returncode}: {tail}")
    return ChildResult("ok", proc)


def python_env() -> dict[str, str]:
    """The environment for a child ``python``: this checkout's package first on the path."""
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(
        [str(REPO / "python"), *filter(None, [env.get("PYTHONPATH")])]
    )
    return env


# --------------------------------------------------------------------------------------
# Results
# --------------------------------------------------------------------------------------


@dataclass
class Table:
    """One result table: ``rows`` are lists of JSON values in the order of ``columns``."""

    title: str
    columns: list[str]
    rows: list[list[Any]] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    env: dict[str, Any] | None = None  # set when the table comes from an earlier run (merge)

    def add(self, *cells: Any) -> None:
        if len(cells) != len(self.columns):
            raise ValueError(
                f"table {self.title!r}: a row has {len(cells)} cells, expected {len(self.columns)}"
            )
        self.rows.append([plain(c) for c in cells])

    def to_dict(self) -> dict[str, Any]:
        d = {
            "title": self.title,
            "columns": list(self.columns),
            "rows": [list(r) for r in self.rows],
            "notes": list(self.notes),
        }
        if self.env is not None:
            d["env"] = plain(self.env)
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Table:
        rows = [list(r) for r in d["rows"]]
        return cls(d["title"], list(d["columns"]), rows, list(d["notes"]), d.get("env"))


def plain(o: Any) -> Any:
    """JSON-ready: numpy scalars and arrays to Python, NaN and inf to None."""
    if hasattr(o, "tolist") and not isinstance(o, (str, bytes)):
        o = o.tolist()
    if isinstance(o, float) and not math.isfinite(o):
        return None
    if isinstance(o, dict):
        return {str(k): plain(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [plain(v) for v in o]
    if isinstance(o, Path):
        return str(o)
    return o


def results_path(script: str, quick: bool = False) -> Path:
    """``benchmarks/results/<script>.json`` (``results/quick/`` for smoke runs)."""
    return (RESULTS / "quick" if quick else RESULTS) / f"{script}.json"


def write_results(
    script: str,
    env: dict[str, Any],
    tables: Sequence[Table],
    *,
    out: Path | None = None,
    quick: bool = False,
    command: Sequence[str] | None = None,
    merge: bool = False,
) -> Path:
    """Write one results file in the harness schema; return its path.

    The env block gets the load average at the end of the run (``load_average_end``).

    ``merge=True`` (a partial run, such as ``--only``) keeps the file's other tables, each
    with the env block of the run that measured it; tables of the same title are replaced.
    """
    path = Path(out) if out is not None else results_path(script, quick)
    tables = list(tables)
    if merge and path.exists():
        old_doc, old_tables = read_results(path)
        new = {t.title: t for t in tables}
        merged = []
        for t in old_tables:
            if t.title in new:
                merged.append(new.pop(t.title))
            else:
                t.env = t.env or {**old_doc["env"], "command": old_doc["command"]}
                merged.append(t)
        tables = merged + list(new.values())
    cmd = list(sys.argv if command is None else command)
    if cmd:
        cmd[0] = f"benchmarks/{Path(cmd[0]).name}"
    env = dict(env)
    try:
        env.setdefault("load_average_end", [round(x, 2) for x in os.getloadavg()])
    except OSError:
        pass
    doc = {
        "schema": SCHEMA,
        "script": script,
        "command": " ".join(["python", *cmd]),
        "env": plain(env),
        "tables": [t.to_dict() for t in tables],
    }
    validate(doc)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(doc, indent=1, allow_nan=False) + "\n")
    return path


def validate(doc: dict[str, Any]) -> None:
    """Raise ValueError unless ``doc`` follows the harness schema."""
    for key in ("script", "command", "env", "tables"):
        if key not in doc:
            raise ValueError(f"results: missing key {key!r}")
    for t in doc["tables"]:
        for key in ("title", "columns", "rows", "notes"):
            if key not in t:
                raise ValueError(f"results table: missing key {key!r}")
        for r in t["rows"]:
            if len(r) != len(t["columns"]):
                raise ValueError(f"table {t['title']!r}: row {r!r} does not fit the columns")


def read_results(path: Path) -> tuple[dict[str, Any], list[Table]]:
    """The env block and the tables of a results file."""
    doc = json.loads(Path(path).read_text())
    validate(doc)
    return doc, [Table.from_dict(t) for t in doc["tables"]]


def print_table(table: Table) -> None:
    """A plain-text view of a table on stdout (the docs render the JSON)."""
    print(f"\n## {table.title}")
    print(" | ".join(table.columns))
    for r in table.rows:
        print(" | ".join(fmt(c) for c in r))
    for n in table.notes:
        print(f"  note: {n}")


def fmt(x: Any) -> str:
    """A cell as text: seconds and ratios with 3-4 significant digits, None as empty."""
    if x is None:
        return ""
    if isinstance(x, bool):
        return "yes" if x else "no"
    if isinstance(x, float):
        if x == 0 or not math.isfinite(x):
            return f"{x:g}"
        a = abs(x)
        if a >= 1000:
            return f"{x:,.0f}"
        if a >= 100:
            return f"{x:.0f}"
        if a >= 1:
            return f"{x:.3g}"
        return f"{x:.3g}" if a >= 1e-3 else f"{x:.2e}"
    return str(x)


def ratio(a: float | None, b: float | None) -> float | None:
    """``a / b``, or None when either is missing or b is 0."""
    if a is None or b is None or b == 0:
        return None
    return a / b
