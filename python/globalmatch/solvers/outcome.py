"""The result contract shared by every solver and pipeline.

- :data:`Status`: the one set of words for how a solve ended. ``"optimal"``: proven optimal
  (the gap is closed); ``"time_limit"``, ``"node_limit"``, ``"iteration_limit"``: a limit was
  reached first (an outcome with the best solution found, never an exception);
  ``"interrupted"``: Ctrl-C; ``"heuristic"``: a solution without a proof of optimality;
  ``"ambiguous"``: optimal, but another solution has the same objective (3D registration: a
  pose more than a few degrees away fits about as well, see
  :class:`globalmatch.registration.Confidence`).
- ``success`` is ``status == "optimal"`` everywhere (registration: ``status == "converged"``).
- A result that holds a matching has ``row_ind``, ``col_ind`` ((k,) int64) and ``pairs``
  ((k, 2) int64); a result over several blocks has one of each per block.
- ``time`` is seconds in the solver; ``stage_times`` is seconds per stage of a pipeline.
"""

from __future__ import annotations

from typing import Any, Literal, get_args

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "STATUSES",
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
    "time_limit",
    "node_limit",
    "iteration_limit",
    "interrupted",
    "heuristic",
    "ambiguous",
]
STATUSES: tuple[str, ...] = get_args(Status)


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
    """Mixin of the results that hold one matching per block as ``pairs`` (a tuple of
    ``(k_b, 2)`` arrays): ``row_ind`` and ``col_ind`` per block."""

    @property
    def row_ind(self) -> tuple[NDArray[np.int64], ...]:
        """The matched rows of each block."""
        return tuple(p[:, 0] for p in self.pairs)  # type: ignore[attr-defined]

    @property
    def col_ind(self) -> tuple[NDArray[np.int64], ...]:
        """The matched columns of each block."""
        return tuple(p[:, 1] for p in self.pairs)  # type: ignore[attr-defined]


class ChainMatching(BlockMatchings):
    """Mixin of the results over a chain of three views: ``pairs = (pairs12, pairs23)``."""

    pairs12: NDArray[np.int64]
    pairs23: NDArray[np.int64]

    @property
    def pairs(self) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
        """``(pairs12, pairs23)``: the matching of each view pair of the chain."""
        return (self.pairs12, self.pairs23)


class Succeeds:
    """Mixin: ``success`` is ``status == "optimal"``."""

    status: Any

    @property
    def success(self) -> bool:
        """``status == "optimal"``."""
        return bool(self.status == "optimal")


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
