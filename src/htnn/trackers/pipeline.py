"""One tracking pipeline for the whole HTNN family, one switch per variant (SPEC section 8).

| tracker         | CANN drive (``drive``)            | decoded from (``decode``) |
|-----------------|-----------------------------------|---------------------------|
| ``siamfc``      | none                              | S_A   (``"ann"``)         |
| ``cann_m``      | nu_M M          (``"motion"``)    | S_C   (``"cann"``)        |
| ``cann_dh``     | S_A             (``"ann"``)       | S_C                       |
| ``htnn_rep_only``| I_ext of Eq. representation_fusion (``"fused"``) | S_C        |
| ``htnn_est_only``| S_A                              | S_H   (``"fused"``)       |
| ``htnn``        | I_ext                             | S_H                       |
| ``htnn_adaptive``| I_ext, camera motion removed     | S_H, lambda per frame (:mod:`htnn.adaptive`) |

``htnn_adaptive`` also runs the ANN's own track as a shadow wherever the two part, and a sequential test
decides which one the tracker follows (rule 8 of :mod:`htnn.adaptive`).

Every variant shares the SiamFC branch's search-region handling and damped scale rule, so comparisons
differ only in fusion.
"""

from __future__ import annotations

import collections
import dataclasses
import functools
from dataclasses import dataclass, field
from typing import Any

import cv2
import numpy as np
import torch

from htnn.adaptive import (
    AGREED_CENTRE_REPORTS,
    MINIMAX_REPORTS,
    SCORE_LLR,
    SCORE_LLR_AGREED,
    AdaptiveLambda,
    AdaptiveParams,
    AdaptiveSteps,
    TrackArbiter,
    accept_remote_peak,
    agreed_reference,
    global_affine,
    global_shift,
    match_illumination,
    motion_reliability,
    peak_width_sq,
    scale_at,
)
from htnn.cann import CANN, CANNParams, shift_state
from htnn.fusion import (
    FusionParams,
    estimation_fusion,
    motion_crop,
    motion_cue,
    normalise_cann_state,
    representation_fusion,
    smooth_motion,
)
from htnn.images import as_rgb
from htnn.siamfc.network import SiamNet
from htnn.siamfc.tracker import AnnFrame, SiamFCBranch, SiamFCParams, box_from_centre
from htnn.trackers.base import Tracker, validate_box

__all__ = ["DRIVES", "DECODES", "HybridConfig", "HybridTracker", "FrameDiagnostics", "to_gray"]

DRIVES = ("none", "motion", "ann", "fused")
DECODES = ("ann", "cann", "fused")


@dataclass(frozen=True)
class HybridConfig:
    """A tracker of the family: the two switches plus every parameter, each with one source of truth.

    Attributes:
        drive: what drives the CANN: ``none``, ``motion`` (nu_M M), ``ann`` (S_A), ``fused`` (I_ext).
        decode: which map is decoded by argmax: ``ann`` (S_A), ``cann`` (S_C), ``fused`` (S_H).
        siamfc: SiamFC inference constants.
        cann: CANN dynamics (tau_c, A, k, a, L, ...); ``cann.n`` always follows the SiamFC grid.
        fusion: fusion weights (nu_A, nu_M, nu_AM, lambda) and motion-cue smoothing.
        seed: seed of the random state (the pipeline is deterministic; recorded with every result).
        adaptive: adaptive fusion (``htnn_adaptive``); None keeps the paper's fixed parameters.
    """

    drive: str = "fused"
    decode: str = "fused"
    siamfc: SiamFCParams = field(default_factory=SiamFCParams)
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
        if self.cann.n != self.siamfc.grid:
            object.__setattr__(self, "cann", dataclasses.replace(self.cann, n=self.siamfc.grid))

    @property
    def uses_cann(self) -> bool:
        return self.drive != "none"

    @property
    def uses_motion(self) -> bool:
        return self.drive in ("motion", "fused")

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


