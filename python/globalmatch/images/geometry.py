r"""Robust two-view geometry, and the consensus test that rejects what chance explains.

:func:`estimate_geometry` fits a homography ``H`` (``y ~ H x``) or a fundamental matrix ``F``
(``y^T F x = 0``) to matches with OpenCV's USAC MAGSAC++, then asks whether the fit could be
chance: the **a-contrario test** of Moisan & Stival (ORSA, 2004) and Moisan, Moulon &
Monasse (AC-RANSAC, 2012). For a model ``M`` fitted to ``n`` tentative matches, with
residuals sorted increasingly :math:`r_{(1)} \le \dots \le r_{(n)}` (the transfer error
:math:`\|H x_i - y_i\|` of a homography, the distance of :math:`y_i` to the epipolar line
:math:`F x_i`), the expected number of false alarms is

.. math::

    \mathrm{NFA}(M) = \min_{s < k \le n,\ r_{(k)} \le \tau}\;
        N_s\,(n - s)\,\binom{n}{k}\binom{k}{s}\,\alpha\big(r_{(k)}\big)^{k - s},

with :math:`s` the model's sample size (4 for ``H``; 7 for ``F``), :math:`N_s` the models one
sample gives (1 for ``H``; 3 for the 7-point ``F``), :math:`\tau` the inlier threshold and
:math:`\alpha(\varepsilon)` the probability that a match *unrelated to the model* has a
residual at most :math:`\varepsilon`. It is the expected number of models, over every
sample and every size ``k``, that would fit ``k`` random matches as well as ``M`` fits its
``k`` best: the ``s`` matches of the sample fit exactly, each of the other ``k - s`` with
probability :math:`\alpha`. A model is kept only when :math:`\mathrm{NFA}(M) < 1`.

:math:`\alpha` is measured, not assumed: it is the share of the mismatched pairs
:math:`(x_i, y_j)`, :math:`j = (i + t) \bmod n`, :math:`t = 1..T` (at most 50 000 pairs;
deterministic), with residual at most :math:`\varepsilon` (plus one, over their number plus
one), and at least the uniform-background value (:math:`\pi \varepsilon^2 / A` for ``H``,
:math:`\min(1, 2 \varepsilon D / A)` for ``F``, :math:`A` and :math:`D` the area and the
diagonal of the bounding box of image 2's points). The measured share keeps the points'
own layout: a degenerate ``F`` (an epipole inside a cluster of points, which puts every
line near every point) fits mismatched pairs as well as matched ones, and is rejected.

``min_inliers`` is a floor on top of the test. The ``log10`` of the NFA is kept in
``Geometry.log10_nfa``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray
from scipy.special import gammaln

from globalmatch import _validation as _v
from globalmatch.solvers.outcome import Status, Succeeds

__all__ = [
    "Geometry",
    "epipolar_distance",
    "estimate_geometry",
    "fit_geometry",
    "inliers_of",
    "log10_nfa",
    "residuals",
    "transfer",
]

FloatArray = NDArray[np.float64]
Model = Literal["auto", "homography", "fundamental"]
ModelName = Literal["homography", "fundamental"]

# Minimal sample sizes of OpenCV's estimators (a homography from 4 matches; a fundamental
# matrix from 7, 8 for the estimator to run) and the models one minimal sample gives.
_MIN_MATCHES = {"homography": 4, "fundamental": 8}
_SAMPLE = {"homography": 4, "fundamental": 7}
_MODELS_PER_SAMPLE = {"homography": 1, "fundamental": 3}
# The homography is chosen when it explains this share of the fundamental matrix's inliers.
_PLANE_SHARE = 0.8
_H_WIDER = 1.5
# Mismatched pairs measured for the background residual distribution.
_NULL_PAIRS = 50_000


@dataclass(frozen=True, repr=False)
class Geometry(Succeeds):
    """A robust two-view model and the matches that support it.

    Attributes
    ----------
    model : {"homography", "fundamental"} or None
        The model; None when none passed (see ``status``).
    matrix : (3, 3) float64 or None
        ``H`` with ``y ~ H x`` (image 1 to image 2), or ``F`` with ``y^T F x = 0``.
    inliers : (K,) bool
        Over the matches it was fitted to (the final matches, in a guided result).
    status : Status
        ``"estimated"`` (MAGSAC on the matches, passed the consensus test), ``"given"``
        (the caller's matrix), ``"too_few_matches"`` (fewer than 4 / 8), ``"no_consensus"``
        (chance explains the fit, or fewer than ``min_inliers`` inliers: the images may not
        overlap) or ``"not_run"``. ``success`` is True for the first two.
    message : str
        What happened, in words.
    n_tentative : int
        Number of matches it was fitted to.
    threshold : float
        Inlier threshold in px (transfer error for ``H``, distance to the epipolar line for
        ``F``).
    log10_nfa : float
        ``log10`` of the number of false alarms of the best fit (module docstring); below 0
        means chance does not explain it. NaN when the test did not run (a given model, too
        few matches, matches chosen by the model itself).
    """

    model: ModelName | None
    matrix: FloatArray | None
    inliers: NDArray[np.bool_]
    status: Status
    message: str
    n_tentative: int
    threshold: float
    log10_nfa: float

    @property
    def n_inliers(self) -> int:
        """Number of inliers."""
        return int(np.count_nonzero(self.inliers))

    @property
    def found(self) -> bool:
        """A model is there (estimated or given)."""
        return self.matrix is not None

    def __repr__(self) -> str:
        return (
            f"Geometry(model={self.model!r}, status={self.status!r}, "
            f"inliers={self.n_inliers}/{self.n_tentative})"
        )


def transfer(h: FloatArray, pts: FloatArray) -> FloatArray:
    """``H x`` of every point (rows ``(x, y)``), dehomogenised; far away (1e12) at infinity."""
    q = np.column_stack([pts, np.ones(len(pts))]) @ h.T
    with np.errstate(divide="ignore", invalid="ignore"):
        out = q[:, :2] / q[:, 2:3]
    return np.where(np.isfinite(out), out, 1e12)


def epipolar_distance(f: FloatArray, x1: FloatArray, x2: FloatArray) -> FloatArray:
    """Distance of ``x2`` to the epipolar line ``F x1`` (element-wise pairs)."""
    lines = np.column_stack([x1, np.ones(len(x1))]) @ f.T
    num = np.abs(np.sum(lines[:, :2] * x2, axis=1) + lines[:, 2])
    den = np.hypot(lines[:, 0], lines[:, 1])
    with np.errstate(divide="ignore", invalid="ignore"):
        d = num / den
    return np.where(np.isfinite(d), d, np.inf)


def residuals(model: str, matrix: FloatArray, x1: FloatArray, x2: FloatArray) -> FloatArray:
    """Residual of each pair ``x1[t] <-> x2[t]``: transfer error ``|H x1 - x2|`` of a
    homography, distance of ``x2`` to the epipolar line ``F x1`` of a fundamental matrix."""
    if model == "homography":
        return np.asarray(np.linalg.norm(transfer(matrix, x1) - x2, axis=1), dtype=np.float64)
    return epipolar_distance(matrix, x1, x2)


def inliers_of(
    model: str, matrix: FloatArray, x1: FloatArray, x2: FloatArray, threshold: float
) -> NDArray[np.bool_]:
    """The pairs whose :func:`residuals` are at most ``threshold``."""
    return residuals(model, matrix, x1, x2) <= threshold


def _fit(
    model: str, x1: FloatArray, x2: FloatArray, threshold: float
) -> tuple[FloatArray | None, NDArray[np.bool_]]:
    import cv2

    none = np.zeros(len(x1), dtype=bool)
    if len(x1) < _MIN_MATCHES[model]:
        return None, none
    a = np.ascontiguousarray(x1, dtype=np.float64)
    b = np.ascontiguousarray(x2, dtype=np.float64)
    try:
        if model == "homography":
            m, mask = cv2.findHomography(a, b, cv2.USAC_MAGSAC, threshold)
        else:
            m, mask = cv2.findFundamentalMat(a, b, cv2.USAC_MAGSAC, threshold, 0.999)
    except cv2.error:  # degenerate input (all points on a line, duplicates, ...)
        return None, none
    if m is None or mask is None or m.shape != (3, 3) or not np.all(np.isfinite(m)):
        return None, none
    return np.asarray(m, dtype=np.float64), mask.ravel().astype(bool)


def _log10_binom(n: object, k: object) -> NDArray[np.float64]:
    """``log10 C(n, k)``, element-wise."""
    nn = np.asarray(n, dtype=np.float64)
    kk = np.asarray(k, dtype=np.float64)
    return np.asarray((gammaln(nn + 1) - gammaln(kk + 1) - gammaln(nn - kk + 1)) / np.log(10.0))


def log10_nfa(
    model: ModelName,
    matrix: FloatArray,
    x1: FloatArray,
    x2: FloatArray,
    threshold: float,
    box2: tuple[float, float],
) -> tuple[float, int]:
    """``(log10 NFA, k)`` of a model on the matches ``x1[t] <-> x2[t]`` (module docstring):
    the smallest NFA over the sizes ``k`` whose ``k``-th residual is within ``threshold``,
    and that ``k`` (``(inf, 0)`` when fewer than ``s + 1`` residuals are).

    ``box2`` is ``(width, height)`` of the bounding box of image 2's points (the uniform
    background's floor under the measured residual distribution).
    """
    n = len(x1)
    s = _SAMPLE[model]
    res = np.sort(residuals(model, matrix, x1, x2))
    ks = np.arange(s + 1, n + 1)
    if ks.size == 0:
        return float("inf"), 0
    eps = res[ks - 1]
    ks, eps = ks[eps <= threshold], eps[eps <= threshold]
    if ks.size == 0:
        return float("inf"), 0
    # Residuals of mismatched pairs (x1[i], x2[(i + t) mod n]): the background.
    shifts = min(n - 1, int(np.ceil(_NULL_PAIRS / n)))
    null = np.sort(_shifted_residuals(model, matrix, x1, x2, shifts))
    measured = (np.searchsorted(null, eps, side="right") + 1.0) / (null.size + 1.0)
    w, h = max(box2[0], 1.0), max(box2[1], 1.0)
    if model == "homography":
        uniform = np.pi * eps * eps / (w * h)
    else:
        uniform = 2.0 * eps * np.hypot(w, h) / (w * h)
    alpha = np.clip(np.maximum(measured, uniform), 1e-300, 1.0)
    log_nfa = (
        np.log10(_MODELS_PER_SAMPLE[model] * (n - s))
        + _log10_binom(n, ks)
        + _log10_binom(ks, s)
        + (ks - s) * np.log10(alpha)
    )
    best = int(np.argmin(log_nfa))
    return float(log_nfa[best]), int(ks[best])


def _shifted_residuals(
    model: str, matrix: FloatArray, x1: FloatArray, x2: FloatArray, shifts: int
) -> FloatArray:
    """The residuals of the pairs ``(x1[i], x2[(i + t) mod n])``, ``t = 1..shifts``: the
    model applied to ``x1`` once, then compared with every shifted ``x2``."""
    n = len(x1)
    rows = np.arange(n)
    if model == "homography":
        q = transfer(matrix, x1)
        out = [np.hypot(*(q - x2[(rows + t) % n]).T) for t in range(1, shifts + 1)]
    else:
        lines = np.column_stack([x1, np.ones(n)]) @ matrix.T
        with np.errstate(divide="ignore", invalid="ignore"):
            lines = lines / np.hypot(lines[:, 0], lines[:, 1])[:, None]
        out = []
        for t in range(1, shifts + 1):
            y = x2[(rows + t) % n]
            out.append(np.abs(lines[:, 0] * y[:, 0] + lines[:, 1] * y[:, 1] + lines[:, 2]))
    null = np.concatenate(out) if out else np.empty(0)
    return np.where(np.isfinite(null), null, np.inf)


def _box(points: FloatArray) -> tuple[float, float]:
    """``(width, height)`` of the bounding box of ``points`` (1 x 1 when fewer than 2)."""
    if len(points) < 2:
        return 1.0, 1.0
    span = np.ptp(points, axis=0)
    return float(span[0]), float(span[1])


def estimate_geometry(
    points1,
    points2,
    pairs,
    *,
    model: Model = "auto",
    threshold: float = 2.0,
    min_inliers: int = 12,
) -> Geometry:
    r"""A homography or a fundamental matrix from matches, robustly, if chance does not explain
    it (OpenCV USAC MAGSAC++, then the a-contrario test of the module docstring).

    Parameters
    ----------
    points1, points2 : (n1, 2), (n2, 2) array_like
        Points ``(x, y)``.
    pairs : (K, 2) array_like of int
        Matches ``(i, j)``: ``points1[i] <-> points2[j]``.
    model : {"auto", "homography", "fundamental"}, default "auto"
        ``"auto"`` fits both and keeps the homography when, at 1.5 ``threshold`` (its
        transfer error is 2-D, the epipolar distance 1-D), it has at least 0.8 of the
        fundamental matrix's inliers at ``threshold``.
    threshold : float, default 2.0
        Inlier threshold in px.
    min_inliers : int, default 12
        Fewer inliers than this is no consensus, whatever the NFA.

    Returns
    -------
    Geometry
        Status ``"estimated"`` when the model's NFA is below 1 and it has ``min_inliers``
        inliers; ``"no_consensus"`` (``matrix`` None) otherwise, or ``"too_few_matches"``.
        Never raises on too few or degenerate matches: the status says so.

    Examples
    --------
    >>> import numpy as np
    >>> rng = np.random.default_rng(0)
    >>> x = rng.uniform(0, 100, (40, 2))
    >>> g = estimate_geometry(x, x + [5.0, 2.0], np.column_stack([np.arange(40)] * 2))
    >>> g.model, g.n_inliers, g.log10_nfa < 0
    ('homography', 40, True)
    >>> y = rng.uniform(0, 100, (40, 2))  # unrelated points: chance explains any fit
    >>> estimate_geometry(x, y, np.column_stack([np.arange(40)] * 2), min_inliers=0).status
    'no_consensus'
    >>> estimate_geometry(x, x, [[0, 0], [1, 1]]).status
    'too_few_matches'
    """
    p1 = _v.as_points(points1, "points1")
    p2 = _v.as_points(points2, "points2")
    pr = np.asarray(pairs)
    if pr.size == 0:
        pr = np.empty((0, 2), dtype=np.int64)
    if pr.ndim != 2 or pr.shape[1] != 2:
        raise ValueError(f"`pairs` must have shape (K, 2), got {pr.shape}")
    pr = _v.as_index_array(pr.ravel(), "pairs").reshape(-1, 2)
    if pr.size and (pr[:, 0].max() >= len(p1) or pr[:, 1].max() >= len(p2)):
        raise ValueError("`pairs` index points outside `points1` / `points2`")
    if model not in ("auto", "homography", "fundamental"):
        raise ValueError(f"`model` must be 'auto', 'homography' or 'fundamental', got {model!r}")
    threshold = _v.check_positive_float(threshold, "threshold")
    min_inliers = _v.check_int(min_inliers, "min_inliers", 0)
    return fit_geometry(
        p1[pr[:, 0]], p2[pr[:, 1]], _box(p2), model=model, threshold=threshold,
        min_inliers=min_inliers,
    )  # fmt: skip


def fit_geometry(
    x1: FloatArray,
    x2: FloatArray,
    box2: tuple[float, float],
    *,
    model: Model,
    threshold: float,
    min_inliers: int,
    a_contrario: bool = True,
) -> Geometry:
    """:func:`estimate_geometry` on checked arrays: the matched points ``x1[t] <-> x2[t]``
    (``(n, 2)`` float64) and ``box2`` (width, height of image 2's points).

    ``a_contrario=False`` skips the NFA test, for matches that the model itself chose (a
    guided round's, which lie within the model's support by construction).
    """
    n = len(x1)
    need = 4 if model in ("auto", "homography") else 8
    if n < need:
        kind = "homography" if need == 4 else "fundamental matrix"
        return Geometry(
            None, None, np.zeros(n, dtype=bool), "too_few_matches",
            f"{n} tentative matches, fewer than the {need} a {kind} needs",
            n, threshold, float("nan"),
        )  # fmt: skip
    chosen, matrix, inliers = _fit_chosen(x1, x2, model, threshold)
    if matrix is None:
        return Geometry(
            None, None, np.zeros(n, dtype=bool), "no_consensus",
            f"no {chosen} fits the {n} tentative matches (degenerate or too few)",
            n, threshold, float("nan"),
        )  # fmt: skip
    n_inl = int(inliers.sum())
    nfa, k_best = float("nan"), 0
    if a_contrario:
        nfa, k_best = log10_nfa(chosen, matrix, x1, x2, threshold, box2)
        if k_best == 0:
            return Geometry(
                None, None, inliers, "no_consensus",
                f"the best {chosen} fits {n_inl} of {n} tentative matches, no more than the "
                f"{_SAMPLE[chosen]} it is fitted from: the images may not overlap",
                n, threshold, nfa,
            )  # fmt: skip
        if not nfa < 0.0:
            return Geometry(
                None, None, inliers, "no_consensus",
                f"the best {chosen} fits {n_inl} of {n} tentative matches, as chance would "
                f"(NFA 10^{nfa:.1f} >= 1): the images may not overlap",
                n, threshold, nfa,
            )  # fmt: skip
    if n_inl < min_inliers:
        return Geometry(
            None, None, inliers, "no_consensus",
            f"only {n_inl} of {n} tentative matches fit a {chosen} (fewer than "
            f"min_inliers={min_inliers}): the images may not overlap",
            n, threshold, nfa,
        )  # fmt: skip
    evidence = f", NFA 10^{nfa:.1f}" if a_contrario else ""
    return Geometry(
        chosen, matrix, inliers, "estimated",
        f"{chosen} with {n_inl} of {n} matches within {threshold:g} px{evidence}",
        n, threshold, nfa,
    )  # fmt: skip


def _fit_chosen(
    x1: FloatArray, x2: FloatArray, model: Model, threshold: float
) -> tuple[ModelName, FloatArray | None, NDArray[np.bool_]]:
    """MAGSAC fits of the model (``"auto"``: both, then the rule of
    :func:`estimate_geometry`): the chosen model, its matrix (None if none fits), inliers."""
    if model != "auto":
        return (model, *_fit(model, x1, x2, threshold))
    fundamental = _fit("fundamental", x1, x2, threshold)
    # The transfer error of H is 2-D, the epipolar distance of F 1-D: H is judged at a wider
    # threshold, then its inliers are re-counted at `threshold`.
    hm, _ = _fit("homography", x1, x2, _H_WIDER * threshold)
    nh = 0 if hm is None else int(inliers_of("homography", hm, x1, x2, _H_WIDER * threshold).sum())
    nf = int(fundamental[1].sum())
    if hm is not None and nh >= _PLANE_SHARE * nf:
        homography = _fit("homography", x1, x2, threshold)
        if homography[0] is not None:
            return ("homography", *homography)
    if fundamental[0] is not None:
        return ("fundamental", *fundamental)
    return ("homography", *_fit("homography", x1, x2, threshold))
