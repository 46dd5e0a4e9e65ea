"""NanoTrack's square crops, pixel for pixel as OpenCV's tracker takes them.

Coordinates here are OpenCV's continuous ones: x, y with pixel i covering [i, i + 1), so a box
(x0, y0, w, h) has its centre at (x0 + w / 2, y0 + h / 2). A crop of integer side ``side`` around
centre (cx, cy) starts at pixel ``trunc(cx) - (side + 1) // 2`` (and likewise in y) and spans ``side``
whole pixels; pixels outside the frame take the frame's mean colour (rounded to uint8); the crop is
resized to ``out_size`` with bilinear interpolation on uint8 (``cv2.resize``).
"""

from __future__ import annotations

import math

import cv2
import numpy as np

__all__ = ["crop_origin", "subwindow", "mean_colour"]


def crop_origin(centre_xy: tuple[float, float], side: int) -> tuple[int, int]:
    """Top-left pixel (x0, y0) of the ``side`` x ``side`` crop around a continuous centre."""
    half = (int(side) + 1) // 2
    return math.trunc(float(centre_xy[0])) - half, math.trunc(float(centre_xy[1])) - half


def mean_colour(image: np.ndarray) -> tuple[float, ...]:
    """Per-channel mean of the whole frame (the padding colour)."""
    return tuple(float(v) for v in cv2.mean(image)[: image.shape[2]])


def subwindow(
    image: np.ndarray,
    centre_xy: tuple[float, float],
    side: int,
    out_size: int,
    fill: tuple[float, ...] | None = None,
) -> np.ndarray:
    """The ``side`` x ``side`` crop around ``centre_xy`` resized to ``out_size`` (H x W x 3 uint8).

    Only the part of the crop inside the frame is copied and padded (equal to padding the whole
    frame first, as OpenCV does, without copying it).
    """
    side = int(side)
    if side < 1:
        raise ValueError(f"crop side must be at least 1 pixel, got {side}")
    h, w = image.shape[:2]
    x0, y0 = crop_origin(centre_xy, side)
    x1, y1 = x0 + side, y0 + side
    if fill is None:
        fill = mean_colour(image)
    ix0, iy0, ix1, iy1 = max(x0, 0), max(y0, 0), min(x1, w), min(y1, h)
    if ix0 >= ix1 or iy0 >= iy1:
        crop = np.empty((side, side, image.shape[2]), dtype=image.dtype)
        crop[:] = np.asarray(fill[: image.shape[2]]).round().clip(0, 255).astype(image.dtype)
    elif (ix0, iy0, ix1, iy1) == (x0, y0, x1, y1):
        crop = image[y0:y1, x0:x1]
    else:
        crop = cv2.copyMakeBorder(
            image[iy0:iy1, ix0:ix1],
            iy0 - y0,
            y1 - iy1,
            ix0 - x0,
            x1 - ix1,
            cv2.BORDER_CONSTANT,
            value=fill,
        )
    return cv2.resize(crop, (out_size, out_size), interpolation=cv2.INTER_LINEAR)
