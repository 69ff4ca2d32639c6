"""scipy's own tests of linear_sum_assignment, run against globalmatch.compat.

The installed ``scipy/optimize/tests/test_linear_assignment.py`` runs unchanged in a pytest
subprocess, with the ``linear_sum_assignment`` it imported replaced by the facade (see
``_peer_plugin.py``); the test asserts how many of scipy's tests ran, that every one passed and
that every one called the facade.
"""

from __future__ import annotations

from _peer_suite import assert_suite_passed, require_module, run_peer_suite

SCIPY_MODULE = "scipy.optimize.tests.test_linear_assignment"
# scipy 1.17: 9 test functions, 22 tests after parametrization.
SCIPY_AT_LEAST = 22


def test_scipy_linear_assignment_suite(tmp_path):
    require_module(SCIPY_MODULE)
    out = run_peer_suite(SCIPY_MODULE, {"linear_sum_assignment": "linear_sum_assignment"}, tmp_path)
    assert_suite_passed(out, SCIPY_AT_LEAST)
    assert out["patched"]["linear_sum_assignment"]["now"].startswith("globalmatch.compat.")
