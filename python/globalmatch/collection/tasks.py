"""Per-image work of a collection, run as Dask tasks: reading, features, the feature cache,
and the matching of a chunk of pairs."""

from __future__ import annotations

import hashlib
import io
import os
import tempfile
import time
from collections.abc import Sequence
from typing import Any

import numpy as np

__all__ = ["extract_features", "load_features", "match_chunk", "read_gray"]

# A cache file's format; a change makes older cache files misses, not errors.
_CACHE_VERSION = 1


def _source_bytes(source: Any) -> tuple[str, bytes]:
    """``(name, bytes)`` of a path or of a ``(name, bytes)`` pair."""
    if isinstance(source, tuple):
        return str(source[0]), bytes(source[1])
    with open(source, "rb") as fh:
        return str(source), fh.read()


def _exif_focal(data: bytes, width: int, height: int) -> float | None:
    """The focal length in px from EXIF ``FocalLengthIn35mmFilm``, or from ``FocalLength`` and
    ``FocalPlaneXResolution`` (None when the image has neither)."""
    try:
        from PIL import Image
    except ImportError:  # pragma: no cover - Pillow comes with matplotlib
        return None
    try:
        with Image.open(io.BytesIO(data)) as im:
            exif = im.getexif().get_ifd(0x8769)
    except Exception:
        return None
    side = float(max(width, height))
    f35 = exif.get(0xA405)
    if f35:
        return float(f35) * side / 36.0
    f_mm, res, unit = exif.get(0x920A), exif.get(0xA20E), exif.get(0xA210, 2)
    if f_mm and res:
        per_mm = float(res) / (25.4 if unit == 2 else 10.0 if unit == 3 else 1.0)
        return float(f_mm) * per_mm
    return None


def read_gray(source: Any) -> tuple[np.ndarray, float | None, bytes]:
    """The 8-bit gray image of a path or ``(name, bytes)``, its EXIF focal length in px (or
    None) and its bytes. Raises ValueError for a file that is not an image."""
    import cv2

    name, data = _source_bytes(source)
    buf = np.frombuffer(data, dtype=np.uint8)
    gray = cv2.imdecode(buf, cv2.IMREAD_GRAYSCALE) if buf.size else None
    if gray is None or gray.ndim != 2 or gray.size == 0:
        raise ValueError(f"cannot decode {name} as an image ({len(data)} bytes)")
    return gray, _exif_focal(data, gray.shape[1], gray.shape[0]), data


def _cache_path(cache_dir: str, data: bytes, descriptor: str, n_points: int) -> str:
    h = hashlib.sha1(data)
    h.update(f"|{descriptor}|{n_points}|v{_CACHE_VERSION}".encode())
    return os.path.join(cache_dir, h.hexdigest() + ".npz")


def _save_atomic(path: str, **arrays: Any) -> None:
    """Write an npz file whole or not at all (a killed worker leaves no half file)."""
    fd, tmp = tempfile.mkstemp(dir=os.path.dirname(path), suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as fh:
            np.savez(fh, **arrays)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.remove(tmp)
        raise


def extract_features(
    index: int, source: Any, cache_dir: str, descriptor: str = "sift", n_points: int = 2000
) -> dict[str, Any]:
    """Features of one image, from the cache or computed and cached (a Dask task).

    Returns a small record: ``index``, ``ok``, ``error`` (why the image was skipped),
    ``cache`` (the npz file), ``n_features``, ``width``, ``height``, ``focal`` (EXIF, px, or
    None), ``cached`` (found in the cache), ``seconds``. Never raises for a bad image.
    """
    tic = time.perf_counter()
    out: dict[str, Any] = {"index": index, "ok": False, "error": "", "cached": False}
    try:
        gray, focal, data = read_gray(source)
    except (OSError, ValueError) as exc:
        out["error"] = f"{type(exc).__name__}: {exc}"
        out["seconds"] = time.perf_counter() - tic
        return out
    path = _cache_path(cache_dir, data, descriptor, n_points)
    if os.path.isfile(path):
        try:
            with np.load(path) as f:
                out.update(n_features=len(f["points"]), cached=True)
        except Exception:  # a damaged cache file is recomputed
            os.remove(path)
    if not out["cached"]:
        import cv2

        from globalmatch.images.two_view import _opencv_features

        cv2.setNumThreads(1)  # one task per core: Dask runs the parallelism
        pts, sizes, angles, desc = _opencv_features(gray, descriptor, n_points)
        _save_atomic(path, points=pts, sizes=sizes, angles=angles, descriptors=desc)
        out["n_features"] = len(pts)
    out.update(
        ok=True,
        cache=path,
        width=int(gray.shape[1]),
        height=int(gray.shape[0]),
        focal=focal,
        seconds=time.perf_counter() - tic,
    )
    return out


def load_features(path: str) -> dict[str, np.ndarray]:
    """The arrays of a cache file: ``points`` (N, 2), ``sizes``, ``angles``, ``descriptors``."""
    with np.load(path) as f:
        return {k: f[k] for k in ("points", "sizes", "angles", "descriptors")}


def match_chunk(
    jobs: Sequence[tuple[int, int, str, str]], options: dict[str, Any]
) -> dict[str, Any]:
    """Match a chunk of pairs (a Dask task): ``jobs`` are ``(i, j, cache_i, cache_j)``.

    Every pair runs :func:`globalmatch.images.guided.guided_match` on the cached keypoints and
    descriptors with ``options``; its solves run in Rust with the GIL released. A pair that
    raises is returned as failed with the reason; the others go on. Returns ``{"results":
    [...], "seconds": wall time in the task}``.
    """
    import cv2

    from globalmatch.images.guided import guided_match

    cv2.setNumThreads(1)
    tic = time.perf_counter()
    cache: dict[str, dict[str, np.ndarray]] = {}
    results = []
    for i, j, ci, cj in jobs:
        t0 = time.perf_counter()
        rec: dict[str, Any] = {"pair": (int(i), int(j))}
        try:
            for c in (ci, cj):
                if c not in cache:
                    cache[c] = load_features(c)
            f1, f2 = cache[ci], cache[cj]
            res = guided_match(
                f1["points"], f2["points"], f1["descriptors"], f2["descriptors"], **options
            )
            geo = res.geometry
            matches = np.column_stack([res.row_ind, res.col_ind]).astype(np.uint32)
            rec.update(
                status="ok",
                matches=matches,
                inliers=matches[geo.inliers] if geo.found else np.empty((0, 2), np.uint32),
                model=geo.model if geo.found else None,
                matrix=geo.matrix if geo.found else None,
                message="; ".join(res.warnings) or geo.message,
            )
            if not geo.found:
                rec["matches"] = np.empty((0, 2), np.uint32)
        except Exception as exc:
            rec.update(status="failed", message=f"{type(exc).__name__}: {exc}")
        rec["seconds"] = time.perf_counter() - t0
        results.append(rec)
    return {"results": results, "seconds": time.perf_counter() - tic}
