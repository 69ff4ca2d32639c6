"""Image sequences: chain frame-to-frame matches into tracks, factorize tracks into 3-D points.

Maciel & Costeira (TPAMI 2003, Secs. 2.10 and 4.1.1) match a sequence frame to frame, stack the
tracked image points into the measurement matrix ``W`` and recover shape and motion by the
Tomasi-Kanade factorization. :func:`match_sequence` runs the whole pipeline on
images; the other functions do the steps after matching, on points and indices only:

- :func:`match_sequence`: match every frame to the next globally and chain the matches
  (a :class:`SequenceMatches`);
- :func:`chain_tracks`: one-to-one matches between consecutive frames -> :class:`Tracks`;
- :func:`track_matrix`: tracks + feature points -> ``W = [U; V]`` of shape ``(2F, P)``;
- :func:`reject_outlier_tracks`: drop the columns of ``W`` far from its rank-3 affine subspace;
- :func:`factorize`: orthographic factorization with metric upgrade -> :class:`Factorization`.

Layout used throughout: ``F`` frames, ``P`` points (complete tracks); row ``f`` of ``W`` holds
the ``x`` (column) coordinates of all points in frame ``f`` and row ``F + f`` their ``y`` (row)
coordinates. Points in 3-D are rows of a ``(P, 3)`` array. See :func:`globalmatch.io.write_ply`
to save them.

Examples
--------
Three frames of four features; feature 3 of frame 0 is lost after frame 1:

>>> import numpy as np
>>> from globalmatch.images.sequence import chain_tracks
>>> tr = chain_tracks([4, 4, 3], [([0, 1, 2, 3], [1, 0, 2, 3]), ([0, 1, 2], [0, 1, 2])])
>>> tr
Tracks(n_frames=3, n_tracks=4, n_complete=3)
>>> tr.index
array([[ 0,  1,  2,  3],
       [ 1,  0,  2,  3],
       [ 1,  0,  2, -1]])
>>> tr.lengths.tolist()
[3, 3, 3, 2]
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from globalmatch import _validation as _v
from globalmatch._stages import StageTimer
from globalmatch.images.selection import KRule, Selection, select_matches
from globalmatch.images.two_view import _features
from globalmatch.solvers.outcome import BlockMatchings, Status, Succeeds

__all__ = [
    "Factorization",
    "SequenceMatches",
    "Tracks",
    "chain_tracks",
    "factorize",
    "match_sequence",
    "reject_outlier_tracks",
    "track_matrix",
]


def _readonly(arr: NDArray[Any]) -> NDArray[Any]:
    view = arr.view()
    view.flags.writeable = False
    return view


# --------------------------------------------------------------------------------------------
# tracks


@dataclasses.dataclass(frozen=True, eq=False, repr=False)
class Tracks:
    """Feature tracks through a sequence: which feature of each frame belongs to which track.

    Attributes
    ----------
    index : ndarray of int64, shape (F, T), read-only
        ``index[f, t]`` is the feature index of track ``t`` in frame ``f``, or -1 where the
        track is absent. Every track is a contiguous run of frames (a track ends when its
        feature is not matched to the next frame).
    n_points : tuple of int, length F
        Number of features in each frame.

    Notes
    -----
    Tracks are ordered by their first frame, then by their feature index in that frame.
    Build them with :func:`chain_tracks`.
    """

    index: NDArray[np.int64]
    n_points: tuple[int, ...]

    def __post_init__(self) -> None:
        counts = _v.as_frame_counts(self.n_points, "n_points")
        index = _v._as_array(self.index, "index")
        if index.dtype.kind not in "iu" or index.ndim != 2 or index.shape[0] != len(counts):
            raise ValueError(
                f"`index` must be a 2-D integer array with one row per frame ({len(counts)}), "
                f"got dtype {index.dtype} and shape {index.shape}"
            )
        index = np.asarray(index, dtype=np.int64)
        if np.any((index < -1) | (index >= np.array(counts)[:, None])):
            raise ValueError("`index` entries must be -1 or a feature index of their frame")
        object.__setattr__(self, "index", _readonly(index))
        object.__setattr__(self, "n_points", counts)

    def __repr__(self) -> str:
        return (
            f"Tracks(n_frames={self.n_frames}, n_tracks={self.n_tracks}, "
            f"n_complete={int(np.count_nonzero(self.is_complete))})"
        )

    @property
    def n_frames(self) -> int:
        """Number of frames ``F``."""
        return int(self.index.shape[0])

    @property
    def n_tracks(self) -> int:
        """Number of tracks ``T``."""
        return int(self.index.shape[1])

    @property
    def lengths(self) -> NDArray[np.int64]:
        """Number of frames in which each track is seen, shape (T,)."""
        return np.count_nonzero(self.index >= 0, axis=0).astype(np.int64)

    @property
    def first_frame(self) -> NDArray[np.int64]:
        """First frame of each track, shape (T,)."""
        return np.argmax(self.index >= 0, axis=0).astype(np.int64)

    @property
    def is_complete(self) -> NDArray[np.bool_]:
        """True for the tracks seen in every frame, shape (T,)."""
        return np.all(self.index >= 0, axis=0)

    def select(self, tracks: ArrayLike) -> Tracks:
        """The tracks picked by a boolean mask of shape (T,) or by indices (order kept)."""
        sel = np.asarray(tracks)
        if sel.dtype.kind == "b":
            if sel.shape != (self.n_tracks,):
                raise ValueError(
                    f"`tracks` mask must have shape ({self.n_tracks},), got {sel.shape}"
                )
            sel = np.flatnonzero(sel)
        else:
            sel = _v.as_index_array(sel, "tracks")
            if sel.size and (sel.min() < 0 or sel.max() >= self.n_tracks):
                raise ValueError(
                    f"`tracks` indices must lie in [0, {self.n_tracks}), got "
                    f"{int(sel[(sel < 0) | (sel >= self.n_tracks)][0])}"
                )
        return Tracks(_readonly(self.index[:, sel]), self.n_points)

    def complete(self) -> Tracks:
        """The tracks seen in every frame (order kept)."""
        return self.select(self.is_complete)

    def points(self, features: Sequence[ArrayLike]) -> NDArray[np.float64]:
        """Image points of every track in every frame.

        Parameters
        ----------
        features : sequence of F array_like, shapes (n_f, 2)
            The feature points ``(x, y)`` of each frame, ``n_f = n_points[f]``.

        Returns
        -------
        ndarray of float64, shape (F, T, 2)
            ``out[f, t]`` is the point of track ``t`` in frame ``f``; NaN where it is absent.
        """
        pts = _frame_points(features, self.n_points)
        out = np.full((self.n_frames, self.n_tracks, 2), np.nan)
        for f, p in enumerate(pts):
            seen = self.index[f] >= 0
            out[f, seen] = p[self.index[f, seen]]
        return out


def _frame_points(
    features: Sequence[ArrayLike], n_points: tuple[int, ...]
) -> list[NDArray[np.float64]]:
    if isinstance(features, (str, bytes)) or not hasattr(features, "__len__"):
        raise TypeError(
            f"`features` must be a sequence of (n_f, 2) point arrays, got {type(features).__name__}"
        )
    if len(features) != len(n_points):
        raise ValueError(
            f"`features` must hold one point array per frame ({len(n_points)}), got {len(features)}"
        )
    pts = []
    for f, p in enumerate(features):
        arr = _v.as_points(p, f"features[{f}]")
        if arr.shape[0] != n_points[f]:
            raise ValueError(
                f"`features[{f}]` must have n_points[{f}] = {n_points[f]} rows, "
                f"got shape {arr.shape}"
            )
        pts.append(arr)
    return pts


def chain_tracks(n_points: Sequence[int], matches: Sequence[Any], *, min_length: int = 1) -> Tracks:
    """Chain one-to-one matches between consecutive frames into tracks.

    Feature ``i`` of frame ``f`` and feature ``j`` of frame ``f + 1`` are on the same track
    exactly when ``(i, j)`` is a match of ``matches[f]``; every feature lies on one track, so a
    feature without a match to the previous frame starts a new one.

    Parameters
    ----------
    n_points : sequence of int, length F >= 1
        Number of features in each frame.
    matches : sequence of F - 1 pairs ``(rows, cols)``
        ``matches[f]`` matches frame ``f`` to frame ``f + 1``: feature ``rows[m]`` of frame
        ``f`` to feature ``cols[m]`` of frame ``f + 1``. Integer arrays of equal length,
        one-to-one (no index repeated), in range. An :class:`~globalmatch.AssignmentResult`
        is accepted too (its ``row_ind``, ``col_ind``).
    min_length : int, optional
        Keep only tracks seen in at least this many frames (default 1: all of them).

    Returns
    -------
    Tracks
        ``index`` of shape (F, T); tracks ordered by first frame, then feature index there.

    Raises
    ------
    ValueError
        If ``matches`` does not hold F - 1 pairs, or a pair has unequal lengths, indices out of
        range or a repeated index (not one-to-one).
    TypeError
        If the counts or indices are not integers.

    Notes
    -----
    O(sum of n_f + F T) time; no search: each frame's track labels are pulled forward through
    its matches.

    Examples
    --------
    >>> from globalmatch.images.sequence import chain_tracks
    >>> tr = chain_tracks([2, 2], [([0], [1])])
    >>> tr.index.tolist()
    [[0, 1, -1], [1, -1, 0]]
    >>> tr.lengths.tolist(), tr.complete().index.tolist()
    ([2, 1, 1], [[0], [1]])
    """
    counts = _v.as_frame_counts(n_points, "n_points")
    min_len = _v.check_int(min_length, "min_length", minimum=1)
    n_frames = len(counts)
    if isinstance(matches, (str, bytes)) or not hasattr(matches, "__len__"):
        raise TypeError(
            f"`matches` must be a sequence of (rows, cols) pairs, got {type(matches).__name__}"
        )
    if len(matches) != n_frames - 1:
        raise ValueError(
            f"`matches` must hold F - 1 = {n_frames - 1} pairs (one per consecutive pair of "
            f"frames), got {len(matches)}"
        )
    pairs = [
        _v.as_match_pair(m, (counts[f], counts[f + 1]), f"matches[{f}]")
        for f, m in enumerate(matches)
    ]

    labels = [np.arange(counts[0], dtype=np.int64)]
    n_tracks = counts[0]
    for f, (rows, cols) in enumerate(pairs):
        nxt = np.full(counts[f + 1], -1, dtype=np.int64)
        nxt[cols] = labels[f][rows]
        new = nxt < 0
        n_new = int(np.count_nonzero(new))
        nxt[new] = np.arange(n_tracks, n_tracks + n_new, dtype=np.int64)
        n_tracks += n_new
        labels.append(nxt)

    index = np.full((n_frames, n_tracks), -1, dtype=np.int64)
    for f, lab in enumerate(labels):
        index[f, lab] = np.arange(lab.shape[0], dtype=np.int64)
    tracks = Tracks(_readonly(index), counts)
    if min_len > 1:
        tracks = tracks.select(tracks.lengths >= min_len)
    return tracks


def track_matrix(
    tracks: Tracks, features: Sequence[ArrayLike], *, complete: bool = True
) -> NDArray[np.float64]:
    """The Tomasi-Kanade measurement matrix ``W = [U; V]`` of the tracks.

    .. math::

        W = \\begin{bmatrix} U \\\\ V \\end{bmatrix} \\in \\mathbb{R}^{2F \\times P}, \\qquad
        U_{fp} = x_{fp}, \\quad V_{fp} = y_{fp},

    where ``(x_fp, y_fp)`` is the point of track ``p`` in frame ``f``: row ``f`` holds the x
    (column) coordinates of frame ``f``, row ``F + f`` its y (row) coordinates.

    Parameters
    ----------
    tracks : Tracks
        From :func:`chain_tracks`.
    features : sequence of F array_like, shapes (n_f, 2)
        The feature points ``(x, y)`` of each frame.
    complete : bool, optional
        True (default): only the tracks seen in every frame, column ``p`` being track
        ``np.flatnonzero(tracks.is_complete)[p]``, so ``W`` is finite. False: every track,
        column ``p`` being track ``p``, NaN where it is absent.

    Returns
    -------
    ndarray of float64, shape (2F, P)

    Examples
    --------
    >>> from globalmatch.images.sequence import chain_tracks, track_matrix
    >>> tr = chain_tracks([2, 2], [([0, 1], [1, 0])])
    >>> track_matrix(tr, [[[0, 1], [2, 3]], [[4, 5], [6, 7]]])
    array([[0., 2.],
           [6., 4.],
           [1., 3.],
           [7., 5.]])
    """
    if not isinstance(tracks, Tracks):
        raise TypeError(
            f"`tracks` must be a Tracks (from chain_tracks), got {type(tracks).__name__}"
        )
    complete = _v.check_bool(complete, "complete")
    pts = tracks.points(features)
    if complete:
        pts = pts[:, tracks.is_complete]
    return np.concatenate((pts[:, :, 0], pts[:, :, 1]), axis=0)


# --------------------------------------------------------------------------------------------
# rank-3 outlier rejection


def _affine_fit(W: NDArray[np.float64], rank: int) -> tuple[NDArray[np.float64], NDArray[Any]]:
    """Row means and the top-``rank`` left singular vectors of the centred columns."""
    t = W.mean(axis=1)
    u, _, _ = np.linalg.svd(W - t[:, None], full_matrices=False)
    return t, u[:, :rank]


def _distances(
    W: NDArray[np.float64], t: NDArray[np.float64], basis: NDArray[np.float64]
) -> NDArray[np.float64]:
    """Per column ``||(I - B B^T)(w_p - t)|| / sqrt(F)`` (RMS over frames of the 2-D error)."""
    c = W - t[:, None]
    e = c - basis @ (basis.T @ c)
    return np.sqrt(np.sum(e * e, axis=0) / (W.shape[0] // 2))


def reject_outlier_tracks(
    W: ArrayLike,
    *,
    rank: int = 3,
    threshold: float | None = None,
    cutoff: float = 3.0,
    max_iter: int = 20,
    n_samples: int = 200,
    rng: int | np.random.Generator | None = None,
) -> tuple[NDArray[np.bool_], NDArray[np.float64]]:
    """Find the columns of ``W`` (tracks) far from its best rank-``rank`` affine subspace.

    Under orthographic (affine) projection the columns of ``W`` lie on an affine subspace of
    dimension 3, ``w_p = t + B s_p``. The residual of column ``p`` for a fit ``(t, B)`` (``B``
    with orthonormal columns) is

    .. math::

        r_p = \\frac{1}{\\sqrt{F}} \\, \\lVert (I - B B^T)(w_p - t) \\rVert_2 ,

    the RMS over frames of the image distance (px) between the track's points and the
    subspace. A column is an inlier when ``r_p <= tau``.

    Rule, in order:

    1. Start (LMedS): among the fit to all columns and ``n_samples`` affine hulls of
       ``rank + 1`` random columns, take the fit of least median residual; its residuals
       give the first inliers (steps 3 and 4).
    2. Fit on the current inliers: ``t`` = their mean, ``B`` = top ``rank`` left singular
       vectors of their centred columns; compute ``r`` for all columns.
    3. ``tau`` = ``threshold`` if given, else ``med + cutoff * 1.4826 * MAD`` of the residuals
       of all columns (median and MAD ignore the outliers while they are fewer than half;
       taken over the current inliers instead, they would shrink at every pass), never below
       ``1e-9 * RMS(centred W)`` so exact data keeps every column.
    4. Inliers = ``r <= tau``; repeat 2-4 until they stop changing or ``max_iter`` fits.

    With Gaussian image noise the inlier residuals follow a scaled chi distribution, so a few
    true tracks (about 0.3 % for ``cutoff=3``) fall beyond ``tau``.

    Parameters
    ----------
    W : array_like, shape (2F, P)
        Finite track matrix, layout ``[U; V]`` (:func:`track_matrix`), ``P >= rank + 2``.
    rank : int, optional
        Dimension of the affine subspace (3 for orthographic cameras), ``1 <= rank < 2F``.
    threshold : float, optional
        Fixed inlier threshold ``tau`` in px (same units as ``r``). Default: the robust rule.
    cutoff : float, optional
        Number of robust standard deviations above the median (default 3).
    max_iter : int, optional
        Maximum number of refits (step 2).
    n_samples : int, optional
        Number of random minimal samples in step 1 (0: start from the fit to all columns).
    rng : int, Generator or None, optional
        Randomness of step 1; None means a fixed seed (0), so the result is reproducible.

    Returns
    -------
    keep : ndarray of bool, shape (P,)
        True for the inlier columns.
    residuals : ndarray of float64, shape (P,)
        ``r_p`` of every column for the final fit (px).

    Examples
    --------
    >>> import numpy as np
    >>> from globalmatch.images.sequence import reject_outlier_tracks
    >>> g = np.random.default_rng(1)
    >>> W = g.normal(size=(8, 3)) @ g.normal(size=(3, 40)) * 50 + 100
    >>> W[:, 7] += 30.0  # a corrupted track
    >>> keep, r = reject_outlier_tracks(W)
    >>> np.flatnonzero(~keep).tolist(), bool(r[keep].max() < 1e-9)
    ([7], True)
    """
    W = _v.as_track_matrix(W, "W")
    n_rows, n_cols = W.shape
    rank = _v.check_int(rank, "rank")
    if not 1 <= rank < n_rows:
        raise ValueError(f"`rank` must satisfy 1 <= rank < 2F = {n_rows}, got {rank}")
    if n_cols < rank + 2:
        raise ValueError(
            f"`W` must have at least rank + 2 = {rank + 2} columns to tell outliers from "
            f"inliers, got shape {W.shape}"
        )
    tau_fixed = None if threshold is None else _v.check_positive_float(threshold, "threshold")
    cutoff = _v.check_positive_float(cutoff, "cutoff")
    max_iter = _v.check_int(max_iter, "max_iter", minimum=1)
    n_samples = _v.check_int(n_samples, "n_samples", minimum=0)
    gen = _v.as_rng(rng)

    centred = W - W.mean(axis=1, keepdims=True)
    floor = 1e-9 * float(np.sqrt(np.mean(centred * centred)))

    def tau_of(r: NDArray[np.float64]) -> float:
        if tau_fixed is not None:
            return tau_fixed
        med = float(np.median(r))
        mad = float(np.median(np.abs(r - med)))
        return max(med + cutoff * 1.4826 * mad, floor)

    # 1. LMedS start
    t, basis = _affine_fit(W, rank)
    r = _distances(W, t, basis)
    best = float(np.median(r))
    for _ in range(n_samples):
        cols = gen.choice(n_cols, size=rank + 1, replace=False)
        diffs = W[:, cols[1:]] - W[:, cols[:1]]
        u, s, _ = np.linalg.svd(diffs, full_matrices=False)
        if s[-1] <= 1e-10 * max(s[0], floor):
            continue  # degenerate sample: the points do not span a rank-dimensional hull
        r_s = _distances(W, W[:, cols[0]], u)
        med = float(np.median(r_s))
        if med < best:
            best, r = med, r_s
    keep = r <= tau_of(r)

    # 2-4. refit on the inliers
    for _ in range(max_iter):
        if np.count_nonzero(keep) < rank + 1:
            break  # too few inliers to fit (only with a small fixed threshold)
        t, basis = _affine_fit(W[:, keep], rank)
        r = _distances(W, t, basis)
        new = r <= tau_of(r)
        if np.array_equal(new, keep):
            break
        keep = new
    return keep, r


# --------------------------------------------------------------------------------------------
# factorization


@dataclasses.dataclass(frozen=True, eq=False, repr=False)
class Factorization:
    """Shape and motion from :func:`factorize`: ``W ~ motion @ shape.T + translation[:, None]``.

    Attributes
    ----------
    motion : ndarray of float64, shape (2F, 3)
        Camera rows: row ``f`` is the x axis ``i_f`` of frame ``f``, row ``F + f`` its y axis
        ``j_f`` (the layout of ``W``). After the metric upgrade they are (nearly) orthonormal.
    shape : ndarray of float64, shape (P, 3)
        The 3-D points, one row per point (column of ``W``), centred at the origin, in px.
    translation : ndarray of float64, shape (2F,)
        Row means of ``W``: the image of the centroid in every frame.
    residual_rms : float
        ``sqrt(mean((W - motion @ shape.T - translation[:, None])**2))`` over all ``2F * P``
        entries, in px (``sqrt(sum_{k>3} s_k^2 / (2 F P))``).
    singular_values : ndarray of float64, shape (min(2F, P),)
        All singular values of the centred ``W``, descending.
    metric_ok : bool
        True when the metric upgrade was done and ``L = Q Q^T`` came out positive definite.
        False when ``metric=False`` or ``L`` had to be replaced by its nearest positive
        definite matrix (then the shape is only an approximation of a Euclidean one).
    metric_residual : float
        RMS of the 3F orthonormality constraints ``|i_f|^2 - 1, |j_f|^2 - 1, i_f . j_f`` for
        the returned motion (NaN when ``metric=False``).
    """

    motion: NDArray[np.float64]
    shape: NDArray[np.float64]
    translation: NDArray[np.float64]
    residual_rms: float
    singular_values: NDArray[np.float64]
    metric_ok: bool
    metric_residual: float

    def __repr__(self) -> str:
        return (
            f"Factorization(n_frames={self.n_frames}, n_points={self.n_points}, "
            f"residual_rms={self.residual_rms:.3g}, metric_ok={self.metric_ok})"
        )

    @property
    def n_frames(self) -> int:
        """Number of frames ``F``."""
        return int(self.motion.shape[0] // 2)

    @property
    def n_points(self) -> int:
        """Number of points ``P``."""
        return int(self.shape.shape[0])

    def reproject(self) -> NDArray[np.float64]:
        """The rank-3 reconstruction ``motion @ shape.T + translation[:, None]``, (2F, P)."""
        return self.motion @ self.shape.T + self.translation[:, None]


def _gram_row(a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
    """Coefficients of ``a^T L b`` in ``(L11, L12, L13, L22, L23, L33)``, one row per frame."""
    return np.column_stack(
        (
            a[:, 0] * b[:, 0],
            a[:, 0] * b[:, 1] + a[:, 1] * b[:, 0],
            a[:, 0] * b[:, 2] + a[:, 2] * b[:, 0],
            a[:, 1] * b[:, 1],
            a[:, 1] * b[:, 2] + a[:, 2] * b[:, 1],
            a[:, 2] * b[:, 2],
        )
    )


def _metric_upgrade(M: NDArray[np.float64]) -> tuple[NDArray[np.float64], bool]:
    """``Q`` with ``M Q`` as close to orthonormal camera rows as least squares allows."""
    n_frames = M.shape[0] // 2
    i, j = M[:n_frames], M[n_frames:]
    G = np.vstack((_gram_row(i, i), _gram_row(j, j), _gram_row(i, j)))
    c = np.concatenate((np.ones(2 * n_frames), np.zeros(n_frames)))
    x, *_ = np.linalg.lstsq(G, c, rcond=None)
    L = np.array([[x[0], x[1], x[2]], [x[1], x[3], x[4]], [x[2], x[4], x[5]]])
    evals, evecs = np.linalg.eigh(L)
    delta = 1e-6 * float(np.max(np.abs(evals)))
    ok = bool(evals[0] > delta)
    evals = np.maximum(evals, delta)  # nearest matrix with eigenvalues >= delta (Frobenius)
    return evecs * np.sqrt(evals), ok


def _nearest_rotation(A: NDArray[np.float64]) -> NDArray[np.float64]:
    u, _, vt = np.linalg.svd(A)
    d = np.sign(np.linalg.det(u @ vt))
    return (u * np.array([1.0, 1.0, d])) @ vt


def factorize(W: ArrayLike, *, metric: bool = True) -> Factorization:
    """Tomasi-Kanade orthographic factorization of a track matrix, with metric upgrade.

    Orthographic cameras project point ``X_p`` to ``(i_f . X_p + a_f, j_f . X_p + b_f)`` with
    orthonormal ``i_f, j_f``, so

    .. math::

        W = M S + t \\mathbf{1}^T, \\quad M = \\begin{bmatrix} I \\\\ J \\end{bmatrix}
        \\in \\mathbb{R}^{2F \\times 3}, \\quad S \\in \\mathbb{R}^{3 \\times P},

    and the centred ``W - t 1^T`` has rank 3. Steps:

    1. ``t`` = row means of ``W``; SVD ``W - t 1^T = U diag(s) V^T``; keep 3 terms:
       ``M0 = U_3 diag(s_3)^{1/2}``, ``S0 = diag(s_3)^{1/2} V_3^T`` (best rank 3, Eckart-Young).
    2. Metric upgrade (``metric=True``): ``M0 Q`` must have orthonormal rows per frame,
       ``i_f^T L i_f = j_f^T L j_f = 1``, ``i_f^T L j_f = 0`` with ``L = Q Q^T``, rows of
       ``M0``. These 3F equations are linear in the 6 entries of the symmetric ``L``: solved
       by least squares. ``Q = V diag(e)^{1/2}`` from ``L = V diag(e) V^T``; if ``L`` is not
       positive definite, its eigenvalues are raised to ``1e-6 max|e|`` (the nearest such
       matrix) and ``metric_ok`` is False. ``M = M0 Q``, ``S = Q^{-1} S0``.
    3. Gauge: ``Q`` is defined up to an orthogonal matrix. It is fixed so that the first
       frame's camera axes are the world x and y axes: ``R`` = the rotation nearest to
       ``[i_1; j_1; i_1 x j_1]``, ``M <- M R^T``, ``S <- R S``. The world origin is the
       centroid of the points. Orthographic images cannot tell the shape from its mirror
       image in depth (``z -> -z`` with the third camera axis flipped), so the sign of
       ``shape[:, 2]`` is arbitrary.

    Parameters
    ----------
    W : array_like, shape (2F, P)
        Finite track matrix ``[U; V]`` (:func:`track_matrix`), ``F >= 3`` frames, ``P >= 4``
        points.
    metric : bool, optional
        Do the metric upgrade and gauge fixing (default True). False returns the affine
        factors ``M0, S0`` of step 1.

    Returns
    -------
    Factorization
        ``motion`` (2F, 3), ``shape`` (P, 3), ``translation`` (2F,), ``residual_rms`` (px, RMS
        of ``W`` minus its reconstruction over all ``2F P`` entries), ``singular_values``,
        ``metric_ok``, ``metric_residual``.

    Raises
    ------
    ValueError
        If ``W`` is not 2-D and finite, has an odd number of rows, fewer than 3 frames or
        fewer than 4 points.

    Notes
    -----
    The reconstruction (hence ``residual_rms``) does not depend on the upgrade, only on the
    rank-3 truncation. Depth needs rotation: over a few frames of little rotation the third
    singular value is at the noise level, ``L`` is typically not positive definite
    (``metric_ok`` False) and ``shape[:, 2]`` is meaningless. Remove outlier tracks first (:func:`reject_outlier_tracks`): one bad
    column can tilt the subspace. Cost: one SVD of a (2F, P) matrix.

    References
    ----------
    C. Tomasi and T. Kanade, "Shape and motion from image streams under orthography: a
    factorization method", IJCV 9(2), 1992.

    Examples
    --------
    A non-planar cloud seen by three orthographic cameras:

    >>> import numpy as np
    >>> from globalmatch.images.sequence import factorize
    >>> X = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 1, 1.0]]) * 10
    >>> c, s = np.cos(0.3), np.sin(0.3)
    >>> R = [np.eye(3), [[c, 0, s], [0, 1, 0], [-s, 0, c]], [[1, 0, 0], [0, c, -s], [0, s, c]]]
    >>> Rs = np.array(R)
    >>> W = np.vstack([Rs[:, 0] @ X.T, Rs[:, 1] @ X.T])  # u of all frames, then v
    >>> res = factorize(W)
    >>> res
    Factorization(n_frames=3, n_points=5, residual_rms=..., metric_ok=True)
    >>> bool(res.residual_rms < 1e-9), bool(res.metric_residual < 1e-9)
    (True, True)
    >>> np.allclose(res.shape[:, :2], X[:, :2] - X[:, :2].mean(axis=0))  # frame 0 = x, y
    True
    """
    W = _v.as_track_matrix(W, "W", min_frames=3, min_points=4)
    metric = _v.check_bool(metric, "metric")
    n_frames = W.shape[0] // 2

    t = W.mean(axis=1)
    centred = W - t[:, None]
    u, s, vt = np.linalg.svd(centred, full_matrices=False)
    root = np.sqrt(s[:3])
    M = u[:, :3] * root
    S = root[:, None] * vt[:3]

    ok = False
    metric_residual = float("nan")
    if metric:
        Q, ok = _metric_upgrade(M)
        M = M @ Q
        S = np.linalg.solve(Q, S)
        i, j = M[:n_frames], M[n_frames:]
        R = _nearest_rotation(np.stack((i[0], j[0], np.cross(i[0], j[0]))))
        M = M @ R.T
        S = R @ S
        i, j = M[:n_frames], M[n_frames:]
        cons = np.concatenate(
            (np.sum(i * i, axis=1) - 1, np.sum(j * j, axis=1) - 1, np.sum(i * j, axis=1))
        )
        metric_residual = float(np.sqrt(np.mean(cons * cons)))

    err = centred - M @ S
    return Factorization(
        motion=_readonly(M),
        shape=_readonly(np.ascontiguousarray(S.T)),
        translation=_readonly(t),
        residual_rms=float(np.sqrt(np.mean(err * err))),
        singular_values=_readonly(s),
        metric_ok=ok,
        metric_residual=metric_residual,
    )


# --------------------------------------------------------------------------------------------
# matching a sequence


@dataclasses.dataclass(frozen=True, repr=False)
class SequenceMatches(BlockMatchings, Succeeds):
    """Matches between consecutive frames of a sequence, chained into tracks.

    Attributes
    ----------
    points : list of (n_f, 2) float64
        The features of every frame (after dropping border and flat patches).
    matches : list of Selection
        ``matches[f]`` joins frame ``f`` to frame ``f + 1``.
    tracks : Tracks
        The chained tracks (:func:`chain_tracks`).
    stage_times : dict
        Seconds per stage: ``features``, ``support``, ``costs``, ``solve`` (summed over frames).

    ``status`` is ``"optimal"`` when every frame pair was solved to optimality (``success``
    likewise). ``blocks[f]`` holds the ``(k_f, 2)`` matches of frames ``f, f + 1`` in their
    own indices, ``block_shapes[f]`` their ``(n_f, n_{f+1})``; ``pairs``, ``row_ind`` and
    ``col_ind`` are those of the block-diagonal problem. ``objective`` is the total of the
    frame pairs' objectives.
    """

    points: list[NDArray[np.float64]]
    matches: list[Selection]
    tracks: Any
    stage_times: dict[str, float] = dataclasses.field(default_factory=dict)

    @property
    def status(self) -> Status:
        """``"optimal"`` when every frame pair is, else the first other status."""
        return next((m.status for m in self.matches if m.status != "optimal"), "optimal")

    @property
    def blocks(self) -> tuple[NDArray[np.int64], ...]:  # type: ignore[override]
        """The matches of every frame pair ``f, f + 1``, each ``(k_f, 2)`` int64."""
        return tuple(m.pairs for m in self.matches)

    @property
    def block_shapes(self) -> tuple[tuple[int, int], ...]:  # type: ignore[override]
        """``(n_f, n_{f+1})`` of every frame pair."""
        return tuple((len(a), len(b)) for a, b in zip(self.points[:-1], self.points[1:]))

    @property
    def objective(self) -> float:
        """The total of the frame pairs' objectives (optimal total correlations)."""
        return float(sum(m.objective for m in self.matches))

    def __repr__(self) -> str:
        return (
            f"SequenceMatches(n_frames={len(self.points)}, n_tracks={self.tracks.n_tracks}, "
            f"complete={int(self.tracks.is_complete.sum())})"
        )


