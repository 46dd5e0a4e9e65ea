"""NanoTrack's training pairs: the two crops and, per cell of the 16 x 16 map, a class label and a box target.

Label assignment (the published NanoTrack training code's ``PointTarget``, an anchor-free assignment after
SiamBAN). Cell (i, j) stands for its grid point ``(x_j, y_i)`` in the 255-pixel search crop,
``x_j = 127 + 16 (j - 8)`` (:func:`htnn.nanotrack.scoring.grid_points`: the points the tracker decodes
with). For the target box ``(x1, y1, x2, y2)``, centre ``(cx, cy)`` and size ``(w, h)`` in search-crop
pixels:

- the regression target of every cell is ``(x_j - x1, y_i - y1, x2 - x_j, y2 - y_i)``: the distances from
  its grid point to the box's left, top, right and bottom sides, what the head's ``exp`` output predicts;
- positive (1): the grid point lies inside the ellipse of semi-axes w/4 and h/4 about the centre,
  ``((x - cx) / (w / 4))^2 + ((y - cy) / (h / 4))^2 < 1`` (the target's central region);
- negative (0): it lies outside the ellipse inscribed in the box (semi-axes w/2, h/2: the sum ``> 1``);
- ignored (-1): in between;
- at most ``max_positives`` (16) positives and ``max_negatives`` (48: the published 64 cells in all less
  the 16 positives) negatives are kept, drawn at random; the others become ignored.

A negative pair (the search crop around another sequence's target) has negatives only: the cells inside
that target's central ellipse, at most ``negative_pair_cells`` (16) of them; every other cell is ignored
and the regression targets are unused (no positive cell reads them).

The crops (:func:`htnn.training.transforms.jittered_crop`): the exemplar is the context region of the
exemplar frame's box (side ``sqrt((w + p)(h + p))``, ``p = (w + h) / 2``) resized to 127, the search crop
the region 255 / 127 times as wide around the search frame's box resized to 255, each with its shift and
per-axis scale jitter; values are 0..255, RGB unless ``bgr``, as the network takes them.
"""

from __future__ import annotations

import numpy as np
import torch
from numpy.random import Generator

from htnn.nanotrack.params import NanoTrackParams
from htnn.nanotrack.scoring import grid_points
from htnn.siamfc.crops import context_size
from htnn.training.config import NanoTrackTrainConfig
from htnn.training.transforms import Box, Image, image_tensor, jittered_crop

__all__ = ["POSITIVE", "NEGATIVE", "IGNORED", "point_labels", "NanoTrackPairTransform"]

POSITIVE, NEGATIVE, IGNORED = 1, 0, -1


def _keep_at_most(rng: Generator | None, mask: np.ndarray, count: int) -> np.ndarray:
    """``mask`` with all but ``count`` of its True cells (drawn at random) turned False."""
    cells = np.flatnonzero(mask)
    if len(cells) <= count:
        return mask
    if rng is None:
        raise ValueError(f"{len(cells)} cells to keep {count} of: pass a generator to draw them")
    kept = np.zeros(mask.size, dtype=bool)
    kept[rng.choice(cells, size=count, replace=False)] = True
    return kept.reshape(mask.shape)


def point_labels(
    box: Box,
    rng: Generator | None = None,
    negative: bool = False,
    params: NanoTrackParams | None = None,
    max_positives: int = 16,
    max_negatives: int = 48,
    negative_pair_cells: int = 16,
) -> tuple[np.ndarray, np.ndarray]:
    """Class labels (S x S int64: 1, 0, -1) and box targets (4 x S x S float32) of the module docstring.

    ``box`` is the target's corners ``(x1, y1, x2, y2)`` in search-crop pixels; ``params`` gives the grid
    (score size, stride, search size; default NanoTrack v2's). ``rng`` draws the cells kept where there
    are more than the maximum (needed only then).
    """
    p = params or NanoTrackParams()
    xs, ys = grid_points(p.score_size, p.stride, p.instance_size)
    x1, y1, x2, y2 = (float(v) for v in box)
    cx, cy, w, h = (x1 + x2) / 2, (y1 + y2) / 2, x2 - x1, y2 - y1
    targets = np.stack([xs - x1, ys - y1, x2 - xs, y2 - ys]).astype(np.float32)
    dx, dy = xs.astype(np.float64) - cx, ys.astype(np.float64) - cy
    central = (dx / (w / 4)) ** 2 + (dy / (h / 4)) ** 2 < 1
    labels = np.full(xs.shape, IGNORED, dtype=np.int64)
    if negative:
        labels[_keep_at_most(rng, central, negative_pair_cells)] = NEGATIVE
        return labels, targets
    outside = (dx / (w / 2)) ** 2 + (dy / (h / 2)) ** 2 > 1
    labels[_keep_at_most(rng, central, max_positives)] = POSITIVE
    labels[_keep_at_most(rng, outside, max_negatives)] = NEGATIVE
    return labels, targets


class NanoTrackPairTransform:
    """Pair transform ``(rng, image_z, image_x, box_z, box_x, negative) -> (z, x, labels, targets)`` of a
    run config (its context, jitters, cell counts and channel order).

    ``z`` is 3 x 127 x 127 and ``x`` 3 x 255 x 255 float32 (0..255, RGB, or BGR with ``cfg.bgr_input``);
    ``labels`` and ``targets`` are those of :func:`point_labels` for the search box as it lands in ``x``.
    Boxes are 1-based ``x, y, w, h``.
    """

    def __init__(self, cfg: NanoTrackTrainConfig, params: NanoTrackParams | None = None) -> None:
        self.cfg = cfg
        self.params = params or NanoTrackParams()

    def _tensor(self, crop: np.ndarray) -> torch.Tensor:
        return image_tensor(crop[:, :, ::-1] if self.cfg.bgr_input else crop)

    def __call__(
        self, rng: Generator, image_z: Image, image_x: Image, box_z: Box, box_x: Box, negative: bool = False
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
        c, p = self.cfg, self.params
        side_z = context_size((float(box_z[3]), float(box_z[2])), c.context)
        z, _ = jittered_crop(
            rng, image_z, box_z, side_z, p.exemplar_size, c.exemplar_shift, c.exemplar_stretch
        )
        side_x = (
            context_size((float(box_x[3]), float(box_x[2])), c.context) * p.instance_size / p.exemplar_size
        )
        x, corners = jittered_crop(rng, image_x, box_x, side_x, p.instance_size, c.max_shift, c.max_stretch)
        counts = (c.max_positives, c.max_negatives, c.negative_pair_cells)
        labels, targets = point_labels(corners, rng, negative, p, *counts)
        return self._tensor(z), self._tensor(x), torch.from_numpy(labels), torch.from_numpy(targets)
