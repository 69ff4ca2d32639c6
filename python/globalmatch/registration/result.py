"""The result of a registration and its metrics (defined here, once)."""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
from numpy.typing import NDArray

from globalmatch.solvers.outcome import Status, Succeeds

__all__ = ["Confidence", "RegistrationResult", "apply_transform", "correspondence_metrics"]


def apply_transform(transform: NDArray[np.float64], points: NDArray[np.float64]) -> NDArray[Any]:
    """``points`` (N, d) mapped by the homogeneous ``transform`` (d + 1, d + 1)."""
    d = points.shape[1]
    return points @ transform[:d, :d].T + transform[:d, d]


def correspondence_metrics(
    source: NDArray[np.float64],
    target: NDArray[np.float64],
    transform: NDArray[np.float64],
    correspondences: NDArray[np.int64],
    inlier_threshold: float,
) -> tuple[NDArray[np.bool_], float]:
    """``(inliers, rmse)`` of correspondences under a transform (the one definition).

    ``inliers[t]`` is True when the pair ``(i, j) = correspondences[t]`` has residual
    ``||T(source[i]) - target[j]|| <= inlier_threshold``; ``rmse`` is the root mean square of
    the inlier residuals (NaN when there is no inlier).
    """
    if len(correspondences) == 0:
        return np.zeros(0, dtype=bool), float("nan")
    moved = apply_transform(transform, source[correspondences[:, 0]])
    res = np.linalg.norm(moved - target[correspondences[:, 1]], axis=1)
    inliers = res <= inlier_threshold
    rmse = float(np.sqrt(np.mean(res[inliers] ** 2))) if inliers.any() else float("nan")
    return inliers, rmse


@dataclasses.dataclass(frozen=True, repr=False)
class Confidence:
    r"""How sure a 3D registration is of its pose; every number is measured, none is a model.

    Attributes
    ----------
    lp_optimum : float
        The certified optimal value of the linear problem (Eq. 30) of the sign combination
        that led to the chosen pose: :math:`\max_P \sum_{ij} P_{ij}\, x_i^\top S\, y_j` over
        ``k`` pairs of its draw (centred points; squared length units). It is exact (the LP
        certificate holds) but on its own scale: compare it across the sign combinations of
        one problem, not across clouds.
    score : float
        Fraction of the working (voxelised) source points within ``score_distance`` of the
        target under the chosen pose, after a trimmed ICP at the working resolution.
    runner_up : float
        The same score for the best pose that differs from the chosen one by more than
        ``distinct_angle`` degrees (0.0 when no other pose was found).
    runner_up_angle : float
        Rotation angle in degrees between the chosen pose and that runner-up (NaN if none).
    margin : float
        ``1 - runner_up / score``: 1 when nothing else fits, 0 when another pose fits as well
        (a symmetric object, or too little overlap to tell). Below ``min_margin`` the status
        is ``"ambiguous"``.
    inlier_fraction : float
        Fraction of all (full-resolution) source points within ``inlier_threshold`` of the
        target after the final refinement (Open3D's ``fitness``); for partial overlap it is
        at most the overlap.
    n_poses : int
        Distinct candidate poses that were refined and scored.
    n_trials : int
        Voting trials run (early stopping ends the voting when two agree).
    agreeing_trials : int
        Trials whose best pose lies within ``agree_angle`` of the chosen pose.
    score_distance : float
        The distance used for ``score`` and ``runner_up``.
    """

    lp_optimum: float
    score: float
    runner_up: float
    runner_up_angle: float
    margin: float
    inlier_fraction: float
    n_poses: int
    n_trials: int
    agreeing_trials: int
    score_distance: float

    def __repr__(self) -> str:
        return (
            f"Confidence(margin={self.margin:.3f}, score={self.score:.3f}, "
            f"runner_up={self.runner_up:.3f}, inlier_fraction={self.inlier_fraction:.3f}, "
            f"lp_optimum={self.lp_optimum:.4g}, trials={self.n_trials}, "
            f"agreeing={self.agreeing_trials})"
        )


