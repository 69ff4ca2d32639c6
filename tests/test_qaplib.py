"""QAPLIB reader and the exact solver on small staged instances with proven optima."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

import globalmatch as gm
from globalmatch.io import qaplib as io_qaplib


def data_root() -> Path:
    env = os.environ.get("GLOBALMATCH_DATA")
    if env:
        return Path(env)
    return Path(__file__).resolve().parents[1].parent / "shared" / "data"


QAPLIB = data_root() / "qaplib_small"
needs_data = pytest.mark.skipif(not QAPLIB.is_dir(), reason="qaplib_small not staged")


def instance(name):
    return io_qaplib.read_instance(
        QAPLIB / "qapdata" / f"{name}.dat", QAPLIB / "qapsoln" / f"{name}.sln"
    )


@needs_data
def test_every_solution_matches_its_cost():
    names = sorted(p.stem for p in (QAPLIB / "qapdata").glob("*.dat"))
    assert len(names) >= 20
    for name in names:
        inst = instance(name)
        assert io_qaplib.qap_cost(inst.A, inst.B, inst.permutation) == inst.optimum
        p = inst.problem()
        x = p.indicator([np.column_stack([np.arange(inst.n), inst.permutation])])
        assert p.value(x) == pytest.approx(inst.optimum, rel=1e-12)


@needs_data
def test_inverse_permutation_is_detected():
    _, stored = io_qaplib.read_sln(QAPLIB / "qapsoln" / "kra30a.sln")
    inst = instance("kra30a")
    np.testing.assert_array_equal(inst.permutation, np.argsort(stored))


@needs_data
@pytest.mark.parametrize("name", ["chr12b", "scr12"])
def test_small_instances_reach_the_optimum(name):
    inst = instance(name)
    res = gm.solve_quadratic(inst.problem(), method="bnb")
    assert res.status == "optimal"
    assert res.objective == inst.optimum
    assert res.lower_bound <= inst.optimum
    perm = res.pairs[:, 1]
    assert io_qaplib.qap_cost(inst.A, inst.B, perm) == inst.optimum


def test_reader_errors(tmp_path):
    bad = tmp_path / "bad.dat"
    bad.write_text("2\n0 1\n1 0\n0 3\n")
    with pytest.raises(ValueError, match=r"must hold n = 2 and then 2 n\^2 = 8 numbers, got 6"):
        io_qaplib.read_dat(bad)
    bad.write_text("x\n")
    with pytest.raises(ValueError, match=r"is not a QAPLIB \.dat file"):
        io_qaplib.read_dat(bad)
    bad.write_text("0\n")
    with pytest.raises(ValueError, match="must start with the size n >= 1"):
        io_qaplib.read_dat(bad)
    sln = tmp_path / "bad.sln"
    sln.write_text("2 5\n1 1\n")
    with pytest.raises(ValueError, match=r"must list a permutation of 1..2"):
        io_qaplib.read_sln(sln)
    sln.write_text("2\n")
    with pytest.raises(ValueError, match=r"is not a QAPLIB \.sln file"):
        io_qaplib.read_sln(sln)
    dat = tmp_path / "t.dat"
    dat.write_text("2\n0 1\n1 0\n0 3\n3 0\n")
    sln.write_text("2 7\n1 2\n")
    with pytest.raises(ValueError, match=r"`sln` states cost 7\.0 but its permutation gives"):
        io_qaplib.read_instance(dat, sln)
    sln.write_text("3 7\n1 2 3\n")
    with pytest.raises(ValueError, match="`sln` is for n = 3 but the instance has n = 2"):
        io_qaplib.read_instance(dat, sln)
    with pytest.raises(TypeError, match=r"`path` must be a str or os\.PathLike"):
        io_qaplib.read_dat(3)
