"""The HTNN tracker family: the paper's Algorithm 1 with one switch for the CANN's drive and one for the
map the estimate is decoded from.

| tracker          | CANN drive (``drive``)                  | decoded from (``decode``) |
|------------------|-----------------------------------------|---------------------------|
| ``siamfc``       | none                                    | S_A (``"ann"``)           |
| ``cann_m``       | nu_M M (``"motion"``)                   | S_C (``"cann"``)          |
| ``cann_dh``      | S_A (``"ann"``)                         | S_C                       |
| ``htnn_rep_only``| I_ext, Eq. representation_fusion (``"fused"``) | S_C                |
| ``htnn_est_only``| S_A                                     | S_H (``"fused"``)         |
| ``htnn``         | I_ext                                   | S_H                       |

Every variant shares the ANN branch's search-region handling and size rule, so comparisons differ only
in fusion. The branch is SiamFC (the paper's) or NanoTrack (the ``_nano`` variants); the CANN's grid is
the branch's response map upsampled (``HybridConfig.ann.grid``). ``htnn_adaptive`` (:mod:`htnn.adaptive`) is
a subclass that overrides the extension points of :meth:`HybridTracker.update`.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
import torch

from htnn.branch import AnnBranch, BranchFrame, argmax2d
from htnn.cann import CANN, CANNParams
from htnn.fusion import (
    FusionParams,
    estimation_fusion,
    motion_crop,
    motion_cue,
    normalise_cann_state,
    representation_fusion,
)
from htnn.images import as_rgb, to_gray
from htnn.siamfc.branch import SiamFCParams
from htnn.stages import NO_CLOCK, StageClock
from htnn.trackers.base import Tracker, validate_box
from htnn.validation import check_integer

if TYPE_CHECKING:
    from htnn.adaptive.params import AdaptiveParams
    from htnn.nanotrack.params import NanoTrackParams

__all__ = ["DRIVES", "DECODES", "HybridConfig", "HybridTracker", "FrameState", "FrameDiagnostics"]

DRIVES = ("none", "motion", "ann", "fused")
DECODES = ("ann", "cann", "fused")


@dataclass(frozen=True)
class HybridConfig:
    """A tracker of the family: the two switches plus every parameter, each with one source of truth.

    Attributes:
        drive: what drives the CANN: ``none``, ``motion`` (nu_M M), ``ann`` (S_A), ``fused`` (I_ext).
        decode: which map is decoded by argmax: ``ann`` (S_A), ``cann`` (S_C), ``fused`` (S_H).
        ann: the ANN branch's constants: SiamFC's (:class:`~htnn.siamfc.branch.SiamFCParams`) or NanoTrack's
            (:class:`~htnn.nanotrack.params.NanoTrackParams`).
        cann: CANN dynamics (tau_c, A, k, a, L, ...); ``cann.n`` always follows the ANN branch's grid.
        fusion: fusion weights (nu_A, nu_M, nu_AM, lambda) and motion-cue smoothing.
        seed: seed of torch's random state at ``init`` (the pipeline itself is deterministic).
        adaptive: the settings of ``htnn_adaptive`` (:class:`htnn.adaptive.AdaptiveParams`); None for the
            paper's fixed-parameter trackers.
    """

    drive: str = "fused"
    decode: str = "fused"
    ann: SiamFCParams | NanoTrackParams = field(default_factory=SiamFCParams)
    cann: CANNParams = field(default_factory=CANNParams)
    fusion: FusionParams = field(default_factory=FusionParams)
    seed: int = 0
    adaptive: AdaptiveParams | None = None

    def __post_init__(self) -> None:
        if self.drive not in DRIVES:
            raise ValueError(f"drive must be one of {DRIVES}, got {self.drive!r}")
        if self.decode not in DECODES:
            raise ValueError(f"decode must be one of {DECODES}, got {self.decode!r}")
        if self.decode != "ann" and self.drive == "none":
            raise ValueError("decoding from the CANN needs a drive")
        check_integer("", "seed", self.seed, 0, 2**63 - 1)
        if self.cann.n != self.ann.grid:
            object.__setattr__(self, "cann", dataclasses.replace(self.cann, n=self.ann.grid))

    @property
    def uses_cann(self) -> bool:
        return self.drive != "none"

    @property
    def uses_motion(self) -> bool:
        return self.drive in ("motion", "fused")

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


@dataclass
class FrameState:
    """Everything one frame of Algorithm 1 computes (maps N x N; positions are grid cells (row, col))."""

    ann: BranchFrame
    pos_ann: tuple[int, int]
    M: np.ndarray | None = None  # the motion cue
    I_ext: np.ndarray | None = None  # the CANN's drive
    steps: int | None = None  # the CANN's steps this frame (None: the paper's L)
    U: np.ndarray | None = None  # the CANN's state after the frame's steps
    S_C: np.ndarray | None = None
    pos_cann: tuple[int, int] | None = None
    lam: float | None = None  # estimation-fusion weight (decode "fused" only)
    S_H: np.ndarray | None = None
    loc: tuple[int, int] | None = None  # the decoded cell


@dataclass
class FrameDiagnostics:
    """One frame's maps and decoded positions as recorded with ``record=True`` (float32 maps)."""

    frame: int
    S_A: np.ndarray
    M: np.ndarray | None
    I_ext: np.ndarray | None
    U: np.ndarray | None
    S_C: np.ndarray | None
    S_H: np.ndarray | None
    pos_ann: tuple[int, int]
    pos_cann: tuple[int, int] | None
    pos_final: tuple[int, int]
    box: np.ndarray
    lam: float | None = None
    score_ann: float | None = None  # the raw response R at the ANN's peak


