"""FlyNet: the heuristic sparse-coding feature branch (paper appendix, "FlyNet feature branch").

A pair (exemplar, search) is turned into a 17 x 17 response map without convolutional features:

1. both RGB patches become grayscale with the luminance weights (0.299, 0.587, 0.114), scaled to 0..1;
2. the 127 x 127 exemplar is centre-padded to 255 x 255 (constant ``pad_value``, 0 by default);
3. both 255 x 255 patches are area-downsampled by 4 (``cv2.INTER_AREA``) to 63 x 63 = 3,969 values;
4. the two vectors are concatenated (7,938 values) and projected by a fixed sparse binary matrix onto
   512 units, each unit summing a seeded random 10 % (round(0.1 * 7938) = 794) of the inputs;
5. winner-take-all keeps the 50 % largest projections (256 of 512) and binarises the code;
6. an MLP 512 -> 1024 -> 1024 -> 17^2 (ReLU between) gives the response logits, reshaped to 17 x 17.

Downstream FlyNet shares SiamFC's interface (paper: "the same downstream response-map interface"): the
tracker runs :class:`htnn.siamfc.branch.SiamFCBranch` (three scales, bicubic upsampling to the 85-cell
grid, scale penalty, window, argmax, damped scale) with :class:`FlyNetMatcher` standing in for the SiamNet.
Each response cell is SiamFC's 8 search-crop pixels, so the 17 x 17 map covers the same displacements.

Open choices (not in the paper), fixed here: the exemplar padding value is 0 (``pad_value``); the map the
tracker decodes is the sigmoid of the logits (``response="sigmoid"``, in (0, 1), so the multiplicative
scale penalty lowers off-centre scales as intended); ``response="logit"`` keeps the raw logits.

Checkpoints (``NAME.pth`` + ``NAME.json``): ``{"format", "config", "state_dict"}`` where the state dict
holds the MLP and the projection buffer, and the JSON sidecar repeats the :class:`FlyNetConfig`.
"""

from __future__ import annotations

import dataclasses
import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import torch
from torch import nn

from htnn.files import atomic_torch_save, atomic_write_text
from htnn.images import as_rgb
from htnn.siamfc.branch import SiamFCBranch, SiamFCParams
from htnn.siamfc.checkpoints import CheckpointError, load_state_dict_strict, read_model_checkpoint
from htnn.trackers.base import Tracker, validate_box
from htnn.trackers.checkpoint_config import CheckpointConfig

__all__ = [
    "FLYNET_FORMAT",
    "LUMINANCE",
    "FlyNetConfig",
    "FlyNet",
    "FlyNetMatcher",
    "FlyNetTracker",
    "sparse_binary_projection",
    "winner_take_all",
    "gray_patch",
    "patch_vector",
    "pair_vectors",
    "save_flynet",
    "load_flynet",
    "flynet_sidecar_path",
    "build_flynet_tracker",
]

FLYNET_FORMAT = "htnn-flynet/1"
#: Luminance weights of the grayscale conversion (paper appendix).
LUMINANCE = (0.299, 0.587, 0.114)


