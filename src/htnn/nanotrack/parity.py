"""Our NanoTrack against OpenCV's, on one sequence: the two box tracks, their agreement, their metrics.

Both trackers start from the same first ground-truth box and see the same decoded frames, interleaved
frame by frame. Agreement is the IoU between the two tracks on every tracked frame (1 .. N-1: frame 0
is the given box for both).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from htnn.datasets.base import Sequence
from htnn.evaluation.metrics import SequenceMetrics, evaluate_sequence, iou
from htnn.evaluation.runner import absent_mask
from htnn.trackers.base import Tracker

__all__ = ["ParityResult", "compare_trackers"]


@dataclass
class ParityResult:
    """One sequence's comparison.

    Attributes:
        name: sequence name.
        frames: frames tracked (including the first).
        ious: per-frame IoU between the two tracks on frames 1 .. N-1.
        ours, reference: metrics of each track against the ground truth.
        ours_boxes, reference_boxes: the two N x 4 tracks (1-based x, y, w, h).
        ours_seconds, reference_seconds: time spent in ``update`` over frames 1 .. N-1.
    """

    name: str
    frames: int
    ious: np.ndarray
    ours: SequenceMetrics
    reference: SequenceMetrics
    ours_boxes: np.ndarray
    reference_boxes: np.ndarray
    ours_seconds: float
    reference_seconds: float

    @property
    def mean_iou(self) -> float:
        return float(np.mean(self.ious)) if len(self.ious) else float("nan")

    @property
    def min_iou(self) -> float:
        return float(np.min(self.ious)) if len(self.ious) else float("nan")


def compare_trackers(
    seq: Sequence, ours: Tracker, reference: Tracker, max_frames: int | None = None, name: str | None = None
) -> ParityResult:
    """Run both trackers over ``seq`` (its first ``max_frames`` frames) from its first box."""
    n = len(seq) if max_frames is None else min(len(seq), int(max_frames))
    gt = seq.boxes[:n]
    tracks = {"ours": np.zeros((n, 4)), "reference": np.zeros((n, 4))}
    seconds = {"ours": 0.0, "reference": 0.0}
    trackers = {"ours": ours, "reference": reference}
    for i in range(n):
        image = seq.frame(i)
        for key, tracker in trackers.items():
            if i == 0:
                tracker.init(image, gt[0])
                tracks[key][0] = gt[0]
                continue
            start = time.perf_counter()
            tracks[key][i] = tracker.update(image)
            seconds[key] += time.perf_counter() - start
    absent = absent_mask(seq)
    absent = None if absent is None else absent[:n]
    return ParityResult(
        name=name or seq.name,
        frames=n,
        ious=iou(tracks["ours"][1:], tracks["reference"][1:]),
        ours=evaluate_sequence(tracks["ours"], gt, absent=absent),
        reference=evaluate_sequence(tracks["reference"], gt, absent=absent),
        ours_boxes=tracks["ours"],
        reference_boxes=tracks["reference"],
        ours_seconds=seconds["ours"],
        reference_seconds=seconds["reference"],
    )
