"""lap's own tests of lapjv and lapmod, run against globalmatch.compat.

The wheel of ``lap`` (0.5.13; not ``lapx``, whose wheel ships no tests) installs
``lap/tests/test_lapjv.py``, ``test_lapmod.py`` and ``test_arr_loop.py``. Each runs unchanged in
a pytest subprocess with the ``lapjv`` / ``lapmod`` it imported replaced by the facades (see
``_peer_plugin.py``); the test asserts how many of lap's tests ran, that every one passed and
that every one called a facade. Skipped with a reason when lap's tests are not installed.
"""

from __future__ import annotations

import pytest

from _peer_suite import assert_suite_passed, require_module, run_peer_suite

# (module, names to replace, tests in lap 0.5.13 after parametrization)
LAP_SUITES = [
    ("lap.tests.test_lapjv", ("lapjv",), 31),
    ("lap.tests.test_lapmod", ("lapjv", "lapmod"), 25),
    ("lap.tests.test_arr_loop", ("lapjv", "lapmod"), 2),
]


@pytest.mark.parametrize(
    ("module", "names", "at_least"), LAP_SUITES, ids=[m for m, _, _ in LAP_SUITES]
)
def test_lap_suite(module, names, at_least, tmp_path):
    require_module(module)
    out = run_peer_suite(module, {name: name for name in names}, tmp_path)
    assert_suite_passed(out, at_least)
    for name in names:
        assert out["patched"][name]["now"] == f"globalmatch.compat.{name}"
