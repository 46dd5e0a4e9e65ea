"""OpenCV's own ``cv2.TrackerNano`` behind the project's tracker interface: the reference for parity.

It takes BGR frames and integer 0-based Rects; this wrapper takes RGB frames and 1-based annotation
boxes and converts both ways (:mod:`htnn.nanotrack.boxes`). ``cv2.setNumThreads`` is process-wide and
left to the caller.
"""

from __future__ import annotations

import cv2
import numpy as np

from htnn.images import as_rgb
from htnn.nanotrack.boxes import from_opencv_rect, to_opencv_rect
from htnn.nanotrack.weights import NanoTrackWeights, bundled_weights
from htnn.trackers.base import Tracker

__all__ = ["has_opencv_nano", "create_opencv_nano", "OpenCVNanoTracker"]


def has_opencv_nano() -> bool:
    """Whether this OpenCV build has ``cv2.TrackerNano`` (it needs the dnn module)."""
    return hasattr(cv2, "TrackerNano_create") and hasattr(cv2, "TrackerNano_Params")


def create_opencv_nano(weights: NanoTrackWeights | None = None) -> cv2.TrackerNano:
    """A fresh ``cv2.TrackerNano`` on the v2 ONNX pair (default: the bundled files)."""
    w = weights or bundled_weights()
    params = cv2.TrackerNano_Params()
    params.backbone = str(w.backbone_onnx)
    params.neckhead = str(w.head_onnx)
    return cv2.TrackerNano_create(params)


class OpenCVNanoTracker(Tracker):
    """``cv2.TrackerNano`` on RGB frames and 1-based boxes (the first box rounded to whole pixels)."""

    name = "opencv-nano"

    def __init__(self, weights: NanoTrackWeights | None = None) -> None:
        self.weights = weights
        self.tracker: cv2.TrackerNano | None = None
        self.tracking_score = float("nan")

    def init(self, image: np.ndarray, box: np.ndarray) -> None:
        self.tracker = create_opencv_nano(self.weights)
        self.tracker.init(cv2.cvtColor(as_rgb(image), cv2.COLOR_RGB2BGR), to_opencv_rect(box))

    def update(self, image: np.ndarray) -> np.ndarray:
        if self.tracker is None:
            raise RuntimeError("OpenCVNanoTracker.update called before init")
        _, rect = self.tracker.update(cv2.cvtColor(as_rgb(image), cv2.COLOR_RGB2BGR))
        self.tracking_score = float(self.tracker.getTrackingScore())
        return from_opencv_rect(rect)