def match_sequence(
    frames,
    *,
    max_disparity: float = 30.0,
    k: int | KRule = "auto",
    min_correlation: float = 0.8,
    n_points: int = 500,
    detector: Literal["shi_tomasi", "harris", "canny"] = "shi_tomasi",
    patch_size: int = 7,
    points=None,
    progress: bool = False,
) -> SequenceMatches:
    """Match every frame to the next one globally and chain the matches into tracks.

    Features are detected once per frame (or given as ``points``, a list of ``(n_f, 2)``
    arrays); frame ``f`` is matched to frame ``f + 1`` by :func:`~globalmatch.images.selection.select_matches` on the patch
    correlations of the pairs within ``max_disparity`` px of each other (the motion between
    consecutive frames is small); the matches are chained with
    :func:`globalmatch.images.sequence.chain_tracks` (Maciel & Costeira 2003, Secs. 2.10 and 4.1.1).
    Each pair of frames is an independent block of the block-diagonal problem, so solving them
    one after the other is the joint optimum.

    Parameters
    ----------
    frames : sequence of (H, W) or (H, W, 3|4) array_like
        At least two images of the same size.
    progress : bool, default False
        Show a progress bar over the frames (tqdm, on stderr).

    Returns
    -------
    SequenceMatches

    Examples
    --------
    >>> import numpy as np
    >>> rng = np.random.default_rng(1)
    >>> scene = rng.random((80, 140))
    >>> frames = [scene[:, 3 * f : 3 * f + 100] for f in range(4)]  # the camera pans 3 px
    >>> seq = match_sequence(frames, max_disparity=6, n_points=80)
    >>> int(seq.tracks.is_complete.sum()) > 20
    True
    """
    from globalmatch.images.costs import patch_correlation
    from globalmatch.images.features import extract_patches, to_gray
    from globalmatch.images.support import radius_support

    frames = list(frames)
    if len(frames) < 2:
        raise ValueError(f"`frames` must hold at least 2 images, got {len(frames)}")
    if points is not None and len(points) != len(frames):
        raise ValueError(
            f"`points` must hold one array per frame ({len(frames)}), got {len(points)}"
        )
    n_points = _v.check_int(n_points, "n_points", 1)
    patch_size = _v.check_int(patch_size, "patch_size", 3)
    if detector not in ("shi_tomasi", "harris", "canny"):
        raise ValueError(f"`detector` must be 'shi_tomasi', 'harris' or 'canny', got {detector!r}")
    if not (np.isfinite(max_disparity) and max_disparity >= 0):
        raise ValueError(f"`max_disparity` must be a finite number >= 0, got {max_disparity!r}")
    border = max(8, patch_size // 2)
    timer = StageTimer(("features", "support", "costs", "solve"))
    shape0 = None
    feats: list[NDArray[np.float64]] = []
    patches: list[NDArray[np.float64]] = []
    iterator = range(len(frames))
    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=2 * len(frames) - 1, desc="frames", unit="step", leave=False)
    for f in iterator:
        timer.restart()
        g = to_gray(frames[f], f"frames[{f}]")
        if shape0 is None:
            shape0 = g.shape
        elif g.shape != shape0:
            raise ValueError(
                f"all frames must have the same size: `frames[0]` is {shape0[1]} x {shape0[0]}, "
                f"`frames[{f}]` is {g.shape[1]} x {g.shape[0]} (width x height)"
            )
        given = None if points is None else points[f]
        c = _features(g, given, n_points, detector, border, f"points[{f}]")
        x, kept = extract_patches(g, c, patch_size)
        feats.append(c[kept])
        patches.append(x)
        timer.lap("features")
        if bar is not None:
            bar.update(1)
    selections: list[Selection] = []
    for f in range(len(frames) - 1):
        timer.restart()
        support = radius_support(feats[f], feats[f + 1], max_disparity)
        timer.lap("support")
        scores = patch_correlation(patches[f], patches[f + 1], support)
        timer.lap("costs")
        sel = select_matches(scores, support, k=k, threshold=min_correlation)
        timer.lap("solve")
        selections.append(sel)
        if bar is not None:
            bar.update(1)
    if bar is not None:
        bar.close()
    tracks = chain_tracks([len(p) for p in feats], [(s.row_ind, s.col_ind) for s in selections])
    return SequenceMatches(points=feats, matches=selections, tracks=tracks, stage_times=timer.times)
