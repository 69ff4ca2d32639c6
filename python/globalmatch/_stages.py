"""Stage timing of the pipelines: ``stage_times`` (seconds per stage, summed over repeats)."""

from __future__ import annotations

import time

__all__ = ["StageTimer"]


class StageTimer:
    """Wall-clock seconds per stage: :meth:`lap` closes the running stage and starts the next.

    Examples
    --------
    >>> timer = StageTimer()
    >>> timer.lap("features"); timer.lap("solve")
    >>> sorted(timer.times)
    ['features', 'solve']
    """

    def __init__(self, stages: tuple[str, ...] = ()) -> None:
        self.times: dict[str, float] = dict.fromkeys(stages, 0.0)
        self._tic = time.perf_counter()

    def restart(self) -> None:
        """Start a stage now (the time since the last lap is not counted)."""
        self._tic = time.perf_counter()

    def lap(self, stage: str) -> None:
        """Add the seconds since the last lap (or restart) to ``stage``."""
        now = time.perf_counter()
        self.times[stage] = self.times.get(stage, 0.0) + now - self._tic
        self._tic = now
