"""Drift analysis of the paper's Results section ("Drift analysis").

Procedure, per sequence (the paper's wording in quotes, our explicit choices after it):

1. "the last stage of complete tracking failure, defined as the final frame of a period in which IoU
   remains below 0.1 for 30 consecutive frames": we take the *last* run of at least ``fail_length`` (30)
   consecutive evaluated frames with IoU < ``fail_iou`` (0.1). Its first frame is the failure *onset*
   ``f``. A sequence without such a run has no failure and is counted as neither type. Only frames with
   a valid ground truth are considered (invalid/absent frames are dropped first, so a run bridges an
   annotation gap; displacements are then taken between consecutive evaluated frames).
2. "the interval in which tracking degrades from success to failure": from the last frame ``s < f`` that
   is still a success (IoU >= ``success_iou``, 0.5, the SR level) to the onset; its transitions are
   ``t = s+1 .. f``. Frame 0 (the initialisation) counts as a success if no later one exists.
3. "a failure is classified as instantaneous drift if, under a given threshold, the ratio between the
   predicted displacement and the ground-truth displacement exceeds the threshold, and this displacement
   causes a sharp IoU drop": for each transition ``t`` of the interval, the displacement ratio is
   ``r_t = ||x^_t - x^_{t-1}|| / max(||x*_t - x*_{t-1}||, min_gt_displacement)`` (centres; the floor,
   1 px by default, keeps a jump off a still target finite and large). The displacement *causes a sharp
   drop* when the IoU falls, from the frame before the displacement to the lowest IoU within
   ``drop_window`` frames starting at the displaced frame, by at least ``drop_min``:
   ``IoU_{t-1} - min(IoU_t, ..., IoU_{t+drop_window-1}) >= drop_min``. Defaults ``drop_min = 0.3``,
   ``drop_window = 1``: "sharp" and "this displacement causes" read as a large loss of overlap in the
   very frame the displacement happens (0.3 is more than half of the margin above the 0.5 success level
   a tracked target has). A slow drift loses overlap a few hundredths per frame and never qualifies.
4. Otherwise the failure is accumulative drift.

Per sequence this reduces to one number, the *critical ratio*: the largest ``r_t`` among the
sharp-drop transitions of the interval (``-inf`` if none). The failure is instantaneous exactly for the
thresholds below it. Counts over sequences are reported per threshold (20 thresholds uniformly in
[0, 3], ``np.linspace(0, 3, 20)``) and averaged over the thresholds, as in the paper's table.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field

import numpy as np

from htnn.evaluation.metrics import as_boxes, centers, evaluation_mask, iou

__all__ = [
    "DRIFT_THRESHOLDS",
    "DriftParams",
    "SequenceDrift",
    "DriftCounts",
    "analyze_drift",
    "drift_counts",
    "drift_statistics",
]

#: The paper's 20 displacement-ratio thresholds, uniformly in [0, 3].
DRIFT_THRESHOLDS: np.ndarray = np.linspace(0.0, 3.0, 20)


@dataclass(frozen=True)
class DriftParams:
    """Parameters of the drift classifier (module docstring)."""

    fail_iou: float = 0.1
    fail_length: int = 30
    success_iou: float = 0.5
    drop_min: float = 0.3
    drop_window: int = 1
    min_gt_displacement: float = 1.0


@dataclass
class SequenceDrift:
    """Drift analysis of one sequence; frame indices refer to the original sequence."""

    failed: bool
    onset: int | None = None
    end: int | None = None
    degrade_start: int | None = None
    critical_ratio: float = float("-inf")
    ratios: np.ndarray = field(default_factory=lambda: np.zeros(0))
    drops: np.ndarray = field(default_factory=lambda: np.zeros(0))

    def is_instantaneous(self, threshold: float) -> bool:
        """Instantaneous drift at ``threshold`` (ratio strictly above it with a sharp drop)."""
        return self.failed and self.critical_ratio > threshold

    def failure_fractions(self, thresholds: np.ndarray = DRIFT_THRESHOLDS) -> tuple[float, float]:
        """(instantaneous, accumulative): the fraction of ``thresholds`` at which this sequence counts as
        each kind of failure (both 0 without a failure; they sum to 1 with one). Summed over sequences,
        they are the threshold-averaged counts of the paper's table."""
        if not self.failed:
            return 0.0, 0.0
        inst = float(np.mean(self.critical_ratio > np.asarray(thresholds, dtype=np.float64)))
        return inst, 1.0 - inst

    def kind(self, threshold: float) -> str:
        """``"instantaneous"``, ``"accumulative"`` or ``"none"``."""
        if not self.failed:
            return "none"
        return "instantaneous" if self.is_instantaneous(threshold) else "accumulative"


