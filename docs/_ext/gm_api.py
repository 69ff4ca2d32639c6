"""Sphinx extension: the API reference written from every public module's ``__all__``.

At ``builder-inited`` it walks the installed :mod:`globalmatch` with :mod:`pkgutil` and writes
one page per public module (no path component starting with ``_``) into ``api/generated/``:
the module docstring, a table of its ``__all__`` and the full documentation of the names whose
home is that module. A name's home is the module that defines it when that module is public
and lists it; otherwise (a name defined in a private module, a constant) the deepest public
module that lists it. Every other module that lists the name gets an alias entry in the
inventory that points at the home, so ``globalmatch.solve_assignment``,
``globalmatch.solvers.solve_assignment`` and ``globalmatch.solvers.assignment.solve_assignment``
are all documented names that lead to one description.

A module added to the package, or a name added to an ``__all__``, appears without editing the
docs. A public name that ends up without an entry, or a public function or class without a
docstring, is a warning (an error under ``-W``).
"""

from __future__ import annotations

import importlib
import inspect
import pkgutil
import re
import types
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from sphinx.application import Sphinx
from sphinx.domains.python import ObjectEntry
from sphinx.errors import PycodeError
from sphinx.pycode import ModuleAnalyzer
from sphinx.util import logging
from sphinx.util.nodes import make_refnode

logger = logging.getLogger(__name__)

PACKAGE = "globalmatch"
OUT_DIR = Path("api", "generated")


def is_public(modname: str) -> bool:
    """A module is public when no component of its dotted name starts with ``_``."""
    return not any(part.startswith("_") for part in modname.split("."))


def public_modules(package: str = PACKAGE) -> list[str]:
    """The package and every public module under it, sorted by dotted name."""
    root = importlib.import_module(package)
    names = [package]
    for info in pkgutil.walk_packages(root.__path__, f"{package}."):
        if is_public(info.name):
            names.append(info.name)
    return sorted(names)


@dataclass
class Name:
    """One name of one module's ``__all__``."""

    module: str
    name: str
    obj: Any
    home: str = ""
    kind: str = ""  # module, class, exception, function, data

    @property
    def fullname(self) -> str:
        return f"{self.module}.{self.name}"

    @property
    def target(self) -> str:
        """The documented (home) name this entry leads to."""
        if self.kind == "module":
            return self.obj.__name__
        return f"{self.home}.{self.name}"


@dataclass
class Reference:
    """The public surface: modules with their ``__all__`` entries."""

    modules: dict[str, types.ModuleType] = field(default_factory=dict)
    names: list[Name] = field(default_factory=list)

    def homed_in(self, modname: str) -> list[Name]:
        return [n for n in self.names if n.module == modname and n.home == modname]


def kind_of(obj: Any) -> str:
    if isinstance(obj, types.ModuleType):
        return "module"
    if inspect.isclass(obj) and not isinstance(obj, types.GenericAlias):
        return "exception" if issubclass(obj, BaseException) else "class"
    if inspect.isfunction(obj) or inspect.isbuiltin(obj):
        return "function"
    return "data"


def collect(package: str = PACKAGE) -> Reference:
    ref = Reference()
    for modname in public_modules(package):
        ref.modules[modname] = importlib.import_module(modname)
    for modname, module in ref.modules.items():
        for name in getattr(module, "__all__", ()):
            obj = getattr(module, name)
            ref.names.append(Name(modname, name, obj, kind=kind_of(obj)))
    listing: dict[tuple[int, str], list[str]] = {}
    for n in ref.names:
        listing.setdefault((id(n.obj), n.name), []).append(n.module)
    for n in ref.names:
        if n.kind == "module":
            n.home = n.obj.__name__
            continue
        holders = listing[(id(n.obj), n.name)]
        defining = getattr(n.obj, "__module__", None) if n.kind != "data" else None
        if defining in holders and getattr(n.obj, "__qualname__", n.name) == n.name:
            n.home = defining
        else:
            n.home = max(holders, key=lambda m: (m.count("."), m))
    return ref


