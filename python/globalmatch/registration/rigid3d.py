"""3D rigid registration without an initial guess (Maciel & Costeira 2003, Problem 7, Sec. 4.4)."""

from __future__ import annotations

import itertools
import time
from typing import Callable

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial import cKDTree

from globalmatch import _validation as _v
from globalmatch._stages import StageTimer
from globalmatch.errors import InfeasibleError
from globalmatch.registration._geometry import (
    estimate_normals,
    fit_rigid,
    refine_point_to_plane,
)
from globalmatch.registration.result import (
    RegistrationResult,
    apply_transform,
    correspondence_metrics,
)
from globalmatch.solvers.batch import solve_assignment_batch

__all__ = ["SIGNS_3D", "radial_support", "register_rigid3d", "solve_rigid_lp"]

#: The 512 sign matrices S (each 3 x 3 of +-1) of the linearised cost, Eq. 30.
SIGNS_3D: NDArray[np.float64] = np.array(
    list(itertools.product((1.0, -1.0), repeat=9)), dtype=np.float64
).reshape(512, 3, 3)


def radial_support(
    x: NDArray[np.float64],
    y: NDArray[np.float64],
    *,
    max_disparity: float | None = None,
    support_fraction: float = 0.2,
) -> tuple[NDArray[np.int64], NDArray[np.int64], float]:
    r"""Pairs whose distances to their set's centroid differ by at most ``max_disparity``.

    .. math:: S = \{(i, j) : \big|\,\|x_i - \bar x\| - \|y_j - \bar y\|\,\big| \le \delta\}

    A rigid motion keeps the distance of a point to the centroid (up to the centroid shift of
    a partial overlap), so this disparity bound holds for any rotation. With
    ``max_disparity=None``, :math:`\delta` is the smallest bound that gives on average
    ``support_fraction * len(y)`` pairs per row (the paper's 6000 of 100 x 300 is 0.2).
    Built with sorting and ``searchsorted``: never ``len(x) x len(y)``.

    Returns ``rows, cols, delta`` (rows sorted, unique pairs).
    """
    rx = np.linalg.norm(x - x.mean(axis=0), axis=1)
    ry = np.linalg.norm(y - y.mean(axis=0), axis=1)
    order = np.argsort(ry, kind="stable")
    sry = ry[order]

    def counts(delta: float) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
        lo = np.searchsorted(sry, rx - delta, side="left")
        hi = np.searchsorted(sry, rx + delta, side="right")
        return lo, hi

    if max_disparity is None:
        target = support_fraction * len(y) * len(x)
        lo_d, hi_d = 0.0, float(max(rx.max(), ry.max()) + 1e-12)
        for _ in range(50):
            mid = 0.5 * (lo_d + hi_d)
            lo, hi = counts(mid)
            if (hi - lo).sum() >= target:
                hi_d = mid
            else:
                lo_d = mid
        delta = hi_d
    else:
        delta = float(max_disparity)
    lo, hi = counts(delta)
    n = hi - lo
    rows = np.repeat(np.arange(len(x), dtype=np.int64), n)
    starts = np.repeat(lo - np.concatenate([[0], np.cumsum(n)[:-1]]), n)
    cols = order[np.arange(int(n.sum())) + starts].astype(np.int64)
    return rows, cols, delta


