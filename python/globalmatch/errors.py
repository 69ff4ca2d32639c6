"""Exceptions raised by globalmatch.

Bad input (a wrong type, shape or value) raises the built-in :class:`TypeError` or
:class:`ValueError`, with a message that names the argument. Errors that belong to the problem
itself derive from :class:`GlobalmatchError`. Limits (time, nodes, iterations) are never
exceptions: they are outcomes reported by a result's ``status``.
"""

from __future__ import annotations

from typing import Any

__all__ = ["GlobalmatchError", "InfeasibleError"]


class GlobalmatchError(Exception):
    """Base class of the errors that globalmatch raises on its own account."""


class InfeasibleError(GlobalmatchError, ValueError):
    """The support admits fewer disjoint pairs than the constraint asks for.

    It is also a :class:`ValueError`, so code that treats every bad input alike keeps working.

    Parameters
    ----------
    message : str
        What was asked and what the support admits.
    maximum : int or None, optional
        The size of a maximum matching of the support (the largest feasible ``k``), when known.

    Attributes
    ----------
    maximum : int or None
        As given.
    """

    maximum: int | None

    def __init__(self, message: str, maximum: int | None = None) -> None:
        super().__init__(message)
        self.maximum = None if maximum is None else int(maximum)

    def __reduce__(self) -> tuple[Any, ...]:
        # Keep ``maximum`` across pickling (multiprocessing, joblib): the default reduction
        # only replays ``args``, which holds the message alone.
        return (type(self), (str(self), self.maximum))
