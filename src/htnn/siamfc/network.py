"""SiamNet: backbone + head, with fast CPU inference modes (channels-last; bf16 autocast or int8)."""

from __future__ import annotations

import contextlib
import copy
from collections.abc import Iterator

import torch
from torch import nn

from htnn.siamfc.backbone import AlexNetV1
from htnn.siamfc.head import SiamFCHead

__all__ = ["SiamNet", "PRECISIONS"]

PRECISIONS = ("bf16", "fp32", "int8")


class SiamNet(nn.Module):
    """The Siamese network: shared backbone phi and the cross-correlation head."""

    def __init__(self, backbone: nn.Module | None = None, head: SiamFCHead | None = None) -> None:
        super().__init__()
        self.backbone = backbone if backbone is not None else AlexNetV1()
        self.head = head if head is not None else SiamFCHead()

    def forward(self, z: torch.Tensor, x: torch.Tensor) -> torch.Tensor:
        return self.head(self.backbone(z), self.backbone(x))

    # --- inference helpers ---------------------------------------------------------------------
    def prepare_inference(self, precision: str = "bf16") -> SiamNet:
        """Eval mode, no gradients, channels-last memory layout; ``precision`` picks the arithmetic.

        ``"int8"`` builds (once per network) a post-training-quantised copy of the backbone
        (:mod:`htnn.siamfc.quantize`); the float backbone stays for training and the other modes.
        """
        if precision not in PRECISIONS:
            raise ValueError(f"precision must be one of {PRECISIONS}, got {precision!r}")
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
