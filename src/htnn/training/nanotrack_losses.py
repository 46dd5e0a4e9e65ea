"""NanoTrack's training objective: cross-entropy on the labelled cells, a linear IoU loss on the positives.

As the published NanoTrack training code computes it (``select_cross_entropy_loss``, ``select_iou_loss``
with ``linear_iou``; total ``CLS_WEIGHT * cls + LOC_WEIGHT * loc``, both 1 in ``configv2.yaml``):

- classification: log-softmax over the two logit channels (channel 1 the target, as the tracker's score
  reads it), negative log-likelihood averaged over the batch's positive cells and, apart, over its
  negative cells; the loss is half the one plus half the other (ignored cells, label -1, do not count);
- regression: at the batch's positive cells, with predicted and target distances (l, t, r, b) from the
  grid point to the box sides, areas ``(l + r)(t + b)``, intersection
  ``(min(l, l') + min(r, r')) (min(t, t') + min(b, b'))``, union the two areas less the intersection,
  ``IoU = (intersection + 1) / (union + 1)`` (the +1 keeps tiny boxes finite); the loss is the mean of
  ``1 - IoU``: 0 for a perfect regression.

A term with no cells to average (a batch of negative pairs only has no positives) is 0; the published code
also returns 0 for the classification term of a single positive cell, which is not reproduced here.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F

from htnn.training.nanotrack_targets import NEGATIVE, POSITIVE

__all__ = ["select_cross_entropy", "linear_iou_loss", "nanotrack_loss"]


def _mean_or_zero(values: torch.Tensor, like: torch.Tensor) -> torch.Tensor:
    """The mean of ``values``, or a 0 that keeps ``like``'s graph where there are none."""
    return values.mean() if values.numel() else like.sum() * 0.0


def select_cross_entropy(logits: torch.Tensor, labels: torch.Tensor) -> torch.Tensor:
    """Half the mean NLL of the positive cells plus half that of the negative cells (B x 2 x S x S logits,
    B x S x S labels 1 / 0 / -1)."""
    log_p = F.log_softmax(logits.float(), dim=1)
    positive = -log_p[:, 1][labels == POSITIVE]
    negative = -log_p[:, 0][labels == NEGATIVE]
    return 0.5 * _mean_or_zero(positive, log_p) + 0.5 * _mean_or_zero(negative, log_p)


def linear_iou_loss(predicted: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """Mean ``1 - (intersection + 1) / (union + 1)`` of N x 4 distance rows (l, t, r, b), in pixels."""
    pl, pt, pr, pb = predicted.float().unbind(-1)
    tl, tt, tr, tb = target.float().unbind(-1)
    predicted_area = (pl + pr) * (pt + pb)
    target_area = (tl + tr) * (tt + tb)
    intersection = (torch.minimum(pl, tl) + torch.minimum(pr, tr)) * (
        torch.minimum(pt, tt) + torch.minimum(pb, tb)
    )
    union = predicted_area + target_area - intersection
    return _mean_or_zero(1.0 - (intersection + 1.0) / (union + 1.0), predicted)


def nanotrack_loss(
    logits: torch.Tensor,
    distances: torch.Tensor,
    labels: torch.Tensor,
    targets: torch.Tensor,
    cls_weight: float = 1.0,
    loc_weight: float = 1.0,
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """``(total, classification, regression)`` losses of a batch of head outputs.

    ``logits`` B x 2 x S x S, ``distances`` B x 4 x S x S (the head's ``exp`` output), ``labels`` B x S x S
    and ``targets`` B x 4 x S x S from :func:`htnn.training.nanotrack_targets.point_labels`.
    """
    cls = select_cross_entropy(logits, labels)
    positive = labels == POSITIVE
    rows = distances.permute(0, 2, 3, 1)[positive]
    loc = linear_iou_loss(rows, targets.to(distances.device).permute(0, 2, 3, 1)[positive])
    return cls_weight * cls + loc_weight * loc, cls, loc
