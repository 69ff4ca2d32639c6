"""Registration baselines of Maciel & Costeira 2003, Secs. 4.3-4.4: ICP (rigid and affine),
Scott & Longuet-Higgins and Shapiro & Brady.

They return the same :class:`~globalmatch.registration.RegistrationResult` as the global
method. They need a good initial pose (ICP, Scott & Longuet-Higgins) or no affine distortion
and no clutter (Shapiro & Brady); they make no optimality claim. ICP's status is
``"converged"`` or ``"iteration_limit"``; the two spectral methods, a closed-form rule with
nothing to converge, say ``"heuristic"``; all say ``"too_few_matches"`` or ``"degenerate"``
when the pairs fix no transform. ICP uses scipy's KD-tree; the
two spectral methods form the dense ``p1 x p2`` (or ``p x p``) proximity matrices their
definitions need, so they are for small point sets.
"""

from __future__ import annotations

import time
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial import cKDTree
from scipy.spatial.distance import cdist

from globalmatch import _validation as _v
from globalmatch.registration.geometry import fit_affine, fit_rigid
from globalmatch.registration.result import (
    RegistrationResult,
    apply_transform,
    correspondence_metrics,
)
from globalmatch.solvers.outcome import Status

__all__ = ["icp", "scott_longuet_higgins", "shapiro_brady"]

Model = Literal["rigid", "affine"]


def _check_model(model: object) -> Model:
    if model not in ("rigid", "affine"):
        raise ValueError(f"`model` must be 'rigid' or 'affine', got {model!r}")
    return model  # type: ignore[return-value]


def _fit(model: Model, src: NDArray[np.float64], dst: NDArray[np.float64]) -> NDArray[np.float64]:
    return fit_rigid(src, dst) if model == "rigid" else fit_affine(src, dst, "source")


def _spacing(points: NDArray[np.float64]) -> float:
    if len(points) < 2:
        return 1.0
    s = float(np.median(cKDTree(points).query(points, k=2)[0][:, 1]))
    return s if s > 0 else 1.0


def _check_threshold(threshold: object) -> float | None:
    return None if threshold is None else _v.check_positive(threshold, "inlier_threshold")


def _result(src, dst, transform, pairs, threshold, status, message, t0, method, nit=0):
    if threshold is None:
        threshold = 3.0 * _spacing(dst)
    if status in ("too_few_matches", "degenerate"):  # no answer: no correspondences
        pairs = np.empty((0, 2), dtype=np.int64)
    inliers, rmse = correspondence_metrics(src, dst, transform, pairs, threshold)
    seconds = time.perf_counter() - t0
    return RegistrationResult(
        transform=transform,
        correspondences=pairs,
        inliers=inliers,
        rmse=rmse,
        inlier_threshold=threshold,
        status=status,
        message=message,
        time=seconds,
        stage_times={"total": seconds},
        nit=nit,
        n_lps=0,
        method=method,
    )


