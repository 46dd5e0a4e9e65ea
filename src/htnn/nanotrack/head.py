"""NanoTrack v2's head (``DepthwiseBAN``): pixel-wise correlation, channel attention, two towers.

Each branch (classification, regression) projects template and search features with a 1x1 conv + BN,
correlates every template position with every search position (8 x 8 = 64 channels on the 16 x 16
search grid), re-weights those 64 channels by a squeeze-excite style attention, and runs six
depthwise-separable blocks (3x3 depthwise, 1x1 pointwise, BN, ReLU6) before a 1x1 predictor. The
regression output goes through ``exp``: four positive distances (left, top, right, bottom) in
search-crop pixels. Module names follow ``nanotrackv2.pth`` (``ban_head.*``).

The checkpoint also holds a ``neck`` (an ``AdjustLayer`` of 64 -> 64 channels); it cannot apply to the
backbone's 48 channels and the published ONNX graphs do not contain it, so the port leaves it out.
"""

from __future__ import annotations

import torch
from torch import Tensor, nn

__all__ = ["ChannelAttention", "PixelwiseCorrelation", "DepthwiseBAN"]


class ChannelAttention(nn.Module):
    """x * sigmoid(fc2(relu(fc1(global average of x)))), with 1x1 convs as the two layers."""

    def __init__(self, channels: int) -> None:
        super().__init__()
        self.avg_pool = nn.AdaptiveAvgPool2d(1)
        self.fc1 = nn.Conv2d(channels, channels, 1)
        self.relu = nn.ReLU(inplace=True)
        self.fc2 = nn.Conv2d(channels, channels, 1)
        self.sigmoid = nn.Sigmoid()

    def forward(self, x: Tensor) -> Tensor:
        return x * self.sigmoid(self.fc2(self.relu(self.fc1(self.avg_pool(x)))))


class PixelwiseCorrelation(nn.Module):
    """Correlate each template position with the search map: (B, C, h, w) x (B, C, H, W) -> (B, h*w, H, W)."""

    def __init__(self, channels: int, template_cells: int) -> None:
        super().__init__()
        self.conv_kernel = nn.Sequential(nn.Conv2d(channels, channels, 1), nn.BatchNorm2d(channels))
        self.conv_search = nn.Sequential(nn.Conv2d(channels, channels, 1), nn.BatchNorm2d(channels))
        self.CA_layer = ChannelAttention(template_cells)

    def kernel(self, template: Tensor) -> Tensor:
        """The projected template as (B, h*w, C), computed once per template."""
        k = self.conv_kernel(template)
        return k.flatten(2).transpose(1, 2)

    def forward(self, kernel: Tensor, search: Tensor) -> Tensor:
        s = self.conv_search(search)
        b, _, h, w = s.shape
        corr = torch.bmm(kernel, s.flatten(2)).view(b, kernel.shape[1], h, w)
        return self.CA_layer(corr)


def _tower(inp: int, width: int, blocks: int) -> nn.Sequential:
    layers: list[nn.Module] = []
    for i in range(blocks):
        c = inp if i == 0 else width
        layers += [
            nn.Conv2d(c, c, 3, 1, 1, groups=c, bias=False),
            nn.Conv2d(c, width, 1, bias=False),
            nn.BatchNorm2d(width),
            nn.ReLU6(inplace=True),
        ]
    return nn.Sequential(*layers)


class DepthwiseBAN(nn.Module):
    """NanoTrack v2's head: (template 48 x 8 x 8, search 48 x 16 x 16) -> (cls 2, reg 4) x 16 x 16."""

    def __init__(self, channels: int = 48, template_side: int = 8, width: int = 96, blocks: int = 6) -> None:
        super().__init__()
        cells = template_side * template_side
        self.corr_pw_cls = PixelwiseCorrelation(channels, cells)
        self.corr_pw_reg = PixelwiseCorrelation(channels, cells)
        self.cls_pw_tower = _tower(cells, width, blocks)
        self.bbox_pw_tower = _tower(cells, width, blocks)
        self.cls_pred = nn.Sequential(nn.Conv2d(width, 2, 1))
        self.bbox_pred = nn.Sequential(nn.Conv2d(width, 4, 1))

    def kernels(self, template: Tensor) -> tuple[Tensor, Tensor]:
        """The two branches' projected templates (classification, regression)."""
        return self.corr_pw_cls.kernel(template), self.corr_pw_reg.kernel(template)

    def respond(self, kernels: tuple[Tensor, Tensor], search: Tensor) -> tuple[Tensor, Tensor]:
        """Classification logits and positive box distances for search features and prepared kernels."""
        cls = self.cls_pred(self.cls_pw_tower(self.corr_pw_cls(kernels[0], search)))
        reg = torch.exp(self.bbox_pred(self.bbox_pw_tower(self.corr_pw_reg(kernels[1], search))))
        return cls, reg

    def forward(self, template: Tensor, search: Tensor) -> tuple[Tensor, Tensor]:
        return self.respond(self.kernels(template), search)
