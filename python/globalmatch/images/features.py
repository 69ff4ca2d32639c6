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

__all__ = [
    "compute_descriptors",
    "detect_corners",
    "detect_edges",
    "extract_patches",
    "to_gray",
    "to_uint8_gray",
]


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


_check_int = _v.check_int

# ITU-R BT.709 luma, the weights of skimage.color.rgb2gray.
_LUMA = np.array([0.2125, 0.7154, 0.0721])


def to_gray(image, name: str = "image") -> np.ndarray:
    """A grayscale float64 image from a 2-D image or an ``(H, W, 3|4)`` RGB(A) one.

    Colour is converted with the BT.709 luma weights (as ``skimage.color.rgb2gray``; the alpha
    channel is ignored). Integer images are scaled to ``[0, 1]`` by their dtype's maximum, float
    images are kept as they are.

    Examples
    --------
    >>> import numpy as np
    >>> to_gray(np.full((2, 2, 3), 255, dtype=np.uint8)).max().round(6)
    np.float64(1.0)
    """
    arr = np.asarray(image)
    if arr.dtype == bool or not (
        np.issubdtype(arr.dtype, np.integer) or np.issubdtype(arr.dtype, np.floating)
    ):
        raise TypeError(f"`{name}` must hold real numbers, got dtype {arr.dtype}")
    scale = float(np.iinfo(arr.dtype).max) if np.issubdtype(arr.dtype, np.integer) else 1.0
    if arr.ndim == 3 and arr.shape[2] in (3, 4):
        arr = arr[..., :3].astype(np.float64) @ _LUMA
    elif arr.ndim != 2:
        raise ValueError(
            f"`{name}` must be a grayscale (H, W) or colour (H, W, 3|4) image, got shape "
            f"{arr.shape}"
        )
    out = arr.astype(np.float64) / scale
    if not np.all(np.isfinite(out)):
        raise ValueError(f"`{name}` must be finite (no NaN or inf)")
    return out


def to_uint8_gray(image, name: str = "image") -> np.ndarray:
    """:func:`to_gray`, then scaled to uint8 (``[0, 1]`` -> ``[0, 255]``; other float ranges
    are min-max normalised), the input OpenCV's detectors expect."""
    g = to_gray(image, name)
    lo, hi = float(g.min()), float(g.max())
    if lo < 0.0 or hi > 1.0:
        g = (g - lo) / (hi - lo) if hi > lo else np.zeros_like(g)
    return np.clip(np.rint(g * 255.0), 0, 255).astype(np.uint8)


def _check_grid(grid) -> tuple[int, int]:
    if len(grid) != 2:
        raise ValueError(f"`grid` must be a pair (n_rows, n_cols), got {grid!r}")
    return _check_int(grid[0], "grid[0]", 1), _check_int(grid[1], "grid[1]", 1)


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
    gr, gc = _check_grid(grid)
    empty = np.empty((0, 2), dtype=np.float64)
    if n_points == 0 or min(img.shape) <= 2 * border:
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
    return _bucket(peaks, response[peaks[:, 0], peaks[:, 1]], img.shape, (gr, gc), n_points)


def _bucket(
    peaks: np.ndarray,
    strength: np.ndarray,
    shape: tuple[int, int],
    grid: tuple[int, int],
    n_points: int,
) -> np.ndarray:
    """Round-robin selection over grid cells (see :func:`detect_corners`); (x, y) raster order."""
    h, w = shape
    gr, gc = grid
    # Raster order first so that every later tie is broken by (row, col).
    raster = np.lexsort((peaks[:, 1], peaks[:, 0]))
    peaks = peaks[raster]
    strength = strength[raster]
    r, c = peaks[:, 0], peaks[:, 1]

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


