r"""Calibrated trinocular matching (Maciel & Costeira 2003, Sec. 4.2), solved globally.

Three views with known cameras. The matchings :math:`P_{12}` (views 1-2) and :math:`P_{23}`
(views 2-3) are chosen together; their compound :math:`P_{13} = P_{12} P_{23}` must agree with
the third epipolar geometry, which makes the criterion quadratic in the stacked variables.

- :func:`trinocular_problem`: supports from epipolar bands, costs from epipolar distances and
  patch correlation; a :class:`~globalmatch.TrinocularProblem`.
- :func:`match_trinocular`: detection (optional), problem, exact solve; a
  :class:`TrinocularMatches` with the matches, the triplets and the certificate.
- :func:`pairwise_matches`: the same pair costs matched one view pair at a time (the
  baseline without the third view).

**Criterion.** Every pair of :math:`P_{12}`, of :math:`P_{23}` and of the implied
:math:`P_{13}` pays

.. math::

    s_{ij} = \frac{d_{ij}}{\delta} + \lambda\,(1 - \rho_{ij}) - r,

with :math:`d_{ij}` the distance of the second point to the epipolar line of the first,
:math:`\delta` the band half-width (``max_distance``), :math:`\rho_{ij}` the correlation of
their normalised patches, :math:`\lambda` its weight and :math:`r` the reward of a match
(``reward``). So a pair is worth making when it is close to its epipolar line and alike, and
a pair of views 1-2 and one of views 2-3 through the same point of view 2 form a *triplet*
that also pays the term of its implied pair of views 1-3: a triplet consistent with all
three geometries earns three rewards, and a chain that the third view contradicts is
penalised (its :math:`d_{13}` is large). Pairs are candidates only inside the epipolar bands
(:math:`d \le \delta`) of views 1-2 and 2-3; the 1-3 term is paid for every chain, with no
band, so no consistent triplet is lost to a threshold.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
from numpy.typing import NDArray

from globalmatch import _validation as _v
from globalmatch.solvers.outcome import ChainMatching, Status, Succeeds
from globalmatch.solvers.trinocular import (
    TrinocularProblem,
    TrinocularResult,
    chain_pairs,
    solve_trinocular,
)

__all__ = [
    "TrinocularMatches",
    "match_trinocular",
    "pairwise_matches",
    "trinocular_problem",
]

FloatArray = NDArray[np.float64]


def _fundamentals(cameras, fundamentals) -> tuple[FloatArray, FloatArray, FloatArray]:
    from globalmatch.images.support import fundamental_from_projections

    if (cameras is None) == (fundamentals is None):
        raise ValueError(
            "give exactly one of `cameras` (three 3 x 4) and `fundamentals` (F12, F23, F13)"
        )
    if cameras is not None:
        if len(cameras) != 3:
            raise ValueError(f"`cameras` must hold 3 projection matrices, got {len(cameras)}")
        p = [_v.as_camera(c, f"cameras[{i}]") for i, c in enumerate(cameras)]
        return (
            fundamental_from_projections(p[0], p[1]),
            fundamental_from_projections(p[1], p[2]),
            fundamental_from_projections(p[0], p[2]),
        )
    if len(fundamentals) != 3:
        raise ValueError(f"`fundamentals` must hold (F12, F23, F13), got {len(fundamentals)}")
    return tuple(_v.as_fundamental(f, f"fundamentals[{i}]") for i, f in enumerate(fundamentals))  # type: ignore[return-value]


def _patch_sets(images, points, patch_size: int) -> list[FloatArray] | None:
    from globalmatch.images.features import extract_patches, to_gray

    if images is None:
        return None
    out = []
    for v, (img, pts) in enumerate(zip(images, points)):
        gray = to_gray(img, f"images[{v}]")
        patches, kept = extract_patches(gray, pts, patch_size)
        full = np.zeros((len(pts), *patches.shape[1:]))
        full[kept] = patches  # points too close to the border keep a zero patch (rho = 0)
        out.append(full)
    return out


def _pair_terms(pts, patches, i, j, F, rows, cols, delta, weight, reward) -> FloatArray:
    from globalmatch.images.costs import patch_correlation
    from globalmatch.images.support import epipolar_distance

    s = epipolar_distance(pts[i], pts[j], F, rows, cols) / delta - reward
    if patches is not None and weight > 0:
        s = s + weight * (1.0 - patch_correlation(patches[i], patches[j], rows, cols))
    return s


def trinocular_problem(
    points,
    *,
    cameras=None,
    fundamentals=None,
    images=None,
    max_distance: float = 1.0,
    weight: float = 1.0,
    reward: float = 1.0,
    patch_size: int = 11,
) -> TrinocularProblem:
    r"""The trinocular problem of three point sets with known epipolar geometry.

    Parameters
    ----------
    points : sequence of 3 (n_v, 2) array_like
        Points ``(x, y)`` of each view.
    cameras : sequence of 3 (3, 4) array_like, optional
        Projection matrices; the fundamental matrices follow from them.
    fundamentals : sequence of 3 (3, 3) array_like, optional
        ``(F12, F23, F13)`` instead of ``cameras``, with :math:`x_j^\top F_{ij} x_i = 0`.
    images : sequence of 3 images, optional
        Grey or colour; without them the correlation term is left out.
    max_distance : float, default 1.0
        Band half-width :math:`\delta` in px.
    weight : float, default 1.0
        :math:`\lambda`, the weight of :math:`1 - \rho`.
    reward : float, default 1.0
        :math:`r`, the reward of each match.
    patch_size : int, default 11
        Odd side of the correlation patches.

    Returns
    -------
    TrinocularProblem
        Supports ``pairs12``, ``pairs23`` from the bands, every chain through view 2 as a
        triplet. See the module documentation for the costs.
    """
    from globalmatch.images.support import epipolar_band

    if isinstance(points, np.ndarray) or len(points) != 3:
        raise ValueError("`points` must be a sequence of 3 point arrays, one per view")
    pts = [_v.as_points(p, f"points[{v}]") for v, p in enumerate(points)]
    delta = _v.check_positive(max_distance, "max_distance")
    weight = _v.check_positive(weight, "weight", allow_zero=True)
    reward = _v.check_positive(reward, "reward", allow_zero=True)
    patch_size = _v.check_positive_int(patch_size, "patch_size")
    if patch_size % 2 == 0:
        raise ValueError(f"`patch_size` must be odd, got {patch_size}")
    if images is not None and len(images) != 3:
        raise ValueError(f"`images` must hold 3 images, got {len(images)}")
    f12, f23, f13 = _fundamentals(cameras, fundamentals)
    patches = _patch_sets(images, pts, patch_size)
    n = (len(pts[0]), len(pts[1]), len(pts[2]))
    s12 = epipolar_band(pts[0], pts[1], f12, max_distance=delta)
    s23 = epipolar_band(pts[1], pts[2], f23, max_distance=delta)
    (r12, c12), (r23, c23) = (s12.rows, s12.cols), (s23.rows, s23.cols)
    w12 = _pair_terms(pts, patches, 0, 1, f12, r12, c12, delta, weight, reward)
    w23 = _pair_terms(pts, patches, 1, 2, f23, r23, c23, delta, weight, reward)
    e, f = chain_pairs((r12, c12), (r23, c23), shape=n)
    wt = _pair_terms(pts, patches, 0, 2, f13, r12[e], c23[f], delta, weight, reward)
    return TrinocularProblem(n, (r12, c12), w12, (r23, c23), w23, triplets=(e, f), triplet_cost=wt)


@dataclasses.dataclass(frozen=True, eq=False, repr=False)
class TrinocularMatches(ChainMatching, Succeeds):
    """What :func:`match_trinocular` returns.

    Attributes
    ----------
    points : tuple of 3 ndarray (n_v, 2)
        The points of each view (detected or given).
    pairs12, pairs23 : ndarray of int64, shape (k, 2)
        Matched point indices of views 1-2 and 2-3.
    pairs13 : ndarray of int64, shape (t, 2)
        The implied matches of views 1-3 (``P13 = P12 P23``).
    triplets : ndarray of int64, shape (t, 3)
        Points matched in all three views, ``(a, b, c)``.
    problem : TrinocularProblem
    result : TrinocularResult
        Objective, lower bound, gap, status, nodes and time of the exact solve (``status``,
        ``success``, ``objective`` and ``time`` are also properties of the matches).

    ``shape`` is ``(n1, n2, n3)``; ``blocks`` is ``(pairs12, pairs23)`` and ``pairs`` the
    pairs of the block-diagonal problem (views 1-2, then 2-3, offset by ``n1`` and ``n2``).
    """

    points: tuple[FloatArray, FloatArray, FloatArray]
    pairs12: NDArray[np.int64]
    pairs23: NDArray[np.int64]
    pairs13: NDArray[np.int64]
    triplets: NDArray[np.int64]
    problem: TrinocularProblem
    result: TrinocularResult

    @property
    def shape(self) -> tuple[int, int, int]:  # type: ignore[override]
        """``(n1, n2, n3)``: the number of points in each view."""
        n1, n2, n3 = (len(p) for p in self.points)
        return (n1, n2, n3)

    @property
    def status(self) -> Status:
        """The exact solve's status (``result.status``)."""
        return self.result.status

    @property
    def objective(self) -> float:
        """The exact solve's objective (``result.objective``)."""
        return float(self.result.objective)

    @property
    def time(self) -> float:
        """Seconds in the exact solver (``result.time``)."""
        return self.result.time

    def __repr__(self) -> str:
        r = self.result
        return (
            f"TrinocularMatches(pairs12={len(self.pairs12)}, pairs23={len(self.pairs23)}, "
            f"triplets={len(self.triplets)}, status={r.status!r}, gap={r.gap:.3g})"
        )


