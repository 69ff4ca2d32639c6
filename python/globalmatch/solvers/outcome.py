"""The result contract shared by every solver and pipeline.

- :data:`Status`: the one set of words for how a solve or a pipeline ended.

  - An answer that is what its method promises (``success`` is True): ``"optimal"`` (proven
    optimal: the gap is closed), ``"converged"`` (an iterative refinement met its tolerance),
    ``"estimated"`` (a robust model fit that passed its consensus test), ``"given"`` (the
    caller's model, used as given), ``"completed"`` (a pipeline ran every step).
  - An answer without that promise: ``"heuristic"`` (no proof of optimality), ``"ambiguous"``
    (another answer, far from this one, fits about as well).
  - A limit reached first, with the best answer found (an outcome, never an exception):
    ``"time_limit"``, ``"node_limit"``, ``"iteration_limit"``, ``"interrupted"`` (Ctrl-C).
  - No answer (the result holds an empty matching): ``"too_few_matches"``,
    ``"no_consensus"`` (nothing beyond what chance explains), ``"degenerate"``, ``"not_run"``.

- ``success`` is one property, :class:`Succeeds`: ``status in SUCCESS_STATUSES``.
- A result that holds a matching has ``pairs`` ((k, 2) int64) and the same pairs as
  ``row_ind`` / ``col_ind`` ((k,) int64). A result over several blocks also has ``blocks``
  (one ``(k_b, 2)`` array of each block's own indices); its ``pairs`` are those of the
  block-diagonal problem (block ``b``'s rows and columns offset by the sizes of the blocks
  before it).
- ``objective`` is the value the method minimised at the answer; ``time`` is the seconds
  spent on this result; ``nit`` counts iterations and ``nodes`` branch-and-bound nodes;
  ``stage_times`` is seconds per stage of a pipeline.
"""

from __future__ import annotations

from typing import Any, Literal, get_args

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "STATUSES",
    "SUCCESS_STATUSES",
    "BlockMatchings",
    "ChainMatching",
    "Matching",
    "Status",
    "Succeeds",
    "gap_and_message",
    "pairs_array",
    "readonly",
]

Status = Literal[
    "optimal",
    "converged",
    "estimated",
    "given",
    "completed",
    "heuristic",
    "ambiguous",
    "time_limit",
    "node_limit",
    "iteration_limit",
    "interrupted",
    "too_few_matches",
    "no_consensus",
    "degenerate",
    "not_run",
]
#: Every word of :data:`Status`.
STATUSES: tuple[str, ...] = get_args(Status)
#: The words for which ``success`` is True.
SUCCESS_STATUSES: frozenset[str] = frozenset(
    {"optimal", "converged", "estimated", "given", "completed"}
)


def readonly(arr: NDArray[Any]) -> NDArray[Any]:
    """A read-only view of ``arr`` (the caller's array keeps its own flags)."""
    view = arr.view()
    view.flags.writeable = False
    return view


def pairs_array(rows: NDArray[Any], cols: NDArray[Any]) -> NDArray[np.int64]:
    """``(k, 2)`` int64 array of ``(rows[t], cols[t])``."""
    out = np.empty((len(rows), 2), dtype=np.int64)
    out[:, 0] = rows
    out[:, 1] = cols
    return out


class Matching:
    """Mixin of the results that hold one matching as ``row_ind``, ``col_ind``."""

    row_ind: NDArray[np.int64]
    col_ind: NDArray[np.int64]

    @property
    def pairs(self) -> NDArray[np.int64]:
        """The matched pairs as a ``(k, 2)`` int64 array of ``(row, col)``."""
        return pairs_array(self.row_ind, self.col_ind)


class BlockMatchings:
    """Mixin of the results that hold one matching per block.

    A subclass provides ``blocks`` (a tuple of ``(k_b, 2)`` int64 arrays, each in its block's
    own indices) and ``block_shapes`` (a tuple of ``(n1_b, n2_b)``); ``pairs``, ``row_ind``
    and ``col_ind`` are the pairs of the block-diagonal problem.
    """

    blocks: tuple[NDArray[np.int64], ...]
    block_shapes: tuple[tuple[int, int], ...]

    @property
    def pairs(self) -> NDArray[np.int64]:
        """All pairs as one ``(k, 2)`` int64 array, in the block-diagonal problem's indices."""
        shapes = np.asarray(self.block_shapes, dtype=np.int64).reshape(-1, 2)
        offsets = np.zeros_like(shapes)
        if len(shapes):
            offsets[1:] = np.cumsum(shapes, axis=0)[:-1]
        parts = [
            np.asarray(b, dtype=np.int64).reshape(-1, 2) + o for b, o in zip(self.blocks, offsets)
        ]
        return np.concatenate(parts, axis=0) if parts else np.empty((0, 2), dtype=np.int64)

    @property
    def row_ind(self) -> NDArray[np.int64]:
        """The matched rows, in the block-diagonal problem's indices."""
        return self.pairs[:, 0]

    @property
    def col_ind(self) -> NDArray[np.int64]:
        """The matched columns, in the block-diagonal problem's indices."""
        return self.pairs[:, 1]


class ChainMatching(BlockMatchings):
    """Mixin of the results over a chain of three views (``shape = (n1, n2, n3)``):
    ``blocks = (pairs12, pairs23)``."""

    pairs12: NDArray[np.int64]
    pairs23: NDArray[np.int64]
    shape: tuple[int, int, int]

    @property
    def blocks(self) -> tuple[NDArray[np.int64], ...]:  # type: ignore[override]
        """``(pairs12, pairs23)``: the matching of each view pair of the chain."""
        return (self.pairs12, self.pairs23)

    @property
    def block_shapes(self) -> tuple[tuple[int, int], ...]:  # type: ignore[override]
        """``((n1, n2), (n2, n3))``."""
        n1, n2, n3 = self.shape
        return ((n1, n2), (n2, n3))


class Succeeds:
    """Mixin: ``success`` is ``status in SUCCESS_STATUSES``."""

    status: Any

    @property
    def success(self) -> bool:
        """True when the answer is what the method promises (see :data:`SUCCESS_STATUSES`)."""
        return self.status in SUCCESS_STATUSES


def gap_and_message(status: str, objective: float, lower: float, found: str) -> tuple[float, str]:
    """The relative gap and the message of an exact solve that ended with ``status``."""
    gap = max(0.0, objective - lower) / max(1.0, abs(objective)) if np.isfinite(lower) else np.inf
    if status == "optimal":
        gap = 0.0
    message = {
        "optimal": "optimal: the lower bound meets the objective",
        "time_limit": f"time limit reached: best {found} found with its lower bound",
        "node_limit": f"node limit reached: best {found} found with its lower bound",
        "interrupted": f"interrupted: best {found} found with its lower bound",
        "heuristic": "heuristic: no lower bound meets the objective",
    }[status]
    return float(gap), f"{message} (gap {gap:.3g})"
