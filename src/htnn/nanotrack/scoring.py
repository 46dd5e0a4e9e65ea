"""From NanoTrack's head outputs to a decision map: score, boxes, change penalty, window (float32).

The arithmetic follows the order and the primitives OpenCV evaluates its expressions with (``cv2.exp``,
whose results differ from numpy's in the last bits; a division of a map by a scalar as a product with
the float32 reciprocal; a fused multiply-add in the penalty's exponent; ``cv2.addWeighted`` for the
window blend): with the same network outputs the maps are bit-identical to OpenCV's, so near-ties
break as OpenCV's do. All maps are S x S on the network's grid. Cell (i, j) sits at search-crop pixel
``(x, y) = ((j - S // 2) * stride + instance // 2, (i - S // 2) * stride + instance // 2)``; the
regression gives distances (left, top, right, bottom) from that point to the box sides, in
search-crop pixels.
"""

from __future__ import annotations

import cv2
import numpy as np

__all__ = [
    "hann_window",
    "grid_points",
    "target_probability",
    "decode_boxes",
    "size_function",
    "change_penalty",
    "decision_map",
]


def hann_window(size: int, sqrt: bool = True) -> np.ndarray:
    """S x S Hann window: ``cv2.createHanningWindow`` (square root of the outer product) or the product."""
    if sqrt:
        return cv2.createHanningWindow((size, size), cv2.CV_32F)
    h = np.hanning(size)
    return np.outer(h, h).astype(np.float32)


def grid_points(size: int, stride: int, instance_size: int) -> tuple[np.ndarray, np.ndarray]:
    """Search-crop coordinates (x, y) of every cell, each S x S float32."""
    offsets = ((np.arange(size) - size // 2) * stride + instance_size // 2).astype(np.float32)
    xs, ys = np.meshgrid(offsets, offsets)
    return xs, ys


def target_probability(cls: np.ndarray) -> np.ndarray:
    """Softmax over the two classification channels, the target channel (1): S x S float32."""
    c = cls.astype(np.float32, copy=False)
    top = np.maximum(c[0], c[1])
    e0, e1 = cv2.exp(c[0] - top), cv2.exp(c[1] - top)
    return e1 / (e0 + e1)


def decode_boxes(reg: np.ndarray, xs: np.ndarray, ys: np.ndarray) -> np.ndarray:
    """Corner boxes (x1, y1, x2, y2) per cell in search-crop pixels: 4 x S x S float32."""
    r = reg.astype(np.float32, copy=False)
    return np.stack([xs - r[0], ys - r[1], xs + r[2], ys + r[3]])


def size_function(w: np.ndarray | float, h: np.ndarray | float) -> np.ndarray:
    """sqrt((w + p)(h + p)) with p = (w + h) / 2: the context-padded side of a w x h box."""
    w32, h32 = np.float32(w), np.float32(h)
    pad = (w32 + h32) * np.float32(0.5)
    return np.sqrt((w32 + pad) * (h32 + pad))


def change_penalty(
    corners: np.ndarray, reference_size: float, target_ratio: float, penalty_k: float
) -> np.ndarray:
    """exp(-k (r_ratio * r_scale - 1)): 1 where a cell's box keeps the target's size and aspect.

    ``r_scale`` is max(s, 1/s) of size_function(box) / ``reference_size``; ``r_ratio`` likewise of
    ``target_ratio`` / (box w / box h).
    """
    bw, bh = corners[2] - corners[0], corners[3] - corners[1]
    scale = size_function(bw, bh) * np.float32(1.0 / float(reference_size))
    scale = np.maximum(scale, np.float32(1.0) / scale)
    ratio = np.float32(target_ratio) / (bw / bh)
    ratio = np.maximum(ratio, np.float32(1.0) / ratio)
    # OpenCV evaluates -k * m + k as one fused multiply-add; float64 gives the same float32 result
    k = float(np.float32(penalty_k))
    exponent = ((ratio * scale).astype(np.float64) * -k + k).astype(np.float32)
    return cv2.exp(exponent)


def decision_map(
    probability: np.ndarray, penalty: np.ndarray, window: np.ndarray, influence: float
) -> np.ndarray:
    """(1 - influence) * penalty * probability + influence * window: the map NanoTrack takes the argmax of."""
    weight = float(np.float32(influence))
    return cv2.addWeighted(penalty * probability, 1.0 - weight, window, weight, 0.0)
