"""The ``globalmatch solve`` command line, checked against the API and the brute force."""

from __future__ import annotations

import csv
import json
import subprocess
import sys

import numpy as np
import pytest

import globalmatch as gm
from _oracles import brute_force, from_dense, from_triples, random_instance
from globalmatch.cli import main


def run(argv, capsys):
    """main(argv) in-process: (exit code, stdout, stderr)."""
    try:
        code = main([str(a) for a in argv])
    except SystemExit as e:  # main should return, but accept an explicit exit too
        code = e.code
    code = 0 if code is None else code
    out, err = capsys.readouterr()
    return code, out, err


def read_csv(path):
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    assert rows[0] == ["row", "col", "cost"], rows[0]
    body = rows[1:]
    r = np.array([int(x[0]) for x in body], dtype=np.int64)
    c = np.array([int(x[1]) for x in body], dtype=np.int64)
    v = np.array([float(x[2]) for x in body])
    return r, c, v


def assert_one_line_error(code, err):
    assert code == 2
    assert "Traceback" not in err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].strip()


@pytest.fixture
def dense_problem(tmp_path):
    rng = np.random.default_rng(1)
    cost = rng.normal(size=(5, 7))
    path = tmp_path / "dense.npz"
    np.savez(path, cost=cost)
    return path, cost


@pytest.fixture
def coo_problem(tmp_path):
    rng = np.random.default_rng(2)
    inst = random_instance(rng, 5, 4, 0.6, low=-3, high=3, plant_rows=False)
    path = tmp_path / "coo.npz"
    # stored out of order, int32 indices: the CLI must not care
    order = rng.permutation(inst.nnz)
    np.savez(
        path,
        shape=np.array(inst.shape),
        rows=inst.rows[order].astype(np.int32),
        cols=inst.cols[order].astype(np.int32),
        values=inst.values[order],
    )
    return path, inst


@pytest.mark.parametrize("maximize", [False, True])
def test_solve_dense(dense_problem, tmp_path, capsys, maximize):
    path, cost = dense_problem
    out = tmp_path / "m.csv"
    argv = ["solve", path, "--out", out] + (["--maximize"] if maximize else [])
    code, _, err = run(argv, capsys)
    assert code == 0, err
    r, c, v = read_csv(out)
    res = gm.solve_assignment(cost, maximize=maximize)
    assert np.array_equal(r, res.row_ind) and np.array_equal(c, res.col_ind)
    np.testing.assert_allclose(v, cost[r, c], rtol=1e-12, atol=0)
    bf = brute_force(from_dense(cost), maximize=maximize)
    assert v.sum() == pytest.approx(bf.best[5], rel=1e-12)


def test_solve_dense_with_support_and_k(tmp_path, capsys):
    cost = np.arange(16.0).reshape(4, 4)
    support = np.eye(4, dtype=bool) | np.eye(4, k=1, dtype=bool)
    path = tmp_path / "p.npz"
    np.savez(path, cost=cost, support=support)
    out = tmp_path / "m.csv"
    code, _, err = run(["solve", path, "--k", "2", "--out", out], capsys)
    assert code == 0, err
    r, c, v = read_csv(out)
    assert len(r) == 2 and np.all(support[r, c])
    bf = brute_force(from_dense(cost, support))
    assert v.sum() == bf.best[2]  # 0 + 5 (pairs (0,0), (1,1))