@dataclasses.dataclass(frozen=True, eq=False, repr=False)
class RegistrationResult(Succeeds):
    """A transform from ``source`` to ``target`` with the correspondences it rests on.

    Attributes
    ----------
    transform : ndarray of float64, shape (d + 1, d + 1)
        Homogeneous transform mapping source points to target points:
        ``target ~ source @ transform[:d, :d].T + transform[:d, d]``.
    correspondences : ndarray of int64, shape (n, 2)
        Pairs ``(source index, target index)`` found by the method (3D: every source point
        whose nearest target point lies within ``inlier_threshold`` under ``transform``,
        Open3D's ``correspondence_set``).
    inliers : ndarray of bool, shape (n,)
        ``inliers[t]``: the residual ``||T(source[i]) - target[j]||`` of pair ``t`` is at most
        ``inlier_threshold``.
    rmse : float
        Root mean square residual over the inlier pairs (NaN without inliers).
    inlier_threshold : float
        The distance used for ``inliers`` and ``rmse``.
    status : Status
        ``"converged"``: the refinement met its tolerance; ``"iteration_limit"``: it ran out
        of iterations first; ``"ambiguous"`` (3D): another pose, more than a few degrees
        away, fits about as well (see :class:`Confidence`). The spectral baselines say
        ``"heuristic"`` (a closed-form rule: nothing converges, nothing is proven); the
        baselines also say ``"too_few_matches"`` (fewer pairs than a fit needs) or
        ``"degenerate"`` (the pairs fix no transform): no answer, so ``correspondences`` is
        empty and ``transform`` is the last one fitted (or the identity).
    success : bool
        ``status == "converged"`` (a property: registration converges rather than proves
        optimality, so this is its success).
    message : str
        One line describing the outcome.
    time : float
        Wall-clock seconds of the whole call.
    stage_times : dict of str to float
        Wall-clock seconds of the stages (``"total"`` is ``time``).
    nit : int
        Iterations of the refinement (ICP steps, or LP / fit alternations of the 2D method;
        0 for the direct baselines).
    n_lps : int
        Number of linear assignment problems solved.
    method : str
        Which registration produced it.
    voxel_size : float or None
        The working resolution of the global stage (3D; None when the clouds were used as
        given).
    confidence : Confidence or None
        How sure the 3D registration is (None for the other methods).
    n_source : int or None
        Number of source points (3D; for ``fitness``).

    The Open3D names are there too: ``transformation`` (``transform``),
    ``correspondence_set`` (``correspondences``), ``inlier_rmse`` (``rmse``) and ``fitness``
    (inlier correspondences per source point).
    """

    transform: NDArray[np.float64]
    correspondences: NDArray[np.int64]
    inliers: NDArray[np.bool_]
    rmse: float
    inlier_threshold: float
    status: Status
    message: str
    time: float
    stage_times: dict[str, float]
    nit: int
    n_lps: int
    method: str
    voxel_size: float | None = None
    confidence: Confidence | None = None
    n_source: int | None = None

    @property
    def pairs(self) -> NDArray[np.int64]:
        """The correspondences, ``(n, 2)`` int64 ``(source index, target index)``."""
        return np.asarray(self.correspondences, dtype=np.int64).reshape(-1, 2)

    @property
    def row_ind(self) -> NDArray[np.int64]:
        """Source index of each correspondence."""
        return self.pairs[:, 0]

    @property
    def col_ind(self) -> NDArray[np.int64]:
        """Target index of each correspondence."""
        return self.pairs[:, 1]

    def __repr__(self) -> str:
        return (
            f"RegistrationResult(method={self.method!r}, d={self.transform.shape[0] - 1}, "
            f"correspondences={len(self.correspondences)}, inliers={int(self.inliers.sum())}, "
            f"rmse={self.rmse:.4g}, status={self.status!r}, "
            f"time={self.time:.3g}s)"
        )

    @property
    def transformation(self) -> NDArray[np.float64]:
        """Open3D's name of ``transform`` (4 x 4, source to target)."""
        return self.transform

    @property
    def correspondence_set(self) -> NDArray[np.int64]:
        """Open3D's name of ``correspondences``: ``(n, 2)`` int64 (source index, target index)."""
        return self.pairs

    @property
    def inlier_rmse(self) -> float:
        """Open3D's name of ``rmse``."""
        return self.rmse

    @property
    def fitness(self) -> float:
        """Inlier correspondences per source point (Open3D's ``fitness`` of
        ``evaluate_registration`` / ``registration_icp``); NaN when the source size is unknown."""
        if not self.n_source:
            return float("nan")
        return self.n_inliers / self.n_source

    @property
    def n_inliers(self) -> int:
        """Number of inlier correspondences."""
        return int(self.inliers.sum())