def solve_rigid_lp(
    x: NDArray[np.float64],
    y: NDArray[np.float64],
    rows: NDArray[np.int64],
    cols: NDArray[np.int64],
    k: int,
    *,
    n_refine: int = 5,
    n_candidates: int = 8,
    n_threads: int | None = None,
) -> tuple[NDArray[np.float64], NDArray[np.int64], float, int]:
    r"""One registration problem: the 512 sign-combination LPs of Eq. 30, then refinement.

    With both sets centred, a rigid match maximises :math:`\mathrm{tr}(R^\top X^\top P Y)`
    (``X`` p1 x 3, ``Y`` p2 x 3). Linearising over the 3 x 3 matrix
    :math:`M(P) = X^\top P Y` with a sign matrix :math:`S` gives the linear cost
    :math:`\sum_{ab} S_{ab} M_{ab}(P) = \sum_{ij} P_{ij}\, x_i^\top S\, y_j`, maximised over
    exactly ``k`` pairs of the support for all 512 sign matrices in one batch. Each solution
    gives a pose by Kabsch; the ``n_candidates`` best by the least-squares residual of their
    ``k`` pairs are refined by alternating an exact ``k``-pair LP on the squared distances
    :math:`\|R x_i + t - y_j\|^2` with Kabsch, ``n_refine`` times (a batch per round), and the
    pose of least residual wins.

    Returns ``(transform (4x4), pairs (k, 2), residual (mean squared), n_lps)``.
    """
    xc = x - x.mean(axis=0)
    yc = y - y.mean(axis=0)
    outer = (xc[rows][:, :, None] * yc[cols][:, None, :]).reshape(len(rows), 9)
    values = SIGNS_3D.reshape(512, 9) @ outer.T
    shape = (len(x), len(y))
    results = solve_assignment_batch(
        values, support=(rows, cols), shape=shape, k=k, maximize=True, n_threads=n_threads
    )
    n_lps = len(results)
    cands = []
    seen = set()
    for res in results:
        key = tuple(res.col_ind.tolist()) + tuple(res.row_ind.tolist())
        if key in seen:
            continue
        seen.add(key)
        t = fit_rigid(x[res.row_ind], y[res.col_ind])
        r2 = float(np.mean(np.sum((apply_transform(t, x[res.row_ind]) - y[res.col_ind]) ** 2, 1)))
        cands.append((r2, t, res.pairs))
    cands.sort(key=lambda c: c[0])
    cands = cands[:n_candidates]
    for _ in range(n_refine):
        costs = np.stack(
            [np.sum((apply_transform(t, x[rows]) - y[cols]) ** 2, axis=1) for _, t, _ in cands]
        )
        sols = solve_assignment_batch(
            costs, support=(rows, cols), shape=shape, k=k, n_threads=n_threads
        )
        n_lps += len(sols)
        new = []
        for res in sols:
            t = fit_rigid(x[res.row_ind], y[res.col_ind])
            r2 = float(
                np.mean(np.sum((apply_transform(t, x[res.row_ind]) - y[res.col_ind]) ** 2, 1))
            )
            new.append((r2, t, res.pairs))
        cands = new
    best = min(cands, key=lambda c: c[0])
    return best[1], best[2], best[0], n_lps