@dataclass(frozen=True)
class FlyNetConfig(CheckpointConfig):
    """The FlyNet architecture (paper appendix defaults).

    Attributes:
        exemplar_sz: exemplar patch side (127), centre-padded to ``instance_sz``.
        instance_sz: search patch side (255).
        downsample: area-downsampling factor (4): 255 -> 63 cells per side.
        code_dim: units of the sparse projection (512).
        sample_fraction: fraction of the inputs each unit sums (0.1).
        wta_fraction: fraction of the units kept by winner-take-all (0.5).
        hidden: width of the two hidden MLP layers (1024).
        response_sz: side of the response map (17).
        seed: seed of the projection matrix (saved with the model as a buffer as well).
        pad_value: grayscale value (0..1) of the exemplar's padding (0).
    """

    exemplar_sz: int = 127
    instance_sz: int = 255
    downsample: int = 4
    code_dim: int = 512
    sample_fraction: float = 0.1
    wta_fraction: float = 0.5
    hidden: int = 1024
    response_sz: int = 17
    seed: int = 0
    pad_value: float = 0.0

    def __post_init__(self) -> None:
        if self.exemplar_sz > self.instance_sz:
            raise ValueError(f"exemplar_sz {self.exemplar_sz} exceeds instance_sz {self.instance_sz}")
        if self.downsample < 1 or self.instance_sz // self.downsample < 1:
            raise ValueError(f"downsample must be in [1, instance_sz], got {self.downsample}")
        if not 0.0 < self.sample_fraction <= 1.0 or not 0.0 < self.wta_fraction <= 1.0:
            raise ValueError("sample_fraction and wta_fraction must lie in (0, 1]")
        if self.code_dim < 1 or self.hidden < 1 or self.response_sz < 1:
            raise ValueError("code_dim, hidden and response_sz must be positive")

    @property
    def cells(self) -> int:
        """Side of a downsampled patch: instance_sz // downsample (63)."""
        return self.instance_sz // self.downsample

    @property
    def patch_dim(self) -> int:
        """Values per downsampled patch (3,969)."""
        return self.cells * self.cells

    @property
    def input_dim(self) -> int:
        """Length of the concatenated pair vector (7,938)."""
        return 2 * self.patch_dim

    @property
    def samples_per_unit(self) -> int:
        """Inputs summed by each projection unit: round(sample_fraction * input_dim) (794)."""
        return max(1, int(round(self.sample_fraction * self.input_dim)))

    @property
    def winners(self) -> int:
        """Units set to 1 by winner-take-all: round(wta_fraction * code_dim) (256)."""
        return max(1, int(round(self.wta_fraction * self.code_dim)))


# --- the fixed coding stage -------------------------------------------------------------------------


def sparse_binary_projection(input_dim: int, code_dim: int, samples: int, seed: int) -> torch.Tensor:
    """A ``code_dim x input_dim`` uint8 matrix, each row with exactly ``samples`` ones at seeded random
    columns (sampled without replacement): FlyNet's fixed sparse binary projection."""
    if not 1 <= samples <= input_dim:
        raise ValueError(f"samples per unit must lie in [1, {input_dim}], got {samples}")
    rng = np.random.default_rng(seed)
    mat = np.zeros((code_dim, input_dim), dtype=np.uint8)
    for row in range(code_dim):
        mat[row, rng.choice(input_dim, size=samples, replace=False)] = 1
    return torch.from_numpy(mat)


def winner_take_all(activations: torch.Tensor, winners: int) -> torch.Tensor:
    """Binary code keeping the ``winners`` largest activations of each row (exactly that many ones)."""
    idx = activations.topk(winners, dim=-1).indices
    return torch.zeros_like(activations).scatter_(-1, idx, 1.0)


def gray_patch(patch: np.ndarray) -> np.ndarray:
    """Luminance (0.299, 0.587, 0.114) of an H x W x 3 RGB patch (0..255), scaled to float32 0..1."""
    p = np.asarray(patch, dtype=np.float32)
    if p.ndim == 2:
        return p / 255.0
    return p[..., :3] @ (np.asarray(LUMINANCE, dtype=np.float32) / 255.0)


def patch_vector(patch: np.ndarray, config: FlyNetConfig) -> np.ndarray:
    """One patch's flattened ``patch_dim`` vector: grayscale, centre-pad to ``instance_sz`` (exemplars),
    area-downsample by ``downsample``."""
    g = gray_patch(patch)
    n = config.instance_sz
    if g.shape[0] != g.shape[1] or g.shape[0] > n:
        raise ValueError(f"FlyNet patches must be square and at most {n} pixels, got {g.shape}")
    if g.shape[0] < n:
        before = (n - g.shape[0]) // 2
        after = n - g.shape[0] - before
        g = np.pad(g, ((before, after), (before, after)), constant_values=config.pad_value)
    c = config.cells
    return cv2.resize(g, (c, c), interpolation=cv2.INTER_AREA).reshape(-1)


