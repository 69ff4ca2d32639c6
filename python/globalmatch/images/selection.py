r"""Selection: the globally optimal matching over a scored support, and the rules that choose
how many matches it keeps (Maciel & Costeira 2003, Sec. 4.1).

.. math::

    \max_{P} \; \sum_{(i, j) \in P} s_{ij} \quad \text{over partial permutations } P
    \subseteq S,\ |P| = k .

How many matches (``k``) is the one choice the method leaves to the user; :func:`select_matches`
offers four rules, all exact:

- ``k=<int>``: exactly that many pairs (the paper's ``p_t``); InfeasibleError when the support
  cannot hold them (it says the maximum).
- ``k="auto"`` (default), the **marginal rule**: keep adding pairs while the best matching with
  one more pair scores more than ``threshold`` higher. The optimal value ``v(k)`` is concave in
  ``k`` (its increments do not increase), so the rule stops at the unique ``k*`` with
  ``v(k*) - v(k* - 1) > threshold >= v(k* + 1) - v(k*)``; it is the free problem on the scores
  minus ``threshold``, solved in one run. For correlations, ``threshold`` is the smallest
  correlation a marginal pair must bring.
- ``k="knee"``: the knee of the full curve ``v(0..k_max)`` (largest distance above the chord,
  :func:`choose_k`); needs the full curve, i.e. a longer solve.
- ``k="max"``: as many pairs as the support admits.

Every result carries the optimal value curve ``v(t)`` computed by the same solve, the paper's
Fig. 13 in one run.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from globalmatch import _validation as _v
from globalmatch.solvers.outcome import Matching, Status, Succeeds
from globalmatch.solvers.support import Support

__all__ = ["KRule", "Selection", "choose_k", "select_matches"]

IntArray = NDArray[np.int64]
FloatArray = NDArray[np.float64]
KRule = Literal["auto", "knee", "max"]


@dataclass(frozen=True, repr=False)
class Selection(Matching, Succeeds):
    """The optimal matching over a scored support, and how its size was chosen.

    Attributes
    ----------
    row_ind, col_ind : (K,) int64
        Matched pairs, sorted by row (``pairs`` gives them as ``(K, 2)``).
    pair_scores : (K,) float64
        Score of each matched pair (``objective`` is their total, the optimised value).
    k : int
        Number of matches ``K``.
    rule : str
        How ``k`` was chosen: ``"given"``, ``"auto"``, ``"knee"`` or ``"max"``.
    curve : (T + 1,) float64 or None
        ``curve[t]`` is the optimal total score with exactly ``t`` pairs, for ``t = 0..T``
        (``T >= K``; ``T`` is the largest ``k`` the solve reached).
    status : Status
        From the solver (``"optimal"``); ``success`` is True for it.
    message : str
        The solver's message.
    assignment : AssignmentResult
        The solver's result, with its LP certificate (``row_dual``, ``col_dual``, ``k_dual``)
        and its ``time``. With ``k="auto"`` it is the result of the free problem on the
        shifted scores.
    """

    row_ind: IntArray
    col_ind: IntArray
    pair_scores: FloatArray
    k: int
    rule: str
    curve: FloatArray | None
    status: Status
    message: str
    assignment: Any

    @property
    def objective(self) -> float:
        """The optimised value: the total score of the matches (maximised for similarities,
        minimised for costs)."""
        return float(np.sum(self.pair_scores))

    @property
    def time(self) -> float:
        """Seconds in the solver (its last solve)."""
        return float(self.assignment.time)

    def __repr__(self) -> str:
        return f"Selection(k={self.k}, rule={self.rule!r}, status={self.status!r})"


def choose_k(
    curve,
    *,
    rule: Literal["threshold", "knee"] = "threshold",
    threshold: float = 0.0,
    maximize: bool = True,
) -> int:
    r"""Number of matches from an optimal value curve ``curve[t]``, ``t = 0..T``.

    - ``"threshold"``: the number of leading increments ``curve[t] - curve[t - 1]`` greater than
      ``threshold`` (with ``maximize=False`` the curve is a cost and the increments must be
      smaller than ``threshold``). On an optimal curve the increments are monotone, so this is
      where the marginal pair stops paying.
    - ``"knee"``: on the part of the curve up to its best value, the ``t`` of largest distance
      above the chord from ``(0, curve[0])`` to ``(t_best, curve[t_best])``, with both axes
      scaled to ``[0, 1]`` (Kneedle, Satopaa et al. 2011). ``0`` when the curve is a line.

    Examples
    --------
    >>> choose_k([0.0, 0.9, 1.7, 2.2, 2.4, 2.5], threshold=0.4)
    3
    >>> choose_k([0.0, 1.0, 1.8, 2.1, 2.3, 2.4], rule="knee")
    2
    """
    c = np.asarray(curve, dtype=np.float64)
    if c.ndim != 1 or c.size == 0:
        raise ValueError(f"`curve` must be a non-empty 1-D array, got shape {c.shape}")
    if not np.all(np.isfinite(c)):
        raise ValueError("`curve` must be finite (no NaN or inf)")
    maximize = _v.check_bool(maximize, "maximize")
    if not maximize:
        c = -c
    if rule == "threshold":
        t = float(threshold) if maximize else -float(threshold)
        gains = np.diff(c)
        stop = np.flatnonzero(~(gains > t))
        return int(stop[0]) if stop.size else int(gains.size)
    if rule == "knee":
        best = int(np.argmax(c))
        if best == 0:
            return 0
        x = np.arange(best + 1) / best
        span = c[best] - c[0]
        if span <= 0:
            return 0
        y = (c[: best + 1] - c[0]) / span
        return int(np.argmax(y - x))
    raise ValueError(f"`rule` must be 'threshold' or 'knee', got {rule!r}")


def _lookup(rows: IntArray, cols: IntArray, n2: int, qi: IntArray, qj: IntArray) -> IntArray:
    """Positions of the pairs (qi, qj) in the support (rows, cols)."""
    key = rows * max(n2, 1) + cols
    order = np.argsort(key, kind="stable")
    pos = np.searchsorted(key[order], qi * max(n2, 1) + qj)
    return order[pos]


def select_matches(
    scores,
    support,
    cols=None,
    shape: tuple[int, int] | None = None,
    *,
    k: int | KRule = "auto",
    threshold: float = 0.8,
    maximize: bool = True,
    curve: bool = True,
) -> Selection:
    """Globally optimal matching over a scored support, with ``k`` chosen by a rule.

    Parameters
    ----------
    scores : (m,) array_like of float
        Score of each support pair (e.g. :func:`globalmatch.images.costs.patch_correlation`),
        in the order of the support.
    support : Support, or (m,) array_like of int
        The support (e.g. from :mod:`globalmatch.images.support`). Or, with ``cols`` and
        ``shape``, its rows: the support as index arrays (any order, no duplicates).
    cols : (m,) array_like of int, optional
        The support's columns, only when ``support`` holds its rows.
    shape : (int, int), optional
        ``(n1, n2)``, the number of points in each view, only when ``support`` holds rows.
    k : int or {"auto", "knee", "max"}, default "auto"
        Number of matches, or the rule that picks it (module docstring).
    threshold : float, default 0.8
        For ``k="auto"``: the smallest score gain a marginal pair must bring when maximising
        (the largest cost it may add when minimising).
    maximize : bool, default True
        Scores are similarities (True) or costs (False).
    curve : bool, default True
        Also return the optimal value curve (``Selection.curve``). ``False`` skips it where
        that makes the solve faster, with the same matching size and total: ``k="auto"`` (the
        free problem, then solved one row at a time; much faster on large supports), and a
        ``k`` that matches every row. ``Selection.curve`` is then None (``"knee"`` always
        computes its curve).

    Returns
    -------
    Selection

    Raises
    ------
    InfeasibleError
        ``k`` is larger than the support admits (the message gives the maximum).

    Examples
    --------
    >>> from globalmatch import Support
    >>> support = Support((2, 2), rows=[0, 0, 1, 1], cols=[0, 1, 0, 1])
    >>> sel = select_matches([0.9, 0.85, 0.3, 0.95], support)
    >>> sel.k, sel.pairs.tolist()
    (2, [[0, 0], [1, 1]])
    >>> select_matches([0.9, 0.85, 0.3, 0.95], [0, 0, 1, 1], [0, 1, 0, 1], (2, 2), k=1).col_ind
    array([1])
    """
    from globalmatch import SparseCost, solve_assignment

    maximize = _v.check_bool(maximize, "maximize")
    want_curve = _v.check_bool(curve, "curve")
    shape, r, c = _support_arrays(support, cols, shape)
    s = _v.as_value_array(scores, "scores")
    if isinstance(k, str):
        if k not in ("auto", "knee", "max"):
            raise ValueError(f"`k` must be an int or one of 'auto', 'knee', 'max', got {k!r}")
    else:
        k = _v.check_int(k, "k", 0)
    t = float(threshold)
    if not np.isfinite(t):
        raise ValueError(f"`threshold` must be finite, got {threshold!r}")

    values: FloatArray | None
    if k == "auto":
        res = solve_assignment(
            SparseCost(shape, r, c, s - t), constraint="free", maximize=maximize, curve=want_curve
        )
        values = None
        if res.curve is not None:
            values = np.asarray(res.curve) + t * np.arange(len(res.curve))
        rule = "auto"
    elif k == "max" or (k == "knee" and want_curve):
        res = solve_assignment(
            SparseCost(shape, r, c, s), k=None, maximize=maximize, curve=want_curve
        )
        values = None if res.curve is None else np.asarray(res.curve, dtype=np.float64)
        rule = str(k)
        if k == "knee" and values is not None:
            k_knee = choose_k(values, rule="knee", maximize=maximize)
            res = solve_assignment(
                SparseCost(shape, r, c, s), k=k_knee, maximize=maximize, curve=False
            )
    elif k == "knee":
        res = _knee_without_curve(SparseCost(shape, r, c, s), maximize)
        values = None
        rule = "knee"
    else:
        k_given = int(k)
        if k_given > min(shape):
            # Say the maximum, as the solver does when the support is what limits k.
            from globalmatch.errors import InfeasibleError

            most = solve_assignment(SparseCost(shape, r, c, s), k=None, curve=False).k
            raise InfeasibleError(
                f"the support admits at most {most} disjoint pairs ({shape[0]} x {shape[1]} "
                f"points), {k_given} were asked for (`k`)",
                most,
            )
        res = solve_assignment(
            SparseCost(shape, r, c, s), k=k_given, maximize=maximize, curve=want_curve
        )
        values = None if res.curve is None else np.asarray(res.curve, dtype=np.float64)
        rule = "given"
    mi = np.asarray(res.row_ind, dtype=np.int64)
    mj = np.asarray(res.col_ind, dtype=np.int64)
    ms = s[_lookup(r, c, shape[1], mi, mj)] if mi.size else np.empty(0)
    return Selection(
        row_ind=mi,
        col_ind=mj,
        pair_scores=ms,
        k=int(mi.size),
        rule=rule,
        curve=values,
        status=res.status,
        message=res.message,
        assignment=res,
    )


def _support_arrays(
    support: object, cols: object, shape: object
) -> tuple[tuple[int, int], IntArray, IntArray]:
    """``shape, rows, cols`` of a Support, or of rows, cols and shape given apart."""
    if isinstance(support, Support):
        if cols is not None or shape is not None:
            raise TypeError("`cols` and `shape` must be left out when `support` is a Support")
        return support.shape, support.rows, support.cols
    if cols is None or shape is None:
        raise TypeError(
            "`support` must be a Support, or the support's rows with `cols` and `shape`, got "
            f"{type(support).__name__} without `cols` and `shape`"
        )
    n_shape = _v.as_shape(shape)
    return n_shape, _v.as_index_array(support, "rows"), _v.as_index_array(cols, "cols")


def _knee_without_curve(cost: Any, maximize: bool) -> Any:
    """The ``"knee"`` matching of :func:`choose_k` from two free solves instead of the curve.

    On the optimal value curve ``v(t)`` (concave when maximising) the knee maximises
    ``v(t) - t * v(t_best) / t_best`` over ``t <= t_best``, the distance above the chord from
    ``(0, 0)`` to the best point ``(t_best, v(t_best))``; with the axes scaled to ``[0, 1]``
    the maximiser is the same. The first free solve gives ``t_best`` (the fewest pairs of
    best total) and ``v(t_best)``; the second, on the scores less the chord's slope, gives the
    maximiser with the fewest pairs and an optimal matching of that size.
    """
    from globalmatch import SparseCost, solve_assignment

    best = solve_assignment(cost, constraint="free", maximize=maximize)
    if best.k == 0 or (best.cost <= 0 if maximize else best.cost >= 0):
        return solve_assignment(cost, k=0, maximize=maximize)
    slope = best.cost / best.k
    shifted = SparseCost(cost.shape, cost.rows, cost.cols, np.asarray(cost.values) - slope)
    knee = solve_assignment(shifted, constraint="free", maximize=maximize)
    return solve_assignment(cost, k=knee.k, maximize=maximize)
