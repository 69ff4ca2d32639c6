"""The result of a registration and its metrics (defined here, once)."""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
from numpy.typing import NDArray

from globalmatch._deprecation import renamed

__all__ = ["RegistrationResult", "apply_transform", "correspondence_metrics"]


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


@dataclasses.dataclass(frozen=True, eq=False, repr=False)
class RegistrationResult:
    """A transform from ``source`` to ``target`` with the correspondences it rests on.

    Attributes
    ----------
    transform : ndarray of float64, shape (d + 1, d + 1)
        Homogeneous transform mapping source points to target points:
        ``target ~ source @ transform[:d, :d].T + transform[:d, d]``.
    correspondences : ndarray of int64, shape (n, 2)
        Pairs ``(source index, target index)`` found by the method (for the 3D registration
        with refinement: the final nearest-neighbour pairs of the refinement).
    inliers : ndarray of bool, shape (n,)
        ``inliers[t]``: the residual ``||T(source[i]) - target[j]||`` of pair ``t`` is at most
        ``inlier_threshold``.
    rmse : float
        Root mean square residual over the inlier pairs (NaN without inliers).
    inlier_threshold : float
        The distance used for ``inliers`` and ``rmse``.
    status : str
        ``"converged"``, or ``"iteration_limit"`` when the refinement ran out of iterations
        (the baselines also say ``"too_few_pairs"`` or ``"degenerate"``).
    success : bool
        True when ``status == "converged"`` (registration converges rather than proves
        optimality, so this is its ``success``).
    message : str
        One line describing the outcome.
    stage_times : dict of str to float
        Wall-clock seconds of the stages (``"total"`` always present; ``timings``, the old
        name, is deprecated).
    n_lps : int
        Number of linear assignment problems solved.
    method : str
        Which registration produced it.
    """

    transform: NDArray[np.float64]
    correspondences: NDArray[np.int64]
    inliers: NDArray[np.bool_]
    rmse: float
    inlier_threshold: float
    status: str
    success: bool
    message: str
    stage_times: dict[str, float]
    n_lps: int
    method: str

    timings = renamed("RegistrationResult", "timings", "stage_times")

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
            f"time={self.stage_times.get('total', float('nan')):.3g}s)"
        )

    @property
    def n_inliers(self) -> int:
        """Number of inlier correspondences."""
        return int(self.inliers.sum())
