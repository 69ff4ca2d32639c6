"""pytest plugin for running a peer's installed test module against globalmatch.compat.

Loaded with ``-p _peer_plugin`` in the pytest subprocess that :mod:`_peer_suite` starts. Before
collection it replaces, in the peer's test module, the names the tests call (for instance
``linear_sum_assignment``, which ``from scipy.optimize import linear_sum_assignment`` bound
there) by counting wrappers of the facades, so the peer's tests run unchanged, with their own
parametrization and fixtures, on globalmatch's functions. At the end it writes a JSON report:
the collected test ids, the outcome of each, and how many facade calls each test made.

Configured through the environment: ``GLOBALMATCH_PEER_MODULE`` (dotted name),
``GLOBALMATCH_PEER_PATCHES`` (JSON object: name in the peer module -> name in
globalmatch.compat) and ``GLOBALMATCH_PEER_REPORT`` (path of the JSON report).
"""

from __future__ import annotations

import functools
import importlib
import json
import os
from typing import Any

_state: dict[str, Any] = {
    "collected": [],
    "outcomes": {},
    "calls": {},
    "patched": {},
    "current": None,
}


def _counting(name: str, facade: Any) -> Any:
    @functools.wraps(facade)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        calls = _state["calls"].setdefault(_state["current"], {})
        calls[name] = calls.get(name, 0) + 1
        return facade(*args, **kwargs)

    return wrapper


def pytest_configure(config: Any) -> None:
    from globalmatch import compat

    module = importlib.import_module(os.environ["GLOBALMATCH_PEER_MODULE"])
    for name, target in json.loads(os.environ["GLOBALMATCH_PEER_PATCHES"]).items():
        original = getattr(module, name)  # AttributeError: the peer no longer calls `name`
        facade = getattr(compat, target)
        setattr(module, name, _counting(name, facade))
        _state["patched"][name] = {
            "original": f"{original.__module__}.{original.__qualname__}",
            "now": f"{facade.__module__}.{facade.__qualname__}",
        }


def pytest_collection_finish(session: Any) -> None:
    _state["collected"] = [item.nodeid for item in session.items]


def pytest_runtest_setup(item: Any) -> None:
    _state["current"] = item.nodeid


def pytest_runtest_logreport(report: Any) -> None:
    outcomes = _state["outcomes"]
    if report.when == "call" or report.outcome != "passed":
        # A failure in setup or teardown overrides a passed call.
        if outcomes.get(report.nodeid) in (None, "passed"):
            outcomes[report.nodeid] = report.outcome
        if report.outcome == "failed":
            _state.setdefault("errors", {})[report.nodeid] = str(report.longrepr)[-3000:]


def pytest_collectreport(report: Any) -> None:
    if report.failed:
        _state.setdefault("collect_errors", {})[report.nodeid] = str(report.longrepr)[-3000:]


def pytest_sessionfinish(session: Any, exitstatus: int) -> None:
    _state["exitstatus"] = int(exitstatus)
    with open(os.environ["GLOBALMATCH_PEER_REPORT"], "w", encoding="utf-8") as f:
        json.dump({k: v for k, v in _state.items() if k != "current"}, f, indent=1)
