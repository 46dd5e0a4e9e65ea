"""The settings of ``htnn_adaptive``, each with the default the method was adopted with."""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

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
        for name in (
            "memory", "warmup_lam", "d_floor", "sidelobe_widths", "align_min_response", "align_min_shift",
            "velocity_memory", "jump_ratio", "lag_tolerance", "arbitration_threshold",
        ):  # fmt: skip
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
                raise ValueError(f"adaptive parameter {name} must be a finite number, got {value!r}")
        for name in ("warmup", "align_max_side", "steps_max", "arbitration_horizon"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int):
                raise ValueError(f"adaptive parameter {name} must be an integer, got {value!r}")
        if not self.memory >= 1.0 or not self.velocity_memory >= 1.0:
            raise ValueError(
                f"memory and velocity_memory must be >= 1 frame, got {self.memory}, {self.velocity_memory}"
            )
        if not 0.0 <= self.warmup_lam <= 1.0:
            raise ValueError(f"warmup_lam must lie in [0, 1], got {self.warmup_lam}")
        if self.warmup < 0 or self.align_max_side < 16 or self.d_floor <= 0:
            raise ValueError(
                f"need warmup >= 0, align_max_side >= 16 and d_floor > 0, got {self.warmup}, "
                f"{self.align_max_side}, {self.d_floor}"
            )
        if not 1 <= self.steps_max <= 10_000 or not self.lag_tolerance > 0:
            raise ValueError(
                f"need 1 <= steps_max <= 10000 and lag_tolerance > 0, got {self.steps_max}, "
                f"{self.lag_tolerance}"
            )
        if not self.arbitration_threshold > 0 or self.arbitration_horizon < 1:
            raise ValueError(
                "arbitration_threshold must be > 0 and arbitration_horizon >= 1, got "
                f"{self.arbitration_threshold}, {self.arbitration_horizon}"
            )
        if not self.sidelobe_widths > 0 or self.align_min_shift < 0 or not self.jump_ratio > 0:
            raise ValueError(
                f"need sidelobe_widths > 0, align_min_shift >= 0 and jump_ratio > 0, got "
                f"{self.sidelobe_widths}, {self.align_min_shift}, {self.jump_ratio}"
            )

    def with_(self, **changes: object) -> AdaptiveParams:
        return replace(self, **changes)
