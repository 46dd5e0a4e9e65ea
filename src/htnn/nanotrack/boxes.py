"""Box conventions between the project's annotations and OpenCV's ``cv::Rect``.

* Annotation boxes are ``[x, y, w, h]``, 1-based: the top-left pixel of the image is (1, 1) and the box
  covers pixel columns x .. x + w - 1 (OTB / got10k convention).
* OpenCV's Rect is ``(x, y, w, h)`` in integers, 0-based: column 0 is the first pixel. The same box is
  ``(x - 1, y - 1, w, h)``. ``cv2.TrackerNano.init`` accepts only integers, so a fractional annotation
  is rounded (half up) on the way in.
* Inside NanoTrack (OpenCV's arithmetic) positions are continuous 0-based coordinates with pixel i
  covering [i, i + 1): a Rect's centre is (x + w / 2, y + h / 2). The 0-based pixel-index centre
  (row, col) that :class:`htnn.siamfc.tracker.SiamFCBranch` uses is that minus 0.5.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

__all__ = ["to_opencv_rect", "from_opencv_rect"]


def _round_half_up(v: float) -> int:
    return int(math.floor(float(v) + 0.5))


def to_opencv_rect(box: Sequence[float]) -> tuple[int, int, int, int]:
    """A 1-based annotation box as OpenCV's integer 0-based Rect (rounded half up; sides at least 1)."""
    x, y, w, h = (float(v) for v in box)
    return (
        _round_half_up(x - 1),
        _round_half_up(y - 1),
        max(1, _round_half_up(w)),
        max(1, _round_half_up(h)),
    )


def from_opencv_rect(rect: Sequence[float]) -> np.ndarray:
    """OpenCV's 0-based Rect as a 1-based annotation box ``[x + 1, y + 1, w, h]`` (float64)."""
    x, y, w, h = (float(v) for v in rect)
    return np.array([x + 1.0, y + 1.0, w, h], dtype=np.float64)