def register_rigid3d(
    source: ArrayLike,
    target: ArrayLike,
    *,
    n_points: int = 100,
    n_target: int = 300,
    k_fraction: float = 0.9,
    support_fraction: float = 0.2,
    max_disparity: float | None = None,
    n_trials: int = 10,
    vote_distance: float | None = None,
    n_refine: int = 5,
    refine: bool = True,
    trim: float = 0.3,
    n_neighbors: int = 10,
    max_iter: int = 50,
    tol: float = 1e-7,
    inlier_threshold: float | None = None,
    rng: int | np.random.Generator | None = None,
    n_threads: int | None = None,
    callback: Callable[[int, int], None] | None = None,
) -> RegistrationResult:
    r"""Rigid 3D registration from any initial pose (Problem 7 and the voting of Sec. 4.4).

    Finds :math:`R \in SO(3)`, :math:`t` and correspondences minimising
    :math:`\sum_{(i,j) \in P} \|R x_i + t - y_j\|^2` over partial permutations ``P`` with
    exactly :math:`k = \lceil k_\text{fraction}\, p_1 \rceil` pairs on a support from a
    disparity bound (outliers on both sides), without an initial guess:

    1. **Voting.** ``n_trials`` times: draw ``n_points`` source and ``n_target`` target points
       (``rng``), solve the problem (:func:`solve_rigid_lp`: 512 sign-combination LPs in one
       batch, Eq. 30, then refinement), and give a vote to every source point of the draw
       whose match lies within ``vote_distance`` under the trial's pose.
    2. **Final problem** on the ``n_points`` most-voted source points (ties by index) against
       a fresh draw of target points; its pose, by Kabsch on the ``k`` matches.
    3. **Refinement** (``refine=True``): trimmed point-to-plane ICP on all points, normals
       from the ``n_neighbors`` nearest target points, keeping the ``trim`` fraction of
       smallest distances. If the refined final pose leaves a trimmed mean squared distance
       above ``(spacing / 2)^2`` (``spacing``: median nearest-neighbour distance in
       ``target``), the voting trials' poses are refined too and the one of least trimmed
       distance is kept (a consensus safeguard beyond the paper; it costs one ICP per
       trial and only runs when the final problem's pose is poor).

    Parameters
    ----------
    source, target : array_like, shapes (N, 3) and (M, 3)
        The point sets (e.g. voxel-downsampled scans of 1-2 thousand points).
    n_points, n_target : int, default 100, 300
        Sizes p1, p2 of each linear problem (the paper's sizes).
    k_fraction : float, default 0.9
        Pairs per problem, ``k = ceil(k_fraction * p1)`` (the paper's 0.9 p1).
    support_fraction, max_disparity
        The support: see :func:`radial_support`. If the support cannot hold ``k`` pairs, the
        bound is doubled until it can.
    n_trials : int, default 10
        Voting rounds.
    vote_distance : float, optional
        Distance for a vote; default twice the median nearest-neighbour spacing of the
        target draw.
    n_refine : int, default 5
        LP / Kabsch alternations in each problem.
    refine, trim, n_neighbors, max_iter, tol
        The final trimmed point-to-plane ICP (``trim=0.3``: the smallest 30 % of distances).
    inlier_threshold : float, optional
        Distance for ``result.inliers``; default 3 times the median nearest-neighbour
        spacing of ``target``.
    rng : None, int or numpy.random.Generator
        Source of the random draws: None (seed 0), an int seed or a Generator; the same
        input and seed give the same result.
    n_threads : int, optional
        Threads of the batch LP solver.
    callback : callable, optional
        ``callback(done, total)`` after each of the ``n_trials + 1`` linear problems (voting
        trials, then the final problem), e.g. to show progress.

    Returns
    -------
    RegistrationResult
        ``transform`` (4 x 4, source to target); ``correspondences``: the refinement's final
        pairs (or the final problem's matches with ``refine=False``).

    Raises
    ------
    TypeError, ValueError
        Points that are not (N, 3), empty, non-finite; options out of range.

    Examples
    --------
    >>> import numpy as np
    >>> from scipy.spatial.transform import Rotation
    >>> from globalmatch.registration import register_rigid3d
    >>> rng = np.random.default_rng(0)
    >>> src = rng.normal(size=(200, 3)) * [3, 2, 1]
    >>> R = Rotation.from_euler("zyx", [150, -40, 70], degrees=True).as_matrix()
    >>> res = register_rigid3d(src, src @ R.T + [1, 2, 3], n_trials=2, rng=0)
    >>> bool(np.allclose(res.transform[:3, :3], R, atol=1e-6))
    True
    """
    t0 = time.perf_counter()
    src = _v.as_point_set(source, "source", 3)
    dst = _v.as_point_set(target, "target", 3)
    n_points = _v.check_count(n_points, "n_points", minimum=3)
    n_target = _v.check_count(n_target, "n_target", minimum=3)
    k_fraction = _v.check_fraction(k_fraction, "k_fraction")
    support_fraction = _v.check_fraction(support_fraction, "support_fraction")
    if max_disparity is not None:
        max_disparity = _v.check_positive(max_disparity, "max_disparity")
    n_trials = _v.check_count(n_trials, "n_trials", minimum=0)
    n_refine = _v.check_count(n_refine, "n_refine", minimum=0)
    refine = _v.check_bool(refine, "refine")
    trim = _v.check_fraction(trim, "trim")
    n_neighbors = _v.check_count(n_neighbors, "n_neighbors", minimum=3)
    max_iter = _v.check_count(max_iter, "max_iter", minimum=1)
    tol = _v.check_positive(tol, "tol")
    n_threads = _v.check_n_threads(n_threads)
    if callback is not None and not callable(callback):
        raise TypeError(f"`callback` must be callable or None, got {type(callback).__name__}")
    gen = _v.as_rng(rng)
    if len(src) < 3 or len(dst) < 3:
        raise ValueError(
            f"`source` and `target` need at least 3 points each, got {len(src)} and {len(dst)}"
        )
    tree = cKDTree(dst)
    spacing = float(np.median(tree.query(dst, k=2)[0][:, 1]))
    if spacing == 0:
        raise ValueError("`target` is degenerate: its points coincide")
    if inlier_threshold is None:
        inlier_threshold = 3.0 * spacing
    inlier_threshold = _v.check_positive(inlier_threshold, "inlier_threshold")
    p1, p2 = min(n_points, len(src)), min(n_target, len(dst))
    k = max(3, int(np.ceil(k_fraction * p1)))
    k = min(k, p1, p2)
    timer = StageTimer()
    problem = _SampledProblem(
        src, dst, k, spacing, max_disparity, support_fraction, n_refine, n_threads
    )
    # 1. voting
    timer.restart()
    votes, trial_poses = _vote(problem, gen, p1, p2, n_trials, vote_distance, callback)
    timer.lap("voting")

    # 2. final problem on the most-voted points
    ix = np.sort(np.argsort(-votes, kind="stable")[:p1])
    jy = np.sort(gen.choice(len(dst), p2, replace=False))
    transform, pairs = problem(ix, jy)
    if callback is not None:
        callback(n_trials + 1, n_trials + 1)
    timer.lap("final")

    # 3. refinement, and the choice among the final pose and the voting trials' poses
    status, nit = "converged", 0
    if refine:
        transform, pairs, nit, ok = _refine(
            src, dst, tree, [transform, *trial_poses], spacing, trim, n_neighbors, max_iter, tol
        )
        status = "converged" if ok else "iteration_limit"
        timer.lap("refine")
    inliers, rmse = correspondence_metrics(src, dst, transform, pairs, inlier_threshold)
    stage_times = timer.times
    stage_times["total"] = time.perf_counter() - t0
    return RegistrationResult(
        transform=transform,
        correspondences=pairs,
        inliers=inliers,
        rmse=rmse,
        inlier_threshold=inlier_threshold,
        status=status,
        success=status == "converged",
        message=(
            f"{status}: {problem.n_lps} LPs ({n_trials} voting trials + final problem), "
            f"{nit} refinement iterations, {int(inliers.sum())} inliers"
        ),
        stage_times=stage_times,
        n_lps=problem.n_lps,
        method="globalmatch-rigid3d",
    )


