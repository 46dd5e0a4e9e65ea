"""``htnn_adaptive``: the HTNN pipeline with adaptive fusion at its extension points.

Per frame, in the order :meth:`HybridTracker.update` calls them: ANN^SiamFC's own track moves on
(:mod:`~htnn.adaptive.comparison`); the motion cue is taken with the camera's translation removed
(:mod:`~htnn.adaptive.camera`); the CANN's state is carried with the predicted displacement
(:mod:`~htnn.adaptive.transport`) and runs as many steps as its lag needs (:mod:`~htnn.adaptive.steps`);
lambda is the MSE-optimal weight estimated online (:mod:`~htnn.adaptive.weight`); a remote ANN peak
beyond the CANN's reach that clearly out-scores the fused location is taken
(:mod:`~htnn.adaptive.redetection`); where the fused track and ANN^SiamFC's part, a sequential test
decides which one the tracker follows and which box it reports.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from htnn.adaptive.camera import global_shift
from htnn.adaptive.comparison import ComparisonStep, TrackComparison
from htnn.adaptive.params import AdaptiveParams
from htnn.adaptive.redetection import accept_remote_peak, bump_reach_sq
from htnn.adaptive.steps import AdaptiveSteps
from htnn.adaptive.transport import VelocityEstimate, transport_state
from htnn.adaptive.weight import AdaptiveLambda, peak_width_sq
from htnn.branch import AnnBranch, argmax2d
from htnn.trackers.hybrid import FrameDiagnostics, FrameState, HybridConfig, HybridTracker

__all__ = ["AdaptiveTracker", "AdaptiveFrame", "AdaptiveDiagnostics"]


@dataclass
class AdaptiveDiagnostics(FrameDiagnostics):
    """The hybrid's diagnostics plus what adaptive fusion decided on the frame."""

    camera_shift: tuple[float, float] | None = None  # (dy, dx) pixels, None without alignment
    steps: int | None = None  # the CANN's steps (None: the paper's L)
    confidence: float | None = None  # v / v_bar of the ANN map
    parted: bool = False  # the fused track and ANN^SiamFC's are farther apart than the bump's reach
    evidence: float | None = None  # the live test's evidence of H_S against H_F
    switched: bool = False  # handed to ANN^SiamFC's track on this frame
    reported_shadow: bool = False  # the box reported is ANN^SiamFC's
    score_shadow: float | None = None  # r_S, ANN^SiamFC's peak score (raw)
    score_fused: float | None = None  # r_F, the best within the bump's reach of the fused choice
    score_reference: float | None = None  # the first frame's ANN peak, the scores' reference


@dataclass
class AdaptiveFrame(FrameState):
    """One frame of :class:`AdaptiveTracker`: the hybrid's fields plus the adaptive decisions."""

    w_ann_sq: float = 0.0  # the ANN map's squared curvature width
    camera: tuple[float, float] | None = None  # (dy, dx) pixels, None without alignment
    score_shadow: float | None = None  # r_S, ANN^SiamFC's own track's peak score
    comparison: ComparisonStep | None = None
    reported_shadow: bool = False


