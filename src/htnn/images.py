"""Frames as every tracker takes them: H x W x 3 RGB uint8 arrays."""

from __future__ import annotations

import cv2
import numpy as np

__all__ = ["as_rgb", "to_gray", "to_uint8"]


def to_uint8(image: np.ndarray) -> np.ndarray:
    """``image`` as uint8 values 0..255: uint16 scaled by 255 / 65535; floats in [0, 1] scaled by 255,
    floats in [0, 255] rounded. Other types, NaN, and floats outside [0, 255] raise ValueError."""
    if image.dtype == np.uint8:
        return image
    if image.dtype == np.uint16:
        return np.round(image / 257.0).astype(np.uint8)
    if np.issubdtype(image.dtype, np.floating):
        if image.size == 0 or not np.isfinite(image).all():
            raise ValueError("the image holds NaN or infinite values")
        lo, hi = float(image.min()), float(image.max())
        if lo < 0 or hi > 255:
            raise ValueError(f"a float image must hold values in [0, 1] or [0, 255], got [{lo:g}, {hi:g}]")
        scale = 255.0 if hi <= 1.0 else 1.0
        return np.clip(np.round(image * scale), 0, 255).astype(np.uint8)
    raise ValueError(f"expected an 8- or 16-bit or float image, got dtype {image.dtype}")


def as_rgb(image: np.ndarray) -> np.ndarray:
    """A contiguous H x W x 3 uint8 view of ``image``: gray is repeated to three channels, alpha dropped,
    16-bit and float images converted by :func:`to_uint8`.

    Raises ValueError naming the shape or type for anything that is not a gray or 3/4-channel image.
    """
    image = np.asarray(image)
    if image.dtype != np.uint8:
        image = to_uint8(image)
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
