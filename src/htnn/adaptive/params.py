"""The settings of ``htnn_adaptive``, each with the default the method was adopted with."""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from htnn.validation import check_bool, check_integer, check_number

__all__ = ["AdaptiveParams"]


@dataclass(frozen=True)
class AdaptiveParams:
    """Settings of adaptive fusion (the method: ``docs/adaptive.md``).

    The fusion weight's floor is the paper's lambda (``FusionParams.lam``): the adaptive weight only moves
    toward the ANN, where the CANN's lag dominates the two branches' disagreement.

    Attributes:
        adapt_lambda: set the estimation-fusion weight lambda per frame from the MSE-optimal convex weight
            (:mod:`htnn.adaptive.weight`); off: the paper's fixed lambda.
        confidence: scale the ANN's fluctuation per frame by its response map's localisation variance
            w^2 / PSR^2 against the running mean.
        memory: time constant (frames) of the running means behind lambda and the CANN's steps.
        warmup: frames before lambda is estimated (the second differences need 3).
        warmup_lam: lambda on those frames: 1.0, the ANN alone (a CANN with no motion history is pure lag).
        d_floor: floor (cells^2) of E|D|^2: two integer argmaxes disagree by about 2 x 2/12 cells^2 even
            when the branches agree.
        sidelobe_widths: the PSR's sidelobes are the cells farther than this many curvature widths w from
            the peak (3: where a Gaussian peak is down to 1 % of its height).
        align_motion: remove the camera's translation between frames before the frame difference
            (:mod:`htnn.adaptive.camera`).
        align_max_side: frames are area-downscaled to this longest side for the shift estimate.
        align_min_response: phase-correlation peak below which a shift is not trusted.
        align_min_shift: shifts below this (image pixels) count as zero.
        camera_transport: move the CANN state by the camera's shift before it integrates the frame
            (:mod:`htnn.adaptive.transport`).
        velocity_transport: also move it by the target's own recent velocity.
        velocity_memory: time constant (frames) of that velocity's running mean.
        redetect: take a remote ANN peak beyond the CANN's reach where it clearly out-scores the fused
            location (:mod:`htnn.adaptive.redetection`).
        jump_ratio: how much more the remote peak must score, measured above the map's median.
        adapt_steps: the CANN's steps per frame L from the one-step lag of the displacement the bump has to
            absorb (:mod:`htnn.adaptive.steps`); never fewer than the paper's L.
        steps_max: the most steps a frame gets.
        lag_tolerance: the lag (cells) the steps aim to leave: half a cell, below which the argmax does
            not move.
        arbitrate: run ANN^SiamFC's own track beside the fused one and test, where the two part, which
            one holds the target (:mod:`htnn.adaptive.comparison`).
        arbitration_threshold: A, the sequential test's boundary on log-likelihood ratios: log 19, Wald's
            boundary for error rates alpha = beta = 0.05.
        arbitration_horizon: frames a test lives without reaching a boundary.
    """

    adapt_lambda: bool = True
    confidence: bool = True
    memory: float = 10.0
    warmup: int = 5
    warmup_lam: float = 1.0
    d_floor: float = 0.5
    sidelobe_widths: float = 3.0
    align_motion: bool = True
    align_max_side: int = 320
    align_min_response: float = 0.05
    align_min_shift: float = 0.25
    camera_transport: bool = True
    velocity_transport: bool = True
    velocity_memory: float = 2.0
    redetect: bool = True
    jump_ratio: float = 1.5
    adapt_steps: bool = True
    steps_max: int = 32
    lag_tolerance: float = 0.5
    arbitrate: bool = True
    arbitration_threshold: float = math.log(19.0)
    arbitration_horizon: int = 15

    def __post_init__(self) -> None:
        switches = ("adapt_lambda", "confidence", "align_motion", "camera_transport", "velocity_transport")
        for name in (*switches, "redetect", "adapt_steps", "arbitrate"):
            check_bool("adaptive", name, getattr(self, name))
        check_number("adaptive", "memory", self.memory, 1.0, 1e6)
        check_integer("adaptive", "warmup", self.warmup, 0, 10_000)
        check_number("adaptive", "warmup_lam", self.warmup_lam, 0.0, 1.0)
        check_number("adaptive", "d_floor", self.d_floor, 0.0, low_open=True)
        check_number("adaptive", "sidelobe_widths", self.sidelobe_widths, 0.0, 100.0, low_open=True)
        check_integer("adaptive", "align_max_side", self.align_max_side, 16, 8192)
        check_number("adaptive", "align_min_response", self.align_min_response, 0.0, 1.0)
        check_number("adaptive", "align_min_shift", self.align_min_shift, 0.0)
        check_number("adaptive", "velocity_memory", self.velocity_memory, 1.0, 1e6)
        check_number("adaptive", "jump_ratio", self.jump_ratio, 0.0, low_open=True)
        check_integer("adaptive", "steps_max", self.steps_max, 1, 10_000)
        check_number("adaptive", "lag_tolerance", self.lag_tolerance, 0.0, low_open=True)
        check_number("adaptive", "arbitration_threshold", self.arbitration_threshold, 0.0, low_open=True)
        check_integer("adaptive", "arbitration_horizon", self.arbitration_horizon, 1, 100_000)

    def with_(self, **changes: object) -> AdaptiveParams:
        return replace(self, **changes)