class AdaptiveTracker(HybridTracker):
    """HTNN with adaptive fusion (module docstring); ``config.adaptive`` holds its settings."""

    frame_type = AdaptiveFrame

    def __init__(
        self, branch: AnnBranch, config: HybridConfig, name: str = "htnn_adaptive", record: bool = False
    ) -> None:
        if config.adaptive is None:
            config = dataclasses.replace(config, adaptive=AdaptiveParams())
        super().__init__(branch, config, name, record)
        self.params: AdaptiveParams = config.adaptive
        self.reach_sq = bump_reach_sq(config.cann.a, self.branch.n)

    def init(self, image: np.ndarray, box: np.ndarray) -> None:
        super().init(image, box)
        p = self.params
        self.velocity = VelocityEstimate(p.velocity_memory)
        self.comparison = TrackComparison(self.branch, p, self.reach_sq) if p.arbitrate else None
        self.weight = AdaptiveLambda(p, self.config.fusion.lam) if p.adapt_lambda else None
        self.steps = (
            AdaptiveSteps(p, self.config.cann.steps, self.reach_sq)
            if p.adapt_steps and self.cann is not None
            else None
        )

    def _observe_ann(self, image: np.ndarray, f: AdaptiveFrame) -> None:
        f.w_ann_sq = peak_width_sq(f.ann.S_A)
        if self.comparison is not None:
            f.score_shadow = self.comparison.follow(image, f.ann, self.branch)

    def _previous_centre(
        self, gray: np.ndarray, centre: tuple[float, float], f: AdaptiveFrame
    ) -> tuple[float, float]:
        """The previous frame is cropped where the camera's shift puts this frame's region."""
        if not self.params.align_motion:
            return centre
        h, w = 2.0 * self.branch.target_sz
        shift, _ = global_shift(self.prev_gray, gray, self.params, exclude=(*centre, h, w))
        f.camera = (float(shift[0]), float(shift[1]))
        return (centre[0] - shift[0], centre[1] - shift[1])

    def _cann_step(self, f: AdaptiveFrame) -> None:
        p = self.params
        if p.camera_transport or p.velocity_transport:
            move = np.zeros(2)
            if f.camera is not None and p.camera_transport:
                move += f.camera
            if p.velocity_transport:
                move += self.velocity.value
            self.U = transport_state(self.U, move, self.branch.cell_size(f.ann))
        if self.steps is None:
            super()._cann_step(f)
            return
        lag_before = np.subtract(f.pos_ann, argmax2d(self.U[0]))
        f.steps = self.steps.steps(lag_before)
        super()._cann_step(f)
        self.steps.observe(lag_before, np.subtract(f.pos_ann, f.pos_cann), f.steps)

    def _fusion_weight(self, f: AdaptiveFrame) -> float:
        if self.weight is None:
            return self.config.fusion.lam
        c = self.branch.n // 2
        self.weight.observe(
            np.subtract(f.pos_ann, c),
            np.subtract(f.pos_cann, c),
            self.branch.center + self.branch.cell_to_displacement(f.pos_ann, f.ann),
            self.branch.cell_size(f.ann),
        )
        return self.weight.weight(f.ann.S_A, f.S_C, f.w_ann_sq)

    def _decode(self, f: AdaptiveFrame) -> tuple[int, int]:
        loc = super()._decode(f)
        if f.S_H is not None and self.params.redetect:
            reach = f.w_ann_sq + self.reach_sq  # sqrt(w_A^2 + 2 a^2) cells
            if accept_remote_peak(f.ann.R, f.pos_ann, loc, reach, self.params.jump_ratio):
                loc = f.pos_ann
        return loc

    def _move(self, f: AdaptiveFrame) -> np.ndarray:
        step = None
        if self.comparison is not None and f.S_H is not None:
            step = self.comparison.test(self.branch, f.loc, f.ann, f.pos_ann, f.score_shadow)
            f.comparison = step
        if step is not None and step.switched:
            self.branch = self.comparison.hand_over()
            self.velocity.reset()
            if self.cann is not None:
                self.U = self.cann.bump(1).numpy()
            box = self.branch.box
            centre = self.branch.n // 2
            f.loc, f.S_C, f.S_H = (centre, centre), None, None
        else:
            before = self.branch.center.copy()
            box = super()._move(f)
            if self.params.velocity_transport:
                self.velocity.observe(self.branch.center - before, f.camera)
        if step is not None:
            box, f.reported_shadow = self.comparison.report(box, self.branch, step)
        return box

    def _diagnose(self, f: AdaptiveFrame, box: np.ndarray) -> AdaptiveDiagnostics:
        base = super()._diagnose(f, box)
        step = f.comparison or ComparisonStep(score_shadow=f.score_shadow)
        confidence = None
        if self.weight is not None and self.params.confidence:
            confidence = self.weight.last.get("v_ratio")
        return AdaptiveDiagnostics(
            **vars(base),
            **vars(step),  # the comparison's fields under their own names
            camera_shift=f.camera,
            steps=f.steps,
            confidence=confidence,
            reported_shadow=f.reported_shadow,
            score_reference=self.comparison.reference if self.comparison else None,
        )
