"""The verdict on a claim from the interval of its measured difference.

A claim states a direction: the measured difference is above a margin (``direction = +1``: "HTNN's Pr is
higher than ANN^SiamFC's", margin 0; "never worse by more than a point", margin -1 point) or below it
(``direction = -1``: "HTNN's VNE is lower"). The interval decides, never the point estimate alone:

* *agrees*: the whole interval lies beyond the margin in the claimed direction;
* *disagrees*: the whole interval lies beyond the margin against it;
* *unresolved at n = N*: the interval contains the margin (N: the sequences it was measured on), or
  there is one sequence (no spread to bound a difference by);
* *not run*: the trackers or the experiment the claim needs did not run.
"""

from __future__ import annotations

__all__ = ["AGREES", "DISAGREES", "NOT_RUN", "verdict", "unresolved"]

AGREES = "agrees"
DISAGREES = "disagrees"
NOT_RUN = "not run"


def unresolved(n: int) -> str:
    """The verdict of an interval that contains the margin, on ``n`` sequences."""
    return f"unresolved at n = {n}"


def verdict(low: float, high: float, direction: int, n: int, margin: float = 0.0) -> str:
    """*agrees*, *disagrees* or *unresolved at n = N* for an interval ``[low, high]`` of a difference
    claimed above (``direction`` +1) or below (-1) ``margin``; an interval touching the margin, and one
    measured on fewer than two sequences, is unresolved."""
    if direction not in (1, -1):
        raise ValueError(f"direction must be +1 or -1, got {direction}")
    if low > high:
        raise ValueError(f"interval low {low} above high {high}")
    above, below = low > margin, high < margin
    if n >= 2 and (above or below):
        return AGREES if above == (direction > 0) else DISAGREES
    return unresolved(n)
