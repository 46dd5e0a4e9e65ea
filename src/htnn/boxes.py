"""The box convention every tracker and benchmark shares.

Boxes are ``[x, y, w, h]`` in the annotation's 1-based pixel convention (OTB, GOT-10k): the top-left
pixel of the image is (1, 1). Inside the trackers a target is a 0-based ``(row, col)`` centre of the
pixel grid and an ``(h, w)`` size, as in siamfc-pytorch.
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np

__all__ = ["BoxError", "validate_box", "box_from_centre", "centre_from_box"]


class BoxError(ValueError):
    """An initial box is malformed, NaN, of zero size or outside the image; the message names the value."""


def validate_box(
    box: Iterable[float], image_shape: tuple[int, ...] | None = None, where: str = "box"
) -> np.ndarray:
    """Check an ``x, y, w, h`` box and return it as float64; raises :class:`BoxError` naming the fault."""
    try:
        b = np.asarray(list(box), dtype=np.float64).reshape(-1)
    except (TypeError, ValueError) as exc:
        raise BoxError(f"{where}: not four numbers x,y,w,h: {box!r}") from exc
    if b.size != 4:
        raise BoxError(f"{where}: expected four numbers x,y,w,h, got {b.size}: {b.tolist()}")
    if not np.isfinite(b).all():
        raise BoxError(f"{where}: contains NaN or infinite values: {b.tolist()}")
    if b[2] <= 0 or b[3] <= 0:
        raise BoxError(f"{where}: width and height must be positive, got w={b[2]:g}, h={b[3]:g}")
    if b[2] < 1 or b[3] < 1:
        raise BoxError(f"{where}: width and height must be at least one pixel, got w={b[2]:g}, h={b[3]:g}")
    if image_shape is not None:
        h, w = image_shape[:2]
        # pixel j (1-based) covers [j, j + 1): the image is [1, w + 1) x [1, h + 1)
        if b[0] >= w + 1 or b[1] >= h + 1 or b[0] + b[2] <= 1 or b[1] + b[3] <= 1:
            raise BoxError(f"{where}: {b.tolist()} lies entirely outside the {w}x{h} image")
        if b[2] > 4 * w or b[3] > 4 * h:
            raise BoxError(f"{where}: {b[2]:g}x{b[3]:g} is more than four times the {w}x{h} image")
    return b


def centre_from_box(box: Iterable[float]) -> tuple[np.ndarray, np.ndarray]:
    """The 0-based ``(row, col)`` centre and ``(h, w)`` size of a 1-based ``[x, y, w, h]`` box."""
    x, y, w, h = (float(v) for v in box)
    return (
        np.array([y - 1 + (h - 1) / 2, x - 1 + (w - 1) / 2], dtype=np.float64),
        np.array([h, w], dtype=np.float64),
    )


def box_from_centre(center: np.ndarray, target_sz: np.ndarray) -> np.ndarray:
    """[x, y, w, h] (1-based) of a 0-based (row, col) centre and an (h, w) size."""
    cy, cx = center
    h, w = target_sz
    return np.array([cx + 1 - (w - 1) / 2, cy + 1 - (h - 1) / 2, w, h], dtype=np.float64)
