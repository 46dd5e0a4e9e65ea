"""Frames as every tracker takes them: H x W x 3 RGB uint8 arrays."""

from __future__ import annotations

import cv2
import numpy as np

__all__ = ["as_rgb", "to_gray"]


def as_rgb(image: np.ndarray) -> np.ndarray:
    """A contiguous H x W x 3 view of ``image``: gray is repeated to three channels, alpha dropped.

    Raises ValueError naming the shape for anything that is not a 2-D gray or 3/4-channel image.
    """
    image = np.asarray(image)
    if image.ndim == 2:
        image = np.repeat(image[:, :, None], 3, axis=2)
    if image.ndim != 3 or image.shape[2] not in (3, 4) or image.shape[0] < 1 or image.shape[1] < 1:
        raise ValueError(f"expected an H x W x 3 RGB image, got an array of shape {image.shape}")
    return np.ascontiguousarray(image[:, :, :3])


def to_gray(image: np.ndarray) -> np.ndarray:
    """Luminance 0.299 R + 0.587 G + 0.114 B of an RGB uint8 frame, as uint8 (OpenCV's RGB2GRAY)."""
    if image.ndim == 2:
        return image
    return cv2.cvtColor(np.ascontiguousarray(image[..., :3]), cv2.COLOR_RGB2GRAY)