def _f32(a: np.ndarray | None) -> np.ndarray | None:
    return None if a is None else np.asarray(a, dtype=np.float32)


class HybridTracker(Tracker):
    """The ANN branch + CANN with representation- and estimation-fusion, switched per variant.

    :meth:`update` is the paper's Algorithm 1; the methods it calls (``_observe_ann``,
    ``_previous_centre``, ``_drive``, ``_cann_step``, ``_fusion_weight``, ``_decode``, ``_move``) are the
    extension points a subclass overrides, and ``frame_type`` the per-frame record it fills.
    """

    frame_type: type[FrameState] = FrameState

    def __init__(
        self, branch: AnnBranch, config: HybridConfig | None = None, name: str = "htnn", record: bool = False
    ) -> None:
        self.config = config or HybridConfig()
        self.name = name
        self.record = record
        self.branch = branch
        self.cann = CANN(self.config.cann, dtype=torch.float32) if self.config.uses_cann else None
        self.diagnostics: list[FrameDiagnostics] = []
        self.clock = NO_CLOCK

    def attach_clock(self, clock: StageClock) -> None:
        """Time this tracker's stages (and its ANN branch's) on ``clock`` from now on."""
        self.clock = clock
        self.branch.clock = clock

    def init(self, image: np.ndarray, box: np.ndarray) -> None:
        image = as_rgb(image)
        box = validate_box(box, image.shape, where="initial box")
        torch.manual_seed(self.config.seed)
        self.branch.init(image, box)
        self.frame_index = 0
        self.frame_shape = image.shape[:2]
        self.prev_gray = to_gray(image) if self.config.uses_motion else None
        self.U = self.cann.bump(1).numpy() if self.cann is not None else None
        self.diagnostics = []

    def update(self, image: np.ndarray) -> np.ndarray:
        """Algorithm 1 for one frame: ANN branch, motion cue, representation-fusion, the CANN's L steps,
        estimation-fusion and decoding, then recentring and the scale update."""
        image = as_rgb(image)
        self.frame_index += 1
        if image.shape[:2] != self.frame_shape:
            h, w = self.frame_shape
            raise ValueError(
                f"frame {self.frame_index} is {image.shape[1]}x{image.shape[0]}, the first frame was "
                f"{w}x{h}: a sequence's frames must keep one size"
            )
        ann = self.branch.respond(image)
        f = self.frame_type(ann=ann, pos_ann=argmax2d(ann.S_A))
        self._observe_ann(image, f)
        if self.cann is not None:
            if self.config.uses_motion:
                with self.clock("motion"):
                    f.M = self._motion_cue(image, f)
            with self.clock("cann"):
                f.I_ext = self._drive(f)
                self._cann_step(f)
        with self.clock("fusion"):
            f.loc = self._decode(f)
        with self.clock("move"):
            box = self._move(f)
        if self.record:
            self.diagnostics.append(self._diagnose(f, box))
        return box

    # --- extension points -----------------------------------------------------------------------------
    def _observe_ann(self, image: np.ndarray, f: FrameState) -> None:
        """Called with the ANN's response before any fusion (nothing to do in the paper's trackers)."""

    def _previous_centre(
        self, gray: np.ndarray, centre: tuple[float, float], f: FrameState
    ) -> tuple[float, float]:
        """Where the previous frame is cropped for the frame difference: the same region."""
        return centre

    def _motion_cue(self, image: np.ndarray, f: FrameState) -> np.ndarray:
        """M: the smoothed frame difference over the response's footprint (Eq. motion_cue)."""
        gray = to_gray(image)
        side = self.branch.footprint(f.ann)
        centre = tuple(self.branch.center)
        prev_crop = motion_crop(self.prev_gray, self._previous_centre(gray, centre, f), side, self.branch.n)
        curr_crop = motion_crop(gray, centre, side, self.branch.n)
        self.prev_gray = gray
        return motion_cue(prev_crop, curr_crop, self.config.fusion, self.branch.n)

    def _drive(self, f: FrameState) -> np.ndarray:
        """I_ext: representation-fusion (Eq. representation_fusion), the motion cue alone, or S_A."""
        if self.config.drive == "fused":
            return representation_fusion(f.ann.R, f.M, self.config.fusion)
        if self.config.drive == "motion":
            return self.config.fusion.nu_M * f.M
        return f.ann.S_A

    def _cann_step(self, f: FrameState) -> None:
        """The CANN integrates the frame: L Euler steps with the drive held fixed; S_C and its peak."""
        drive = np.asarray(f.I_ext, dtype=np.float32)[None]
        self.U = self.cann.run(self.U, drive, f.steps)
        f.U = self.U[0].astype(np.float64)
        f.S_C = normalise_cann_state(f.U)
        f.pos_cann = argmax2d(f.S_C)

    def _fusion_weight(self, f: FrameState) -> float:
        """lambda of estimation-fusion: the paper's fixed weight."""
        return self.config.fusion.lam

    def _decode(self, f: FrameState) -> tuple[int, int]:
        """The cell decoded by argmax from S_A, S_C or S_H = lambda S_A + (1 - lambda) S_C."""
        if self.config.decode == "ann":
            return f.pos_ann
        if self.config.decode == "cann":
            return f.pos_cann
        f.lam = self._fusion_weight(f)
        f.S_H = estimation_fusion(f.ann.S_A, f.S_C, f.lam)
        return argmax2d(f.S_H)

    def _move(self, f: FrameState) -> np.ndarray:
        """Move the target to the decoded cell, damp its size, and carry the CANN to the new grid."""
        box = self.branch.apply(f.loc, f.ann)
        if self.cann is not None:
            centre = self.branch.n // 2
            self.U = self.cann.carry(self.U, np.array([[f.loc[0] - centre, f.loc[1] - centre]]))
        return box

    def _diagnose(self, f: FrameState, box: np.ndarray) -> FrameDiagnostics:
        return FrameDiagnostics(
            frame=self.frame_index,
            S_A=_f32(f.ann.S_A),
            M=_f32(f.M),
            I_ext=_f32(f.I_ext),
            U=_f32(f.U),
            S_C=_f32(f.S_C),
            S_H=_f32(f.S_H),
            pos_ann=f.pos_ann,
            pos_cann=f.pos_cann,
            pos_final=tuple(f.loc),
            box=box.copy(),
            lam=f.lam,
            score_ann=float(f.ann.R[f.pos_ann]),
        )
