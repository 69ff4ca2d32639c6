"""Corner detection and normalised patches for correlation matching.

Points are ``(x, y) = (column, row)`` float64 arrays of shape ``(N, 2)``, as everywhere in
globalmatch. Patches are rows of a ``(N, size * size)`` float64 array, each with zero mean and
unit Euclidean norm, so that the inner product of two patches is their normalised
cross-correlation (NCC) in ``[-1, 1]`` -- the correlation of Maciel & Costeira (2003), Sec. 4.1.

scikit-image is needed only by :func:`detect_corners` and is imported lazily
(``pip install globalmatch[images]``).
"""

from __future__ import annotations

from typing import Literal

import numpy as np

from globalmatch import _validation as _v

__all__ = ["detect_corners", "extract_patches"]


def _as_image(image, name: str = "image") -> np.ndarray:
    arr = np.asarray(image)
    if arr.dtype == bool or not (
        np.issubdtype(arr.dtype, np.integer) or np.issubdtype(arr.dtype, np.floating)
    ):
        raise TypeError(f"`{name}` must hold real numbers, got dtype {arr.dtype}")
    if arr.ndim != 2:
        raise ValueError(
            f"`{name}` must be 2-D (a grayscale image, rows x columns), got shape {arr.shape}; "
            "convert colour images first, e.g. with skimage.color.rgb2gray"
        )
    arr = arr.astype(np.float64, copy=False)
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"`{name}` must be finite (no NaN or inf)")
    return arr


def _check_int(value, name: str, minimum: int) -> int:
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
        raise TypeError(f"`{name}` must be an int, got {type(value).__name__}")
    if value < minimum:
        raise ValueError(f"`{name}` must be >= {minimum}, got {value}")
    return int(value)