# The end of a first sentence: a full stop before a capital, not after an abbreviation.
_SENTENCE_END = re.compile(
    r"(?<!e\.g)(?<!i\.e)(?<!Fig)(?<!Eq)(?<!Sec)(?<!Secs)(?<!vs)\.\s+(?=[A-Z(])"
)


def attr_docs(modname: str) -> dict[str, list[str]]:
    """The ``#:`` doc comments of a module's constants, by name."""
    try:
        found = ModuleAnalyzer.for_module(modname).find_attr_docs()
    except PycodeError:
        return {}
    return {name: lines for (scope, name), lines in found.items() if not scope}


# A cross-reference role whose target is a bare name (no dots), e.g. :func:`match_images`.
_BARE_ROLE = re.compile(r":(py:)?(\w+):`~?([A-Za-z_]\w*)`")


def _qualified(text: str, modname: str) -> str:
    """``text`` with bare role targets qualified by ``modname``, where the sentence came from.

    A summary is shown on another module's page, where a bare name would not resolve; a name
    that ``modname`` does not have becomes a literal.
    """
    module = importlib.import_module(modname)

    def qualify(m: re.Match[str]) -> str:
        role, target = m.group(2), m.group(3)
        if hasattr(module, target):
            return f":py:{role}:`~{modname}.{target}`"
        return f"``{target}``"

    return _BARE_ROLE.sub(qualify, text)


def summary(n: Name) -> str:
    """The first sentence of a name's documentation."""
    if n.kind == "data":
        lines = attr_docs(n.home).get(n.name, [])
        doc = "\n".join(lines)
    else:
        doc = inspect.getdoc(n.obj) or ""
    first = " ".join(doc.split("\n\n")[0].split())
    if not first:
        return ""
    first = _SENTENCE_END.split(first, maxsplit=1)[0].rstrip(".")
    source = n.obj.__name__ if n.kind == "module" else n.home
    return _qualified(first, source) + "."


def _examples(n: Name) -> list[str]:
    """The gallery examples that use the name (sphinx-gallery's backreferences)."""
    return [f".. minigallery:: {n.fullname}", "   :add-heading: Examples using ``{n.name}``", ""]


def _directive(n: Name) -> list[str]:
    if n.kind == "class":
        lines = [f".. autoclass:: {n.fullname}", "   :members:", "   :inherited-members:", ""]
        return lines + _examples(n)
    if n.kind == "exception":
        return [f".. autoexception:: {n.fullname}", "   :members:", ""]
    if n.kind == "function":
        return [f".. autofunction:: {n.fullname}", "", *_examples(n)]
    # Constants and type aliases: their ``#:`` doc comment (autodata cannot format a
    # ``tuple[...]`` alias), then the alias or a short value.
    lines = [f".. py:data:: {n.name}", ""]
    lines += [f"   {line}" if line else "" for line in attr_docs(n.home).get(n.name, [])]
    text = repr(n.obj)
    if isinstance(n.obj, (types.GenericAlias, type(Literal[0]))) or text.startswith("typing."):
        lines += ["", f"   Alias of ``{text.replace('typing.', '')}``."]
    elif isinstance(n.obj, (str, int, float)) and len(text) < 60:
        lines += ["", f"   Value: ``{text}``."]
    return [*lines, ""]