def icp(
    source: ArrayLike,
    target: ArrayLike,
    *,
    model: Model = "rigid",
    init: ArrayLike | None = None,
    max_distance: float | None = None,
    outlier_std: float | None = 3.0,
    max_iter: int = 50,
    tol: float = 1e-8,
    inlier_threshold: float | None = None,
) -> RegistrationResult:
    r"""Iterative closest point (Besl & McKay 1992; Zhang 1994), rigid or affine.

    Repeats: pair every moved source point with its nearest target point (KD-tree), drop the
    pairs farther than ``max_distance`` (:math:`D_{max}`) and, statistically, those farther
    than mean + ``outlier_std`` standard deviations of the remaining distances, then fit the
    transform by least squares to the kept pairs, until the mean distance changes by less than
    ``tol`` (relative) or ``max_iter`` iterations.

    Parameters
    ----------
    source, target : array_like, shapes (N, d) and (M, d)
    model : {"rigid", "affine"}, default "rigid"
    init : array_like, shape (d + 1, d + 1), optional
        Initial transform; default the identity.
    max_distance : float, optional
        :math:`D_{max}`; default no limit.
    outlier_std : float or None, default 3.0
        Statistical rejection; None disables it.
    max_iter, tol
        Stopping rule.
    inlier_threshold : float, optional
        For ``result.inliers``; default 3 times the median nearest-neighbour spacing of
        ``target``.

    Examples
    --------
    >>> import numpy as np
    >>> from globalmatch.baselines.point_registration import icp
    >>> rng = np.random.default_rng(0)
    >>> src = rng.normal(size=(50, 2))
    >>> c, s = np.cos(0.2), np.sin(0.2)
    >>> res = icp(src, src @ [[c, s], [-s, c]] + [0.1, 0.0])
    >>> bool(np.allclose(res.transform[:2, :2], [[c, -s], [s, c]], atol=1e-6))
    True
    """
    t0 = time.perf_counter()
    src = _v.as_point_set(source, "source")
    dst = _v.as_point_set(target, "target")
    _v.check_same_dim(src, dst, "source", "target")
    model = _check_model(model)
    inlier_threshold = _check_threshold(inlier_threshold)
    d = src.shape[1]
    if init is None:
        transform = np.eye(d + 1)
    else:
        transform = np.asarray(init, dtype=np.float64)
        if transform.shape != (d + 1, d + 1) or not np.all(np.isfinite(transform)):
            raise ValueError(
                f"`init` must be a finite ({d + 1}, {d + 1}) transform, got shape {transform.shape}"
            )
    if max_distance is not None:
        max_distance = _v.check_positive(max_distance, "max_distance")
    if outlier_std is not None:
        outlier_std = _v.check_positive(outlier_std, "outlier_std")
    max_iter = _v.check_count(max_iter, "max_iter")
    tol = _v.check_positive(tol, "tol")
    tree = cKDTree(dst)
    floor = 1e-12 * float(np.ptp(dst, axis=0).max() or 1.0)  # an exact fit has mean ~ 0
    prev = np.inf
    status: Status = "iteration_limit"
    pairs = np.zeros((0, 2), dtype=np.int64)
    it = 0
    for it in range(1, max_iter + 1):  # noqa: B007 - reported below
        dist, j = tree.query(apply_transform(transform, src))
        keep = np.ones(len(src), dtype=bool)
        if max_distance is not None:
            keep &= dist <= max_distance
        if outlier_std is not None and keep.sum() > 1:
            dk = dist[keep]
            keep &= dist <= dk.mean() + outlier_std * dk.std()
        idx = np.flatnonzero(keep)
        if len(idx) < d + 1:
            status = "too_few_matches"
            break
        pairs = np.column_stack([idx, j[idx]]).astype(np.int64)
        try:
            transform = _fit(model, src[idx], dst[j[idx]])
        except ValueError:
            status = "degenerate"
            break
        mean = float(dist[keep].mean())
        if abs(prev - mean) <= tol * max(mean, floor) or mean <= floor:
            status = "converged"
            break
        prev = mean
    return _result(
        src, dst, transform, pairs, inlier_threshold, status,
        f"{status} after {it} iterations ({model} ICP), {len(pairs)} pairs", t0, f"icp-{model}",
        nit=it,
    )  # fmt: skip


def _pairs_fit(model: Model, src, dst, pairs) -> tuple[NDArray[np.float64], Status]:
    d = src.shape[1]
    if len(pairs) < d + 1:
        return np.eye(d + 1), "too_few_matches"
    try:
        return _fit(model, src[pairs[:, 0]], dst[pairs[:, 1]]), "heuristic"
    except ValueError:
        return np.eye(d + 1), "degenerate"


def _mutual_best(score: NDArray[np.float64], maximize: bool) -> NDArray[np.int64]:
    """Pairs (i, j) where score[i, j] is the best of its row and of its column."""
    f = np.argmax if maximize else np.argmin
    j = f(score, axis=1)
    i_of_j = f(score, axis=0)
    rows = np.flatnonzero(i_of_j[j] == np.arange(score.shape[0]))
    return np.column_stack([rows, j[rows]]).astype(np.int64)