@dataclass
class DriftCounts:
    """Failure counts over a set of sequences, per displacement-ratio threshold."""

    thresholds: np.ndarray
    instantaneous: np.ndarray
    accumulative: np.ndarray
    failures: int
    sequences: int

    @property
    def mean_instantaneous(self) -> float:
        """Mean over thresholds (the paper's table entries)."""
        return float(np.mean(self.instantaneous))

    @property
    def mean_accumulative(self) -> float:
        return float(np.mean(self.accumulative))

    def as_dict(self) -> dict:
        return {
            "thresholds": self.thresholds.tolist(),
            "instantaneous": self.instantaneous.tolist(),
            "accumulative": self.accumulative.tolist(),
            "failures": self.failures,
            "sequences": self.sequences,
            "mean_instantaneous": self.mean_instantaneous,
            "mean_accumulative": self.mean_accumulative,
        }


def _last_long_run(mask: np.ndarray, length: int) -> tuple[int, int] | None:
    """Last run of True of at least ``length`` elements as half-open (start, stop)."""
    m = np.concatenate([[False], mask, [False]]).astype(np.int8)
    d = np.diff(m)
    starts, stops = np.flatnonzero(d == 1), np.flatnonzero(d == -1)
    long = np.flatnonzero(stops - starts >= length)
    if len(long) == 0:
        return None
    k = long[-1]
    return int(starts[k]), int(stops[k])


def analyze_drift(
    pred: np.ndarray,
    gt: np.ndarray,
    params: DriftParams | None = None,
    absent: np.ndarray | None = None,
) -> SequenceDrift:
    """Find the last failure of one sequence and its critical displacement ratio (module docstring)."""
    prm = params or DriftParams()
    p, g = as_boxes(pred), as_boxes(gt)
    if p.shape != g.shape:
        raise ValueError(f"{len(p)} predicted boxes for {len(g)} ground-truth boxes")
    idx = np.flatnonzero(evaluation_mask(g, absent))
    if len(idx) == 0:
        return SequenceDrift(failed=False)
    p, g = p[idx], g[idx]
    o = iou(p, g)
    run = _last_long_run(o < prm.fail_iou, prm.fail_length)
    if run is None:
        return SequenceDrift(failed=False)
    f, stop = run
    ok = np.flatnonzero(o[:f] >= prm.success_iou)
    s = int(ok[-1]) if len(ok) else 0
    ts = np.arange(s + 1, f + 1)
    cp, cg = centers(p), centers(g)
    with np.errstate(invalid="ignore"):
        dp = np.sqrt(np.sum((cp[ts] - cp[ts - 1]) ** 2, axis=1))
        dg = np.sqrt(np.sum((cg[ts] - cg[ts - 1]) ** 2, axis=1))
    ratios = np.nan_to_num(dp, nan=np.inf) / np.maximum(dg, prm.min_gt_displacement)
    w = max(int(prm.drop_window), 1)
    lows = np.array([o[t : min(t + w, len(o))].min() for t in ts]) if len(ts) else np.zeros(0)
    drops = o[ts - 1] - lows if len(ts) else np.zeros(0)
    sharp = drops >= prm.drop_min
    critical = float(ratios[sharp].max()) if sharp.any() else float("-inf")
    return SequenceDrift(
        failed=True,
        onset=int(idx[f]),
        end=int(idx[stop - 1]),
        degrade_start=int(idx[s]),
        critical_ratio=critical,
        ratios=ratios,
        drops=drops,
    )


def drift_counts(results: Iterable[SequenceDrift], thresholds: np.ndarray = DRIFT_THRESHOLDS) -> DriftCounts:
    """Per-threshold numbers of instantaneous and accumulative failures over analysed sequences."""
    res = list(results)
    thr = np.asarray(thresholds, dtype=np.float64)
    crit = np.array([r.critical_ratio for r in res if r.failed], dtype=np.float64)
    inst = (crit[:, None] > thr[None, :]).sum(axis=0) if len(crit) else np.zeros(len(thr), dtype=int)
    acc = len(crit) - inst
    return DriftCounts(
        thresholds=thr,
        instantaneous=inst.astype(int),
        accumulative=np.asarray(acc, dtype=int),
        failures=len(crit),
        sequences=len(res),
    )


def drift_statistics(
    pairs: Iterable[tuple[np.ndarray, np.ndarray]],
    params: DriftParams | None = None,
    thresholds: np.ndarray = DRIFT_THRESHOLDS,
) -> DriftCounts:
    """Drift counts for ``(pred, gt)`` box pairs (optionally ``(pred, gt, absent)`` triples)."""
    results = []
    for item in pairs:
        pred, gt, *rest = item
        results.append(analyze_drift(pred, gt, params, absent=rest[0] if rest else None))
    return drift_counts(results, thresholds)