@dataclass
class FrameDiagnostics:
    """Per-frame maps and decoded positions (N x N float32 maps; positions are grid cells (row, col))."""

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
    scale_id: int
    box: np.ndarray
    lam: float | None = None
    camera_shift: tuple[float, float] | None = None
    score_ann: float | None = None
    score_final: float | None = None
    evidence: float | None = None  # rule 8: the running test statistic while a shadow track lives
    switched: bool = False  # rule 8: the tracker was handed to the shadow track on this frame
    reported_shadow: bool = False  # rule 10: the box reported is ANN^SiamFC's, not the fused track's
    motion_weight: float | None = None  # rule 11: the factor on nu_M and nu_AM in this frame's drive
    steps: int | None = None  # rule 12: the CANN steps this frame ran (None: the paper's L)
    confidence: float | None = None  # rule 13: the ANN map's w^2 / PSR^2 against its running mean
    score_shadow: float | None = None  # rule 8: r_S, ANN^SiamFC's track's peak score (raw)
    score_fused: float | None = None  # rule 8: r_F, the best within the bump's reach of the fused choice
    score_reference: float | None = None  # rule 8: the reference the test divides both scores by


def to_gray(image: np.ndarray) -> np.ndarray:
    """Luminance 0.299 R + 0.587 G + 0.114 B of an RGB uint8 frame, as uint8 (OpenCV's RGB2GRAY)."""
    if image.ndim == 2:
        return image
    return cv2.cvtColor(np.ascontiguousarray(image[..., :3]), cv2.COLOR_RGB2GRAY)


def _argmax2d(S: np.ndarray) -> tuple[int, int]:
    i = int(np.argmax(S))
    return i // S.shape[1], i % S.shape[1]


