"""SiamFC's cross-correlation head: exemplar features slide over search features, times out_scale."""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

__all__ = ["SiamFCHead", "cross_correlation"]


def cross_correlation(z: torch.Tensor, x: torch.Tensor) -> torch.Tensor:
    """Per-pair cross-correlation as one grouped convolution over the batch.

    z: B x C x hz x wz exemplar features (or 1 x C x hz x wz, broadcast to every x);
    x: B x C x hx x wx search features. Returns B x 1 x (hx - hz + 1) x (wx - wz + 1).
    """
    nz = z.size(0)
    nx, c, h, w = x.size()
    if nz == 1 and nx > 1:
        return F.conv2d(x, z)
    if nz != nx:
        raise ValueError(f"cross_correlation: {nz} exemplars for {nx} search crops")
    out = F.conv2d(x.reshape(1, nx * c, h, w), z, groups=nx)
    return out.reshape(nx, 1, out.size(-2), out.size(-1))


class SiamFCHead(nn.Module):
    """Response = out_scale * (phi(z) star phi(x)) + out_bias.

    Args:
        out_scale: the 1e-3 output factor of SiamFC (paper appendix).
        out_bias: a learned output bias; 0 for siamfc-pytorch checkpoints, -2.14836 for the original
            MatConvNet network (it sets the sign of the raw response that drives the CANN).
    """

    def __init__(self, out_scale: float = 1e-3, out_bias: float = 0.0) -> None:
        super().__init__()
        self.out_scale = float(out_scale)
        self.out_bias = float(out_bias)

    def forward(self, z: torch.Tensor, x: torch.Tensor) -> torch.Tensor:
        return cross_correlation(z, x) * self.out_scale + self.out_bias

    def extra_repr(self) -> str:
        return f"out_scale={self.out_scale}, out_bias={self.out_bias}"