def detect_edges(
    image,
    n_points: int = 500,
    *,
    sigma: float = 2.0,
    low_threshold: float | None = None,
    high_threshold: float | None = None,
    min_distance: int = 3,
    border: int = 8,
    grid: tuple[int, int] = (8, 8),
) -> np.ndarray:
    """Up to ``n_points`` edge points (Canny), spread along the edges and over the image.

    Edge pixels are those of the Canny detector (``skimage.feature.canny`` with Gaussian
    ``sigma`` and hysteresis thresholds ``low_threshold`` / ``high_threshold`` on the gradient
    magnitude, skimage's defaults when None). Along an edge every pixel is an edge pixel, so
    they are thinned: an edge pixel is kept when its gradient magnitude is the largest among
    the edge pixels within ``min_distance`` px (Chebyshev; ties by raster order keep the first).
    Pixels closer than ``border`` to the image edge are dropped, and the same round-robin
    bucketing over a ``grid`` of cells as :func:`detect_corners` picks the points.

    Edge points are what the paper matches on poorly textured scenes (Sec. 4.1): many more
    candidates than corners, each less distinctive, which is where a global matcher pays off.

    Returns
    -------
    points : (N, 2) float64 ndarray
        ``(x, y)`` at integer pixel centres in raster order, ``N <= n_points``.

    Examples
    --------
    >>> import numpy as np
    >>> img = np.zeros((60, 60)); img[20:40, 20:40] = 1.0
    >>> pts = detect_edges(img, 50, sigma=1.0)
    >>> bool(len(pts) > 4 and np.all((pts >= 18) & (pts <= 41)))
    True
    """
    from scipy import ndimage

    img = _as_image(image)
    n_points = _check_int(n_points, "n_points", 0)
    min_distance = _check_int(min_distance, "min_distance", 0)
    border = _check_int(border, "border", 0)
    if not (np.isfinite(sigma) and sigma > 0):
        raise ValueError(f"`sigma` must be a positive number, got {sigma!r}")
    gr, gc = _check_grid(grid)
    empty = np.empty((0, 2), dtype=np.float64)
    h, w = img.shape
    if n_points == 0 or min(h, w) <= 2 * border:
        return empty

    from skimage.feature import canny

    edges = canny(img, sigma=sigma, low_threshold=low_threshold, high_threshold=high_threshold)
    smooth = ndimage.gaussian_filter(img, sigma)
    magnitude = np.hypot(ndimage.sobel(smooth, axis=0), ndimage.sobel(smooth, axis=1))
    strength = np.where(edges, magnitude, -1.0)
    if min_distance > 0:
        local_max = ndimage.maximum_filter(strength, size=2 * min_distance + 1, mode="constant")
        edges &= strength >= local_max
    if border:
        edges[:border] = edges[h - border :] = False
        edges[:, :border] = edges[:, w - border :] = False
    peaks = np.argwhere(edges)
    if min_distance > 0 and len(peaks):
        # Equal maxima inside one window all pass the filter: keep the first in raster order.
        keep = np.ones(len(peaks), dtype=bool)
        occupied = np.zeros((h, w), dtype=bool)
        for t, (r, c) in enumerate(peaks.tolist()):
            if occupied[r, c]:
                keep[t] = False
                continue
            occupied[
                max(r - min_distance, 0) : r + min_distance + 1,
                max(c - min_distance, 0) : c + min_distance + 1,
            ] = True
        peaks = peaks[keep]
    if len(peaks) == 0:
        return empty
    return _bucket(peaks, magnitude[peaks[:, 0], peaks[:, 1]], img.shape, (gr, gc), n_points)


def compute_descriptors(
    image, points, *, kind: Literal["sift", "orb"] = "sift", size: float = 16.0
) -> tuple[np.ndarray, np.ndarray]:
    """OpenCV descriptors (SIFT or ORB) at given points, for costs other than correlation.

    Each point becomes a ``cv2.KeyPoint`` of diameter ``size`` and orientation 0: the
    descriptors are upright, as suits stereo pairs and sequences with little in-plane rotation
    (detect keypoints with OpenCV itself when rotation invariance matters). OpenCV drops points whose descriptor
    window leaves the image; the indices of the kept points are returned. Use the descriptors
    with :func:`globalmatch.images.costs.descriptor_distance` (``metric="euclidean"`` for SIFT,
    ``"hamming"`` for ORB). Needs OpenCV (``pip install opencv-python-headless``).

    Returns
    -------
    descriptors : (M, D) ndarray
        float32 rows of 128 for SIFT, uint8 rows of 32 (256 bits) for ORB.
    kept : (M,) int64 ndarray
        Increasing indices into ``points``.
    """
    import cv2

    if kind not in ("sift", "orb"):
        raise ValueError(f"`kind` must be 'sift' or 'orb', got {kind!r}")
    if not (np.isfinite(size) and size > 0):
        raise ValueError(f"`size` must be a positive number, got {size!r}")
    gray = to_uint8_gray(image)
    pts = _v.as_points(points, "points")
    keypoints = [
        cv2.KeyPoint(float(x), float(y), float(size), 0.0, 0.0, 0, t)
        for t, (x, y) in enumerate(pts.tolist())
    ]
    extractor = cv2.SIFT_create() if kind == "sift" else cv2.ORB_create()  # type: ignore[attr-defined]
    kps, desc = extractor.compute(gray, keypoints)
    width = 128 if kind == "sift" else 32
    dtype = np.float32 if kind == "sift" else np.uint8
    if desc is None or not kps:
        return np.empty((0, width), dtype=dtype), np.empty(0, dtype=np.int64)
    kept = np.array([kp.class_id for kp in kps], dtype=np.int64)
    order = np.argsort(kept, kind="stable")
    return np.asarray(desc, dtype=dtype)[order], kept[order]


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