def scott_longuet_higgins(
    source: ArrayLike,
    target: ArrayLike,
    *,
    sigma: float | None = None,
    model: Model = "affine",
    inlier_threshold: float | None = None,
) -> RegistrationResult:
    r"""Scott & Longuet-Higgins (1991): SVD of the Gaussian proximity matrix (Eq. 27).

    :math:`G_{ij} = \exp(-\|x_i - y_j\|^2 / 2\sigma^2)`, :math:`G = U D V^\top`,
    :math:`P = U V^\top` (the singular values replaced by ones); ``(i, j)`` is a match when
    :math:`P_{ij}` is the largest of its row and of its column. The transform is the
    least-squares ``model`` fit to the matches (identity with fewer than d + 1).

    ``sigma`` defaults to the root mean square distance of the target points to their
    centroid divided by 4. Forms the dense ``p1 x p2`` matrix.

    Examples
    --------
    >>> import numpy as np
    >>> from globalmatch.baselines.point_registration import scott_longuet_higgins
    >>> x = np.array([[0.0, 0], [4, 0], [0, 3], [5, 5]])
    >>> scott_longuet_higgins(x, x[::-1] + 0.1).correspondences.tolist()
    [[0, 3], [1, 2], [2, 1], [3, 0]]
    """
    t0 = time.perf_counter()
    src = _v.as_point_set(source, "source")
    dst = _v.as_point_set(target, "target")
    _v.check_same_dim(src, dst, "source", "target")
    model = _check_model(model)
    inlier_threshold = _check_threshold(inlier_threshold)
    if sigma is None:
        sigma = float(np.sqrt(np.mean(np.sum((dst - dst.mean(0)) ** 2, 1)))) / 4 or 1.0
    sigma = _v.check_positive(sigma, "sigma")
    g = np.exp(-cdist(src, dst, "sqeuclidean") / (2 * sigma**2))
    u, _, vt = np.linalg.svd(g, full_matrices=False)
    pairs = _mutual_best(u @ vt, maximize=True)
    transform, status = _pairs_fit(model, src, dst, pairs)
    return _result(
        src, dst, transform, pairs, inlier_threshold, status,
        f"{status}: {len(pairs)} mutual matches", t0, "scott-longuet-higgins",
    )  # fmt: skip


def shapiro_brady(
    source: ArrayLike,
    target: ArrayLike,
    *,
    sigma: float | None = None,
    n_modes: int | None = None,
    model: Model = "affine",
    inlier_threshold: float | None = None,
) -> RegistrationResult:
    r"""Shapiro & Brady (1992): modal matching of the intra-set proximity matrices (Eq. 28).

    :math:`H^{(1)}_{ij} = \exp(-\|x_i - x_j\|^2 / 2\sigma^2)` and likewise :math:`H^{(2)}` on
    the target; their eigenvectors (by decreasing eigenvalue), truncated to the first
    ``n_modes`` (default ``min(p1, p2)``), are the modal coordinates of each point. Each
    target mode's sign is chosen to best agree with the source mode (the sign that makes
    the sorted component profiles closest). ``(i, j)`` is a match when
    :math:`Z_{ij} = \|v^{(1)}_i - v^{(2)}_j\|^2` is the smallest of its row and column. The
    transform is the least-squares ``model`` fit to the matches.

    ``sigma`` defaults to the root mean square distance of the source points to their
    centroid divided by 4 (the same relative scale is used for the target).

    Examples
    --------
    >>> import numpy as np
    >>> from globalmatch.baselines.point_registration import shapiro_brady
    >>> x = np.array([[0.0, 0], [4, 0], [0, 3], [5, 6], [9, 1]])
    >>> c, s = np.cos(2.5), np.sin(2.5)
    >>> res = shapiro_brady(x, x @ [[c, s], [-s, c]])
    >>> res.correspondences[:, 1].tolist()
    [0, 1, 2, 3, 4]
    """
    t0 = time.perf_counter()
    src = _v.as_point_set(source, "source")
    dst = _v.as_point_set(target, "target")
    _v.check_same_dim(src, dst, "source", "target")
    model = _check_model(model)
    inlier_threshold = _check_threshold(inlier_threshold)

    def rms(p):
        return float(np.sqrt(np.mean(np.sum((p - p.mean(0)) ** 2, 1)))) or 1.0

    if sigma is None:
        sigma = rms(src) / 4
    sigma = _v.check_positive(sigma, "sigma")
    sigma2 = sigma * rms(dst) / rms(src)
    m = min(len(src), len(dst))
    if n_modes is not None:
        m = min(m, _v.check_count(n_modes, "n_modes"))

    def modes(p, s):
        h = np.exp(-cdist(p, p, "sqeuclidean") / (2 * s**2))
        w, v = np.linalg.eigh(h)
        return v[:, np.argsort(-w, kind="stable")[:m]]

    v1, v2 = modes(src, sigma), modes(dst, sigma2)
    for c in range(m):
        a, b = np.sort(v1[:, c]), np.sort(v2[:, c])
        q = np.linspace(0, 1, 25)
        if np.sum((np.quantile(a, q) + np.quantile(b, q)[::-1]) ** 2) < np.sum(
            (np.quantile(a, q) - np.quantile(b, q)) ** 2
        ):
            v2[:, c] = -v2[:, c]
    pairs = _mutual_best(cdist(v1, v2, "sqeuclidean"), maximize=False)
    transform, status = _pairs_fit(model, src, dst, pairs)
    return _result(
        src, dst, transform, pairs, inlier_threshold, status,
        f"{status}: {len(pairs)} mutual modal matches", t0, "shapiro-brady",
    )  # fmt: skip
