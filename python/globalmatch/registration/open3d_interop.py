"""Open3D, imported on demand (an optional dependency: ``pip install "globalmatch[open3d]"``)."""

from __future__ import annotations

import ctypes
import importlib
from types import ModuleType

__all__ = ["import_open3d"]


def import_open3d() -> ModuleType:
    """Import and return ``open3d``.

    Open3D's wheel links the system's ``libusb-1.0``. Where that library is missing, the
    import fails; the ``libusb-package`` wheel ships it, and loading it globally first
    (``ctypes.CDLL(path, mode=RTLD_GLOBAL)``) lets the import go through. This does that
    when, and only when, the plain import fails.

    Raises
    ------
    ImportError
        When ``open3d`` is not installed or does not import even then.
    """
    try:
        return importlib.import_module("open3d")
    except ImportError as first:
        if "libusb" not in str(first):
            raise
        try:
            libusb_package = importlib.import_module("libusb_package")
        except ImportError:
            raise ImportError(
                f"{first}; install the library (apt-get install libusb-1.0-0) or the "
                "libusb-package wheel (pip install libusb-package)"
            ) from first
        ctypes.CDLL(str(libusb_package.get_library_path()), mode=ctypes.RTLD_GLOBAL)
        return importlib.import_module("open3d")
