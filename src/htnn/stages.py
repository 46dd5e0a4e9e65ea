"""Where a tracker's time goes: named stages of a frame, timed only when a clock is attached.

A tracker and its ANN branch time their stages with ``with self.clock("network"): ...``; the default
clock is a no-op, so nothing is measured (or costs anything) unless :class:`StageClock` is attached
(``htnn bench speed --stages``).
"""

from __future__ import annotations

import contextlib
import time
from collections import defaultdict
from collections.abc import Iterator

__all__ = ["StageClock", "NO_CLOCK", "STAGES"]

#: The stages of a frame, in the order Algorithm 1 runs them (the network's stage is the only one that
#: is not bookkeeping around it).
STAGES = ("crops", "network", "maps", "motion", "cann", "fusion", "move")


class _NoClock:
    """The default clock: times nothing."""

    def __call__(self, stage: str) -> contextlib.nullcontext:
        return contextlib.nullcontext()


NO_CLOCK = _NoClock()


class StageClock:
    """Accumulates wall time per stage (seconds in :attr:`seconds`)."""

    def __init__(self) -> None:
        self.seconds: dict[str, float] = defaultdict(float)

    @contextlib.contextmanager
    def __call__(self, stage: str) -> Iterator[None]:
        start = time.perf_counter()
        try:
            yield
        finally:
            self.seconds[stage] += time.perf_counter() - start
