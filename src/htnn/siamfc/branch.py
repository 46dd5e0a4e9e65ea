"""SiamFC online inference (paper Algorithm 1): the SiamFC implementation of the ANN branch.

Per frame the branch crops three scaled search regions around the previous centre, computes their
response maps, upsamples them bicubically onto the N x N grid (N = 17 x response_up), applies the scale
penalty, selects the scale, and exposes the chosen scale's raw response R and the normalised S_A
(:func:`htnn.fusion.normalise_ann_response`). Decoding a grid cell into an image displacement and the
damped scale update are separate calls (the interface of :mod:`htnn.branch`), so a hybrid tracker can
decode from another map (S_C, S_H) on the same grid.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass, replace

import cv2
import numpy as np
import torch

from htnn.boxes import box_from_centre, centre_from_box
from htnn.fusion import hann_window, normalise_ann_response
from htnn.siamfc.crops import context_size, crop_and_resize
from htnn.siamfc.network import SiamNet, resolve_precision
from htnn.stages import NO_CLOCK
from htnn.validation import check_integer, check_number

__all__ = ["SiamFCParams", "AnnFrame", "SiamFCBranch"]


@dataclass(frozen=True)
class SiamFCParams:
    """SiamFC's standard inference constants (siamfc-pytorch's, which are the paper's).

    Attributes:
        exemplar_sz: template crop side (127).
        instance_sz: search crop side (255).
        context: context margin p = context * (w + h) around the target (0.5).
        scale_num: number of search scales (3).
        scale_step: eta, the scale step (1.0375); scales eta^{-1, 0, 1}.
        scale_penalty: pi_s on the off-centre scales (0.9745).
        scale_lr: zeta, damping of the size update (0.59).
        window_influence: Hann window weight in S_A (0.176).
        response_sz: SiamFC's response side (17).
        response_up: upsampling factor; 5 gives the 85-cell CANN grid, 16 SiamFC's classic 272 cells.
        total_stride: backbone stride (8).
        precision: ``"bf16"`` (channels-last bf16 autocast), ``"fp32"``, or ``"int8"``
            (post-training-quantised backbone, :mod:`htnn.siamfc.quantize`; fastest on CPUs without AMX).
            The default, ``"auto"``, is resolved on construction (so configs record what ran): bf16 where
            the CPU runs it natively (AVX-512 or AMX), else fp32
            (:func:`htnn.siamfc.network.resolve_precision`).
    """

    exemplar_sz: int = 127
    instance_sz: int = 255
    context: float = 0.5
    scale_num: int = 3
    scale_step: float = 1.0375
    scale_penalty: float = 0.9745
    scale_lr: float = 0.59
    window_influence: float = 0.176
    response_sz: int = 17
    response_up: int = 5
    total_stride: int = 8
    precision: str = "auto"

    def __post_init__(self) -> None:
        check_integer("SiamFC", "exemplar_sz", self.exemplar_sz, 15, 1023)
        check_integer("SiamFC", "instance_sz", self.instance_sz, self.exemplar_sz, 2047)
        check_number("SiamFC", "context", self.context, 0.0, 10.0)
        check_integer("SiamFC", "scale_num", self.scale_num, 1, 15)
        if self.scale_num % 2 == 0:
            raise ValueError(f"SiamFC parameter scale_num must be odd, got {self.scale_num}")
        check_number("SiamFC", "scale_step", self.scale_step, 1.0, 2.0)
        check_number("SiamFC", "scale_penalty", self.scale_penalty, 0.0, 1.0, low_open=True)
        check_number("SiamFC", "scale_lr", self.scale_lr, 0.0, 1.0)
        check_number("SiamFC", "window_influence", self.window_influence, 0.0, 1.0)
        check_integer("SiamFC", "response_sz", self.response_sz, 1, 255)
        check_integer("SiamFC", "response_up", self.response_up, 1, 32)
        check_integer("SiamFC", "total_stride", self.total_stride, 1, 64)
        if not isinstance(self.precision, str):
            raise ValueError(f"SiamFC parameter precision must be a name, got {self.precision!r}")
        object.__setattr__(self, "precision", resolve_precision(self.precision))

    @property
    def grid(self) -> int:
        """N: cells per side of the decoding grid (85 by default)."""
        return self.response_sz * self.response_up

    @property
    def cell_pixels(self) -> float:
        """Search-crop pixels per grid cell: total_stride / response_up (1.6 by default)."""
        return self.total_stride / self.response_up

    def with_(self, **changes: object) -> SiamFCParams:
        return replace(self, **changes)


@dataclass
class AnnFrame:
    """What the ANN branch computed for one frame (all maps N x N, float64)."""

    R: np.ndarray  # chosen scale's raw response (out_scale, out_bias and scale penalty applied), upsampled
    S_A: np.ndarray  # normalised response with the window, peak 1
    scale_id: int  # index of the chosen scale
    x_sz: float  # the chosen scale's search side in image pixels
    peak_scores: np.ndarray  # penalised peak per scale
    R_scales: np.ndarray | None = None  # every scale's penalised upsampled response (S x N x N)

    @property
    def score(self) -> np.ndarray:
        """The appearance score per cell (the comparison with the ANN's own track reads it): R itself."""
        return self.R


class SiamFCBranch:
    """The SiamFC state of one tracked object: template features, centre, size."""

    def __init__(self, net: SiamNet, params: SiamFCParams | None = None) -> None:
        self.clock = NO_CLOCK  # a htnn.stages.StageClock times the frame's stages
        self.params = params or SiamFCParams()
        self.net = net.prepare_inference(self.params.precision)
        p = self.params
        self.n = p.grid
        self.window = hann_window(self.n)
        half = (p.scale_num - 1) / 2
        self.scale_factors = p.scale_step ** np.linspace(-half, half, p.scale_num)
        self.penalties = np.where(np.arange(p.scale_num) == p.scale_num // 2, 1.0, p.scale_penalty)

    # --- state ------------------------------------------------------------------------------------
    def init(self, image: np.ndarray, box: np.ndarray) -> None:
        """Template from the first frame; ``box`` is [x, y, w, h] in 1-based pixel convention."""
        p = self.params
        self.center, self.target_sz = centre_from_box(box)
        self.z_sz = context_size(self.target_sz, p.context)
        self.x_sz = self.z_sz * p.instance_sz / p.exemplar_sz
        self.avg_color = tuple(float(v) for v in image.reshape(-1, image.shape[-1]).mean(axis=0))
        z = crop_and_resize(image, self.center, self.z_sz, p.exemplar_sz, self.avg_color)
        zt = torch.from_numpy(z).permute(2, 0, 1).unsqueeze(0)
        self.kernel = self.net.features(zt)

    def fork(self) -> SiamFCBranch:
        """A second branch on the same template and network, with a copy of this one's state."""
        twin = copy.copy(self)
        twin.center = self.center.copy()
        twin.target_sz = self.target_sz.copy()
        return twin

    def same_state(self, other: SiamFCBranch) -> bool:
        """Whether ``other`` crops exactly the regions this branch crops (same centre and sizes)."""
        return (
            np.array_equal(other.center, self.center)
            and np.array_equal(other.target_sz, self.target_sz)
            and other.x_sz == self.x_sz
        )

    @property
    def box(self) -> np.ndarray:
        """The current estimate as [x, y, w, h] (1-based)."""
        return box_from_centre(self.center, self.target_sz)

    def box_of(self, center: np.ndarray, target_sz: np.ndarray) -> np.ndarray:
        """[x, y, w, h] (1-based) of a 0-based (row, col) centre and an (h, w) size."""
        return box_from_centre(center, target_sz)

    # --- one frame --------------------------------------------------------------------------------
    def respond(self, image: np.ndarray) -> AnnFrame:
        """Responses for the three scales around the current centre; selects the scale (Eq. scale_select)."""
        p = self.params
        with self.clock("crops"):
            crops = np.stack(
                [
                    crop_and_resize(image, self.center, self.x_sz * f, p.instance_sz, self.avg_color)
                    for f in self.scale_factors
                ]
            )
        with self.clock("network"):
            xt = torch.from_numpy(crops).permute(0, 3, 1, 2)
            feats = self.net.features(xt)
            raw = self.net.response(self.kernel, feats)[:, 0].numpy().astype(np.float64)  # S x 17 x 17
        with self.clock("maps"):
            return self._maps(raw)

    def _maps(self, raw: np.ndarray) -> AnnFrame:
        """The raw responses (S x 17 x 17) upsampled onto the grid, the scale chosen, S_A."""
        p = self.params
        ups = np.stack([cv2.resize(r, (self.n, self.n), interpolation=cv2.INTER_CUBIC) for r in raw])
        ups *= self.penalties[:, None, None]
        peak_scores = ups.reshape(ups.shape[0], -1).max(axis=1)
        scale_id = int(np.argmax(peak_scores))
        R = ups[scale_id]
        S_A = normalise_ann_response(R, self.window, p.window_influence)
        return AnnFrame(
            R=R,
            S_A=S_A,
            scale_id=scale_id,
            x_sz=self.x_sz * self.scale_factors[scale_id],
            peak_scores=peak_scores,
            R_scales=ups,
        )

    def cell_to_displacement(self, loc: np.ndarray | tuple[float, float], frame: AnnFrame) -> np.ndarray:
        """Image displacement (dy, dx) of grid cell ``loc`` from the grid centre (MapToImage)."""
        disp_cells = np.asarray(loc, dtype=np.float64) - (self.n - 1) / 2.0
        return disp_cells * self.cell_size(frame)

    def cell_size(self, frame: AnnFrame) -> float:
        """Image pixels per grid cell at the chosen scale: cell_pixels x the search side / instance_sz."""
        return self.params.cell_pixels * frame.x_sz / self.params.instance_sz

    def footprint(self, frame: AnnFrame) -> float:
        """Image-pixel side of the N x N response footprint at the chosen scale."""
        return self.n * self.cell_size(frame)

    def apply(self, loc: np.ndarray | tuple[float, float], frame: AnnFrame) -> np.ndarray:
        """Move the centre to grid cell ``loc`` (Eq. center_update), damp the size (Eq. scale_update)."""
        self.center = self.center + self.cell_to_displacement(loc, frame)
        scale = (1 - self.params.scale_lr) + self.params.scale_lr * self.scale_factors[frame.scale_id]
        self.target_sz = self.target_sz * scale
        self.z_sz *= scale
        self.x_sz *= scale
        if not np.isfinite(self.center).all() or not math.isfinite(self.x_sz):
            raise FloatingPointError("SiamFC state became non-finite")
        return self.box
