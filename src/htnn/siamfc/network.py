"""SiamNet: backbone + head, with fast CPU inference modes (channels-last; bf16 autocast or int8)."""

from __future__ import annotations

import contextlib
import copy
from collections.abc import Iterator

import torch
from torch import nn

from htnn.siamfc.backbone import AlexNetV1
from htnn.siamfc.head import SiamFCHead

__all__ = ["SiamNet", "PRECISIONS", "cpu_has_fast_bf16", "resolve_precision"]

PRECISIONS = ("bf16", "fp32", "int8")


def cpu_has_fast_bf16() -> bool:
    """Whether oneDNN runs bf16 convolutions natively on this CPU (AVX-512 or AMX).

    Why it matters: where it does not (an AVX2-only CPU), PyTorch emulates bf16 and a 3-crop AlexNet
    forward measured 1.39 s against 0.17 s in fp32 (2-core AMD EPYC with AVX2 only); on the AVX-512/AMX
    machines the same forward is several times faster in bf16 than in fp32.
    """
    return bool(torch.backends.mkldnn.is_available() and torch.ops.mkldnn._is_mkldnn_bf16_supported())


def resolve_precision(precision: str) -> str:
    """``"auto"`` -> ``"bf16"`` where :func:`cpu_has_fast_bf16`, else ``"fp32"``; the others unchanged."""
    if precision == "auto":
        return "bf16" if cpu_has_fast_bf16() else "fp32"
    if precision not in PRECISIONS:
        raise ValueError(f"precision must be 'auto' or one of {PRECISIONS}, got {precision!r}")
    return precision


class SiamNet(nn.Module):
    """The Siamese network: shared backbone phi and the cross-correlation head."""

    def __init__(self, backbone: nn.Module | None = None, head: SiamFCHead | None = None) -> None:
        super().__init__()
        self.backbone = backbone if backbone is not None else AlexNetV1()
        self.head = head if head is not None else SiamFCHead()

    def forward(self, z: torch.Tensor, x: torch.Tensor) -> torch.Tensor:
        return self.head(self.backbone(z), self.backbone(x))

    # --- inference helpers ---------------------------------------------------------------------
    def prepare_inference(self, precision: str = "auto") -> SiamNet:
        """Eval mode, no gradients, channels-last memory layout; ``precision`` picks the arithmetic.

        ``"int8"`` builds (once per network) a post-training-quantised copy of the backbone
        (:mod:`htnn.siamfc.quantize`); the float backbone stays for training and the other modes.
        """
        precision = resolve_precision(precision)
        self.eval()
        for p in self.parameters():
            p.requires_grad_(False)
        self.to(memory_format=torch.channels_last)
        if precision == "int8" and getattr(self, "_int8_backbone", None) is None:
            from htnn.siamfc.quantize import quantize_backbone

            # Kept outside the module tree so state_dict() and checkpoints never see the int8 copy.
            object.__setattr__(self, "_int8_backbone", quantize_backbone(self.backbone))
            self._int8_by_shape: dict[tuple[int, ...], nn.Module] = {}
        self.precision = precision
        return self

    @contextlib.contextmanager
    def _autocast(self) -> Iterator[None]:
        precision = getattr(self, "precision", "fp32")
        if precision == "bf16":
            with torch.autocast("cpu", dtype=torch.bfloat16):
                yield
        else:
            yield

    @torch.inference_mode()
    def features(self, images: torch.Tensor) -> torch.Tensor:
        """Backbone features of B x 3 x H x W crops (RGB, float 0..255), returned in float32."""
        x = images.contiguous(memory_format=torch.channels_last)
        if getattr(self, "precision", "fp32") == "int8":
            return self._int8_features(x).float().contiguous()
        with self._autocast():
            f = self.backbone(x)
        return f.float().contiguous()

    def _int8_features(self, x: torch.Tensor) -> torch.Tensor:
        # oneDNN (PyTorch's x86 quantised engine) keeps one kernel per packed weight, chosen for the first
        # input shape it sees; other shapes then run about 2x slower (measured: 3 search crops 23 ms, 47 ms
        # after one exemplar call). So each input shape (exemplar, search batch) gets its own copy.
        key = tuple(x.shape)
        module = self._int8_by_shape.get(key)
        if module is None:
            if len(self._int8_by_shape) >= 8:  # arbitrary image sizes (feature extraction) stay bounded
                self._int8_by_shape.pop(next(iter(self._int8_by_shape)))
            module = self._int8_by_shape[key] = copy.deepcopy(self._int8_backbone)
        return module(x)

    @torch.inference_mode()
    def response(self, z_features: torch.Tensor, x_features: torch.Tensor) -> torch.Tensor:
        """Head response in float32 (the correlation itself is cheap; keep it exact)."""
        return self.head(z_features.float(), x_features.float())
