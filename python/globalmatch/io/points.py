"""Plain-text point lists: one point per line, coordinates separated by white space or commas,
``#`` comments (:func:`read_points`, :func:`write_points`).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray

from globalmatch import _validation as _v

__all__ = ["read_points", "write_points"]


def read_points(path: str | os.PathLike[str], *, dim: int | None = None) -> NDArray[np.float64]:
    """Read a text point list: one point per line, white space or commas, ``#`` comments.

    Parameters
    ----------
    path : str or os.PathLike
    dim : int, optional
        Expected number of coordinates per point (e.g. 2); any when None.

    Returns
    -------
    ndarray of float64, shape (N, d)

    Raises
    ------
    ValueError
        A line that is not numeric, lines of different lengths, no points, the wrong ``dim``,
        or non-finite values.

    Examples
    --------
    >>> import tempfile, os
    >>> from globalmatch.io import read_points, write_points
    >>> path = os.path.join(tempfile.mkdtemp(), "pts.txt")
    >>> write_points(path, [[1, 2], [3.5, 4]])
    >>> read_points(path, dim=2).tolist()
    [[1.0, 2.0], [3.5, 4.0]]
    """
    name = os.fspath(path)
    rows: list[list[float]] = []
    with open(name, encoding="utf-8", errors="replace") as handle:
        for lineno, line in enumerate(handle, 1):
            text = line.split("#", 1)[0].replace(",", " ").strip()
            if not text:
                continue
            try:
                values = [float(w) for w in text.split()]
            except ValueError:
                raise ValueError(
                    f"{name}: line {lineno} is not numeric: {line.strip()!r}"
                ) from None
            if rows and len(values) != len(rows[0]):
                raise ValueError(
                    f"{name}: line {lineno} has {len(values)} coordinates, earlier lines have "
                    f"{len(rows[0])}"
                )
            rows.append(values)
    if not rows:
        raise ValueError(f"{name}: no points found")
    pts = np.array(rows, dtype=np.float64)
    if dim is not None and pts.shape[1] != dim:
        raise ValueError(f"{name}: expected {dim} coordinates per point, got {pts.shape[1]}")
    if not np.all(np.isfinite(pts)):
        raise ValueError(f"{name}: points must be finite (found NaN or inf)")
    return pts


def write_points(path: str | os.PathLike[str], points: ArrayLike) -> None:
    """Write ``points`` (N, d) as a text point list, one point per line (17 significant digits)."""
    pts = _v.as_point_set(points, "points")
    Path(os.fspath(path)).write_text(
        "".join(" ".join(f"{v:.17g}" for v in p) + "\n" for p in pts), encoding="utf-8"
    )
