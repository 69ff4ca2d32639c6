"""2D affine registration without an initial guess (Maciel & Costeira 2003, Problem 6, Sec. 4.3)."""

from __future__ import annotations

import itertools
import time
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from globalmatch import _validation as _v
from globalmatch.registration.geometry import fit_affine
from globalmatch.registration.result import (
    RegistrationResult,
    apply_transform,
    correspondence_metrics,
)
from globalmatch.solvers.batch import solve_assignment_batch

__all__ = ["SIGNS_2D", "register_affine2d"]

#: The 16 sign matrices S (each 2 x 2 of +-1) of the linearised cost, Eq. 26.
SIGNS_2D: NDArray[np.float64] = np.array(
    list(itertools.product((1.0, -1.0), repeat=4)), dtype=np.float64
).reshape(16, 2, 2)


def _directions(n_angles: int) -> NDArray[np.float64]:
    """The 16 sign matrices, then ``n_angles`` rotations and as many reflections."""
    th = 2 * np.pi * np.arange(n_angles) / max(n_angles, 1)
    c, s = np.cos(th), np.sin(th)
    rot = np.stack([np.stack([c, -s], -1), np.stack([s, c], -1)], -2)
    ref = rot * np.array([1.0, -1.0])
    return np.concatenate([SIGNS_2D, rot, ref]) if n_angles else SIGNS_2D


def _normalised_residual(x: NDArray[np.float64], y: NDArray[np.float64], cols) -> float:
    """``1 - R^2`` of the least-squares affine fit of the model to ``y[cols]``."""
    sel = y[cols]
    a = np.column_stack([x, np.ones(len(x))])
    sol, *_ = np.linalg.lstsq(a, sel, rcond=None)
    spread = float(np.sum((sel - sel.mean(axis=0)) ** 2))
    return float(np.sum((a @ sol - sel) ** 2)) / spread if spread > 0 else np.inf


def _trimmed_fit(x: NDArray[np.float64], sel: NDArray[np.float64], keep: float = 0.8):
    """Affine fit to the ``keep`` fraction of pairs with the smallest residuals of a full fit
    (so that a few wrong pairs do not hold the alternation in a local optimum)."""
    t = fit_affine(x, sel, "model")
    res = np.sum((apply_transform(t, x) - sel) ** 2, axis=1)
    idx = np.argsort(res, kind="stable")[: max(3, int(np.ceil(keep * len(x))))]
    try:
        return fit_affine(x[idx], sel[idx], "model")
    except ValueError:  # the kept pairs are collinear: keep the full fit
        return t


def _pose_search(x, y, cols0, n_centres: int, n_threads, n_keep: int = 20, n_alt: int = 10):
    """Refine the sign-LP matching and a grid of similarity poses; keep the best fit."""
    xn = x - x.mean(axis=0)
    xn = xn / np.sqrt(np.mean(np.sum(xn**2, axis=1)))
    ry = float(np.sqrt(np.mean(np.sum((y - y.mean(axis=0)) ** 2, axis=1))))
    # Farthest-point sampling of the centres, from the point nearest the centroid.
    idx = [int(np.argmin(np.linalg.norm(y - y.mean(axis=0), axis=1)))]
    dist = np.linalg.norm(y - y[idx[0]], axis=1)
    while len(idx) < min(n_centres, len(y)):
        j = int(np.argmax(dist))
        idx.append(j)
        dist = np.minimum(dist, np.linalg.norm(y - y[j], axis=1))
    th = 2 * np.pi * np.arange(12) / 12
    c, s = np.cos(th), np.sin(th)
    rot = np.stack([np.stack([c, -s], -1), np.stack([s, c], -1)], -2)
    mats = np.concatenate([rot, rot * np.array([1.0, -1.0])])  # (24, 2, 2)
    mats = np.concatenate([f * ry * mats for f in (0.4, 0.7, 1.0)])  # (72, 2, 2)
    shaped = np.einsum("mab,ib->mia", mats, xn)  # (72, p1, 2)
    n_lps = 0
    scored: list[Any] = []
    for centre in y[idx]:
        pred = shaped + centre
        costs = np.sum((pred[:, :, None, :] - y[None, None, :, :]) ** 2, axis=3)
        sols = solve_assignment_batch(costs, constraint="rows", n_threads=n_threads)
        n_lps += len(sols)
        scored.extend((_normalised_residual(x, y, r.col_ind), len(scored), r.col_ind) for r in sols)
    scored.sort(key=lambda t: (t[0], t[1]))
    cands = [cols0] + [c for _, _, c in scored[:n_keep]]
    for _ in range(n_alt):
        moved = [apply_transform(_trimmed_fit(x, y[c]), x) for c in cands]
        costs = np.stack([np.sum((m[:, None, :] - y[None, :, :]) ** 2, axis=2) for m in moved])
        new = [
            r.col_ind for r in solve_assignment_batch(costs, constraint="rows", n_threads=n_threads)
        ]
        n_lps += len(new)
        if all(np.array_equal(a, b) for a, b in zip(new, cands)):
            break
        cands = new
    res = [_normalised_residual(x, y, c) for c in cands]
    return cands[int(np.argmin(res))], n_lps


