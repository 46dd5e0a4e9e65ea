"""SiamFC's logistic response labels and class-balanced binary cross-entropy (siamfc-pytorch).

Labels (``_create_labels`` of siamfc-pytorch): with the L1 ("block") distance ``d`` of a response cell from
the map centre, in cells, a cell is positive (1) where ``d <= r_pos / total_stride``, ignored (0.5) where
``r_pos / total_stride < d < r_neg / total_stride`` and negative (0) elsewhere. The defaults
``r_pos = 16`` px and ``r_neg = 0`` px make the 13 cells with ``d <= 2`` positive and all others negative.
FlyNet's labels are the same map centred on the displaced target instead of the map centre.

Loss (``BalancedLoss``): binary cross-entropy from logits, weighted so that per response map the positive
cells share weight 0.5 and the negative cells 0.5 (ignored cells weigh 0), averaged over the batch.
"""

from __future__ import annotations

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from htnn.siamfc.backbone import TOTAL_STRIDE

__all__ = ["logistic_labels", "balanced_weights", "balanced_bce_loss", "BalancedLoss"]


def logistic_labels(
    height: int,
    width: int | None = None,
    r_pos: float = 16.0,
    r_neg: float = 0.0,
    total_stride: int = TOTAL_STRIDE,
    center: tuple[float, float] = (0.0, 0.0),
) -> torch.Tensor:
    """The ``height x width`` float32 label map: 1 inside r_pos, 0.5 between r_pos and r_neg, 0 outside.

    ``r_pos`` and ``r_neg`` are in search-crop pixels (divided by ``total_stride`` to get cells); the
    distance is the L1 distance to the target at ``center`` = (dy, dx) cells from the map centre
    ``((h - 1) / 2, (w - 1) / 2)`` (FlyNet's training moves the target; SiamFC's keeps it centred).
    """
    width = height if width is None else width
    y = np.arange(height) - (height - 1) / 2 - center[0]
    x = np.arange(width) - (width - 1) / 2 - center[1]
    dist = np.abs(y)[:, None] + np.abs(x)[None, :]
    rp, rn = r_pos / total_stride, r_neg / total_stride
    labels = np.where(dist <= rp, 1.0, np.where(dist < rn, 0.5, 0.0))
    return torch.from_numpy(labels.astype(np.float32))


def balanced_weights(labels: torch.Tensor) -> torch.Tensor:
    """Per-cell weights: positives (label 1) of each map sum to 0.5, negatives (label 0) to 0.5.

    ``labels`` is ``... x H x W``; the sums run over the last two axes. A map without positives (or
    negatives) gives that class no weight; other labels (0.5, ignored) weigh 0.
    """
    pos = (labels == 1).to(torch.float32)
    neg = (labels == 0).to(torch.float32)
    npos = pos.sum(dim=(-2, -1), keepdim=True)
    nneg = neg.sum(dim=(-2, -1), keepdim=True)
    return 0.5 * pos / npos.clamp(min=1) + 0.5 * neg / nneg.clamp(min=1)


def balanced_bce_loss(logits: torch.Tensor, labels: torch.Tensor) -> torch.Tensor:
    """Class-balanced BCE from logits, summed per map with :func:`balanced_weights`, mean over maps.

    ``labels`` broadcasts to ``logits`` (e.g. one ``H x W`` map for a ``B x 1 x H x W`` batch); the loss
    is computed in float32 whatever the logits' dtype (bf16 autocast).
    """
    logits = logits.float()
    labels = labels.to(device=logits.device, dtype=torch.float32).expand_as(logits)
    weights = balanced_weights(labels)
    per_cell = F.binary_cross_entropy_with_logits(logits, labels, reduction="none") * weights
    per_map = per_cell.sum(dim=(-2, -1))
    return per_map.mean()


class BalancedLoss(nn.Module):
    """:func:`balanced_bce_loss` with cached labels for the response size (as siamfc-pytorch).

    Args:
        r_pos: positive radius in search-crop pixels (16).
        r_neg: negative radius in search-crop pixels (0: everything outside r_pos is negative).
        total_stride: backbone stride, pixels per response cell (8).
    """

    def __init__(self, r_pos: float = 16.0, r_neg: float = 0.0, total_stride: int = TOTAL_STRIDE) -> None:
        super().__init__()
        self.r_pos = float(r_pos)
        self.r_neg = float(r_neg)
        self.total_stride = int(total_stride)
        self._labels: torch.Tensor | None = None

    def labels(self, height: int, width: int, device: torch.device | str = "cpu") -> torch.Tensor:
        cached = self._labels
        if cached is None or cached.shape != (height, width) or cached.device != torch.device(device):
            cached = logistic_labels(height, width, self.r_pos, self.r_neg, self.total_stride).to(device)
            self._labels = cached
        return cached

    def forward(self, logits: torch.Tensor) -> torch.Tensor:
        """Loss of ``B x 1 x H x W`` responses against the centred labels."""
        labels = self.labels(logits.shape[-2], logits.shape[-1], logits.device)
        return balanced_bce_loss(logits, labels)

    def extra_repr(self) -> str:
        return f"r_pos={self.r_pos}, r_neg={self.r_neg}, total_stride={self.total_stride}"