def match_trinocular(
    images=None,
    *,
    cameras=None,
    fundamentals=None,
    points=None,
    n_points: int = 600,
    max_distance: float = 1.0,
    weight: float = 1.0,
    reward: float = 1.0,
    patch_size: int = 11,
    time_limit: float | None = None,
) -> TrinocularMatches:
    """Match three calibrated views globally: ``P12``, ``P23`` and the implied ``P13``.

    Parameters
    ----------
    images : sequence of 3 images, optional
        Needed for detection and for the correlation term.
    cameras, fundamentals
        The geometry; see :func:`trinocular_problem`.
    points : sequence of 3 (n_v, 2) array_like, optional
        Feature points ``(x, y)``; default: ``n_points`` Shi-Tomasi corners per image.
    n_points : int, default 600
    max_distance, weight, reward, patch_size
        See :func:`trinocular_problem`.
    time_limit : float, optional
        Seconds for the exact solve; a reached limit returns the best matching with its
        lower bound (``result.status``).

    Returns
    -------
    TrinocularMatches

    Examples
    --------
    Three synthetic cameras looking at random 3-D points, no images (geometry only):

    >>> import numpy as np
    >>> from globalmatch.images.three_view import match_trinocular
    >>> rng = np.random.default_rng(0)
    >>> X = np.c_[rng.uniform(-1, 1, (40, 2)), rng.uniform(4, 6, 40), np.ones(40)]
    >>> K = np.array([[500.0, 0, 320], [0, 500, 240], [0, 0, 1]])
    >>> def cam(tx, ty):
    ...     return K @ np.c_[np.eye(3), [tx, ty, 0]]
    >>> P = [cam(0, 0), cam(-0.5, 0), cam(-0.25, -0.4)]
    >>> pts = [(X @ p.T)[:, :2] / (X @ p.T)[:, 2:] for p in P]
    >>> m = match_trinocular(cameras=P, points=pts)
    >>> m.result.status, len(m.triplets), bool(np.all(m.triplets[:, 0] == m.triplets[:, 2]))
    ('optimal', 40, True)
    """
    if points is None:
        if images is None:
            raise ValueError("give `images` (to detect corners) or `points`")
        from globalmatch.images.features import detect_corners, to_gray

        n_points = _v.check_positive_int(n_points, "n_points")
        if len(images) != 3:
            raise ValueError(f"`images` must hold 3 images, got {len(images)}")
        points = [
            detect_corners(to_gray(img, f"images[{v}]"), n_points) for v, img in enumerate(images)
        ]
    problem = trinocular_problem(
        points,
        cameras=cameras,
        fundamentals=fundamentals,
        images=images,
        max_distance=max_distance,
        weight=weight,
        reward=reward,
        patch_size=patch_size,
    )
    res = solve_trinocular(problem, time_limit=time_limit)
    pts = tuple(_v.as_points(p, f"points[{v}]") for v, p in enumerate(points))
    return TrinocularMatches(
        points=pts,  # type: ignore[arg-type]
        pairs12=res.pairs12,
        pairs23=res.pairs23,
        pairs13=res.triplets[:, [0, 2]],
        triplets=res.triplets,
        problem=problem,
        result=res,
    )


def pairwise_matches(problem: TrinocularProblem) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """The baseline without the third view: views 1-2 and 2-3 matched separately.

    Each view pair is the exact free assignment of its own pair costs (the same costs as in
    ``problem``, without the triplet terms). Returns the matched ``(a, b)`` and ``(b, c)``.
    """
    from globalmatch.solvers.assignment import SparseCost, solve_assignment

    if not isinstance(problem, TrinocularProblem):
        raise TypeError(f"`problem` must be a TrinocularProblem, got {type(problem).__name__}")
    n1, n2, n3 = problem.shape
    out: list[Any] = []
    for (rows, cols), cost, shape in (
        (problem.pairs12, problem.cost12, (n1, n2)),
        (problem.pairs23, problem.cost23, (n2, n3)),
    ):
        res = solve_assignment(
            SparseCost(shape, rows=rows, cols=cols, values=cost), constraint="free"
        )
        out.append(np.column_stack((res.row_ind, res.col_ind)).astype(np.int64).reshape(-1, 2))
    return out[0], out[1]