def pair_vectors(exemplar: np.ndarray, searches: np.ndarray, config: FlyNetConfig) -> np.ndarray:
    """``S x input_dim`` pair vectors [exemplar, search_s] for one exemplar and S search patches."""
    z = patch_vector(exemplar, config)
    xs = np.stack([patch_vector(x, config) for x in searches])
    return np.concatenate([np.broadcast_to(z, xs.shape), xs], axis=1).astype(np.float32)


# --- the network ------------------------------------------------------------------------------------


class FlyNet(nn.Module):
    """Sparse binary projection + winner-take-all + MLP 512 -> 1024 -> 1024 -> 17^2 (paper appendix).

    The projection is a persistent ``uint8`` buffer (``projection``), so it is saved and restored with
    the state dict; it is fixed (never trained).
    """

    projection: torch.Tensor

    def __init__(self, config: FlyNetConfig | None = None) -> None:
        super().__init__()
        self.config = config or FlyNetConfig()
        c = self.config
        self.register_buffer(
            "projection", sparse_binary_projection(c.input_dim, c.code_dim, c.samples_per_unit, c.seed)
        )
        self.mlp = nn.Sequential(
            nn.Linear(c.code_dim, c.hidden),
            nn.ReLU(inplace=True),
            nn.Linear(c.hidden, c.hidden),
            nn.ReLU(inplace=True),
            nn.Linear(c.hidden, c.response_sz * c.response_sz),
        )

    def project(self, pairs: torch.Tensor) -> torch.Tensor:
        """``B x input_dim`` pair vectors -> ``B x code_dim`` projected activations."""
        if pairs.shape[-1] != self.config.input_dim:
            raise ValueError(
                f"FlyNet expects pair vectors of {self.config.input_dim} values, got {pairs.shape}"
            )
        return pairs.float() @ self.projection.to(torch.float32).t()

    def encode(self, pairs: torch.Tensor) -> torch.Tensor:
        """The binary winner-take-all code (``B x code_dim``, exactly ``winners`` ones per row)."""
        with torch.no_grad():
            return winner_take_all(self.project(pairs), self.config.winners)

    def forward(self, pairs: torch.Tensor) -> torch.Tensor:
        """Response logits ``B x 1 x response_sz x response_sz`` of ``B x input_dim`` pair vectors."""
        s = self.config.response_sz
        return self.mlp(self.encode(pairs)).reshape(-1, 1, s, s)


class FlyNetMatcher:
    """FlyNet behind SiamNet's inference interface, so :class:`SiamFCBranch` runs Algorithm 1 unchanged.

    ``features`` of exemplar crops (``exemplar_sz``) or search crops (``instance_sz``) are their patch
    vectors; ``response`` concatenates the exemplar's vector with each search vector and runs FlyNet.
    """

    def __init__(self, net: FlyNet, response: str = "sigmoid") -> None:
        if response not in ("sigmoid", "logit"):
            raise ValueError(f"response must be 'sigmoid' or 'logit', got {response!r}")
        self.net = net
        self.activation = response

    def prepare_inference(self, precision: str = "fp32") -> FlyNetMatcher:
        """Eval mode without gradients; FlyNet always computes in float32 (``precision`` is accepted)."""
        self.net.eval()
        for p in self.net.parameters():
            p.requires_grad_(False)
        self.precision = precision
        return self

    @torch.inference_mode()
    def features(self, images: torch.Tensor) -> torch.Tensor:
        """``B x 3 x H x W`` RGB crops (0..255) -> ``B x patch_dim`` patch vectors."""
        arr = images.permute(0, 2, 3, 1).cpu().numpy()
        return torch.from_numpy(np.stack([patch_vector(a, self.net.config) for a in arr]))

    @torch.inference_mode()
    def response(self, z_features: torch.Tensor, x_features: torch.Tensor) -> torch.Tensor:
        """``B x 1 x 17 x 17`` responses of one exemplar vector against B search vectors."""
        z = z_features.reshape(1, -1).expand(x_features.shape[0], -1)
        logits = self.net(torch.cat([z, x_features], dim=1))
        return torch.sigmoid(logits) if self.activation == "sigmoid" else logits


