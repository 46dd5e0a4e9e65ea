"""NanoTrack inference behind one interface, in three engines: ONNX Runtime, a PyTorch port, cv2.dnn.

Input convention (what ``cv2.TrackerNano`` feeds its backbone): the crop's RGB channels as float32
0..255, NCHW, no mean subtraction and no scaling (OpenCV builds the blob from its BGR crop with
``blobFromImage(crop, 1.0, swapRB=true)``). Our frames are RGB already, so the crop goes in as it is.

* :class:`OnnxNanoTrack` (the fastest here) runs the published ONNX pair (the files OpenCV
  loads) under ONNX Runtime. The backbone graph declares a fixed 255 x 255 input; it is relaxed to any
  spatial size on load (``onnx`` package) so the 127 x 127 exemplar runs through the same graph, as it
  does in OpenCV.
* :class:`TorchNanoTrack` is a port built from ``nanotrackv2.pth`` (:mod:`.backbone`, :mod:`.head`),
  batch norms folded into the convolutions for inference; the template half of the head's
  correlation is computed once per template. The unfolded module, :class:`NanoTrackV2`, is what
  training fine-tunes.
* :class:`OpenCVDnnNanoTrack` (the default) runs the ONNX pair under ``cv2.dnn``, bit-identical to the
network inside
  ``cv2.TrackerNano`` (for exact reproduction of OpenCV's tracks).

All return the raw head outputs: classification logits (2 x S x S) and positive box distances
(left, top, right, bottom in search-crop pixels, 4 x S x S), S = 16 for v2 and 15 for v3.
"""

from __future__ import annotations

import abc
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import torch
from torch import nn
from torch.nn.utils.fusion import fuse_conv_bn_eval

from htnn.nanotrack.backbone import MobileNetV3SmallV2
from htnn.nanotrack.head import DepthwiseBAN
from htnn.nanotrack.weights import NanoTrackWeights, bundled_weights

__all__ = [
    "ENGINES",
    "NanoTrackNetwork",
    "NanoTrackV2",
    "OnnxNanoTrack",
    "TorchNanoTrack",
    "OpenCVDnnNanoTrack",
    "load_network",
    "to_blob",
    "read_checkpoint",
    "network_state",
    "fold_batchnorms",
]

#: Engine names accepted by :func:`load_network`.
ENGINES: tuple[str, ...] = ("torch", "onnx", "opencv")


def to_blob(crop: np.ndarray) -> np.ndarray:
    """An H x W x 3 RGB uint8 crop as the network's 1 x 3 x H x W float32 input (0..255, RGB)."""
    if crop.ndim != 3 or crop.shape[2] != 3:
        raise ValueError(f"expected an H x W x 3 crop, got shape {crop.shape}")
    return np.ascontiguousarray(crop.transpose(2, 0, 1), dtype=np.float32)[None]


