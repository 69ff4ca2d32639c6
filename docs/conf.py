"""Sphinx configuration of the globalmatch documentation.

Build (warnings are errors, broken references included)::

    pip install ".[docs]"
    sphinx-build -W --keep-going -n -b html docs docs/_build/html

The API reference is written at build time from every public module's ``__all__``
(``_ext/gm_api.py``); the gallery runs the scripts of ``examples/gallery`` (sphinx-gallery).
``-D plot_gallery=0`` builds without running them.
"""

from __future__ import annotations

import sys
from importlib.metadata import PackageNotFoundError
from importlib.metadata import version as _version
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE / "_ext"))

project = "globalmatch"
author = "globalmatch developers"
copyright = "globalmatch developers"
try:
    release = _version("globalmatch")  # the installed package: the version in Cargo.toml
except PackageNotFoundError:  # a source tree on PYTHONPATH, not installed
    import globalmatch

    release = globalmatch.__version__
version = release  # the inventory records it; tests/test_docs_inventory.py compares it

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.mathjax",
    "numpydoc",
    "sphinx_gallery.gen_gallery",
    "myst_parser",
    "gm_api",
]
# The benchmark pages, written from the benchmark scripts' JSON results (docs/_ext/gm_bench.py).
if (HERE / "_ext" / "gm_bench.py").is_file():
    extensions.append("gm_bench")

source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
exclude_patterns = ["_build", "**/*.ipynb", "auto_examples/*.py", "auto_examples/*.zip"]
root_doc = "index"

# Every cross-reference must resolve. Without network there are no intersphinx inventories,
# so references to other projects' objects (numpy, scipy, the standard library) are let pass;
# references into globalmatch are not.
nitpicky = True
nitpick_ignore_regex = [
    (r"py:.*", r"(numpy|np|scipy|sp|cv2|skimage|matplotlib|open3d|o3d|dask|typing)(\..*)?"),
    (r"py:.*", r"(collections\.abc|os|pathlib|dataclasses|types|enum|io)\..*"),
    (
        r"py:.*",
        r"(int|float|bool|str|bytes|tuple|list|dict|set|frozenset|object|None|type|slice"
        r"|Exception|ValueError|TypeError|RuntimeError|KeyError|UserWarning|DeprecationWarning"
        r"|Path|PathLike|ArrayLike|NDArray|Callable|Iterable|Iterator|Sequence|Mapping|Any"
        r"|Literal|Optional|Union)",
    ),
]

autodoc_typehints = "none"  # the numpydoc sections carry the types
autodoc_member_order = "bysource"
autodoc_default_options = {"exclude-members": "__init__, __new__"}
autosummary_generate = False  # the pages are written by gm_api, not by autosummary

numpydoc_show_class_members = False
numpydoc_class_members_toctree = False
numpydoc_xref_param_type = False

myst_heading_anchors = 4
myst_enable_extensions = ["dollarmath"]

html_theme = "pydata_sphinx_theme"
html_title = f"globalmatch {release}"
html_theme_options = {"navigation_depth": 2, "show_toc_level": 2}
html_static_path: list[str] = []

sphinx_gallery_conf = {
    "examples_dirs": ["../examples/gallery"],
    "gallery_dirs": ["auto_examples"],
    "filename_pattern": r"/plot_",
    "within_subsection_order": "FileNameSortKey",
    "download_all_examples": False,
    "remove_config_comments": True,
    "abort_on_example_error": False,  # every failure is reported (as a warning, so -W fails)
    "only_warn_on_example_error": False,
    "show_memory": False,
    "matplotlib_animations": False,
    "image_scrapers": ("gm_scraper.figures",),
    "reset_modules": ("matplotlib",),
    "capture_repr": (),
    # Names of globalmatch in the examples' code link to the API reference, and each function
    # or class there lists the examples that use it.
    "doc_module": ("globalmatch",),
    "reference_url": {"globalmatch": None},
    "backreferences_dir": "api/backrefs",
    "prefer_full_module": {r"globalmatch\..*"},
}
