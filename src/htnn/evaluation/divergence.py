"""Where two trackers part ways, and which of them was right there.

Two trackers that share most of their machinery (HTNN and its own ANN branch, two settings of one tracker)
produce the same boxes until some frame, then separate; from there on a tracker that re-locks on the target
and one that drifts onto clutter can differ by a whole sequence's precision, and which one does is often
decided by a pixel (a weak two-peaked response). A mean difference of Pr mixes two questions this module
separates: at the onset, the first annotated frame where the two centres are more than ``threshold``
pixels apart, whose centre was closer to the ground truth (is the change itself an improvement), and what
the sequence's outcome was afterwards. If the tracker is closer at as many onsets as the baseline (a sign
test), the change does no systematic harm where it first acts, and an outcome difference is the later
amplification of small, unbiased differences.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from htnn.evaluation.metrics import center_error, evaluation_mask, precision
from htnn.evaluation.store import result_paths

__all__ = ["Divergence", "DivergenceSummary", "divergence_onset", "divergences", "summarise", "load_boxes"]


@dataclass(frozen=True)
class Divergence:
    """One sequence's onset of divergence.

    Attributes:
        sequence: the sequence name.
        frame: first annotated frame (0-based) where the two centres are more than the threshold apart.
        error_tracker, error_baseline: centre errors (px) against the ground truth at that frame.
        precision_difference: tracker - baseline precision (:func:`htnn.evaluation.metrics.precision`, the
            frames that count for the metrics) over the whole sequence.
    """

    sequence: str
    frame: int
    error_tracker: float
    error_baseline: float
    precision_difference: float


@dataclass(frozen=True)
class DivergenceSummary:
    """Counts over sequences; ``p_value``: two-sided sign test of tracker-closer against baseline-closer."""

    sequences: int
    diverging: int
    tracker_closer: int
    baseline_closer: int
    ties: int
    p_value: float
    median_error_tracker: float
    median_error_baseline: float


def divergence_onset(
    tracker: np.ndarray,
    baseline: np.ndarray,
    gt: np.ndarray,
    threshold: float = 2.0,
    absent: np.ndarray | None = None,
    sequence: str = "",
) -> Divergence | None:
    """The onset of divergence of two box tracks (N x 4, x y w h) on one sequence, None if they never part.

    Only frames that count for the metrics are considered (valid ground truth, not ``absent``, not the
    initial frame), so both errors at the onset are defined."""
    t, b, g = (np.asarray(x, dtype=np.float64).reshape(-1, 4) for x in (tracker, baseline, gt))
    if not (len(t) == len(b) == len(g)):
        raise ValueError(
            f"{sequence or 'sequence'}: {len(t)} tracker, {len(b)} baseline and {len(g)} gt boxes"
        )
    if not threshold > 0:
        raise ValueError(f"threshold must be > 0 px, got {threshold}")
    mask = evaluation_mask(g, absent, skip_first=True)
    apart = center_error(t, b)
    with np.errstate(invalid="ignore"):
        hits = np.flatnonzero(mask & (apart > threshold))
    if not len(hits):
        return None
    f = int(hits[0])
    et, eb = center_error(t, g), center_error(b, g)
    return Divergence(sequence, f, float(et[f]), float(eb[f]), precision(et[mask]) - precision(eb[mask]))


def divergences(
    tracks: Mapping[str, tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray | None]],
    threshold: float = 2.0,
) -> list[Divergence]:
    """:func:`divergence_onset` of every sequence: ``{name: (tracker, baseline, gt, absent)}``."""
    out = []
    for name, (t, b, g, absent) in tracks.items():
        d = divergence_onset(t, b, g, threshold, absent, name)
        if d is not None:
            out.append(d)
    return out


def summarise(items: Sequence[Divergence], sequences: int) -> DivergenceSummary:
    """Who was closer at the onsets, with a two-sided sign test (ties left out)."""
    from scipy.stats import binomtest

    closer_t = sum(d.error_tracker < d.error_baseline for d in items)
    closer_b = sum(d.error_tracker > d.error_baseline for d in items)
    decided = closer_t + closer_b
    p = float(binomtest(closer_t, decided, 0.5).pvalue) if decided else 1.0
    med = lambda v: float(np.median(v)) if len(v) else math.nan  # noqa: E731
    return DivergenceSummary(
        sequences=sequences,
        diverging=len(items),
        tracker_closer=closer_t,
        baseline_closer=closer_b,
        ties=len(items) - decided,
        p_value=p,
        median_error_tracker=med([d.error_tracker for d in items]),
        median_error_baseline=med([d.error_baseline for d in items]),
    )


def load_boxes(runs: Sequence[str | Path], tracker: str, sequence: str) -> np.ndarray:
    """``<run>/results/<tracker>/<sequence>.txt`` from the first run that has it (``htnn eval`` layout)."""
    for run in runs:
        path = result_paths(Path(run) / "results" / tracker, sequence)[0]
        if path.is_file():
            return np.loadtxt(path, delimiter=",", ndmin=2)
    raise FileNotFoundError(f"no results/{tracker}/{sequence}.txt in {', '.join(map(str, runs))}")
