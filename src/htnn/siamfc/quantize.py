"""Post-training static int8 quantisation of the SiamFC backbone for fast CPU inference.

Why int8: on CPUs without AMX (this project's 2-core AMD EPYC has avx512_bf16 and avx512_vnni but no
AMX) bf16 convolutions run little faster than fp32, while int8 convolutions use the VNNI dot-product
instructions. The backbone is quantised with PyTorch's FX graph mode (``torch.ao.quantization``: conv +
BN + ReLU fused, per-channel symmetric weights, per-tensor affine activations with histogram
calibration, the ``x86`` backend); the cross-correlation head stays float32. Activations use the full
8-bit range where the CPU has VNNI (int32 accumulation; measured on the parity fixture: cosine 0.99912 to
the MATLAB features against 0.99814 with PyTorch's default 7-bit range); elsewhere the 7-bit range
avoids the int16 saturation of the pre-VNNI instructions.

Calibration needs images but nothing may be downloaded: the activation ranges are observed on crops
of scikit-image's bundled photographs (installed with the package, the same sources as the generated
benchmark), exemplar-sized and search-sized, at several positions and zooms. The calibration set is
deterministic, so the quantised network is a pure function of the weights.
"""

from __future__ import annotations

import copy
import warnings

import numpy as np
import torch
from torch import nn

__all__ = ["calibration_crops", "quantize_backbone", "cpu_has_vnni", "CALIBRATION_IMAGES"]

#: Bundled scikit-image photographs used for calibration (licences in ``generator_sources.LICENSES``).
CALIBRATION_IMAGES = (
    "astronaut",
    "chelsea",
    "coffee",
    "rocket",
    "camera",
    "immunohistochemistry",
    "clock",
    "coins",
)


def cpu_has_vnni() -> bool:
    """Whether the CPU advertises AVX-512 VNNI or AVX-VNNI (Linux ``/proc/cpuinfo``; False elsewhere)."""
    try:
        with open("/proc/cpuinfo", encoding="ascii", errors="ignore") as f:
            for line in f:
                if line.startswith("flags"):
                    flags = set(line.split(":", 1)[1].split())
                    return bool(flags & {"avx512_vnni", "avx_vnni"})
    except OSError:
        pass
    return False


def calibration_crops(
    sizes: tuple[int, ...] = (127, 255), per_image: int = 2, seed: int = 0
) -> list[torch.Tensor]:
    """Deterministic B x 3 x S x S float crops (RGB 0..255) per size ``S`` from the bundled photographs.

    Each image gives ``per_image`` square crops per size, side drawn between 25 % and 90 % of the
    image's short side (zoomed like tracking crops of targets of varied size), resized to ``S``.
    """
    import cv2

    from htnn.datasets.generator_sources import load_image

    rng = np.random.default_rng(seed)
    batches: dict[int, list[np.ndarray]] = {s: [] for s in sizes}
    for name in CALIBRATION_IMAGES:
        image = load_image(name)
        h, w = image.shape[:2]
        for size in sizes:
            for _ in range(per_image):
                side = int(rng.uniform(0.25, 0.9) * min(h, w))
                y0 = int(rng.integers(0, h - side + 1))
                x0 = int(rng.integers(0, w - side + 1))
                crop = cv2.resize(
                    image[y0 : y0 + side, x0 : x0 + side], (size, size), interpolation=cv2.INTER_AREA
                )
                batches[size].append(crop)
    return [torch.from_numpy(np.stack(batches[s])).permute(0, 3, 1, 2).float().contiguous() for s in sizes]


def quantize_backbone(
    backbone: nn.Module, calibration: list[torch.Tensor] | None = None, reduce_range: bool | None = None
) -> nn.Module:
    """An int8 copy of ``backbone`` (float in, float out), calibrated on ``calibration`` batches.

    ``reduce_range`` (7-bit activations) defaults to ``not cpu_has_vnni()``.

    The original module is left untouched. Raises ``RuntimeError`` naming the cause when this PyTorch
    build has no x86/fbgemm quantised engine.
    """
    engines = torch.backends.quantized.supported_engines
    if "x86" not in engines and "fbgemm" not in engines:
        raise RuntimeError(
            f"int8 inference needs the x86 or fbgemm quantised engine; this torch has {engines}"
        )
    engine = "x86" if "x86" in engines else "fbgemm"
    torch.backends.quantized.engine = engine
    batches = calibration if calibration is not None else calibration_crops()
    with warnings.catch_warnings():
        # torch.ao.quantization is marked for migration to torchao; the FX path is what this torch ships.
        warnings.simplefilter("ignore")
        from torch.ao.quantization import HistogramObserver, QConfig, QConfigMapping
        from torch.ao.quantization import default_per_channel_weight_observer as weight_observer
        from torch.ao.quantization.quantize_fx import convert_fx, prepare_fx

        reduce = (not cpu_has_vnni()) if reduce_range is None else reduce_range
        qconfig = QConfig(activation=HistogramObserver.with_args(reduce_range=reduce), weight=weight_observer)
        model = copy.deepcopy(backbone).float().eval()
        example = (batches[0][:1].contiguous(memory_format=torch.channels_last),)
        prepared = prepare_fx(model, QConfigMapping().set_global(qconfig), example)
        with torch.inference_mode():
            for batch in batches:
                prepared(batch.contiguous(memory_format=torch.channels_last))
        quantized = convert_fx(prepared)
    quantized.eval()
    return quantized
