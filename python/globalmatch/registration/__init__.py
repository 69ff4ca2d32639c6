"""Point-set registration without an initial guess (Maciel & Costeira 2003, Secs. 4.3-4.4).

- :func:`register_rigid3d`: 3D rigid registration (Problem 7): 512 sign-combination LPs per
  problem, voting over random subsets, Kabsch, trimmed point-to-plane ICP refinement.
- :func:`register_affine2d`: 2D affine registration (Problem 6): 16 sign-combination LPs,
  every model point matched, least-squares affine map.
- :class:`RegistrationResult`: ``transform`` (source to target), ``correspondences``,
  ``inliers``, ``rmse``, status and stage_times; :func:`correspondence_metrics` defines the
  metrics once.
- Helpers: :func:`fit_rigid`, :func:`fit_affine`, :func:`apply_transform`,
  :func:`voxel_downsample`, :func:`rotation_angle`.
"""

from globalmatch.registration._geometry import (
    fit_affine,
    fit_rigid,
    refine_point_to_plane,
    rotation_angle,
    voxel_downsample,
)
from globalmatch.registration.affine2d import register_affine2d
from globalmatch.registration.result import (
    RegistrationResult,
    apply_transform,
    correspondence_metrics,
)
from globalmatch.registration.rigid3d import register_rigid3d

__all__ = [
    "RegistrationResult",
    "apply_transform",
    "correspondence_metrics",
    "fit_affine",
    "fit_rigid",
    "refine_point_to_plane",
    "register_affine2d",
    "register_rigid3d",
    "rotation_angle",
    "voxel_downsample",
]
