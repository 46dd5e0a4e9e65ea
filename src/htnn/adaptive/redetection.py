"""Re-detection beyond the CANN's reach.

The CANN's pull toward a remote peak is gated by its overlap with the bump (paper Eq. remote_peak_pull):
it vanishes once the peak is farther than about sqrt(w_A^2 + 2 a^2) from the bump's centre. That
suppresses transient distractors, and it also stops the hybrid from re-acquiring a target the ANN has
found again after a loss, which SiamFC does by such jumps. The CANN carries no evidence about a location
it cannot reach, so there the choice is the ANN's alone: where the ANN peak lies beyond that reach from
the fused estimate and its score above the map's median exceeds the fused location's by ``jump_ratio``,
the ANN peak is taken.
"""

from __future__ import annotations

import numpy as np

__all__ = ["bump_reach_sq", "accept_remote_peak"]


def bump_reach_sq(a: float, n: int) -> float:
    """The bump's reach sqrt(2) a (Eq. remote_peak_pull), squared, in cells of an n-cell grid."""
    return 2 * (a * n / (2 * np.pi)) ** 2


def accept_remote_peak(
    R: np.ndarray, pos_ann: tuple[int, int], pos_fused: tuple[int, int], reach_sq: float, ratio: float
) -> bool:
    """True when the ANN peak lies beyond ``reach_sq`` (squared cells) from the fused estimate and its
    score above the map's median exceeds the fused location's by ``ratio``."""
    d = np.subtract(pos_ann, pos_fused).astype(float)
    if float(d @ d) <= reach_sq:
        return False
    med = float(np.median(R))
    top, here = float(R[pos_ann]) - med, float(R[pos_fused]) - med
    return top > 0 and top > ratio * max(here, 0.0)