@pytest.mark.parametrize("constraint", ["k", "rows", "free"])
@pytest.mark.parametrize("maximize", [False, True])
def test_solve_coo(coo_problem, tmp_path, capsys, constraint, maximize):
    path, inst = coo_problem
    out = tmp_path / "m.csv"
    argv = ["solve", path, "--constraint", constraint, "--out", out, "--json"]
    if maximize:
        argv.append("--maximize")
    sc = gm.SparseCost(inst.shape, inst.rows, inst.cols, inst.values)
    if constraint == "rows":  # 5 rows, 4 columns: refused, one line, exit 2
        code, _, err = run(argv, capsys)
        assert_one_line_error(code, err)
        assert "rows" in err
        return
    code, stdout, err = run(argv, capsys)
    assert code == 0, err
    res = gm.solve_assignment(sc, constraint=constraint, maximize=maximize)
    r, c, v = read_csv(out)
    assert np.array_equal(r, res.row_ind) and np.array_equal(c, res.col_ind)
    np.testing.assert_array_equal(v, inst.values[inst.lookup(r, c)])
    summary = json.loads(stdout)
    for key in ("k", "cost", "status", "nit", "k_dual", "time"):
        assert key in summary, key
    assert summary["k"] == res.k == len(r)
    assert summary["cost"] == pytest.approx(res.cost, rel=1e-12, abs=1e-12)
    assert summary["cost"] == pytest.approx(v.sum(), rel=1e-12, abs=1e-12)
    assert summary["status"] == "optimal"
    assert summary["nit"] == res.nit
    assert summary["k_dual"] == pytest.approx(res.k_dual, rel=1e-12, abs=1e-12)
    assert isinstance(summary["time"], (int, float)) and summary["time"] >= 0


def test_csv_costs_round_trip(tmp_path, capsys):
    cost = np.array([[0.1 + 1e-13, 1 / 3], [np.pi, -2.0 / 7]])
    path = tmp_path / "p.npz"
    np.savez(path, cost=cost)
    out = tmp_path / "m.csv"
    code, _, err = run(["solve", path, "--out", out], capsys)
    assert code == 0, err
    r, c, v = read_csv(out)
    np.testing.assert_array_equal(v, cost[r, c])  # full precision, not 6 digits


def test_empty_matching_writes_only_the_header(tmp_path, capsys):
    path = tmp_path / "p.npz"
    np.savez(path, cost=np.ones((3, 3)))
    out = tmp_path / "m.csv"
    code, _, err = run(["solve", path, "--constraint", "free", "--out", out], capsys)
    assert code == 0, err
    assert out.read_text().splitlines() == ["row,col,cost"]


# --------------------------------------------------------------------------------------------
# bad files and arguments: exit 2, one line on stderr, no traceback


def bad_files(tmp_path):
    files = {}
    files["missing"] = tmp_path / "does_not_exist.npz"
    text = tmp_path / "text.npz"
    text.write_text("this is not an npz archive\n")
    files["text"] = text
    npy = tmp_path / "array.npy"
    np.save(npy, np.ones((2, 2)))
    files["npy"] = npy
    nokeys = tmp_path / "nokeys.npz"
    np.savez(nokeys, something=np.ones(3))
    files["no-keys"] = nokeys
    nan = tmp_path / "nan.npz"
    np.savez(nan, cost=np.array([[1.0, np.nan], [0.0, 1.0]]))
    files["nan"] = nan
    badsup = tmp_path / "badsup.npz"
    np.savez(badsup, cost=np.ones((2, 2)), support=np.ones((2, 2)))
    files["float-support"] = badsup
    partial = tmp_path / "partial.npz"
    np.savez(partial, shape=np.array([2, 2]), rows=np.array([0]), cols=np.array([1]))
    files["missing-values"] = partial
    oob = tmp_path / "oob.npz"
    np.savez(
        oob,
        shape=np.array([2, 2]),
        rows=np.array([0, 5]),
        cols=np.array([1, 0]),
        values=np.array([1.0, 2.0]),
    )
    files["out-of-range"] = oob
    obj = tmp_path / "object.npz"
    np.savez(obj, cost=np.array([[1, "a"]], dtype=object))
    files["object"] = obj
    truncated = tmp_path / "truncated.npz"
    np.savez(truncated, cost=np.ones((30, 30)))
    truncated.write_bytes(truncated.read_bytes()[:200])
    files["truncated"] = truncated
    return files


BAD = [
    "missing",
    "text",
    "npy",
    "no-keys",
    "nan",
    "float-support",
    "missing-values",
    "out-of-range",
    "object",
    "truncated",
]


@pytest.mark.parametrize("which", BAD)
def test_bad_file(which, tmp_path, capsys):
    path = bad_files(tmp_path)[which]
    out = tmp_path / "m.csv"
    code, _, err = run(["solve", path, "--out", out], capsys)
    assert_one_line_error(code, err)