class FlyNetTracker(Tracker):
    """The FlyNet baseline: FlyNet responses decoded by SiamFC's Algorithm 1 (:class:`SiamFCBranch`)."""

    def __init__(
        self, net: FlyNet, params: SiamFCParams | None = None, response: str = "sigmoid", name: str = "flynet"
    ) -> None:
        params = params or SiamFCParams()
        c = net.config
        if (params.exemplar_sz, params.instance_sz, params.response_sz) != (
            c.exemplar_sz,
            c.instance_sz,
            c.response_sz,
        ):
            params = params.with_(
                exemplar_sz=c.exemplar_sz, instance_sz=c.instance_sz, response_sz=c.response_sz
            )
        self.name = name
        self.net = net
        self.branch = SiamFCBranch(FlyNetMatcher(net, response), params)  # type: ignore[arg-type]
        self.diagnostics: list[Any] = []

    def init(self, image: np.ndarray, box: np.ndarray) -> None:
        image = as_rgb(image)
        self.branch.init(image, validate_box(box, image.shape, where="initial box"))

    def update(self, image: np.ndarray) -> np.ndarray:
        frame = self.branch.respond(as_rgb(image))
        i = int(np.argmax(frame.S_A))
        return self.branch.apply((i // frame.S_A.shape[1], i % frame.S_A.shape[1]), frame)


# --- checkpoints ------------------------------------------------------------------------------------


def flynet_sidecar_path(path: str | os.PathLike) -> Path:
    """``NAME.json`` beside ``NAME.pth``: the FlyNet config in JSON."""
    p = Path(path)
    return p.with_suffix(".json") if p.suffix == ".pth" else p.with_name(p.name + ".json")


def save_flynet(net: FlyNet, path: str | os.PathLike, extra: dict[str, Any] | None = None) -> Path:
    """Write ``path`` (config + full state dict, projection included) and its JSON config sidecar."""
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    state = {k: v.detach().cpu().clone() for k, v in net.state_dict().items()}
    obj = {"format": FLYNET_FORMAT, "config": net.config.to_dict(), "state_dict": state}
    atomic_torch_save(obj, p)
    side = {"format": FLYNET_FORMAT, "config": net.config.to_dict(), **(extra or {})}
    atomic_write_text(flynet_sidecar_path(p), json.dumps(side, indent=2, sort_keys=True) + "\n")
    return p


def load_flynet(path: str | os.PathLike) -> FlyNet:
    """A FlyNet from :func:`save_flynet`'s file; keys and shapes are checked strictly (errors name them)."""
    p = Path(path)
    obj = read_model_checkpoint(p, "FlyNet", FLYNET_FORMAT)
    config_data = obj.get("config")
    if config_data is None and flynet_sidecar_path(p).is_file():
        config_data = json.loads(flynet_sidecar_path(p).read_text()).get("config")
    try:
        config = FlyNetConfig.from_dict(dict(config_data or {}))
    except (TypeError, ValueError) as exc:
        raise CheckpointError(f"{p}: invalid FlyNet config: {exc}") from exc
    net = FlyNet(config)
    load_state_dict_strict(net, obj["state_dict"], str(p))
    return net


def build_flynet_tracker(
    weights: str | os.PathLike | None = None, response: str = "sigmoid", record: bool = False, **params: Any
) -> FlyNetTracker:
    """The registry's ``flynet`` factory: ``weights`` is a FlyNet checkpoint (``htnn train flynet``);
    other keywords are :class:`SiamFCParams` fields (``scale_step``, ``window_influence``, ...)."""
    del record  # FlyNet records no per-frame maps
    if weights is None:
        raise CheckpointError(
            "the flynet tracker needs weights=FILE.pth, a FlyNet checkpoint written by `htnn train flynet`"
        )
    names = {f.name for f in dataclasses.fields(SiamFCParams)}
    unknown = sorted(set(params) - names)
    if unknown:
        raise KeyError(
            f"unknown flynet parameter(s) {', '.join(unknown)}; known: response, {', '.join(sorted(names))}"
        )
    return FlyNetTracker(load_flynet(weights), SiamFCParams(**params), response=response)
