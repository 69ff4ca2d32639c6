"""The source tree has no import circles: no file imports (directly or through others) a file
that imports it back. Imports inside functions count; a package's ``__init__`` and its own
children are not a circle (the package re-exports its children).

Python files are read with :mod:`ast`; Rust files by their ``use`` and ``crate::`` / ``super::``
paths. The check runs on the checkout, so it skips where the sources are not beside the tests.
"""

from __future__ import annotations

import ast
import pathlib
import re

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "python" / "globalmatch"
CORE = ROOT / "crates" / "globalmatch-core" / "src"


def _module_name(path: pathlib.Path) -> str:
    rel = path.relative_to(PACKAGE.parent).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def python_graph() -> dict[str, set[str]]:
    files = {_module_name(p): p for p in PACKAGE.rglob("*.py")}
    graph: dict[str, set[str]] = {name: set() for name in files}
    for name, path in files.items():
        is_pkg = path.name == "__init__.py"
        tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
        for node in ast.walk(tree):
            targets: list[str] = []
            if isinstance(node, ast.Import):
                targets = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom):
                if node.level:
                    base = name.split(".") if is_pkg else name.split(".")[:-1]
                    base = base[: len(base) - (node.level - 1)]
                    mod = ".".join(base + ([node.module] if node.module else []))
                else:
                    mod = node.module or ""
                targets = [mod] + [f"{mod}.{alias.name}" for alias in node.names]
            for target in targets:
                if target in files and target != name:
                    graph[name].add(target)
    return graph


def _rust_module(path: pathlib.Path) -> str:
    rel = path.relative_to(CORE).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] in ("mod", "lib"):
        parts.pop()
    return "::".join(["crate", *parts])


def rust_graph() -> dict[str, set[str]]:
    files = {_rust_module(p): p for p in CORE.rglob("*.rs")}
    graph: dict[str, set[str]] = {name: set() for name in files}
    path_re = re.compile(r"\b((?:crate|super|self)(?:::\w+)+)")
    for name, path in files.items():
        text = re.sub(r"//[^\n]*", "", path.read_text(encoding="utf-8"))
        # `use a::{b, c::d}` groups: expand one level of braces.
        for m in re.finditer(r"\buse\s+([\w:]+)::\{([^}]*)\}", text):
            for item in m.group(2).split(","):
                item = item.strip().split(" ")[0]
                if item:
                    text += f"\n{m.group(1)}::{item}"
        here = name.split("::")
        for m in path_re.finditer(text):
            segs = m.group(1).split("::")
            if segs[0] == "crate":
                resolved = segs
            else:
                base = list(here)
                while segs and segs[0] in ("super", "self"):
                    if segs[0] == "super":
                        base = base[:-1]
                    segs = segs[1:]
                resolved = base + segs
            # the longest prefix that names a module file
            for cut in range(len(resolved), 1, -1):
                target = "::".join(resolved[:cut])
                if target in files:
                    if target != name:
                        graph[name].add(target)
                    break
    return graph


def _is_family(a: str, b: str, sep: str) -> bool:
    """A package and one of its own children (``a`` is ``b``'s parent or the reverse)."""
    return a.startswith(b + sep) or b.startswith(a + sep)


def circles(graph: dict[str, set[str]], sep: str) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan), ignoring the edges
    between a package and its own children."""
    edges = {a: {b for b in bs if not _is_family(a, b, sep)} for a, bs in graph.items()}
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    out: list[list[str]] = []
    counter = 0

    def visit(v: str) -> None:
        nonlocal counter
        index[v] = low[v] = counter
        counter += 1
        stack.append(v)
        on_stack.add(v)
        for w in sorted(edges[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(edges):
        if v not in index:
            visit(v)
    return out


@pytest.mark.skipif(not PACKAGE.is_dir(), reason="the package sources are not beside the tests")
def test_python_modules_import_no_circle():
    assert circles(python_graph(), ".") == []


@pytest.mark.skipif(not CORE.is_dir(), reason="the core crate is not beside the tests")
def test_rust_modules_use_no_circle():
    assert circles(rust_graph(), "::") == []


def test_the_circle_finder_finds_a_circle():
    graph = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}, "p": {"p.x"}, "p.x": {"p"}}
    assert circles(graph, ".") == [["a", "b", "c"]]