class _SampledProblem:
    """The linear problem of a draw ``(ix, jy)`` of source and target points: its support is
    widened until it holds ``k`` pairs; counts the LPs solved."""

    def __init__(
        self,
        src: NDArray[np.float64],
        dst: NDArray[np.float64],
        k: int,
        spacing: float,
        max_disparity: float | None,
        support_fraction: float,
        n_refine: int,
        n_threads: int | None,
    ) -> None:
        self.src, self.dst, self.k, self.spacing = src, dst, k, spacing
        self.max_disparity, self.support_fraction = max_disparity, support_fraction
        self.n_refine, self.n_threads = n_refine, n_threads
        self.n_lps = 0

    def __call__(
        self, ix: NDArray[np.int64], jy: NDArray[np.int64]
    ) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
        x, y = self.src[ix], self.dst[jy]
        delta = self.max_disparity
        while True:
            rows, cols, used = radial_support(
                x, y, max_disparity=delta, support_fraction=self.support_fraction
            )
            try:
                t, pairs, _, n = solve_rigid_lp(
                    x, y, rows, cols, self.k, n_refine=self.n_refine, n_threads=self.n_threads
                )
                break
            except InfeasibleError:
                delta = 2.0 * used if used > 0 else self.spacing
        self.n_lps += n
        return t, np.column_stack([ix[pairs[:, 0]], jy[pairs[:, 1]]])


def _vote(
    problem: _SampledProblem,
    gen: np.random.Generator,
    p1: int,
    p2: int,
    n_trials: int,
    vote_distance: float | None,
    callback: Callable[[int, int], None] | None,
) -> tuple[NDArray[np.int64], list[NDArray[np.float64]]]:
    """Solve ``n_trials`` random draws; a source point gets a vote when its match lies within
    ``vote_distance`` under the draw's pose. Returns the votes and the poses."""
    src, dst = problem.src, problem.dst
    votes = np.zeros(len(src), dtype=np.int64)
    poses = []
    for _ in range(n_trials):
        ix = np.sort(gen.choice(len(src), p1, replace=False))
        jy = np.sort(gen.choice(len(dst), p2, replace=False))
        t, pairs = problem(ix, jy)
        poses.append(t)
        if callback is not None:
            callback(len(poses), n_trials + 1)
        vd = vote_distance
        if vd is None:
            vd = 2.0 * float(np.median(cKDTree(dst[jy]).query(dst[jy], k=2)[0][:, 1]))
        res = np.linalg.norm(apply_transform(t, src[pairs[:, 0]]) - dst[pairs[:, 1]], axis=1)
        np.add.at(votes, pairs[res <= vd, 0], 1)
    return votes, poses


def _refine(
    src: NDArray[np.float64],
    dst: NDArray[np.float64],
    tree: cKDTree,
    starts: list[NDArray[np.float64]],
    spacing: float,
    trim: float,
    n_neighbors: int,
    max_iter: int,
    tol: float,
) -> tuple[NDArray[np.float64], NDArray[np.int64], int, bool]:
    """Trimmed point-to-plane ICP from the first start, then from the others until one leaves
    a trimmed mean squared distance of at most ``(spacing / 2)^2``; the best one is kept.
    Returns its pose, pairs, iterations and whether it converged."""
    normals = estimate_normals(dst, n_neighbors)
    n_keep = max(6, int(np.ceil(trim * len(src))))
    best = None
    for start in starts:
        t, prs, it, ok = refine_point_to_plane(
            src, dst, start, trim=trim, max_iter=max_iter, tol=tol, tree=tree, normals=normals
        )
        d = np.sort(tree.query(apply_transform(t, src))[0])[:n_keep]
        score = float(np.mean(d**2))
        if best is None or score < best[0] - 1e-15:
            best = (score, t, prs, it, ok)
        if score <= (0.5 * spacing) ** 2:
            break  # the final pose is good: no need to look at the trials
    if best is None:  # pragma: no cover - the final pose is always a start
        raise ValueError("`starts` must hold at least one pose")
    return best[1], best[2], best[3], best[4]
