"""Deprecated spellings kept for one release: moved modules and renamed attributes.

Every use warns with a :class:`DeprecationWarning` that names the new spelling. Moved modules
are served by a finder on :data:`sys.meta_path` (no module file stays at the old place, so no
two modules share a name); renamed result fields are read-only properties.
"""

from __future__ import annotations

import importlib
import importlib.abc
import importlib.machinery
import sys
import types
import warnings
from typing import Any

__all__ = ["MOVED_MODULES", "renamed", "warn_renamed"]

#: old module -> the modules that now hold its names, in lookup order.
MOVED_MODULES: dict[str, tuple[str, ...]] = {
    "globalmatch.support": ("globalmatch.images.support",),
    "globalmatch.features": ("globalmatch.images.features",),
    "globalmatch.costs": ("globalmatch.images.costs",),
    "globalmatch.matching": ("globalmatch.images.two_view", "globalmatch.images.sequence"),
    "globalmatch.sequence": ("globalmatch.images.sequence",),
    "globalmatch.trinocular": ("globalmatch.images.three_view",),
    "globalmatch.io_qaplib": ("globalmatch.io.qaplib",),
    "globalmatch.baselines.trinocular": ("globalmatch.baselines.highs",),
    "globalmatch.baselines.registration": ("globalmatch.baselines.point_registration",),
}


def warn_renamed(old: str, new: str, *, stacklevel: int = 3) -> None:
    """Warn that ``old`` is deprecated in favour of ``new`` (both spelled out in full)."""
    warnings.warn(
        f"`{old}` is deprecated and will be removed in the next release; use `{new}`",
        DeprecationWarning,
        stacklevel=stacklevel,
    )


def renamed(owner: str, old: str, new: str) -> property:
    """A read-only property ``old`` that warns and returns the attribute ``new``."""

    def get(self: Any) -> Any:
        warn_renamed(f"{owner}.{old}", f"{owner}.{new}")
        return getattr(self, new)

    return property(get, doc=f"Deprecated alias of ``{new}`` (removed in the next release).")


class _MovedModule(types.ModuleType):
    """A module whose attributes are looked up in the modules that now hold them."""

    _targets: tuple[types.ModuleType, ...]

    def __getattr__(self, name: str) -> Any:
        for target in self._targets:
            if hasattr(target, name):
                return getattr(target, name)
        raise AttributeError(f"module {self.__name__!r} has no attribute {name!r}")

    def __dir__(self) -> list[str]:
        return sorted({n for t in self._targets for n in dir(t)})


class _MovedLoader(importlib.abc.Loader):
    def create_module(self, spec: importlib.machinery.ModuleSpec) -> types.ModuleType:
        targets = MOVED_MODULES[spec.name]
        warn_renamed(spec.name, targets[0], stacklevel=2)
        module = _MovedModule(spec.name)
        module._targets = tuple(importlib.import_module(t) for t in targets)
        module.__all__ = [n for t in module._targets for n in getattr(t, "__all__", ())]  # type: ignore[attr-defined]
        return module

    def exec_module(self, module: types.ModuleType) -> None:
        return None


class _MovedFinder(importlib.abc.MetaPathFinder):
    def find_spec(
        self, fullname: str, path: Any = None, target: Any = None
    ) -> importlib.machinery.ModuleSpec | None:
        if fullname not in MOVED_MODULES:
            return None
        return importlib.machinery.ModuleSpec(fullname, _MovedLoader())


def install() -> None:
    """Put the finder of moved modules on :data:`sys.meta_path` (once)."""
    if not any(isinstance(f, _MovedFinder) for f in sys.meta_path):
        sys.meta_path.insert(0, _MovedFinder())