def module_page(ref: Reference, modname: str) -> str:
    module = ref.modules[modname]
    title = f"``{modname}``"
    lines = [title, "=" * len(title), "", f".. automodule:: {modname}", "   :no-members:", ""]
    entries = [n for n in ref.names if n.module == modname]
    if entries:
        lines += [f".. currentmodule:: {modname}", "", ".. rubric:: Public names", ""]
        lines += [".. list-table::", "   :widths: 30 70", ""]
        for n in entries:
            role = {"module": "mod", "class": "class", "exception": "exc", "function": "func"}
            lines.append(f"   * - :py:{role.get(n.kind, 'data')}:`~{n.fullname}`")
            lines.append(f"     - {summary(n)}")
        lines.append("")
    homed = ref.homed_in(modname)
    if homed:
        for n in homed:
            lines += _directive(n)
    elif not hasattr(module, "__all__"):
        lines += ["This module has no ``__all__``: it defines no public names of its own.", ""]
    return "\n".join(lines)


def _write(path: Path, text: str) -> None:
    # Leave unchanged pages untouched, so that an incremental build re-reads only what changed.
    if not path.is_file() or path.read_text() != text:
        path.write_text(text)


def generate(app: Sphinx) -> None:
    ref = collect()
    app.gm_reference = ref  # type: ignore[attr-defined]
    out = Path(app.srcdir, OUT_DIR)
    out.mkdir(parents=True, exist_ok=True)
    wanted = {f"{m}.rst" for m in ref.modules}
    for stale in out.glob("*.rst"):
        if stale.name not in wanted:
            stale.unlink()
    for modname in ref.modules:
        _write(out / f"{modname}.rst", module_page(ref, modname))
    for n in ref.names:
        if n.kind in ("class", "exception", "function") and n.home == n.module:
            if not inspect.getdoc(n.obj):
                logger.warning("public name %s has no docstring", n.fullname, type="gm_api")


def add_aliases(app: Sphinx, env: Any) -> None:
    """Inventory entries for every name listed away from its home; warn about missing ones."""
    ref: Reference = app.gm_reference  # type: ignore[attr-defined]
    domain = env.get_domain("py")
    for n in ref.names:
        if n.kind == "module":
            if n.target not in domain.modules:
                logger.warning("public module %s is not documented", n.target, type="gm_api")
            continue
        entry = domain.objects.get(n.target)
        if entry is None:
            logger.warning(
                "public name %s (documented as %s) has no entry in the API reference",
                n.fullname,
                n.target,
                type="gm_api",
            )
            continue
        if n.fullname == n.target:
            continue
        # The name itself, and for a class every documented member under the alias too
        # (``globalmatch.QuadraticProblem.from_qap``).
        prefix = n.target + "."
        members = [name for name in domain.objects if name.startswith(prefix)]
        for name in [n.target, *members]:
            alias = n.fullname + name[len(n.target) :]
            if alias not in domain.objects:
                found = domain.objects[name]
                domain.objects[alias] = ObjectEntry(
                    found.docname, found.node_id, found.objtype, aliased=True
                )


def resolve_bare_name(app: Sphinx, env: Any, node: Any, contnode: Any) -> Any:
    """Resolve a reference to a bare name (no dots) that Python's lookup missed.

    A docstring inherited from a mixin, or read on another module's page, names a public
    object without its module (``:data:`SUCCESS_STATUSES```); it resolves when exactly one
    documented object of the package has that name. A dotted target that does not exist stays
    an error.
    """
    if node.get("refdomain") != "py":
        return None
    target = str(node.get("reftarget", "")).lstrip("~")
    if not target or "." in target:
        return None
    domain = env.get_domain("py")
    found = {
        (entry.docname, entry.node_id): name
        for name, entry in domain.objects.items()
        if name.startswith(PACKAGE + ".") and name.rsplit(".", 1)[-1] == target
    }
    if len(found) != 1:
        return None
    (docname, node_id), name = next(iter(found.items()))
    return make_refnode(app.builder, node["refdoc"], docname, node_id, contnode, name)


def setup(app: Sphinx) -> dict[str, Any]:
    app.connect("builder-inited", generate)
    app.connect("env-check-consistency", add_aliases)
    app.connect("missing-reference", resolve_bare_name)
    return {"version": "1", "parallel_read_safe": False, "parallel_write_safe": True}
