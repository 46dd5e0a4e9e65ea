"""Square crops around a centre, resized, padded with the frame's mean colour (SiamFC convention)."""

from __future__ import annotations

from collections.abc import Sequence

import cv2
import numpy as np

__all__ = ["crop_and_resize", "context_size"]


def context_size(target_hw: Sequence[float], context: float = 0.5) -> float:
    """Exemplar side with context: sqrt((w + p)(h + p)), p = context * (w + h) (siamfc-pytorch's context)."""
    h, w = float(target_hw[0]), float(target_hw[1])
    p = context * (w + h)
    return float(np.sqrt((w + p) * (h + p)))


def crop_and_resize(
    image: np.ndarray,
    center_yx: Sequence[float],
    size: float | tuple[float, float],
    out_size: int,
    border_value: Sequence[float] | None = None,
    interpolation: int = cv2.INTER_LINEAR,
) -> np.ndarray:
    """Crop a ``size`` x ``size`` square centred at ``center_yx`` (0-based pixel coordinates) and resize it.

    One affine warp does crop, padding and resizing: output pixel u samples the image at
    ``cx + (u - (out_size - 1) / 2) * size / out_size``, so the crop's centre lands on the output's centre.
    ``size`` may be a (height, width) pair: a rectangle resized to the square output (an aspect-ratio
    jitter of training crops). Pixels outside the image take ``border_value`` (default: the image's mean
    colour). Returns float32 ``out_size x out_size x C``.
    """
    size_h, size_w = (float(v) for v in np.broadcast_to(np.asarray(size, dtype=np.float64), (2,)))
    if not (np.isfinite([size_h, size_w]).all() and min(size_h, size_w) > 0):
        raise ValueError(f"crop size must be positive and finite, got {size}")
    if border_value is None:
        border_value = tuple(float(v) for v in np.mean(image, axis=(0, 1)).reshape(-1))
    scale_y, scale_x = size_h / float(out_size), size_w / float(out_size)
    cy, cx = float(center_yx[0]), float(center_yx[1])
    half = (out_size - 1) / 2.0
    # dst -> src map (WARP_INVERSE_MAP): src = scale * dst + offset
    M = np.array([[scale_x, 0.0, cx - scale_x * half], [0.0, scale_y, cy - scale_y * half]], dtype=np.float64)
    bv = tuple(border_value) if image.ndim == 3 else float(np.asarray(border_value).reshape(-1)[0])
    out = cv2.warpAffine(
        image,
        M,
        (out_size, out_size),
        flags=interpolation | cv2.WARP_INVERSE_MAP,
        borderMode=cv2.BORDER_CONSTANT,
        borderValue=bv,
    )
    return out.astype(np.float32, copy=False)
