"""The benchmark harness (benchmarks/harness.py) and the docs renderer of its results
(docs/_ext/gm_bench.py): timing records from a fake clock, the child-process time-out, the JSON
schema round trip, a results file rendered into a table."""

from __future__ import annotations

import importlib.util
import json
import sys
import time
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


def _load(name: str, path: Path):
    spec = importlib.util.spec_from_file_location(name, path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module  # dataclasses and pickling look the module up by name
    spec.loader.exec_module(module)
    return module


harness = _load("harness", REPO / "benchmarks" / "harness.py")
gm_bench = _load("gm_bench", REPO / "docs" / "_ext" / "gm_bench.py")


class FakeClock:
    """A clock that each call to the benchmarked function advances by the next duration."""

    def __init__(self, durations: list[float]) -> None:
        self.now = 0.0
        self.durations = list(durations)
        self.calls = 0

    def __call__(self) -> float:
        return self.now

    def work(self) -> int:
        self.now += self.durations[self.calls]
        self.calls += 1
        return self.calls


def test_measure_excludes_the_warm_up_and_takes_the_median():
    clock = FakeClock([100.0, 3.0, 1.0, 5.0, 2.0, 4.0])  # the warm-up takes 100 s
    m = harness.measure(clock.work, repeats=5, clock=clock)
    assert clock.calls == 6
    assert m.samples == (3.0, 1.0, 5.0, 2.0, 4.0)
    assert m.warmup_s == 100.0 and not m.warmup_included
    assert (m.median_s, m.min_s, m.max_s, m.n_runs) == (3.0, 1.0, 5.0, 5)
    assert m.iqr_s == (2.0, 4.0)
    assert m.value == 6  # the last run's result
    d = m.to_dict()
    assert d["median_s"] == 3.0 and d["q1_s"] == 2.0 and d["q3_s"] == 4.0 and d["n_runs"] == 5


def test_measure_runs_fewer_repeats_past_its_budget():
    clock = FakeClock([10.0, 10.0, 10.0, 10.0, 10.0, 10.0])
    m = harness.measure(clock.work, repeats=5, max_total_s=30.0, clock=clock)
    assert m.n_runs == 3 and clock.calls == 4  # 3 timed runs fit in 30 s

    clock = FakeClock([50.0])
    m = harness.measure(clock.work, repeats=5, max_total_s=30.0, clock=clock)
    assert m.warmup_included and m.samples == (50.0,) and clock.calls == 1


def test_measure_setup_runs_untimed_before_each_call():
    clock = FakeClock([1.0] * 6)
    seen = []

    def setup() -> None:
        clock.now += 1000.0  # untimed work
        seen.append(clock.calls)

    m = harness.measure(clock.work, repeats=5, setup=setup, clock=clock)
    assert m.samples == (1.0,) * 5
    assert seen == [0, 1, 2, 3, 4, 5]


def test_measure_rejects_no_repeats():
    with pytest.raises(ValueError, match="repeats"):
        harness.measure(lambda: None, repeats=0)


def test_stopwatch_sums_stages_on_its_clock():
    clock = FakeClock([2.0, 3.0, 4.0])
    sw = harness.Stopwatch(clock=clock)
    with sw("a"):
        clock.work()
    with sw("b"):
        clock.work()
    with sw("a"):
        clock.work()
    assert sw.times == {"a": 6.0, "b": 3.0}
    assert sw.total() == 9.0


def _sleep_forever() -> None:
    time.sleep(3600)


def _double(x: int) -> int:
    return 2 * x


def _fail() -> None:
    raise RuntimeError("wrong answer")


def _skip() -> None:
    raise harness.Skip("not applicable")


# The benchmarks fork their peers; Python >= 3.12 warns on a fork once the test process has
# threads (globalmatch's pool, started by other tests), which this checks nothing about.
fork_ok = pytest.mark.filterwarnings("ignore:.*use of fork\\(\\) may lead to deadlocks")


@fork_ok
def test_child_timeout_kills_a_hanging_peer():
    res = harness.run_in_child(_sleep_forever, timeout=0.5)
    assert res.status == "timeout" and not res.ok
    assert "0.5 s" in res.reason


@fork_ok
def test_child_returns_value_error_and_skip():
    assert harness.run_in_child(_double, 21, timeout=60).value == 42
    err = harness.run_in_child(_fail, timeout=60)
    assert err.status == "error" and "RuntimeError: wrong answer" in err.reason
    skip = harness.run_in_child(_skip, timeout=60)
    assert skip.status == "skipped" and skip.reason == "not applicable"


def test_command_timeout():
    res = harness.run_command([sys.executable, "-c", "import time; time.sleep(60)"], timeout=0.5)
    assert res.status == "timeout"
    bad = harness.run_command([sys.executable, "-c", "raise SystemExit(3)"], timeout=60)
    assert bad.status == "error" and "exit 3" in bad.reason


def _env() -> dict:
    return {
        "date": "2026-12-22T03:00:00Z",
        "machine": "x86_64, Test CPU",
        "system": "Linux 6",
        "cores": 2,
        "load_average": [1.5, 1.0, 0.5],
        "python": "3.11.7",
        "commit": "abc123",
        "versions": {"numpy": "2.4.6", "lapcpp": "1.0.0", "missing-peer": None},
    }


def test_results_round_trip(tmp_path):
    t = harness.Table("dense1000: k = 600", ["solver", "median s", "ok"])
    t.add("globalmatch", 0.25, True)
    t.add("peer", float("nan"), False)  # NaN becomes null
    t.notes.append("globalmatch is slower than peer here")
    path = harness.write_results("bench_x", _env(), [t], out=tmp_path / "x.json", command=["x"])
    doc, tables = harness.read_results(path)
    assert doc["script"] == "bench_x"
    assert {k: v for k, v in doc["env"].items() if k != "load_average_end"} == _env()
    assert len(doc["env"]["load_average_end"]) == 3
    assert tables[0].to_dict() == {
        "title": "dense1000: k = 600",
        "columns": ["solver", "median s", "ok"],
        "rows": [["globalmatch", 0.25, True], ["peer", None, False]],
        "notes": ["globalmatch is slower than peer here"],
    }


def test_results_merge_keeps_other_tables_with_their_env(tmp_path):
    out = tmp_path / "x.json"
    a, b = harness.Table("a", ["v"], [[1]]), harness.Table("b", ["v"], [[2]])
    harness.write_results("bench_x", _env(), [a, b], out=out)
    later = {**_env(), "date": "2026-12-23T00:00:00Z"}
    harness.write_results("bench_x", later, [harness.Table("b", ["v"], [[3]])], out=out, merge=True)
    doc, tables = harness.read_results(out)
    assert [t.title for t in tables] == ["a", "b"]
    assert tables[0].env["date"] == _env()["date"] and tables[0].rows == [[1]]
    assert tables[0].env["command"].startswith("python benchmarks/")
    assert tables[1].env is None and tables[1].rows == [[3]]
    assert doc["env"]["date"] == "2026-12-23T00:00:00Z"


def test_table_rejects_a_row_of_the_wrong_width():
    t = harness.Table("t", ["a", "b"])
    with pytest.raises(ValueError, match="1 cells, expected 2"):
        t.add(1)
    with pytest.raises(ValueError, match="missing key 'tables'"):
        harness.validate({"script": "s", "command": "c", "env": {}})


def test_default_results_path_is_in_benchmarks_results():
    assert harness.results_path("bench_x") == REPO / "benchmarks" / "results" / "bench_x.json"
    assert harness.results_path("bench_x", quick=True).parent.name == "quick"


def test_docs_renderer_turns_a_results_file_into_a_table(tmp_path):
    t = harness.Table("dense1000: k = 600", ["solver", "median s", "note"])
    t.add("globalmatch", 0.01234, "a | b")
    t.add("lapcpp", None, "timeout: no answer within 60 s")
    t.notes.append("globalmatch is slower than lapcpp here: 1.20x its median time")
    results = tmp_path / "results"
    harness.write_results("bench_x", _env(), [t], out=results / "bench_x.json", command=["x"])
    bench = tmp_path / "bench"
    bench.mkdir()
    (bench / "bench_x.py").write_text('"""Time X against Y.\n\nMore words."""\n')
    (bench / "bench_y.py").write_text('"""Time Y."""\n')
    pages = gm_bench.write_pages(tmp_path / "out", bench=bench, results=results)
    assert [p.name for p in pages] == ["bench_x.md", "bench_y.md"]
    text = pages[0].read_text()
    lines = text.splitlines()
    header = lines.index("| solver | median s | note |")
    assert lines[header + 1] == "|---|---|---|"
    assert lines[header + 2] == "| globalmatch | 0.0123 | a \\| b |"
    assert lines[header + 3] == "| lapcpp |  | timeout: no answer within 60 s |"
    assert "## dense1000: k = 600" in lines
    assert "- globalmatch is slower than lapcpp here: 1.20x its median time" in lines
    assert "- date: 2026-12-22T03:00:00Z" in lines
    assert any("load average at start (1, 5, 15 min): 1.5, 1, 0.5" in x for x in lines)
    assert any(x.startswith("- versions: numpy 2.4.6, lapcpp 1.0.0") for x in lines)
    assert "- not installed (their rows say so): missing-peer" in lines
    assert lines[0] == "# bench_x.py" and "Time X against Y." in lines
    missing = pages[1].read_text()
    assert "No results file" in missing and "python benchmarks/bench_y.py" in missing


def test_every_committed_results_file_follows_the_schema():
    for path in sorted((REPO / "benchmarks" / "results").glob("*.json")):
        doc = json.loads(path.read_text())
        harness.validate(doc)
        assert (REPO / "benchmarks" / f"{doc['script']}.py").is_file(), path
