"""HSTNN: a frozen SiamFC with a hybrid RNN-SNN temporal response head (paper appendix, "HSTNN temporal
branch" and its Table of the temporal head).

Per frame the SiamFC branch evaluates its three scales, upsamples them to the 85 x 85 grid, applies the
scale penalty and selects the scale (:meth:`htnn.siamfc.branch.SiamFCBranch.respond`). The selected
response ``r_t`` (1 x 85 x 85) is min-max normalised and fed to two parallel recurrent cells:

- :class:`ConvGRUCell`: 3 x 3 convolutional GRU, 1 -> 16 channels (update/reset gates, tanh candidate);
- :class:`ConvLIFCell`: 3 x 3 convolutional leaky integrate-and-fire, 1 -> 16 channels,
  ``u_t = lambda u_{t-1} + W_x * r_t + W_s * s_{t-1}``, ``s_t = 1[u_t >= theta]`` (lambda 0.85,
  theta 1.0), membrane reset to 0 where a spike fired, fast-sigmoid surrogate gradient in training.

Their outputs (GRU hidden state, LIF spikes) are fused by 1 x 1 convolutions 32 -> 16 (ReLU) -> 1 into the
refined response; its argmax replaces the SiamFC peak, and the scale/size update is SiamFC's damped rule.
The recurrent states are reset at :meth:`HSTNNTracker.init`.

Open choices (not in the paper), fixed here: the input conv ``W_x`` has a bias, ``W_s`` none; the reset
uses the detached spike (``u <- u (1 - s)``), as snnTorch does; the fast-sigmoid slope is 10; no cosine
window is applied to the refined map; the recurrent state is not shifted when the search region moves
(training sees the same: the search is re-centred on the previous ground truth each step).

Head checkpoint ``NAME.pth``: ``{"format", "config", "state_dict", "siamfc": {"path", "sha256"}}``, the
SiamFC checkpoint being the one the head was trained on (a mismatch at load time warns).
"""

from __future__ import annotations

import dataclasses
import os
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
import torch
from torch import nn

from htnn.files import atomic_torch_save, sha256_file
from htnn.images import as_rgb
from htnn.siamfc.branch import SiamFCBranch, SiamFCParams
from htnn.siamfc.checkpoints import (
    CheckpointError,
    load_state_dict_strict,
    read_model_checkpoint,
    shared_siamfc,
)
from htnn.siamfc.network import SiamNet
from htnn.trackers.base import Tracker, validate_box
from htnn.trackers.checkpoint_config import CheckpointConfig
from htnn.weights import resolve_weights

__all__ = [
    "HSTNN_FORMAT",
    "HSTNNConfig",
    "HSTNNState",
    "ConvGRUCell",
    "ConvLIFCell",
    "HSTNNHead",
    "HSTNNTracker",
    "spike_fn",
    "minmax_normalise",
    "save_hstnn_head",
    "load_hstnn_head",
    "build_hstnn_tracker",
]

HSTNN_FORMAT = "htnn-hstnn-head/1"


@dataclass(frozen=True)
class HSTNNConfig(CheckpointConfig):
    """The temporal head (paper appendix defaults).

    Attributes:
        hidden: channels of the GRU hidden state and of the LIF layer (16).
        kernel: kernel side of both recurrent cells (3).
        decay: lambda, the LIF membrane decay (0.85).
        threshold: theta, the LIF firing threshold (1.0).
        surrogate_slope: slope of the fast-sigmoid surrogate gradient of the spike (10).
        fuse_hidden: channels after the first 1 x 1 fusion convolution (16).
    """

    hidden: int = 16
    kernel: int = 3
    decay: float = 0.85
    threshold: float = 1.0
    surrogate_slope: float = 10.0
    fuse_hidden: int = 16

    def __post_init__(self) -> None:
        if self.hidden < 1 or self.fuse_hidden < 1:
            raise ValueError("hidden and fuse_hidden must be positive")
        if self.kernel < 1 or self.kernel % 2 == 0:
            raise ValueError(f"kernel must be odd and positive, got {self.kernel}")
        if not 0.0 <= self.decay <= 1.0:
            raise ValueError(f"decay must lie in [0, 1], got {self.decay}")


class _FastSigmoidSpike(torch.autograd.Function):
    """Heaviside forward; fast-sigmoid surrogate ``1 / (1 + slope |v|)^2`` backward."""

    @staticmethod
    def forward(ctx: Any, v: torch.Tensor, slope: float) -> torch.Tensor:  # type: ignore[override]
        ctx.save_for_backward(v)
        ctx.slope = slope
        return (v >= 0).to(v.dtype)

    @staticmethod
    def backward(ctx: Any, grad: torch.Tensor) -> tuple[torch.Tensor, None]:  # type: ignore[override]
        (v,) = ctx.saved_tensors
        return grad / (1.0 + ctx.slope * v.abs()) ** 2, None