def _projection_objective(u: NDArray[np.float64], y: NDArray[np.float64], cols) -> float:
    """Eq. 25: ``||Pi_X P Y||_F^2 = ||U^T P Y||_F^2`` for a row-complete ``P`` (cols per row)."""
    m = u.T @ y[cols]
    return float(np.sum(m * m))


def register_affine2d(
    model: ArrayLike,
    target: ArrayLike,
    *,
    k: int | None = None,
    n_angles: int = 16,
    n_refine: int = 10,
    pose_search: bool | None = None,
    n_centres: int = 30,
    n_reject: int = 20,
    inlier_threshold: float | None = None,
    n_threads: int | None = None,
) -> RegistrationResult:
    r"""Affine registration of a 2D model to a target with clutter, from any pose (Problem 6).

    With :math:`C = I - \mathbf{1}\mathbf{1}^\top / p_1` and the orthogonal projector
    :math:`\Pi = U U^\top` onto the column space of :math:`C X` (``X`` the p1 x 2 model), the
    best affine fit of the model to the target points selected by a row-complete ``P``
    (every model point matched, ``P`` p1 x p2) leaves the residual
    :math:`\|C P Y\|^2 - \|\Pi P Y\|^2`; the method maximises (Eq. 25)

    .. math:: J(P) = \|\Pi\, P Y\|_F^2 = \|U^\top P Y\|_F^2 = \sum_{ab} M_{ab}(P)^2,
              \qquad M(P) = U^\top P Y \in \mathbb{R}^{2 \times 2},

    through its linear approximation (Eq. 26): for each of the 16 sign matrices :math:`S`,
    maximise :math:`\sum_{ab} S_{ab} M_{ab}(P) = \sum_{ij} P_{ij} (U S Y^\top)_{ij}`, an exact
    row-complete assignment (16 LPs in one batch). The solution of largest :math:`J` is kept
    and the affine map is its least-squares fit. That is the paper's method
    (``n_angles=0, n_refine=0, pose_search=False``); the defaults add more linearisation
    directions, re-linearisation, and (with target clutter) a pose search, all described
    below, because the 16 sign matrices alone miss some poses and Eq. 25 favours far-away
    clutter points.

    Parameters
    ----------
    model : array_like, shape (p1, 2)
        Model points; they must not all lie on one line.
    target : array_like, shape (p2, 2)
        Target points, ``p2 >= p1`` (clutter allowed).
    k : int, optional
        Outlier rejection on the model side: keep exactly ``k`` pairs. After the row-complete
        stage, ``n_reject`` rounds of an exact ``k``-pair assignment on the squared residuals
        :math:`\|A x_i + t - y_j\|^2` and a least-squares refit. Default: every model point.
    n_angles : int, default 16
        Extra linearisation directions beyond the paper's 16 sign matrices: the rotations
        :math:`R(\theta)` and reflections :math:`R(\theta)\,\mathrm{diag}(1, -1)` for
        ``n_angles`` evenly spaced :math:`\theta` (``2 * n_angles`` more LPs in the same
        batch). The rank-2 sign matrices are only the rotations / reflections by odd
        multiples of 45 degrees (the other 8 have rank 1 and see one projection of the
        points), which misses shapes whose whitened pose is near a multiple of 90 degrees.
        0 gives the paper's 16 LPs.
    n_refine : int, default 10
        Rounds of re-linearisation of :math:`J` at the current solution (cost
        :math:`U M Y^\top`, the tangent of the convex :math:`J`), stopping early when
        :math:`J` stops increasing. ``n_angles=0, n_refine=0`` is the paper's method.
    pose_search : bool, optional
        Also start from a grid of similarity poses (beyond the paper; for target clutter,
        where Eq. 25 rewards far-away target points): the model, centred and scaled to unit
        RMS radius, placed at ``n_centres`` target points (farthest-point sampling from the
        one nearest the centroid) x 12 angles x 2 (reflection) x 3 scales (0.4, 0.7, 1 times
        the target's RMS radius); each pose is one row-complete LP on the squared distances
        (one batch). The 20 best and the sign-LP solution are refined by alternating that LP
        with an affine refit to the 80 % best-fitting pairs (10 rounds), and the matching of
        least normalised
        residual :math:`\|(I - \Pi_{[X, 1]}) P Y\|^2 / \|C P Y\|^2` (one minus the
        :math:`R^2` of the affine fit) wins. Default: on when ``p2 > p1`` (clutter possible),
        off otherwise.
    n_centres : int, default 30
        Centres of the pose grid.
    n_reject : int, default 20
        Most rounds of the ``k``-pair rejection (only with ``k``); stops when the pairs repeat.
    inlier_threshold : float, optional
        Distance for ``result.inliers``; default 3 times the median nearest-neighbour spacing
        of ``target``.
    n_threads : int, optional
        Threads of the batch LP solver.

    Returns
    -------
    RegistrationResult
        ``transform`` (3 x 3, model to target), ``correspondences`` ``(model, target)``.

    Raises
    ------
    TypeError, ValueError
        Points not of shape (N, 2), empty or non-finite; all model points on one line
        (degenerate for an affine fit); ``p1 > p2``; ``k`` out of range.

    Examples
    --------
    >>> import numpy as np
    >>> from globalmatch.registration import register_affine2d
    >>> rng = np.random.default_rng(0)
    >>> model = rng.uniform(0, 10, (12, 2))
    >>> A = np.array([[-0.9, -0.5], [0.4, -1.1]])  # about 160 degrees and a shear
    >>> order = rng.permutation(12)
    >>> target = (model @ A.T + [5, 2])[order]
    >>> res = register_affine2d(model, target)
    >>> bool(np.array_equal(order[res.correspondences[:, 1]], np.arange(12)))
    True
    >>> bool(np.allclose(res.transform[:2, :2], A))
    True
    """
    t0 = time.perf_counter()
    x = _v.as_point_set(model, "model", 2)
    y = _v.as_point_set(target, "target", 2)
    p1, p2 = len(x), len(y)
    if p1 > p2:
        raise ValueError(
            f"every model point is matched, so `target` needs at least as many points as "
            f"`model`, got {p2} < {p1}"
        )
    cx = x - x.mean(axis=0)
    u, sv, _ = np.linalg.svd(cx, full_matrices=False)
    if p1 < 3 or sv[1] <= 1e-9 * max(sv[0], 1e-300):
        raise ValueError(
            "`model` points are degenerate for an affine fit: they must not all lie on one "
            f"line (and there must be at least 3), got {p1} points"
        )
    if k is not None:
        k = _v.check_k(k, "k", (p1, p2))
        if k is None or k < 3:
            raise ValueError(f"`k` must be >= 3 for an affine fit, got {k}")
    n_angles = _v.check_count(n_angles, "n_angles", minimum=0)
    n_refine = _v.check_count(n_refine, "n_refine", minimum=0)
    pose_search = p2 > p1 if pose_search is None else _v.check_bool(pose_search, "pose_search")
    n_centres = _v.check_count(n_centres, "n_centres")
    n_reject = _v.check_count(n_reject, "n_reject", minimum=0)
    n_threads = _v.check_n_threads(n_threads)
    if inlier_threshold is not None:
        inlier_threshold = _v.check_positive(inlier_threshold, "inlier_threshold")
    yc = y - y.mean(axis=0)  # a row-constant shift of the costs: same solutions
    stage_times: dict[str, float] = {}

    t1 = time.perf_counter()
    costs = np.einsum("ia,sab,jb->sij", u, _directions(n_angles), yc)
    sols = solve_assignment_batch(costs, constraint="rows", maximize=True, n_threads=n_threads)
    n_lps = len(sols)
    scores = [_projection_objective(u, yc, r.col_ind) for r in sols]
    best = int(np.argmax(scores))  # ties: the first sign combination
    cols, score = sols[best].col_ind, scores[best]
    stage_times["sign_lps"] = time.perf_counter() - t1

    t1 = time.perf_counter()
    nit = 0
    for _ in range(n_refine):
        nit += 1
        m = u.T @ yc[cols]
        res = solve_assignment_batch(
            (u @ m @ yc.T)[None], constraint="rows", maximize=True, n_threads=n_threads
        )[0]
        n_lps += 1
        new_score = _projection_objective(u, yc, res.col_ind)
        if np.array_equal(res.col_ind, cols) or new_score <= score:
            break
        cols, score = res.col_ind, new_score
    stage_times["refine"] = time.perf_counter() - t1

    if pose_search:
        t1 = time.perf_counter()
        cols, n = _pose_search(x, y, cols, n_centres, n_threads)
        n_lps += n
        stage_times["pose_search"] = time.perf_counter() - t1

    rows = np.arange(p1, dtype=np.int64)
    transform = fit_affine(x, y[cols], "model")
    if k is not None and k < p1:
        t1 = time.perf_counter()
        for _ in range(n_reject):
            nit += 1
            moved = apply_transform(transform, x)
            d2 = np.sum((moved[:, None, :] - y[None, :, :]) ** 2, axis=2)
            res = solve_assignment_batch(d2[None], k=k, n_threads=n_threads)[0]
            n_lps += 1
            if np.array_equal(res.row_ind, rows) and np.array_equal(res.col_ind, cols):
                break
            rows, cols = res.row_ind, res.col_ind
            transform = fit_affine(x[rows], y[cols], "model")
        stage_times["reject"] = time.perf_counter() - t1

    pairs = np.column_stack([rows, cols]).astype(np.int64)
    if inlier_threshold is None:
        from scipy.spatial import cKDTree

        spacing = float(np.median(cKDTree(y).query(y, k=2)[0][:, 1])) if p2 > 1 else 1.0
        inlier_threshold = 3.0 * spacing if spacing > 0 else 1.0
    inliers, rmse = correspondence_metrics(x, y, transform, pairs, inlier_threshold)
    stage_times["total"] = time.perf_counter() - t0
    return RegistrationResult(
        transform=transform,
        correspondences=pairs,
        inliers=inliers,
        rmse=rmse,
        inlier_threshold=inlier_threshold,
        status="converged",
        message=(
            f"converged: {n_lps} LPs, direction {best} of {16 + 2 * n_angles}, J = {score:.6g}, "
            f"{len(pairs)} pairs"
        ),
        time=stage_times["total"],
        stage_times=stage_times,
        nit=nit,
        n_lps=n_lps,
        method="globalmatch-affine2d",
    )
