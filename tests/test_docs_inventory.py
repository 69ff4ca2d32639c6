"""Every name in every public ``__all__`` is in the built API reference.

Reads the Sphinx inventory (``objects.inv``) of a built documentation, the one named by
``$GLOBALMATCH_DOCS_INVENTORY``: CI builds the docs first and sets it (a missing file is then a
failure); without it the test skips, so that a stale local build never fails a test run. By
hand::

    sphinx-build -W -n -b html docs docs/_build/html
    GLOBALMATCH_DOCS_INVENTORY=docs/_build/html/objects.inv pytest tests/test_docs_inventory.py

The public surface is walked here on its own (not through the docs' extension), from the
installed package.
"""

from __future__ import annotations

import importlib
import os
import pkgutil
import posixpath
from pathlib import Path

import pytest

import globalmatch


def public_names() -> tuple[list[str], list[str]]:
    """The public modules, and ``module.name`` for every name of their ``__all__``."""
    modules = ["globalmatch"] + [
        m.name
        for m in pkgutil.walk_packages(globalmatch.__path__, "globalmatch.")
        if not any(part.startswith("_") for part in m.name.split("."))
    ]
    names = [
        f"{modname}.{name}"
        for modname in modules
        for name in getattr(importlib.import_module(modname), "__all__", ())
    ]
    return modules, names


@pytest.fixture(scope="module")
def inventory() -> tuple[Path, dict[str, dict[str, object]]]:
    inventory = pytest.importorskip("sphinx.util.inventory")
    given = os.environ.get("GLOBALMATCH_DOCS_INVENTORY")
    if not given:
        pytest.skip("GLOBALMATCH_DOCS_INVENTORY is not set (CI builds the docs and sets it)")
    path = Path(given)
    if not path.is_file():
        pytest.fail(f"GLOBALMATCH_DOCS_INVENTORY={given} does not exist")
    with path.open("rb") as stream:
        data = inventory.InventoryFile.load(stream, "", posixpath.join)
    return path, data


def test_every_public_name_is_in_the_reference(inventory):
    _, data = inventory
    documented = {
        name for kind, entries in data.items() if kind.startswith("py:") for name in entries
    }
    modules, names = public_names()
    assert len(names) > 100  # the walk saw the package, not an empty shell
    missing_modules = [m for m in modules if m not in data.get("py:module", {})]
    missing = [n for n in names if n not in documented]
    assert not missing_modules, f"public modules without a page: {missing_modules}"
    assert not missing, f"public names missing from the API reference: {missing}"


def test_reference_is_of_this_version_and_its_pages_exist(inventory):
    path, data = inventory
    items = data["py:function"]
    item = items["globalmatch.solve_assignment"]
    # Sphinx >= 8.2 returns items with attributes, older ones tuples.
    version = getattr(item, "project_version", None) or item[1]
    assert version == globalmatch.__version__
    for name in ("globalmatch.solve_assignment", "globalmatch.solvers.solve_assignment"):
        uri = getattr(items[name], "uri", None) or items[name][2]
        page = path.parent / uri.split("#")[0]
        assert page.is_file(), page
        assert uri.split("#")[1] in page.read_text(encoding="utf-8")


def test_every_gallery_example_drew_its_picture(inventory):
    """Each gallery script ran in the build and drew at least one picture; only those that
    read ``$GLOBALMATCH_DATA`` may skip, and only where it is not set."""
    path, _ = inventory
    scripts = sorted(
        (Path(__file__).resolve().parents[1] / "examples" / "gallery").glob("plot_*.py")
    )
    assert len(scripts) >= 8
    images = path.parent / "_images"
    missing = [
        s.name
        for s in scripts
        if not (images / f"sphx_glr_{s.stem}_001.png").is_file()
        and not (
            "GLOBALMATCH_DATA" in s.read_text(encoding="utf-8")
            and not os.environ.get("GLOBALMATCH_DATA")
        )
    ]
    assert not missing, f"gallery examples without a picture: {missing}"
