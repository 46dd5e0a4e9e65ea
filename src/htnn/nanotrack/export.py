"""Writing a NanoTrack v2 network as the published files, so that every engine can run it.

A folder holding ``nanotrackv2.pth``, ``nanotrack_backbone_sim.onnx`` and ``nanotrack_head_sim.onnx``
(:func:`htnn.nanotrack.weights.weights_in`) is what ``--weights FOLDER`` of the NanoTrack trackers reads:

- :func:`save_checkpoint` writes ``{"epoch", "state_dict"}`` with the state in the published key layout
  (``backbone.*``, ``neck.*``, ``ban_head.*``, batch-norm statistics included), which
  :class:`~htnn.nanotrack.network.TorchNanoTrack` reads;
- :func:`export_onnx` exports the checkpoint's network, batch norms folded as in the published ``_sim``
  graphs, with the published graphs' names and shapes: the backbone takes ``input`` (1 x 3 x 255 x 255)
  to ``output`` (1 x 48 x 16 x 16), the head ``input1`` (1 x 48 x 8 x 8) and ``input2``
  (1 x 48 x 16 x 16) to ``output1`` (1 x 2 x 16 x 16 logits) and ``output2`` (1 x 4 x 16 x 16
  distances), opset 14 like them. It uses torch's TorchScript-based exporter, which needs no package
  beyond torch (the torch.export-based one needs onnxscript);
- :func:`export_error` measures how far another engine's outputs on the exported graphs lie from the
  torch port's, on seeded random crops.
"""

from __future__ import annotations

import io
import warnings
from collections.abc import Mapping
from pathlib import Path

import numpy as np
import torch
from torch import nn

from htnn.files import atomic_torch_save, atomic_write_bytes
from htnn.nanotrack.network import TorchNanoTrack, load_network
from htnn.nanotrack.weights import NanoTrackWeights

__all__ = ["ONNX_OPSET", "save_checkpoint", "export_onnx", "export_error"]

#: The opset of the published v2 graphs.
ONNX_OPSET = 14


def save_checkpoint(state: Mapping[str, torch.Tensor], path: str | Path, epoch: int) -> Path:
    """Write ``state`` (the published key layout) as a NanoTrack checkpoint at ``path``, atomically."""
    tensors = {k: v.detach().cpu().clone() for k, v in state.items()}
    atomic_torch_save({"epoch": int(epoch), "state_dict": tensors}, path)
    return Path(path)


def _export(
    module: nn.Module, inputs: tuple[torch.Tensor, ...], path: Path, names: tuple[list[str], list[str]]
) -> None:
    """``module`` on ``inputs`` as an ONNX graph at ``path`` (inputs and outputs named ``names``)."""
    buffer = io.BytesIO()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)  # the notice that dynamo is the default now
        torch.onnx.export(
            module,
            inputs,
            buffer,
            input_names=names[0],
            output_names=names[1],
            opset_version=ONNX_OPSET,
            dynamo=False,
        )
    atomic_write_bytes(path, buffer.getvalue())


def export_onnx(weights: NanoTrackWeights) -> NanoTrackWeights:
    """Export the network of ``weights.checkpoint`` to ``weights.backbone_onnx`` and ``weights.head_onnx``."""
    net = TorchNanoTrack(weights).net  # batch norms folded, eval mode
    channels = net.backbone.out_channels
    with torch.no_grad():
        _export(net.backbone, (torch.zeros(1, 3, 255, 255),), weights.backbone_onnx, (["input"], ["output"]))
        features = (torch.zeros(1, channels, 8, 8), torch.zeros(1, channels, 16, 16))
        _export(net.ban_head, features, weights.head_onnx, (["input1", "input2"], ["output1", "output2"]))
    return weights


def export_error(weights: NanoTrackWeights, engine: str = "opencv", seed: int = 0) -> float:
    """The largest difference between ``engine``'s outputs and the torch port's on one seeded random crop
    pair, relative to the largest torch output of the same kind (logits, distances)."""
    rng = np.random.default_rng(seed)
    exemplar = rng.integers(0, 256, (127, 127, 3), dtype=np.uint8)
    search = rng.integers(0, 256, (255, 255, 3), dtype=np.uint8)
    outputs = []
    for net in (TorchNanoTrack(weights), load_network(engine, weights, threads=None)):
        outputs.append(net.respond(net.template(exemplar), net.search(search)))
    return max(
        float(np.max(np.abs(ours - theirs)) / max(1e-12, float(np.max(np.abs(ours)))))
        for ours, theirs in zip(outputs[0], outputs[1], strict=True)
    )
