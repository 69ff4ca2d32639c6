"""Image pipelines: features, supports, costs, and matching of two views, sequences and three
views. They compose the solvers of :mod:`globalmatch.solvers`.

- :mod:`globalmatch.images.features`: corners, edges, patches, descriptors.
- :mod:`globalmatch.images.support`: support builders (epipolar band, rectified band, radius,
  box) returning a :class:`globalmatch.Support`.
- :mod:`globalmatch.images.costs`: patch correlation, squared and descriptor distances on a
  support.
- :mod:`globalmatch.images.two_view`: :func:`~globalmatch.images.two_view.match_images`, :func:`~globalmatch.images.two_view.select_matches`,
  :func:`~globalmatch.images.two_view.choose_k`.
- :mod:`globalmatch.images.guided`: descriptor matching without known geometry (kNN support,
  ratio cost), robust geometry, guided global re-matching.
- :mod:`globalmatch.images.sequence`: :func:`~globalmatch.images.sequence.match_sequence`, tracks and Tomasi-Kanade
  factorization.
- :mod:`globalmatch.images.three_view`: :func:`~globalmatch.images.three_view.match_trinocular` (calibrated trinocular
  matching with a quadratic cost).

The submodules import on first use (scikit-image and OpenCV load only when needed).
"""

import importlib as _importlib
from types import ModuleType as _ModuleType

_SUBMODULES = frozenset(
    {"costs", "features", "guided", "sequence", "support", "three_view", "two_view"}
)

__all__ = sorted(_SUBMODULES)


def __getattr__(name: str) -> _ModuleType:
    if name in _SUBMODULES:
        return _importlib.import_module(f"globalmatch.images.{name}")
    raise AttributeError(f"module 'globalmatch.images' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(_SUBMODULES)