class HybridTracker(Tracker):
    """SiamFC + CANN with representation- and estimation-fusion, switched per variant."""

    def __init__(
        self, net: SiamNet, config: HybridConfig | None = None, name: str = "htnn", record: bool = False
    ) -> None:
        self.config = config or HybridConfig()
        self.name = name
        self.record = record
        self.branch = SiamFCBranch(net, self.config.siamfc)
        self.cann = CANN(self.config.cann, dtype=torch.float32) if self.config.uses_cann else None
        self.diagnostics: list[FrameDiagnostics] = []
        self._ones: np.ndarray | None = None  # frame-sized ones: the in-image mask of the motion crops

    # ------------------------------------------------------------------------------------------------
    def init(self, image: np.ndarray, box: np.ndarray) -> None:
        image = as_rgb(image)
        box = validate_box(box, image.shape, where="initial box")
        torch.manual_seed(self.config.seed)
        self.branch.init(image, box)
        self.frame_index = 0
        self.prev_gray = to_gray(image) if self.config.uses_motion else None
        self.U = self.cann.bump(1).numpy() if self.cann is not None else None
        self.diagnostics = []
        self._velocity = np.zeros(2)  # rule 7: the target's own image velocity (pixels per frame)
        self._shadow: SiamFCBranch | None = None  # rule 8: the ANN's own track while it is tested
        self._arbiter: TrackArbiter | None = None
        self._score_ref: float | None = None  # rule 8: the first frame's ANN peak score
        adaptive = self.config.adaptive
        self._parted_tested = False  # rule 8, "always": this parting of the two tracks has had its test
        self._parted_verdict = False  # ... and it ended at Wald's lower boundary (H_S rejected; rule 10)
        self._parting_evidence: float | None = None  # rule 10: the last evidence of this parting's test
        # rule 8, score_reference="agreed": the fused track's scores on its last frames agreed with the shadow
        self._agreed: collections.deque[float] = collections.deque(
            maxlen=adaptive.reference_frames if adaptive is not None else 1
        )
        if adaptive is not None and adaptive.arbitrate and adaptive.shadow == "always":
            self._shadow = self.branch.fork()  # ANN^SiamFC itself, run beside the fused track
        self.adaptive_lambda = (
            AdaptiveLambda(adaptive, self.config.fusion.lam) if adaptive and adaptive.adapt_lambda else None
        )
        self.adaptive_steps = (
            AdaptiveSteps(adaptive, self.config.cann.steps, self._bump_reach_sq())
            if adaptive is not None and adaptive.adapt_steps and self.cann is not None
            else None
        )

    def update(self, image: np.ndarray) -> np.ndarray:
        image = as_rgb(image)
        cfg = self.config
        self.frame_index += 1
        ann = self.branch.respond(image)
        n = self.branch.n
        pos_ann = _argmax2d(ann.S_A)
        shadow_score = None
        if self._shadow is not None:  # rule 8: the shadow track is ANN^SiamFC from where it started
            twin = self._shadow
            same = (
                np.array_equal(twin.center, self.branch.center)
                and np.array_equal(twin.target_sz, self.branch.target_sz)
                and twin.x_sz == self.branch.x_sz
            )
            s_ann = ann if same else twin.respond(image)  # the same state crops the same regions
            s_loc = _argmax2d(s_ann.S_A)
            self._shadow.apply(s_loc, s_ann)
            shadow_score = float(s_ann.R[s_loc])
            if cfg.adaptive.retest_on_jump and self._parted_tested:
                # a jump beyond the bump's reach puts the shadow on another object: a new parting
                jump = np.subtract(s_loc, (self._shadow.n - 1) / 2.0)  # cells of the shadow's own grid
                self._parted_tested = float(jump @ jump) <= self._bump_reach_sq()
                self._parted_verdict = self._parted_verdict and self._parted_tested

        M = I_ext = U_np = S_C = S_H = motion_w = steps = v_ratio = None
        w_ann_sq = peak_width_sq(ann.S_A) if cfg.adaptive is not None else None
        pos_cann = correction = None
        lam = cfg.fusion.lam
        camera = None
        if self.cann is not None:
            if cfg.uses_motion:
                gray = to_gray(image)
                side = self.branch.footprint(ann)
                centre = tuple(self.branch.center)
                prev_centre = centre
                warp = in_image = None
                if cfg.adaptive is not None and cfg.adaptive.align_motion:
                    h, w = 2.0 * self.branch.target_sz
                    if cfg.adaptive.align_model == "affine":
                        warp, _ = global_affine(self.prev_gray, gray, cfg.adaptive, exclude=(*centre, h, w))
                        moved = warp[:, :2] @ np.array([centre[1], centre[0]]) + warp[:, 2]
                        camera = (float(centre[0] - moved[1]), float(centre[1] - moved[0]))
                    else:
                        shift, _ = global_shift(self.prev_gray, gray, cfg.adaptive, exclude=(*centre, h, w))
                        camera = (float(shift[0]), float(shift[1]))
                        prev_centre = (centre[0] - shift[0], centre[1] - shift[1])
                prev_crop = motion_crop(self.prev_gray, prev_centre, side, n, warp)
                curr_crop = motion_crop(gray, centre, side, n)
                if cfg.adaptive is not None and (cfg.adaptive.photometric or cfg.adaptive.motion_weight):
                    in_image = self._in_image(prev_centre, centre, side, warp)
                if cfg.adaptive is not None and cfg.adaptive.photometric:
                    prev_crop = self._match_illumination(prev_crop, curr_crop, in_image, side)
                M = motion_cue(prev_crop, curr_crop, cfg.fusion, n)
                self.prev_gray = gray
            if cfg.drive == "fused":
                fusion = cfg.fusion
                if cfg.adaptive is not None and cfg.adaptive.motion_weight and M is not None:
                    motion_w = self._motion_weight(M, ann, camera, in_image)
                    fusion = dataclasses.replace(
                        fusion, nu_M=motion_w * fusion.nu_M, nu_AM=motion_w * fusion.nu_AM
                    )
                I_ext = representation_fusion(ann.R, M, fusion)
            elif cfg.drive == "motion":
                I_ext = cfg.fusion.nu_M * M
            else:  # "ann": the paper's basic aligned formulation, I_ext = S_A
                I_ext = ann.S_A
            if cfg.adaptive is not None and (
                cfg.adaptive.camera_transport or cfg.adaptive.velocity_transport
            ):
                # rule 7: the state moves with the predicted displacement before it integrates this frame
                move = np.zeros(2)
                if camera is not None and cfg.adaptive.camera_transport:
                    move += camera
                if cfg.adaptive.velocity_transport:
                    move += self._velocity
                cell = self.branch.cell_size(ann)
                di, dj = (int(round(v / cell)) for v in move)
                if di or dj:
                    self.U = shift_state(torch.from_numpy(self.U), di, dj).numpy()
            drive = np.asarray(I_ext, dtype=np.float32)[None]
            if self.adaptive_steps is not None:  # rule 12: the displacement the bump has to absorb
                lag_before = np.subtract(pos_ann, _argmax2d(self.U[0]))
                noise = None
                if cfg.adaptive.lag_target == "mse" and self.adaptive_lambda is not None:
                    v_ratio = self.adaptive_lambda.observe_confidence(ann.S_A, w_ann_sq)
                    noise = self.adaptive_lambda.frame_fluctuation(v_ratio)
                steps = self.adaptive_steps.steps(lag_before, noise)
            self.U = self.cann.run(self.U, drive, steps)
            U_np = self.U[0].astype(np.float64)
            S_C = normalise_cann_state(U_np)
            pos_cann = _argmax2d(S_C)
            if self.adaptive_steps is not None:
                self.adaptive_steps.observe(lag_before, np.subtract(pos_ann, pos_cann), steps)

        if cfg.decode == "ann":
            loc = pos_ann
        elif cfg.decode == "cann":
            loc = pos_cann
        else:
            if self.adaptive_lambda is not None:
                c = n // 2
                self.adaptive_lambda.observe(
                    np.subtract(pos_ann, c),
                    np.subtract(pos_cann, c),
                    self.branch.center + self.branch.cell_to_displacement(pos_ann, ann),
                    self.branch.cell_size(ann),
                )
                lam = self.adaptive_lambda.weight(ann.S_A, S_C, w_ann_sq, v_ratio)
            S_H = estimation_fusion(ann.S_A, S_C, lam)
            loc = _argmax2d(S_H)
            if cfg.adaptive is not None:
                reach_sq = w_ann_sq + self._bump_reach_sq()  # sqrt(w_A^2 + 2 a^2) cells (rule 4)
                alternative = loc if tuple(loc) != tuple(pos_ann) else None
                if cfg.adaptive.redetect and accept_remote_peak(
                    ann.R, pos_ann, loc, reach_sq, cfg.adaptive.jump_ratio, cfg.adaptive.redetect_interior
                ):
                    loc = pos_ann
                else:
                    alternative = pos_ann if tuple(loc) != tuple(pos_ann) else None
            if cfg.adaptive is not None and cfg.adaptive.rescale and tuple(loc) != tuple(pos_ann):
                # the grid (and so the displacement) stays the chosen scale's; only the size follows
                ann = dataclasses.replace(ann, scale_id=scale_at(ann.R_scales, tuple(loc)))
            # the estimation fusion's move of the centre away from the ANN's own peak (rule 10 "corrected")
            correction = np.subtract(loc, pos_ann) * self.branch.cell_size(ann)

        evidence, switched, parted, fused_score = None, False, False, None
        if cfg.adaptive is not None and cfg.adaptive.arbitrate and S_H is not None:
            if self._score_ref is None:
                self._score_ref = float(ann.R[pos_ann])
            bump_sq = self._bump_reach_sq()
            untested = self._shadow is None  # "on_demand": no test lives at the start of this frame
            if cfg.adaptive.shadow == "always":
                if self._score_ref > 0:
                    # the shadow is ANN^SiamFC's own track; a test runs while the two are apart
                    parted = self._apart(loc, ann, bump_sq)
                    if not parted:
                        if self._arbiter is not None and self._arbiter.undecided_verdict() == "shadow":
                            switched = True  # the tracks met again with H_F rejected
                        self._arbiter, self._parted_tested = None, False
                        self._parted_verdict = False
                        self._parting_evidence = None
                        self._agreed.append(float(ann.R[tuple(loc)]))
                    elif self._arbiter is None and not self._parted_tested:  # a CUSUM is never "fused"
                        self._arbiter = self._new_arbiter()
                    if self._arbiter is not None:
                        fused_score = _peak_near(ann.R, loc, bump_sq)
                        verdict = self._arbiter.step(shadow_score, fused_score)
                        evidence = self._parting_evidence = self._arbiter.evidence
                        if verdict == "shadow":
                            switched = True
                        if verdict == "fused":
                            # a verdict, or the horizon run out without one (truncated: no verdict)
                            self._parted_verdict = self._arbiter.evidence <= -self._arbiter.fused_threshold
                            self._arbiter, self._parted_tested = None, True
            elif self._shadow is None and alternative is not None and self._score_ref > 0:
                d = np.subtract(alternative, loc).astype(float)
                if float(d @ d) > bump_sq:  # the two choices part beyond the bump's reach: test them
                    self._shadow = self.branch.fork()
                    self._shadow.apply(alternative, ann)
                    self._arbiter = self._new_arbiter()
            elif shadow_score is not None:
                # the fused track's score near its own choice (the shadow's choice is its own peak)
                fused_score = _peak_near(ann.R, loc, bump_sq)
                verdict = self._arbiter.step(shadow_score, fused_score)
                evidence = self._arbiter.evidence
                met = not self._apart(loc, ann, bump_sq)
                if verdict == "shadow" or (met and self._arbiter.undecided_verdict() == "shadow"):
                    switched = True
                elif verdict == "fused" or met:
                    self._shadow = self._arbiter = None
            if cfg.adaptive.shadow == "on_demand" and untested and self._shadow is None:
                self._agreed.append(float(ann.R[tuple(loc)]))  # no parting on this frame

        if switched:
            box = self._hand_over()
            loc, S_C, S_H, score_final = (n // 2, n // 2), None, None, shadow_score
        else:
            score_final = float(ann.R[tuple(loc)])
            before = self.branch.center.copy()
            box = self.branch.apply(loc, ann)
            if cfg.adaptive is not None and cfg.adaptive.share_size and self._shadow is not None:
                box = self._share_size(ann)
            if cfg.adaptive is not None and cfg.adaptive.velocity_transport:
                own = self.branch.center - before - (np.asarray(camera) if camera is not None else 0.0)
                self._velocity += (own - self._velocity) / cfg.adaptive.velocity_memory  # EMA, memory >= 1
            if self.cann is not None:
                centre = n // 2
                shift = np.array([[loc[0] - centre, loc[1] - centre]])
                self.U = self.cann.carry(self.U, shift)

        # rule 10: apart, ANN^SiamFC's box in the minimax forms, or where H_S is the likelier so far
        report = cfg.adaptive.report if cfg.adaptive is not None else "fused"
        likelier = self._parting_evidence is not None and self._parting_evidence > 0.0
        reported_shadow = (
            parted
            and not switched
            and (
                report in MINIMAX_REPORTS
                or (report == "likelier" and likelier)
                or (report == "verdict" and not self._parted_verdict)
            )
        )
        if reported_shadow:
            box = self._shadow.box.copy()
        elif report in AGREED_CENTRE_REPORTS and not (parted or switched) and self._shadow is not None:
            # the tracks agree: a centre from the two tracks with ANN^SiamFC's size (not fused, rule 9); apart
            # and not reported as ANN^SiamFC's ("verdict", H_S rejected), the fused track's own box
            box = box_from_centre(self._agreed_centre(report, correction), self._shadow.target_sz)

        if self.record:
            f32 = lambda a: None if a is None else np.asarray(a, dtype=np.float32)  # noqa: E731
            self.diagnostics.append(
                FrameDiagnostics(
                    frame=self.frame_index,
                    S_A=f32(ann.S_A),
                    M=f32(M),
                    I_ext=f32(I_ext),
                    U=f32(U_np),
                    S_C=f32(S_C),
                    S_H=f32(S_H),
                    pos_ann=pos_ann,
                    pos_cann=pos_cann,
                    pos_final=tuple(loc),
                    scale_id=ann.scale_id,
                    box=box.copy(),
                    lam=lam if S_H is not None or switched else None,
                    score_ann=float(ann.R[pos_ann]),
                    score_final=score_final,
                    camera_shift=camera,
                    evidence=evidence,
                    switched=switched,
                    reported_shadow=reported_shadow,
                    motion_weight=motion_w,
                    steps=steps,
                    confidence=self._confidence(),
                    score_shadow=shadow_score,
                    score_fused=fused_score,
                    score_reference=self._score_ref,
                )
            )
        return box

    def _confidence(self) -> float | None:
        """Rule 13's v / v_bar of this frame (None where the rule is off or lambda was not set)."""
        if self.adaptive_lambda is None or not self.config.adaptive.confidence:
            return None
        return self.adaptive_lambda.last.get("v_ratio")

    def _apart(self, loc: tuple[float, float], ann: AnnFrame, reach_sq_cells: float) -> bool:
        """Rule 8: the shadow's centre lies beyond the reach from where the fused choice ``loc`` puts the
        tracker (reach in grid cells, compared in image pixels)."""
        gap = self._shadow.center - (self.branch.center + self.branch.cell_to_displacement(loc, ann))
        return float(gap @ gap) > reach_sq_cells * self.branch.cell_size(ann) ** 2

    def _motion_trace(
        self, frame: AnnFrame, camera: tuple[float, float] | None
    ) -> tuple[tuple[float, float], tuple[float, float]]:
        """Rule 11: the target's trace in this frame's aligned motion crops, (centre, half-sides) in cells:
        its box where it was (at the camera shift c) and where it now is (c + v, v its velocity, rule 7)."""
        cell = self.branch.cell_size(frame)
        c = np.asarray(camera if camera is not None else (0.0, 0.0), float)
        v = self._velocity if self.config.adaptive.velocity_transport else np.zeros(2)
        centre = (self.branch.n - 1) / 2.0 + (c + v / 2.0) / cell
        half = (self.branch.target_sz + np.abs(v)) / (2.0 * cell)  # its box, stretched to both places
        return (float(centre[0]), float(centre[1])), (float(half[0]), float(half[1]))

    def _motion_weight(
        self, M: np.ndarray, frame: AnnFrame, camera: tuple[float, float] | None, in_image: np.ndarray
    ) -> float:
        """Rule 11: the motion cue's share above chance on the target's trace."""
        smooth = functools.partial(smooth_motion, params=self.config.fusion)
        return motion_reliability(M, *self._motion_trace(frame, camera), valid=in_image, smooth=smooth)[0]

    def _bump_reach_sq(self) -> float:
        """The bump's reach sqrt(2) a (Eq. remote_peak_pull), squared, in grid cells."""
        return 2 * (self.config.cann.a * self.branch.n / (2 * np.pi)) ** 2

    def _agreed_centre(self, report: str, correction: np.ndarray | None) -> np.ndarray:
        """Rule 10: the centre reported on a frame where the fused track and ANN^SiamFC's agree."""
        if report in ("anchored", "verdict"):
            return self.branch.center
        if report == "corrected":
            # ANN^SiamFC's centre moved by this frame's fusion correction only, not by the drift of the fused
            # track's own crops (each track's map is centred on its own last estimate)
            return self._shadow.center + (correction if correction is not None else 0.0)
        # "midpoint": two estimates of one centre with equal error variance, so the MSE-optimal convex
        # weight is 1/2 whatever their covariance
        return (self.branch.center + self._shadow.center) / 2

    def _share_size(self, frame: AnnFrame) -> np.ndarray:
        """Rule 9: where the shadow's centre is within the bump's reach of the fused one, take its size."""
        centre_cell = ((self.branch.n - 1) / 2.0,) * 2  # the fused track where it now is
        if not self._apart(centre_cell, frame, self._bump_reach_sq()):
            self.branch.target_sz = self._shadow.target_sz.copy()
            self.branch.z_sz, self.branch.x_sz = self._shadow.z_sz, self._shadow.x_sz
        return self.branch.box

    def _new_arbiter(self) -> TrackArbiter:
        a = self.config.adaptive
        agreed = a.score_reference == "agreed"
        return TrackArbiter(
            agreed_reference(list(self._agreed), self._score_ref) if agreed else self._score_ref,
            a.arbitration_threshold,
            a.arbitration_horizon,
            cusum=a.arbitration_test == "cusum",
            table=SCORE_LLR_AGREED if agreed else SCORE_LLR,
            fused_threshold=a.arbitration_fused_threshold,
            require_presence=a.arbitration_presence,
            undecided=a.arbitration_undecided,
        )

    def _hand_over(self) -> np.ndarray:
        """Rule 8 decided for the shadow track: it becomes the tracker; the CANN restarts on it."""
        if self.config.adaptive.shadow == "always":
            self.branch = self._shadow.fork()  # ANN^SiamFC's track goes on beside it
            self._parted_tested = self._parted_verdict = False
            self._parting_evidence = None
        else:
            self.branch, self._shadow = self._shadow, None
        self._arbiter = None
        self._agreed.clear()  # those scores were the track just rejected
        self._velocity = np.zeros(2)
        if self.cann is not None:
            self.U = self.cann.bump(1).numpy()
        return self.branch.box

    def _in_image(
        self,
        prev_centre: tuple[float, float],
        centre: tuple[float, float],
        side: float,
        warp: np.ndarray | None = None,
    ) -> np.ndarray:
        """Cells of this frame's motion crops that lie inside the image in both (rules 6 and 11)."""
        n = self.branch.n
        shape = self.prev_gray.shape[:2]
        if self._ones is None or self._ones.shape != shape:
            self._ones = np.ones(shape, np.float32)
        ones = self._ones
        return (motion_crop(ones, prev_centre, side, n, warp) > 0.999) & (
            motion_crop(ones, centre, side, n) > 0.999
        )

    def _match_illumination(
        self, prev_crop: np.ndarray, curr_crop: np.ndarray, in_image: np.ndarray, side: float
    ) -> np.ndarray:
        """Rule 6 on this frame's crops: background moments, target box left out, image pixels only."""
        n = self.branch.n
        h, w = np.asarray(self.branch.target_sz, float) * n / side
        c = (n - 1) / 2.0
        box = (int(c - h / 2), int(np.ceil(c + h / 2)) + 1, int(c - w / 2), int(np.ceil(c + w / 2)) + 1)
        return match_illumination(prev_crop, curr_crop, in_image, box)


def _peak_near(R: np.ndarray, loc: tuple[int, int], radius_sq: float) -> float:
    """The highest value of R within sqrt(radius_sq) cells of ``loc``."""
    rows, cols = np.ogrid[: R.shape[0], : R.shape[1]]
    disc = (rows - loc[0]) ** 2 + (cols - loc[1]) ** 2 <= radius_sq
    return float(R[disc].max())
