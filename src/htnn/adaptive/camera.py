"""The camera's translation between two frames, so the motion cue sees only what moves in the world.

The paper's motion cue M = |I_k - I_(k-1)| lights up the whole background when the camera pans. The
global translation between consecutive frames is estimated by phase correlation of the area-downscaled
frames under a flat-top Tukey taper, with the target's neighbourhood (twice its size) filled with the
frame's mean so that the background alone decides; the previous frame is then cropped at
centre - shift, so static background cancels and independently moving things (the target) light up M.
Shifts with a weak correlation peak are not trusted; negligible ones count as zero.
"""

from __future__ import annotations

import cv2
import numpy as np

from htnn.adaptive.params import AdaptiveParams

__all__ = ["global_shift"]


def _small(gray: np.ndarray, max_side: int) -> tuple[np.ndarray, float]:
    """The frame area-downscaled to ``max_side`` (float32) and the factor f with full = small * f."""
    h, w = gray.shape[:2]
    f = min(1.0, max_side / max(h, w))
    if f >= 1.0:
        return gray.astype(np.float32), 1.0
    size = (max(16, int(round(w * f))), max(16, int(round(h * f))))
    return cv2.resize(gray, size, interpolation=cv2.INTER_AREA).astype(np.float32), w / size[0]


def _taper(shape: tuple[int, int], fraction: float = 0.25) -> np.ndarray:
    """Separable Tukey window: flat in the middle, so a target near the frame centre does not dominate."""
    from scipy.signal.windows import tukey

    return np.outer(tukey(shape[0], fraction), tukey(shape[1], fraction)).astype(np.float32)


def global_shift(
    prev_gray: np.ndarray,
    gray: np.ndarray,
    params: AdaptiveParams | None = None,
    exclude: tuple[float, float, float, float] | None = None,
) -> tuple[np.ndarray, float]:
    """Camera translation (dy, dx) in image pixels with ``gray(p) ~ prev_gray(p - shift)``, and the
    phase-correlation peak.

    ``exclude`` = (cy, cx, h, w): a region (the target, enlarged by the caller) filled with each frame's
    mean first. Untrusted or negligible shifts come back as zeros.
    """
    p = params or AdaptiveParams()
    if prev_gray.shape != gray.shape:
        raise ValueError(f"frames differ in size: {prev_gray.shape} vs {gray.shape}")
    a, f = _small(prev_gray, p.align_max_side)
    b, _ = _small(gray, p.align_max_side)
    if exclude is not None:
        cy, cx, h, w = (v / f for v in exclude)
        y0, y1 = int(max(0, cy - h / 2)), int(min(a.shape[0], cy + h / 2 + 1))
        x0, x1 = int(max(0, cx - w / 2)), int(min(a.shape[1], cx + w / 2 + 1))
        if y1 > y0 and x1 > x0:
            region = (slice(y0, y1), slice(x0, x1))
            a, b = a.copy(), b.copy()
            a[region] = a.mean()
            b[region] = b.mean()
    (dx, dy), response = cv2.phaseCorrelate(a, b, _taper(a.shape))
    shift = np.array([dy, dx], dtype=np.float64) * f
    if not np.isfinite(shift).all() or response < p.align_min_response:
        return np.zeros(2), float(response)
    if float(np.hypot(*shift)) < p.align_min_shift:
        shift = np.zeros(2)
    return shift, float(response)