def spike_fn(v: torch.Tensor, slope: float = 10.0) -> torch.Tensor:
    """``1[v >= 0]`` with the fast-sigmoid surrogate gradient (``v = u - theta``)."""
    return _FastSigmoidSpike.apply(v, slope)


class HSTNNState(NamedTuple):
    """Recurrent state: GRU hidden ``h``, LIF membrane ``u`` (after reset) and spikes ``s``, each
    ``B x hidden x H x W``."""

    h: torch.Tensor
    u: torch.Tensor
    s: torch.Tensor


class ConvGRUCell(nn.Module):
    """Convolutional GRU: ``z, r = sigma(conv([x, h]))``, ``n = tanh(conv([x, r h]))``,
    ``h' = (1 - z) h + z n``."""

    def __init__(self, in_channels: int = 1, hidden: int = 16, kernel: int = 3) -> None:
        super().__init__()
        self.hidden = hidden
        self.gates = nn.Conv2d(in_channels + hidden, 2 * hidden, kernel, padding=kernel // 2)
        self.candidate = nn.Conv2d(in_channels + hidden, hidden, kernel, padding=kernel // 2)

    def forward(self, x: torch.Tensor, h: torch.Tensor) -> torch.Tensor:
        z, r = torch.sigmoid(self.gates(torch.cat([x, h], dim=1))).chunk(2, dim=1)
        n = torch.tanh(self.candidate(torch.cat([x, r * h], dim=1)))
        return (1.0 - z) * h + z * n


class ConvLIFCell(nn.Module):
    """Convolutional LIF: ``u_t = decay u_{t-1} + W_x * x_t + W_s * s_{t-1}``, ``s_t = 1[u_t >= theta]``,
    then ``u_t <- 0`` where ``s_t = 1`` (the stored membrane is the reset one)."""

    def __init__(
        self,
        in_channels: int = 1,
        channels: int = 16,
        kernel: int = 3,
        decay: float = 0.85,
        threshold: float = 1.0,
        surrogate_slope: float = 10.0,
    ) -> None:
        super().__init__()
        self.w_x = nn.Conv2d(in_channels, channels, kernel, padding=kernel // 2)
        self.w_s = nn.Conv2d(channels, channels, kernel, padding=kernel // 2, bias=False)
        self.decay = float(decay)
        self.threshold = float(threshold)
        self.surrogate_slope = float(surrogate_slope)

    def potential(self, x: torch.Tensor, u: torch.Tensor, s: torch.Tensor) -> torch.Tensor:
        """The membrane before the spike test: ``decay u + W_x * x + W_s * s``."""
        return self.decay * u + self.w_x(x) + self.w_s(s)

    def forward(self, x: torch.Tensor, u: torch.Tensor, s: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """One step: returns (spikes ``s_t``, membrane after reset)."""
        v = self.potential(x, u, s)
        spikes = spike_fn(v - self.threshold, self.surrogate_slope)
        return spikes, v * (1.0 - spikes.detach())


class HSTNNHead(nn.Module):
    """ConvGRU and ConvLIF in parallel on the normalised response, fused by 1 x 1 convs 32 -> 16 -> 1."""

    def __init__(self, config: HSTNNConfig | None = None) -> None:
        super().__init__()
        self.config = c = config or HSTNNConfig()
        self.gru = ConvGRUCell(1, c.hidden, c.kernel)
        self.lif = ConvLIFCell(1, c.hidden, c.kernel, c.decay, c.threshold, c.surrogate_slope)
        self.fuse = nn.Sequential(
            nn.Conv2d(2 * c.hidden, c.fuse_hidden, 1),
            nn.ReLU(inplace=True),
            nn.Conv2d(c.fuse_hidden, 1, 1),
        )

    def initial_state(self, like: torch.Tensor) -> HSTNNState:
        """Zero state for inputs shaped like ``like`` (``B x 1 x H x W``)."""
        b, _, h, w = like.shape
        z = like.new_zeros((b, self.config.hidden, h, w))
        return HSTNNState(z, z.clone(), z.clone())

    def forward(self, r: torch.Tensor, state: HSTNNState | None = None) -> tuple[torch.Tensor, HSTNNState]:
        """One time step on ``B x 1 x H x W`` normalised responses: (refined ``B x 1 x H x W``, new state)."""
        if state is None:
            state = self.initial_state(r)
        h = self.gru(r, state.h)
        s, u = self.lif(r, state.u, state.s)
        out = self.fuse(torch.cat([h, s], dim=1))
        return out, HSTNNState(h, u, s)


def minmax_normalise(r: np.ndarray | torch.Tensor, eps: float = 1e-12) -> Any:
    """``(r - min) / (max - min)`` over the last two axes (a flat map gives zeros)."""
    if isinstance(r, torch.Tensor):
        lo = r.amin(dim=(-2, -1), keepdim=True)
        hi = r.amax(dim=(-2, -1), keepdim=True)
        return (r - lo) / (hi - lo).clamp_min(eps)
    r = np.asarray(r, dtype=np.float64)
    lo, hi = r.min(axis=(-2, -1), keepdims=True), r.max(axis=(-2, -1), keepdims=True)
    return (r - lo) / np.maximum(hi - lo, eps)


class HSTNNTracker(Tracker):
    """SiamFC (frozen) + the HSTNN temporal head; the refined map's argmax moves the target."""

    def __init__(
        self, net: SiamNet, head: HSTNNHead, params: SiamFCParams | None = None, name: str = "hstnn"
    ) -> None:
        self.name = name
        self.branch = SiamFCBranch(net, params or SiamFCParams())
        self.head = head.eval()
        for p in self.head.parameters():
            p.requires_grad_(False)
        self.state: HSTNNState | None = None
        self.refined: np.ndarray | None = None
        self.diagnostics: list[Any] = []

    def init(self, image: np.ndarray, box: np.ndarray) -> None:
        image = as_rgb(image)
        self.branch.init(image, validate_box(box, image.shape, where="initial box"))
        self.state = None  # recurrent states restart with every sequence

    @torch.inference_mode()
    def update(self, image: np.ndarray) -> np.ndarray:
        frame = self.branch.respond(as_rgb(image))
        r = torch.from_numpy(minmax_normalise(frame.R).astype(np.float32))[None, None]
        out, self.state = self.head(r, self.state)
        refined = out[0, 0].numpy()
        self.refined = refined
        i = int(np.argmax(refined))
        return self.branch.apply((i // refined.shape[1], i % refined.shape[1]), frame)


# --- checkpoints ------------------------------------------------------------------------------------


def save_hstnn_head(
    head: HSTNNHead,
    path: str | os.PathLike,
    siamfc_path: str | os.PathLike,
    siamfc_sha256: str | None = None,
    extra: dict[str, Any] | None = None,
) -> Path:
    """Write the head's state, its config and the SiamFC checkpoint (path, sha256) it was trained on."""
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    sp = Path(siamfc_path)
    obj = {
        "format": HSTNN_FORMAT,
        "config": head.config.to_dict(),
        "state_dict": {k: v.detach().cpu().clone() for k, v in head.state_dict().items()},
        "siamfc": {"path": str(sp.resolve()), "sha256": siamfc_sha256 or sha256_file(sp)},
        **(extra or {}),
    }
    atomic_torch_save(obj, p)
    return p


def load_hstnn_head(path: str | os.PathLike) -> tuple[HSTNNHead, dict[str, Any]]:
    """(head, metadata) from :func:`save_hstnn_head`'s file; keys/shapes are checked strictly.

    The metadata holds ``config`` and ``siamfc`` (``path``, ``sha256``) and any extra entries.
    """
    p = Path(path)
    obj = read_model_checkpoint(p, "HSTNN head", HSTNN_FORMAT)
    try:
        config = HSTNNConfig.from_dict(dict(obj.get("config") or {}))
    except (TypeError, ValueError) as exc:
        raise CheckpointError(f"{p}: invalid HSTNN config: {exc}") from exc
    head = HSTNNHead(config)
    load_state_dict_strict(head, obj["state_dict"], str(p))
    meta = {k: v for k, v in obj.items() if k != "state_dict"}
    return head, meta


def build_hstnn_tracker(
    weights: str | os.PathLike | None = None,
    head: str | os.PathLike | None = None,
    record: bool = False,
    out_bias: float | None = None,
    out_scale: float | None = None,
    **params: Any,
) -> HSTNNTracker:
    """The registry's ``hstnn`` factory: ``weights`` the SiamFC checkpoint (as for ``siamfc``), ``head`` the
    HSTNN head checkpoint (``htnn train hstnn``); other keywords are :class:`SiamFCParams` fields."""
    del record  # HSTNN records no per-frame maps
    if head is None:
        raise CheckpointError(
            "the hstnn tracker needs head=FILE.pth, the HSTNN temporal-head checkpoint written by "
            "`htnn train hstnn` (hstnn_last.pth), besides weights= the SiamFC checkpoint it was trained on"
        )
    names = {f.name for f in dataclasses.fields(SiamFCParams)}
    unknown = sorted(set(params) - names)
    if unknown:
        raise KeyError(f"unknown hstnn parameter(s) {', '.join(unknown)}; known: {', '.join(sorted(names))}")
    siamfc_path = resolve_weights(weights)
    temporal, meta = load_hstnn_head(head)
    trained_on = meta.get("siamfc") or {}
    if trained_on.get("sha256") and trained_on["sha256"] != sha256_file(siamfc_path):
        warnings.warn(
            f"HSTNN head {head} was trained on SiamFC {Path(str(trained_on.get('path'))).name} (sha256 "
            f"{str(trained_on['sha256'])[:12]}...), not on {siamfc_path}",
            stacklevel=2,
        )
    siamfc = SiamFCParams(**params)
    net = shared_siamfc(siamfc_path, out_scale, out_bias, siamfc.precision)
    return HSTNNTracker(net, temporal, siamfc)
