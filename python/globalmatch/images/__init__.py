"""Image pipelines: features, supports, costs, and matching of two views, sequences and three
views. They compose the solvers of :mod:`globalmatch.solvers`.

- :mod:`globalmatch.images.features`: corners, edges, patches, descriptors.
- :mod:`globalmatch.images.support`: support builders (epipolar band, rectified band, radius,
  box) returning a :class:`globalmatch.Support`.
- :mod:`globalmatch.images.costs`: patch correlation, squared and descriptor distances on a
  support.
- :mod:`globalmatch.images.two_view`: :func:`~globalmatch.images.two_view.match_images`, the
  facade over the two pipelines (correlation on a support; guided descriptor matching).
- :mod:`globalmatch.images.selection`: :func:`~globalmatch.images.selection.select_matches`
  (the optimal matching over a scored support) and the rules that choose ``k``
  (:func:`~globalmatch.images.selection.choose_k`).
- :mod:`globalmatch.images.guided`: descriptor matching without known geometry (kNN support,
  ratio cost), guided global re-matching.
- :mod:`globalmatch.images.geometry`: robust homography / fundamental matrix and the
  a-contrario consensus test that rejects what chance explains.
- :mod:`globalmatch.images.sequence`: :func:`~globalmatch.images.sequence.match_sequence`, tracks and Tomasi-Kanade
  factorization.
- :mod:`globalmatch.images.three_view`: :func:`~globalmatch.images.three_view.match_trinocular` (calibrated trinocular
  matching with a quadratic cost).

The submodules import on first use (scikit-image and OpenCV load only when needed).
"""

import importlib as _importlib
from types import ModuleType as _ModuleType

_SUBMODULES = frozenset(
    {
        "costs",
        "features",
        "geometry",
        "guided",
        "selection",
        "sequence",
        "support",
        "three_view",
        "two_view",
    }
)

__all__ = sorted(_SUBMODULES)


def __getattr__(name: str) -> _ModuleType:
    if name in _SUBMODULES:
        return _importlib.import_module(f"globalmatch.images.{name}")
    raise AttributeError(f"module 'globalmatch.images' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(_SUBMODULES)
