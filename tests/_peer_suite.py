"""Run a peer's own installed test module against globalmatch.compat (see _peer_plugin.py)."""

from __future__ import annotations

import importlib.util
import json
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

HERE = Path(__file__).resolve().parent

# Warnings are errors, as in our own suite, except two that concern the peers' test code, not
# the facades: their markers are registered in their own configuration files, which are not
# installed (lap's `timeout` is enforced only where pytest-timeout is installed; the whole run
# has a limit), and scipy parametrizes with an iterator (deprecated in pytest 9).
_INI = """\
[pytest]
addopts = -p no:cacheprovider
filterwarnings =
    error
    ignore::pytest.PytestUnknownMarkWarning
    ignore:Passing a non-Collection iterable to parametrize
"""


def require_module(name: str) -> None:
    """Skip the calling test when the peer's test module is not installed."""
    try:
        found = importlib.util.find_spec(name) is not None
    except ModuleNotFoundError:
        found = False
    if not found:
        pytest.skip(f"{name} is not installed (its wheel ships no tests, or the package is absent)")


def run_peer_suite(
    module: str, patches: dict[str, str], tmp_path: Path, timeout: float = 900
) -> dict[str, Any]:
    """Run ``pytest --pyargs module`` in a subprocess with ``patches`` applied; the report."""
    ini = tmp_path / "pytest.ini"
    ini.write_text(_INI)
    report = tmp_path / "peer_report.json"
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(HERE), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    env["GLOBALMATCH_PEER_MODULE"] = module
    env["GLOBALMATCH_PEER_PATCHES"] = json.dumps(patches)
    env["GLOBALMATCH_PEER_REPORT"] = str(report)
    cmd = [sys.executable, "-m", "pytest", "-c", str(ini), "--rootdir", str(tmp_path)]
    cmd += ["-p", "_peer_plugin", "-q", "--pyargs", module]
    proc = subprocess.run(
        cmd, cwd=tmp_path, env=env, capture_output=True, text=True, timeout=timeout, check=False
    )
    if not report.is_file():
        raise AssertionError(
            f"the peer suite {module} did not run (exit {proc.returncode}):\n"
            f"{proc.stdout[-4000:]}\n{proc.stderr[-4000:]}"
        )
    out = json.loads(report.read_text())
    out["stdout"] = proc.stdout
    out["returncode"] = proc.returncode
    return out


def assert_suite_passed(out: dict[str, Any], at_least: int) -> None:
    """Every collected peer test passed and called a facade; at least ``at_least`` of them."""
    collected = out["collected"]
    assert not out.get("collect_errors"), f"peer tests failed to collect: {out['collect_errors']}"
    failed = {t: o for t, o in out["outcomes"].items() if o != "passed"}
    details = "\n".join(f"{t}: {out.get('errors', {}).get(t, o)}" for t, o in failed.items())
    assert not failed, f"{len(failed)} peer tests did not pass:\n{details}"
    assert len(collected) >= at_least, f"only {len(collected)} peer tests collected: {collected}"
    assert sorted(out["outcomes"]) == sorted(collected), "some collected tests did not run"
    idle = [t for t in collected if not sum(out["calls"].get(t, {}).values())]
    assert not idle, f"these peer tests never called a facade: {idle}"
    assert out["returncode"] == 0, out["stdout"][-4000:]
