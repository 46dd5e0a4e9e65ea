"""The tracker interface (got10k toolkit style): ``init(image, box)`` then ``update(image) -> box``."""

from __future__ import annotations

import abc
import time
from collections.abc import Iterable

import numpy as np

from htnn.boxes import BoxError, validate_box

__all__ = ["Tracker", "BoxError", "validate_box", "track_frames"]


class Tracker(abc.ABC):
    """A single-object tracker.

    Subclasses implement :meth:`init` and :meth:`update`. Boxes are ``[x, y, w, h]`` in the annotation's
    pixel convention; images are H x W x 3 RGB uint8 arrays.
    """

    name: str = "tracker"

    @abc.abstractmethod
    def init(self, image: np.ndarray, box: np.ndarray) -> None:
        """Start tracking the object in ``box`` of the first frame."""

    @abc.abstractmethod
    def update(self, image: np.ndarray) -> np.ndarray:
        """Track into the next frame; returns the box ``[x, y, w, h]``."""

    def track(self, frames: Iterable[np.ndarray], box: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Run over a whole sequence; returns (N x 4 boxes, N per-frame seconds)."""
        return track_frames(self, frames, box)


def track_frames(
    tracker: Tracker, frames: Iterable[np.ndarray], box: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    boxes: list[np.ndarray] = []
    times: list[float] = []
    for i, image in enumerate(frames):
        t0 = time.perf_counter()
        if i == 0:
            b = validate_box(box, image.shape, where="initial box")
            tracker.init(image, b)
            out = b
        else:
            out = np.asarray(tracker.update(image), dtype=np.float64)
        times.append(time.perf_counter() - t0)
        boxes.append(out)
    return np.stack(boxes) if boxes else np.zeros((0, 4)), np.asarray(times)
