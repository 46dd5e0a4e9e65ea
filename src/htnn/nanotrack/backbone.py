"""NanoTrack v2's backbone: the first nine blocks of MobileNetV3-small, total stride 16, 48 channels out.

Module names follow the checkpoint (``features.<i>`` and ``features.<i>.conv.<j>``) so
``nanotrackv2.pth`` loads without renaming. A 127 x 127 exemplar gives 8 x 8 features, a 255 x 255
search crop 16 x 16.
"""

from __future__ import annotations

from torch import Tensor, nn

__all__ = ["SqueezeExcite", "InvertedResidual", "MobileNetV3SmallV2", "V2_BLOCKS"]

#: Blocks after the stem: (kernel, expanded channels, output channels, squeeze-excite, hard-swish, stride).
V2_BLOCKS: tuple[tuple[int, int, int, bool, bool, int], ...] = (
    (3, 16, 16, True, False, 2),
    (3, 72, 24, False, False, 2),
    (3, 88, 24, False, False, 1),
    (5, 96, 40, True, True, 2),
    (5, 240, 40, True, True, 1),
    (5, 240, 40, True, True, 1),
    (5, 120, 48, True, True, 1),
    (5, 144, 48, True, True, 1),
)


def _squeezed(channels: int, divisor: int = 8) -> int:
    """MobileNetV3's squeeze width: channels / 4 rounded to a multiple of 8 (never below 90 %)."""
    value = max(divisor, int(channels / 4 + divisor / 2) // divisor * divisor)
    return value + divisor if value < 0.9 * channels / 4 else value


class SqueezeExcite(nn.Module):
    """Channel gating: x * hard_sigmoid(MLP(global average of x))."""

    def __init__(self, channels: int) -> None:
        super().__init__()
        hidden = _squeezed(channels)
        self.avg_pool = nn.AdaptiveAvgPool2d(1)
        self.fc = nn.Sequential(
            nn.Linear(channels, hidden), nn.ReLU(inplace=True), nn.Linear(hidden, channels), nn.Hardsigmoid()
        )

    def forward(self, x: Tensor) -> Tensor:
        gate = self.fc(self.avg_pool(x).flatten(1))
        return x * gate[:, :, None, None]


class InvertedResidual(nn.Module):
    """Expand (1x1) -> depthwise (k x k) -> squeeze-excite -> project (1x1); a skip when shapes agree.

    Without expansion (expanded == input channels) the first 1x1 is absent and the activation sits
    before the squeeze-excite, as in the checkpoint; with it, squeeze-excite gates the depthwise output
    before its activation.
    """

    def __init__(self, inp: int, expanded: int, out: int, kernel: int, se: bool, hswish: bool, stride: int):
        super().__init__()
        act: type[nn.Module] = nn.Hardswish if hswish else nn.ReLU
        pad = (kernel - 1) // 2
        depthwise = nn.Conv2d(expanded, expanded, kernel, stride, pad, groups=expanded, bias=False)
        gate: nn.Module = SqueezeExcite(expanded) if se else nn.Identity()
        project = [nn.Conv2d(expanded, out, 1, bias=False), nn.BatchNorm2d(out)]
        if expanded == inp:
            layers = [depthwise, nn.BatchNorm2d(expanded), act(), gate, *project]
        else:
            expand = [nn.Conv2d(inp, expanded, 1, bias=False), nn.BatchNorm2d(expanded), act()]
            layers = [*expand, depthwise, nn.BatchNorm2d(expanded), gate, act(), *project]
        self.conv = nn.Sequential(*layers)
        self.residual = stride == 1 and inp == out

    def forward(self, x: Tensor) -> Tensor:
        y = self.conv(x)
        return x + y if self.residual else y


class MobileNetV3SmallV2(nn.Module):
    """NanoTrack v2's truncated MobileNetV3-small (``used_layers [4]``): 3 x H x W -> 48 x H/16 x W/16."""

    def __init__(self) -> None:
        super().__init__()
        stem = nn.Sequential(nn.Conv2d(3, 16, 3, 2, 1, bias=False), nn.BatchNorm2d(16), nn.Hardswish())
        blocks: list[nn.Module] = [stem]
        inp = 16
        for kernel, expanded, out, se, hswish, stride in V2_BLOCKS:
            blocks.append(InvertedResidual(inp, expanded, out, kernel, se, hswish, stride))
            inp = out
        self.features = nn.Sequential(*blocks)
        self.out_channels = inp

    def forward(self, x: Tensor) -> Tensor:
        return self.features(x)