class NanoTrackNetwork(abc.ABC):
    """Backbone + head of one NanoTrack version.

    Per frame: ``respond(template, search(crop))``. ``template(crop)`` and ``search(crop)`` return the
    engine's own representation (opaque: numpy for ONNX Runtime, tensors for torch); ``respond`` gives
    ``(cls, reg)`` as float32 numpy arrays of shape (2, S, S) and (4, S, S). ``backbone`` and ``head``
    are the two published graphs on numpy arrays, for comparing engines.
    """

    engine: str = ""
    version: str = "v2"
    score_size: int = 16

    @abc.abstractmethod
    def backbone(self, crop: np.ndarray) -> np.ndarray:
        """Features (1 x C x h x w float32) of an RGB uint8 crop (127 -> 8 x 8, 255 -> 16 x 16)."""

    @abc.abstractmethod
    def head(self, template: np.ndarray, search: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Raw head outputs (1 x 2 x S x S logits, 1 x 4 x S x S distances) of two feature maps."""

    def template(self, crop: np.ndarray) -> Any:
        """What the engine keeps of an exemplar crop (127 x 127 RGB uint8)."""
        return self.backbone(crop)

    def search(self, crop: np.ndarray) -> Any:
        """Backbone features of a search crop (255 x 255 RGB uint8), in the engine's representation."""
        return self.backbone(crop)

    def respond(self, template: Any, search: Any) -> tuple[np.ndarray, np.ndarray]:
        """``(cls, reg)`` of search features against a prepared template."""
        cls, reg = self.head(template, search)
        return cls[0], reg[0]


class OnnxNanoTrack(NanoTrackNetwork):
    """The published ONNX pair under ONNX Runtime (CPU), ``threads`` intra-op threads per session.

    Idle worker threads do not spin: the tracker shares its cores with the rest of a pipeline (and,
    measured on a loaded 2-core machine, spinning made two threads several times slower than one).
    """

    engine = "onnx"

    def __init__(self, weights: NanoTrackWeights | None = None, threads: int = 1) -> None:
        try:
            import onnxruntime as ort
        except ImportError as exc:
            raise ImportError("engine 'onnx' needs onnxruntime and onnx; or use engine='torch'") from exc

        w = weights or bundled_weights()
        self.version = w.version
        opts = ort.SessionOptions()
        opts.intra_op_num_threads = int(threads)
        opts.inter_op_num_threads = 1
        opts.execution_mode = ort.ExecutionMode.ORT_SEQUENTIAL
        opts.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_ALL
        opts.add_session_config_entry("session.intra_op.allow_spinning", "0")
        providers = ["CPUExecutionProvider"]
        self._backbone = ort.InferenceSession(_any_spatial_size(w.backbone_onnx), opts, providers=providers)
        self._head = ort.InferenceSession(str(w.head_onnx), opts, providers=providers)
        self._backbone_input = self._backbone.get_inputs()[0].name
        self.score_size = int(self._head.get_outputs()[0].shape[-1])

    def backbone(self, crop: np.ndarray) -> np.ndarray:
        return self._backbone.run(None, {self._backbone_input: to_blob(crop)})[0]

    def head(self, template: np.ndarray, search: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        cls, reg = self._head.run(["output1", "output2"], {"input1": template, "input2": search})
        return cls, reg


class OpenCVDnnNanoTrack(NanoTrackNetwork):
    """The published ONNX pair under OpenCV's own ``cv2.dnn`` (what ``cv2.TrackerNano`` runs inside).

    Its outputs are bit-identical to the ones ``cv2.TrackerNano`` computes in the same OpenCV build.
    ``threads`` calls ``cv2.setNumThreads`` (process-wide); ``None`` leaves it as it is.
    """

    engine = "opencv"

    def __init__(self, weights: NanoTrackWeights | None = None, threads: int | None = None) -> None:
        w = weights or bundled_weights()
        if threads is not None:
            cv2.setNumThreads(int(threads))
        self.version = w.version
        self._backbone = cv2.dnn.readNet(str(w.backbone_onnx))
        self._head = cv2.dnn.readNet(str(w.head_onnx))
        blank = np.zeros((255, 255, 3), dtype=np.uint8)
        cls, _ = self.head(self.backbone(blank[:127, :127]), self.backbone(blank))
        self.score_size = int(cls.shape[-1])

    def backbone(self, crop: np.ndarray) -> np.ndarray:
        self._backbone.setInput(to_blob(crop))
        return self._backbone.forward().copy()  # the net reuses its output buffer on the next call

    def head(self, template: np.ndarray, search: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        self._head.setInput(template, "input1")
        self._head.setInput(search, "input2")
        cls, reg = self._head.forward(["output1", "output2"])
        return cls, reg


def _any_spatial_size(path: Path) -> bytes:
    """The backbone graph with its input's height and width (and every recorded shape) left free."""
    import onnx

    model = onnx.load(str(path))
    graph = model.graph
    dims = graph.input[0].type.tensor_type.shape.dim
    dims[2].dim_param, dims[3].dim_param = "height", "width"
    for out in graph.output:
        out.type.tensor_type.ClearField("shape")
    del graph.value_info[:]
    return model.SerializeToString()


class NanoTrackV2(nn.Module):
    """NanoTrack v2 as a plain PyTorch module: backbone and head under the checkpoint's names.

    Unfolded (batch norms kept), so it trains; :class:`TorchNanoTrack` is the same module with the batch
    norms folded for inference. ``forward`` maps exemplar crops (B x 3 x 127 x 127) and search crops
    (B x 3 x 255 x 255), float32 0..255, to logits (B x 2 x 16 x 16) and distances (B x 4 x 16 x 16).
    """

    def __init__(self) -> None:
        super().__init__()
        self.backbone = MobileNetV3SmallV2()
        self.ban_head = DepthwiseBAN(channels=self.backbone.out_channels)

    def forward(self, exemplar: torch.Tensor, search: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        return self.ban_head(self.backbone(exemplar), self.backbone(search))


class TorchNanoTrack(NanoTrackNetwork):
    """The PyTorch port of NanoTrack v2 from its checkpoint (float32, batch norms folded).

    ``threads`` sets torch's intra-op thread count (process-wide); ``None`` leaves it as it is.
    """

    engine = "torch"

    def __init__(self, weights: NanoTrackWeights | None = None, threads: int | None = None) -> None:
        w = weights or bundled_weights()
        if w.version != "v2":
            raise ValueError(
                f"the PyTorch port covers NanoTrack v2 only (got {w.version}); use engine 'onnx'"
            )
        if threads is not None:
            torch.set_num_threads(int(threads))
        self.version = w.version
        net = NanoTrackV2()
        net.load_state_dict(network_state(w.checkpoint), strict=True)
        net.eval()
        fold_batchnorms(net)
        self.net = net

    @torch.inference_mode()
    def backbone(self, crop: np.ndarray) -> np.ndarray:
        return self.net.backbone(torch.from_numpy(to_blob(crop))).numpy()

    @torch.inference_mode()
    def head(self, template: np.ndarray, search: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        cls, reg = self.net.ban_head(torch.from_numpy(template), torch.from_numpy(search))
        return cls.numpy(), reg.numpy()

    @torch.inference_mode()
    def template(self, crop: np.ndarray) -> tuple[torch.Tensor, torch.Tensor]:
        return self.net.ban_head.kernels(self.net.backbone(torch.from_numpy(to_blob(crop))))

    @torch.inference_mode()
    def search(self, crop: np.ndarray) -> torch.Tensor:
        return self.net.backbone(torch.from_numpy(to_blob(crop)))

    @torch.inference_mode()
    def respond(self, template: Any, search: Any) -> tuple[np.ndarray, np.ndarray]:
        cls, reg = self.net.ban_head.respond(template, search)
        return cls[0].numpy(), reg[0].numpy()


def read_checkpoint(path: str | Path) -> dict[str, torch.Tensor]:
    """Every tensor of a NanoTrack checkpoint's ``state_dict`` (the unused ``neck`` included).

    Loaded with ``weights_only``; the published file's optimizer state holds numpy scalars, so numpy's
    scalar constructor and dtypes are allowed under the name the pickle uses (numpy 1.x's).
    """
    try:
        from numpy._core.multiarray import scalar
    except ImportError:  # numpy 1.x
        from numpy.core.multiarray import scalar

    allowed = [(scalar, "numpy.core.multiarray.scalar"), np.dtype, np.dtypes.Float64DType]
    with torch.serialization.safe_globals(allowed):
        blob = torch.load(str(path), map_location="cpu", weights_only=True)
    return dict(blob.get("state_dict", blob))


def network_state(checkpoint: str | Path | Mapping[str, torch.Tensor]) -> dict[str, torch.Tensor]:
    """The backbone and head tensors of a checkpoint (a path, or the tensors :func:`read_checkpoint`
    gives): what :class:`NanoTrackV2` loads, the ``neck`` dropped."""
    state = checkpoint if isinstance(checkpoint, Mapping) else read_checkpoint(checkpoint)
    return {k: v for k, v in state.items() if not k.startswith("neck.")}


def fold_batchnorms(module: nn.Module) -> None:
    """Fold every BatchNorm2d that directly follows a Conv2d in a Sequential into that conv (eval only)."""
    for child in module.children():
        fold_batchnorms(child)
    if not isinstance(module, nn.Sequential):
        return
    for i in range(1, len(module)):
        conv, bn = module[i - 1], module[i]
        if isinstance(conv, nn.Conv2d) and isinstance(bn, nn.BatchNorm2d):
            module[i - 1] = fuse_conv_bn_eval(conv, bn)
            module[i] = nn.Identity()


def load_network(
    engine: str = "opencv", weights: NanoTrackWeights | None = None, threads: int | None = 1
) -> NanoTrackNetwork:
    """A NanoTrack network (default: the bundled v2 weights under cv2.dnn, bit-identical to OpenCV's tracker;
    ``"onnx"`` is about a quarter faster and agrees with it on the benchmarks' means, not box for box).

    ``engine``: ``"onnx"`` (ONNX Runtime, v2 or v3), ``"torch"`` (the PyTorch port, v2) or ``"opencv"``
    (``cv2.dnn``, v2 or v3: bit-identical to ``cv2.TrackerNano``'s network). ``threads``: ONNX Runtime's
    per session; for torch and opencv it sets the process-wide count (``torch.set_num_threads``,
    ``cv2.setNumThreads``), and ``None`` leaves that as it is.
    """
    if engine == "torch":
        return TorchNanoTrack(weights, threads)
    if engine == "onnx":
        return OnnxNanoTrack(weights, 1 if threads is None else threads)
    if engine == "opencv":
        return OpenCVDnnNanoTrack(weights, threads)
    raise ValueError(f"unknown engine {engine!r}; expected one of {ENGINES}")