@pytest.mark.parametrize(
    "extra",
    [
        ["--k", "99"],
        ["--k", "-1"],
        ["--k", "two"],
        ["--constraint", "bogus"],
        ["--constraint", "rows", "--k", "1"],
    ],
    ids=["k-too-large", "k-negative", "k-text", "bad-constraint", "k-with-rows"],
)
def test_bad_arguments(extra, dense_problem, tmp_path, capsys):
    path, _ = dense_problem
    code, _, err = run(["solve", path, "--out", tmp_path / "m.csv", *extra], capsys)
    assert code == 2
    assert "Traceback" not in err and err.strip()


def test_infeasible_k_names_the_maximum(tmp_path, capsys):
    path = tmp_path / "p.npz"
    inst = from_triples((3, 3), [0, 1, 2], [0, 0, 1], [1.0, 2.0, 3.0])
    np.savez(path, shape=np.array(inst.shape), rows=inst.rows, cols=inst.cols, values=inst.values)
    code, _, err = run(["solve", path, "--k", "3", "--out", tmp_path / "m.csv"], capsys)
    assert_one_line_error(code, err)
    assert "2" in err


# --------------------------------------------------------------------------------------------
# a real process


def test_python_dash_m(dense_problem, tmp_path):
    path, cost = dense_problem
    out = tmp_path / "m.csv"
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "globalmatch",
            "solve",
            str(path),
            "--out",
            str(out),
            "--json",
            "--maximize",
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stderr
    summary = json.loads(proc.stdout)
    res = gm.solve_assignment(cost, maximize=True)
    assert summary["k"] == res.k and summary["cost"] == pytest.approx(res.cost, rel=1e-12)
    r, c, _ = read_csv(out)
    assert np.array_equal(r, res.row_ind) and np.array_equal(c, res.col_ind)


def test_python_dash_m_bad_file(tmp_path):
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"\x00\x01garbage")
    proc = subprocess.run(
        [sys.executable, "-m", "globalmatch", "solve", str(bad), "--out", str(tmp_path / "o")],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert_one_line_error(proc.returncode, proc.stderr)
    assert proc.stdout == ""


@pytest.mark.parametrize("maximize", [False, True])
def test_solve_without_out_prints_the_status_the_objective_and_the_pairs(
    dense_problem, capsys, maximize
):
    path, cost = dense_problem
    code, out, err = run(["solve", path] + (["--maximize"] if maximize else []), capsys)
    assert code == 0, err
    head, header, *body = out.strip().splitlines()
    bf = brute_force(from_dense(cost), maximize=maximize)
    assert head.startswith("optimal: 5 pairs, ")
    assert float(head.split(" cost ")[1].split()[0]) == pytest.approx(bf.best[5], rel=1e-9)
    assert header == "row,col,cost"
    rows = np.array([[int(x) for x in line.split(",")[:2]] for line in body])
    values = np.array([float(line.split(",")[2]) for line in body])
    np.testing.assert_array_equal(values, cost[rows[:, 0], rows[:, 1]])
    assert values.sum() == pytest.approx(bf.best[5], rel=1e-12)
    assert len(set(rows[:, 0])) == len(set(rows[:, 1])) == 5


def test_solve_json_without_out_holds_the_pairs(coo_problem, capsys):
    path, inst = coo_problem
    code, out, err = run(["solve", path, "--constraint", "free", "--json"], capsys)
    assert code == 0, err
    summary = json.loads(out)  # one object, nothing else on stdout
    bf = brute_force(inst)
    best = float(np.nanmin(bf.best))  # free: the best over every k
    pairs = np.array(summary["pairs"], dtype=np.int64).reshape(-1, 2)
    assert summary["status"] == "optimal" and summary["success"] is True
    assert summary["objective"] == pytest.approx(best, rel=1e-12, abs=1e-12)
    values = inst.values[inst.lookup(pairs[:, 0], pairs[:, 1])]
    np.testing.assert_array_equal(summary["pair_costs"], values)
    assert values.sum() == pytest.approx(best, rel=1e-12, abs=1e-12)
    assert "out" not in summary
