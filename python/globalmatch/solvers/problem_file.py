"""Problem files: a versioned, compressed ``.npz`` of named arrays (quadratic and trinocular
problems are saved and loaded through it)."""

from __future__ import annotations

from typing import Any

import numpy as np

from globalmatch import _validation as _v

__all__ = ["read_problem_file", "write_problem_file"]

_FORMAT_VERSION = 1


def write_problem_file(path: Any, arrays: dict[str, Any]) -> None:
    """Write a problem file: the arrays and the format version, as a compressed ``.npz``."""
    file = _v.as_file_path(path, "path")
    with open(file, "wb") as fh:
        np.savez_compressed(fh, format=np.array([_FORMAT_VERSION]), **arrays)


def read_problem_file(path: Any, required: tuple[str, ...]) -> dict[str, Any]:
    """Read a problem file written by :func:`write_problem_file`, with the ``required`` keys."""
    file = _v.as_file_path(path, "path")
    try:
        with np.load(file, allow_pickle=False) as z:
            data = {k: z[k] for k in z.files}
    except (OSError, ValueError) as exc:
        raise ValueError(f"`path` {file} is not a globalmatch problem file: {exc}") from None
    if "format" not in data or int(data["format"][0]) != _FORMAT_VERSION:
        raise ValueError(
            f"`path` {file} is not a globalmatch problem file of format {_FORMAT_VERSION}"
        )
    missing = [k for k in required if k not in data]
    if missing:
        raise ValueError(f"`path` {file} is not this kind of problem file (no {missing[0]!r})")
    return data
