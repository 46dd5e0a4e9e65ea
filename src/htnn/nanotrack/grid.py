"""NanoTrack as the hybrid's ANN branch: its maps on the CANN's grid (the :mod:`htnn.branch` interface).

The grid. NanoTrack scores an S x S map (S = 16, stride 16) whose centre cell ``c`` = S // 2 sits at the
search crop's centre; the map is not symmetric about it (cells -8 .. +7). The CANN's grid is the map
upsampled bilinearly (below) by the odd factor ``u`` = ``response_up`` (OpenCV's pixel-centre convention, so
native cell c lands on grid cell c u + (u - 1) / 2) and cut symmetric about that cell: N = 2 m + 1 cells
with m = min(c u + (u - 1) / 2, S u - 1 - c u - (u - 1) / 2), 75 for u = 5, centre (N - 1) / 2 = 37. Grid
cell k is native cell c + (k - (N - 1) / 2) / u, and one grid cell is stride / u search-crop pixels, so
stride / (u zoom) image pixels (zoom: crop pixels per image pixel).

The maps. R, the raw response that drives the CANN, is ``logit_scale`` times the target-minus-background
logit: signed like SiamFC's R with its output bias (negative on background, so representation-fusion's
product R o M removes background motion). S_A is NanoTrack's own decision map (its score with the size
and aspect penalty and the window), upsampled and normalised to peak 1: the map NanoTrack maximises. The
appearance score of a cell, for the comparison with the ANN's own track, is NanoTrack's target
probability there.

The box. Moving to a grid cell is NanoTrack's move to the box regressed there (the regression sampled
bilinearly between native cells), with its size update at rate lr x penalty x score.

Upsampling is bilinear, not bicubic as for SiamFC's smooth response: NanoTrack's score is a saturated
softmax, flat near 1 over the target, and a bicubic interpolant of such a plateau overshoots at its
edges, so its argmax sat off NanoTrack's chosen cell on most frames (850 of 980 frames of 20 generated
sequences; decoding there measured 1.2 Pr / 2.0 SR points below NanoTrack on the generated validation
split). A bilinear interpolant peaks at a native cell, so with estimation-fusion's weight at 1 the hybrid
decodes NanoTrack's own choice, box for box.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from htnn.nanotrack.network import NanoTrackNetwork
from htnn.nanotrack.params import NanoTrackParams
from htnn.nanotrack.tracker import NanoFrame, NanoTrackBranch

__all__ = ["NanoGridFrame", "NanoGridBranch", "SCORE_LLR_NANOTRACK"]

#: The comparison's score model g for NanoTrack's target probability as a fraction of the first frame's
#: (the bins of :data:`htnn.adaptive.comparison.SCORE_LLR_EDGES`), calibrated with NanoTrack's own track on
#: the grid over the 200 sequences of the generated validation split (``htnn generate --split val
#: --sequences 200 --frames 50 --seed 3``; ``tools/calibrate_scores.py --branch nanotrack``): 7,241 frames
#: with IoU >= 0.5 against 1,425 with IoU 0, add-one smoothing. The probability stays near the first
#: frame's on the target, so fractions below 0.5 never occurred (those bins hold the smoothing's prior).
SCORE_LLR_NANOTRACK = (-1.62, -1.62, -1.62, -1.62, -1.62, -3.0, -5.19, -5.33, -2.12, 0.38, 0.78, 1.2, -0.52)


@dataclass
class NanoGridFrame:
    """One frame on the CANN's grid; maps are N x N float64."""

    R: np.ndarray  # the raw response: logit_scale x the target-minus-background logit
    S_A: np.ndarray  # NanoTrack's decision map, peak 1
    score: np.ndarray  # target probability (the comparison's appearance score)
    native: NanoFrame  # the S x S maps and the geometry

    @property
    def cell_px(self) -> float:
        return self.native.cell_pixels


def _upsample(m: np.ndarray, up: int, cut: slice) -> np.ndarray:
    n = m.shape[0] * up
    big = cv2.resize(np.asarray(m, np.float64), (n, n), interpolation=cv2.INTER_LINEAR)
    return np.ascontiguousarray(big[cut, cut])


class NanoGridBranch:
    """A :class:`NanoTrackBranch` seen on the CANN's N x N grid (module docstring)."""

    score_table = SCORE_LLR_NANOTRACK

    def __init__(self, network: NanoTrackNetwork, params: NanoTrackParams | None = None) -> None:
        self.params = params or NanoTrackParams()
        self.nano = NanoTrackBranch(network, self.params)
        p = self.params
        self.n = p.grid
        self.up = p.response_up
        first = p.centre_cell * self.up + (self.up - 1) // 2 - (self.n - 1) // 2
        self._cut = slice(first, first + self.n)

    # --- state ------------------------------------------------------------------------------------
    def init(self, image: np.ndarray, box: np.ndarray) -> None:
        self.nano.init(image, box)

    def fork(self) -> NanoGridBranch:
        twin = object.__new__(NanoGridBranch)
        twin.__dict__.update(self.__dict__)
        twin.nano = self.nano.fork()
        return twin

    def same_state(self, other: NanoGridBranch) -> bool:
        return np.array_equal(self.nano._pos, other.nano._pos) and np.array_equal(
            self.nano._size, other.nano._size
        )

    @property
    def center(self) -> np.ndarray:
        return self.nano.center

    @property
    def target_sz(self) -> np.ndarray:
        return self.nano.target_sz

    @property
    def box(self) -> np.ndarray:
        return self.nano.box

    def box_of(self, center: np.ndarray, target_sz: np.ndarray) -> np.ndarray:
        return self.nano.box_of(center, target_sz)

    # --- one frame --------------------------------------------------------------------------------
    @property
    def clock(self) -> object:
        """The stage clock (shared with the NanoTrack branch that does the work)."""
        return self.nano.clock

    @clock.setter
    def clock(self, value: object) -> None:
        self.nano.clock = value

    def respond(self, image: np.ndarray) -> NanoGridFrame:
        native = self.nano.respond(image)
        with self.clock("maps"):
            return self._grid_maps(native)

    def _grid_maps(self, native: NanoFrame) -> NanoGridFrame:
        decision = _upsample(native.decision, self.up, self._cut)
        return NanoGridFrame(
            R=self.params.logit_scale * _upsample(native.logit, self.up, self._cut),
            S_A=decision / decision.max(),
            score=_upsample(native.score, self.up, self._cut),
            native=native,
        )

    def native_cell(self, loc: np.ndarray | tuple[float, float]) -> np.ndarray:
        """The native map cell (fractional) of grid cell ``loc``."""
        return self.params.centre_cell + (np.asarray(loc, np.float64) - (self.n - 1) / 2) / self.up

    def cell_size(self, frame: NanoGridFrame) -> float:
        return frame.native.cell_pixels / self.up

    def footprint(self, frame: NanoGridFrame) -> float:
        return self.n * self.cell_size(frame)

    def cell_to_displacement(self, loc: np.ndarray | tuple[float, float], frame: NanoGridFrame) -> np.ndarray:
        return (np.asarray(loc, np.float64) - (self.n - 1) / 2) * self.cell_size(frame)

    def apply(self, loc: np.ndarray | tuple[float, float], frame: NanoGridFrame) -> np.ndarray:
        """Move to the box regressed at grid cell ``loc`` (between native cells: bilinear)."""
        return self.nano.apply(self.native_cell(loc), frame.native)
