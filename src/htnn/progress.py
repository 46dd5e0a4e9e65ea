"""Progress of long runs over sequences: a tqdm bar, or plain log lines where a bar is unreadable.

The commands' ``--no-progress`` switches the bar to :class:`LogProgress`, so a log or CI run still shows
how far it is and about how long is left.
"""

from __future__ import annotations

import sys
import time
from typing import Any

__all__ = ["LogProgress", "progress_bar"]


class LogProgress:
    """Progress of a long run as plain log lines (for logs and CI, where a bar is unreadable): at most one
    line every ``interval`` seconds on stderr, ``desc: done/total sequences, elapsed, about T left``.
    Has the parts of a tqdm bar the runners use."""

    def __init__(self, total: int, initial: int, desc: str, interval: float = 60.0) -> None:
        self.total, self.n, self.desc, self.interval = total, initial, desc, interval
        self._start_n = initial
        self._start = self._last = time.monotonic()

    def __enter__(self) -> LogProgress:
        return self

    def __exit__(self, *exc: object) -> None:
        if time.monotonic() - self._start >= self.interval:  # a run long enough to have logged: its end
            self._log()

    def set_postfix_str(self, text: str, refresh: bool = True) -> None:
        pass

    def update(self, n: int = 1) -> None:
        self.n += n
        if time.monotonic() - self._last >= self.interval:
            self._log()

    def _log(self) -> None:
        now = time.monotonic()
        self._last = now
        elapsed = now - self._start
        done = self.n - self._start_n
        left = ""
        if 0 < done and self.n < self.total:
            left = f", about {_duration(elapsed / done * (self.total - self.n))} left"
        print(f"{self.desc}: {self.n}/{self.total} sequences, {_duration(elapsed)}{left}", file=sys.stderr)


def _duration(seconds: float) -> str:
    if seconds < 90:
        return f"{seconds:.0f} s"
    if seconds < 5400:
        return f"{seconds / 60:.0f} min"
    return f"{seconds / 3600:.1f} h"


def progress_bar(total: int, initial: int, desc: str, enabled: bool) -> Any:
    """A tqdm bar over sequences; disabled, :class:`LogProgress` (a log line a minute at most)."""
    if not enabled:
        return LogProgress(total, initial, desc)
    from tqdm.auto import tqdm

    return tqdm(total=total, initial=initial, desc=desc, unit="seq", dynamic_ncols=True)
