"""Oxford VGG multi-view data sets (``*.corners``, ``*.P``, ``nview-corners``), as used by the
trinocular benchmark: :func:`read_vgg_views` returns a :class:`MultiView`.
"""

from __future__ import annotations

import dataclasses
import os
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from globalmatch.io.points import read_points

__all__ = ["MultiView", "read_vgg_views"]


@dataclasses.dataclass(frozen=True, eq=False)
class MultiView:
    """Views of one scene: points and camera of each view, and the ground-truth tracks.

    Attributes
    ----------
    names : tuple of str
        The view names (``"001"``, ``"002"``, ...).
    points : tuple of ndarray (n_v, 2)
        Feature points ``(x, y)`` of each view, 0-based pixels.
    cameras : tuple of ndarray (3, 4)
        Projection matrices.
    tracks : ndarray of int64, shape (n_tracks, n_views)
        ``tracks[t, v]``: the index of track ``t``'s point in view ``v``, or -1 if unseen.
    images : tuple of pathlib.Path or None
        The image files, where present.
    """

    names: tuple[str, ...]
    points: tuple[NDArray[np.float64], ...]
    cameras: tuple[NDArray[np.float64], ...]
    tracks: NDArray[np.int64]
    images: tuple[Path | None, ...]

    def true_pairs(self, i: int, j: int) -> NDArray[np.int64]:
        """Ground-truth matches ``(index in view i, index in view j)`` of tracks seen in both,
        as a ``(k, 2)`` int64 array."""
        t = self.tracks
        seen = (t[:, i] >= 0) & (t[:, j] >= 0)
        return np.asarray(t[seen][:, [i, j]], dtype=np.int64)


def read_vgg_views(path: str | os.PathLike[str]) -> MultiView:
    """Read an Oxford VGG multi-view data set (e.g. "Merton College I").

    Layout: ``2D/<name>.corners`` (one ``x y`` per line, (0, 0) the top-left pixel),
    ``2D/<name>.P`` (3 x 4 camera), ``2D/nview-corners`` (one row per track, one 0-based corner
    index or ``*`` per view, in the order of the sorted names) and optionally
    ``images/<name>.jpg`` (or ``.png``, ``.pgm``).

    Raises
    ------
    ValueError
        A missing file, a malformed line, or a track index out of range (the message names
        the file and line).
    """
    root = Path(path)
    two_d = root / "2D"
    names = tuple(sorted(p.stem for p in two_d.glob("*.corners")))
    if not names:
        raise ValueError(f"`path`: no 2D/*.corners files under {root}")
    points = []
    cameras = []
    images: list[Path | None] = []
    for name in names:
        points.append(read_points(two_d / f"{name}.corners", dim=2))
        cam_file = two_d / f"{name}.P"
        if not cam_file.is_file():
            raise ValueError(f"`path`: missing camera file {cam_file}")
        try:
            cam = np.loadtxt(cam_file, dtype=np.float64, ndmin=2)
        except ValueError as exc:
            raise ValueError(f"{cam_file}: not a matrix of numbers ({exc})") from None
        if cam.shape != (3, 4):
            raise ValueError(f"{cam_file}: expected a 3 x 4 matrix, got shape {cam.shape}")
        cameras.append(cam)
        found = [root / "images" / f"{name}{ext}" for ext in (".jpg", ".png", ".pgm")]
        images.append(next((f for f in found if f.is_file()), None))
    tracks_file = two_d / "nview-corners"
    if not tracks_file.is_file():
        raise ValueError(f"`path`: missing track file {tracks_file}")
    rows = []
    with open(tracks_file, encoding="ascii") as fh:
        for line_no, line in enumerate(fh, 1):
            tokens = line.split()
            if not tokens:
                continue
            if len(tokens) != len(names):
                raise ValueError(
                    f"{tracks_file}:{line_no}: expected {len(names)} entries, got {len(tokens)}"
                )
            try:
                row = [-1 if tok == "*" else int(tok) for tok in tokens]
            except ValueError:
                raise ValueError(
                    f"{tracks_file}:{line_no}: entries must be indices or '*', got {line.strip()!r}"
                ) from None
            for v, idx in enumerate(row):
                if idx < -1 or idx >= len(points[v]):
                    raise ValueError(
                        f"{tracks_file}:{line_no}: index {idx} is out of range for the "
                        f"{len(points[v])} corners of view {names[v]}"
                    )
            rows.append(row)
    tracks = np.asarray(rows, dtype=np.int64).reshape(-1, len(names))
    return MultiView(names, tuple(points), tuple(cameras), tracks, tuple(images))
