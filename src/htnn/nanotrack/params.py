"""NanoTrack's tracking constants; the defaults reproduce OpenCV's ``cv2.TrackerNano`` (5.1, measured).

OpenCV's tracker departs from the published ``configv2.yaml`` and from the published Python tracker
(``nanotrack/tracker/nano_tracker.py``) in several constants; each is one field here, and
``NanoTrackParams.published()`` sets the published values:

==========================  ======================  ========================================
field                       OpenCV (default)        published (``configv2.yaml`` / Python)
==========================  ======================  ========================================
window_influence            0.455                   0.49
penalty_k                   0.055                   0.15
lr                          0.37                    0.385
sqrt_window                 True (createHanning..)  False (outer product of Hann windows)
bgr_input                   False (RGB to the net)  True (the frame as cv2 reads it: BGR)
snap_initial_box            True (integer Rect)     False
integer_boxes               True (truncated Rect)   False
==========================  ======================  ========================================

Other departures are arithmetic, not constants, and stay OpenCV's here in both settings: crop sides
are truncated (Python rounds), a crop starts at ``trunc(cx) - (side + 1) // 2`` (Python
``floor(cx - (side + 1) / 2 + 0.5)``), a box's centre is ``x + w / 2`` (Python ``x + (w - 1) / 2``),
and the padding colour is the current frame's mean, rounded (Python: the first frame's, truncated).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace

__all__ = ["NanoTrackParams"]

_PUBLISHED: dict[str, dict[str, float | int]] = {
    "v2": {"window_influence": 0.49, "penalty_k": 0.15, "lr": 0.385, "score_size": 16},
    "v3": {"window_influence": 0.455, "penalty_k": 0.138, "lr": 0.348, "score_size": 15},
}


@dataclass(frozen=True)
class NanoTrackParams:
    """NanoTrack's inference constants (defaults: OpenCV's ``cv2.TrackerNano``).

    Attributes:
        exemplar_size: template crop side in pixels (127).
        instance_size: search crop side after resizing (255).
        stride: search-crop pixels per map cell (16).
        score_size: map cells per side (16 for v2: OpenCV's (255 - 127) // 16 + 8; 15 for v3).
        context_amount: context margin p = context_amount * (w + h) around the target (0.5).
        search_factor: search side / context side before resizing to ``instance_size`` (255 / 127; the
            side is truncated to whole pixels).
        window_influence: weight of the Hann window in the decision map (0.455; yaml 0.49).
        penalty_k: strength of the scale and aspect-ratio change penalty (0.055; yaml 0.15).
        lr: size learning rate, multiplied by penalty x score at the chosen cell (0.37; yaml 0.385).
        min_size: smallest box side in pixels after an update (10).
        sqrt_window: the window is ``cv2.createHanningWindow``, the square root of the outer product of
            two Hann windows (True, OpenCV); False gives the plain outer product (published tracker).
        bgr_input: feed the network BGR crops, as the published tracker does (it takes frames as
            ``cv2.imread`` gives them); OpenCV converts its BGR frames with ``swapRB`` and so feeds RGB.
        snap_initial_box: the first box is rounded to whole pixels as OpenCV's integer ``cv::Rect`` is.
        integer_boxes: reported boxes are OpenCV's integer Rect (x, y, w, h truncated toward zero); the
            state keeps its fractional values either way.
        response_up: the hybrid trackers only (``htnn_nano`` ...): the CANN's grid is the map upsampled
            bilinearly by this odd factor and cut symmetric about the search centre
            (:class:`htnn.nanotrack.grid.NanoGridBranch`): 5, the paper's factor, gives 75 x 75 cells.
        logit_scale: the hybrid trackers only: the raw response R that drives the CANN is this times the
            target-minus-background logit (negative on background, as SiamFC's R with its output bias).
            0.72 puts R's typical peak where the original SiamFC network's is, so the paper's fusion
            weights nu_A, nu_AM act at the target as they did there: on 40 sequences of the generated
            validation split the median peak is 6.01 for SiamFC (R) and 8.39 for NanoTrack (logit;
            ``tools/response_scale.py``).
    """

    exemplar_size: int = 127
    instance_size: int = 255
    stride: int = 16
    score_size: int = 16
    context_amount: float = 0.5
    search_factor: float = 255 / 127
    window_influence: float = 0.455
    penalty_k: float = 0.055
    lr: float = 0.37
    min_size: float = 10.0
    sqrt_window: bool = True
    bgr_input: bool = False
    snap_initial_box: bool = True
    integer_boxes: bool = True
    response_up: int = 5
    logit_scale: float = 0.72

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if f.type in ("bool", bool):
                if not isinstance(value, bool):
                    raise TypeError(f"{f.name} must be a bool, got {value!r}")
                continue
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
                raise ValueError(f"{f.name} must be a finite number, got {value!r}")
            if f.type in ("int", int) and not isinstance(value, int):
                raise TypeError(f"{f.name} must be an int, got {value!r}")
        for name in ("exemplar_size", "instance_size", "stride", "score_size", "search_factor", "min_size"):
            if getattr(self, name) <= 0:
                raise ValueError(f"{name} must be positive, got {getattr(self, name)!r}")
        for name in ("context_amount", "penalty_k"):
            if getattr(self, name) < 0:
                raise ValueError(f"{name} must be >= 0, got {getattr(self, name)!r}")
        for name in ("window_influence", "lr"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ValueError(f"{name} must lie in [0, 1], got {getattr(self, name)!r}")
        if self.response_up % 2 == 0 or not 1 <= self.response_up <= 31:
            raise ValueError(f"response_up must be odd and in [1, 31], got {self.response_up!r}")
        if self.logit_scale <= 0:
            raise ValueError(f"logit_scale must be positive, got {self.logit_scale!r}")
        if self.instance_size < self.exemplar_size:
            raise ValueError(f"instance_size {self.instance_size} is smaller than exemplar_size")

    @property
    def grid(self) -> int:
        """N, the hybrid's grid side: the upsampled map cut symmetric about the centre cell."""
        up = self.response_up
        centre = self.centre_cell * up + (up - 1) // 2
        return 2 * min(centre, self.score_size * up - 1 - centre) + 1

    @property
    def centre_cell(self) -> int:
        """The map cell whose grid point is the search crop's centre (score_size // 2: 8 for v2)."""
        return self.score_size // 2

    @classmethod
    def published(cls, version: str = "v2") -> NanoTrackParams:
        """The published configuration's constants, window and input order (``configv2.yaml`` / ``v3``).

        Crops, centre convention and padding colour stay OpenCV's (see the module docstring).
        """
        if version not in _PUBLISHED:
            raise ValueError(f"unknown NanoTrack version {version!r}; expected one of {sorted(_PUBLISHED)}")
        return cls(
            **_PUBLISHED[version],  # type: ignore[arg-type]
            sqrt_window=False,
            bgr_input=True,
            snap_initial_box=False,
            integer_boxes=False,
        )

    def with_(self, **changes: object) -> NanoTrackParams:
        """A copy with ``changes`` applied (checked again)."""
        return replace(self, **changes)  # type: ignore[arg-type]