def detect_corners(
    image,
    n_points: int = 500,
    *,
    min_distance: int = 5,
    border: int = 8,
    method: Literal["harris", "shi_tomasi"] = "shi_tomasi",
    sigma: float = 1.0,
    threshold_rel: float = 0.001,
    grid: tuple[int, int] = (8, 8),
) -> np.ndarray:
    """Detect up to ``n_points`` corners, spread over the image by bucketing.

    The corner response ``R`` is Shi-Tomasi's smaller eigenvalue of the structure tensor ``A``
    (Gaussian window ``sigma``) or Harris' ``det(A) - 0.05 tr(A)^2``. Candidates are the local
    maxima of ``R`` at least ``min_distance`` px apart, at least ``border`` px from the image
    edge, with ``R >= threshold_rel * max(R)``. To spread the points, the image is cut into a
    ``grid = (n_rows, n_cols)`` of equal cells and the candidates are taken round-robin: first
    the strongest candidate of every cell, then the second strongest of every cell, and so on
    (inside one round, by decreasing response), until ``n_points`` are taken or no candidate is
    left. Textured cells therefore cannot crowd out the rest of the image, and cells with few
    corners simply run out.

    Parameters
    ----------
    image : (H, W) array_like of real numbers
        Grayscale image (any scale; colour images must be converted first).
    n_points : int, default 500
        Maximum number of corners returned (fewer when the image has fewer candidates).
    min_distance : int, default 5
        Minimum separation (Chebyshev distance, px) between two corners.
    border : int, default 8
        Corners closer than this to the image edge are discarded. Keep it at least
        ``size // 2`` of the patches you extract later, or :func:`extract_patches` drops them.
    method : {"harris", "shi_tomasi"}, default "shi_tomasi"
        Corner response. On the Motorcycle stereo pair (``globalmatch demo``) Shi-Tomasi corners
        were matched more reliably than Harris corners.
    sigma : float, default 1.0
        Standard deviation of the Gaussian window of the structure tensor.
    threshold_rel : float, default 0.001
        Minimum response relative to the strongest response in the image (low, because the
        round-robin selection, not the threshold, decides which corners are kept).
    grid : (int, int), default (8, 8)
        Number of bucketing cells along the rows and the columns.

    Returns
    -------
    points : (N, 2) float64 ndarray
        Corner positions ``(x, y) = (column, row)`` at integer pixel centres, ``N <= n_points``,
        sorted by row then column (raster order). Deterministic: ties are broken by raster order.

    Examples
    --------
    >>> import numpy as np
    >>> img = np.zeros((40, 40)); img[10:30, 10:30] = 1.0
    >>> detect_corners(img, 10, border=3).shape
    (4, 2)
    """
    img = _as_image(image)
    n_points = _check_int(n_points, "n_points", 0)
    min_distance = _check_int(min_distance, "min_distance", 1)
    border = _check_int(border, "border", 0)
    if method not in ("harris", "shi_tomasi"):
        raise ValueError(f"`method` must be 'harris' or 'shi_tomasi', got {method!r}")
    if not (np.isfinite(sigma) and sigma > 0):
        raise ValueError(f"`sigma` must be a positive number, got {sigma!r}")
    if not (np.isfinite(threshold_rel) and 0 <= threshold_rel <= 1):
        raise ValueError(f"`threshold_rel` must be in [0, 1], got {threshold_rel!r}")
    if len(grid) != 2:
        raise ValueError(f"`grid` must be a pair (n_rows, n_cols), got {grid!r}")
    gr = _check_int(grid[0], "grid[0]", 1)
    gc = _check_int(grid[1], "grid[1]", 1)

    empty = np.empty((0, 2), dtype=np.float64)
    h, w = img.shape
    if n_points == 0 or h <= 2 * border or w <= 2 * border:
        return empty

    from skimage.feature import corner_harris, corner_peaks, corner_shi_tomasi

    if method == "harris":
        response = corner_harris(img, k=0.05, sigma=sigma)
    else:
        response = corner_shi_tomasi(img, sigma=sigma)
    top = float(response.max())
    if not top > 0:  # flat image: no corner at all
        return empty
    # exclude_border is in pixels; int 0 means "keep everything" for skimage as well.
    peaks = corner_peaks(
        response,
        min_distance=min_distance,
        threshold_abs=threshold_rel * top,
        exclude_border=border if border > 0 else False,
    )
    if len(peaks) == 0:
        return empty
    # Raster order first so that every later tie is broken by (row, col).
    peaks = peaks[np.lexsort((peaks[:, 1], peaks[:, 0]))]
    r, c = peaks[:, 0], peaks[:, 1]
    strength = response[r, c]

    cell = np.minimum(r * gr // h, gr - 1) * gc + np.minimum(c * gc // w, gc - 1)
    # Rank of each candidate inside its cell by decreasing response (stable => raster ties).
    by_cell = np.lexsort((-strength, cell))
    sorted_cell = cell[by_cell]
    first = np.searchsorted(sorted_cell, sorted_cell, side="left")
    rank = np.empty(len(cell), dtype=np.int64)
    rank[by_cell] = np.arange(len(cell)) - first
    # Round-robin: rank 0 of every cell, then rank 1, ...; inside a round, strongest first.
    order = np.lexsort((-strength, rank))[:n_points]
    order.sort()  # back to raster order
    return np.column_stack([c[order], r[order]]).astype(np.float64)


def extract_patches(image, points, size: int = 7) -> tuple[np.ndarray, np.ndarray]:
    """Square patches around points, normalised to zero mean and unit norm.

    For the point ``(x, y)`` rounded to the nearest pixel ``(c, r)``, the patch is
    ``image[r - h : r + h + 1, c - h : c + h + 1]`` with ``h = size // 2``, flattened row by row,
    minus its mean, divided by its Euclidean norm. The inner product of two such patches is their
    normalised cross-correlation in ``[-1, 1]``.

    Two kinds of points are dropped, never padded or filled in, and the indices of the kept
    points are returned so the caller can subset its own arrays:

    - **border**: the patch does not fit inside the image, i.e. ``r < h``, ``c < h``,
      ``r > H - 1 - h`` or ``c > W - 1 - h`` (the point is closer than ``h`` px to the border,
      or outside the image);
    - **flat**: the patch is constant, i.e. its norm after removing the mean is at most
      ``1e-10`` times the norm of the raw patch (or zero). Such a patch has no defined
      correlation with anything.

    Parameters
    ----------
    image : (H, W) array_like of real numbers
        Grayscale image.
    points : (N, 2) array_like of real numbers
        Points ``(x, y) = (column, row)``; must be finite.
    size : int, default 7
        Patch side, odd and >= 3.

    Returns
    -------
    patches : (M, size * size) float64 ndarray
        Normalised patches of the kept points, in the order of ``kept``.
    kept : (M,) int64 ndarray
        Increasing indices into ``points`` of the points that got a patch.

    Examples
    --------
    >>> import numpy as np
    >>> img = np.arange(100.0).reshape(10, 10) ** 2
    >>> patches, kept = extract_patches(img, [[5, 5], [0, 0], [9.4, 2]], size=3)
    >>> kept.tolist(), patches.shape
    ([0], (1, 9))
    """
    img = _as_image(image)
    pts = _v.as_points(points, "points")
    size = _check_int(size, "size", 3)
    if size % 2 == 0:
        raise ValueError(f"`size` must be odd, got {size}")
    half = size // 2
    h, w = img.shape

    col = np.rint(pts[:, 0])
    row = np.rint(pts[:, 1])
    inside = (row >= half) & (row <= h - 1 - half) & (col >= half) & (col <= w - 1 - half)
    idx = np.flatnonzero(inside)
    r = row[idx].astype(np.int64)
    c = col[idx].astype(np.int64)

    offsets = np.arange(-half, half + 1, dtype=np.int64)
    rr = r[:, None, None] + offsets[None, :, None]
    cc = c[:, None, None] + offsets[None, None, :]
    raw = img[rr, cc].reshape(len(idx), size * size)

    centred = raw - raw.mean(axis=1, keepdims=True)
    norm = np.linalg.norm(centred, axis=1)
    raw_norm = np.linalg.norm(raw, axis=1)
    textured = norm > 1e-10 * raw_norm
    patches = centred[textured] / norm[textured, None]
    return patches, idx[textured].astype(np.int64)
