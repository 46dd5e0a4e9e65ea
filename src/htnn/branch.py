"""The ANN-branch interface the hybrid pipeline is written against.

A branch holds the state of one tracked object (its template, centre and size). Each frame it crops its
search region around the current centre and returns its response map on an N x N grid, the grid the
CANN runs on: the branch's own response map upsampled by an integer factor, so one map cell is
``stride / upsampling`` search-crop pixels and the grid's centre cell is the search region's centre.
Decoding a cell into an image displacement and updating the size are separate calls, so a hybrid
tracker can decode from another map on the same grid (the CANN's state S_C, the fused S_H).

SiamFC (:class:`htnn.siamfc.branch.SiamFCBranch`) and NanoTrack (:class:`htnn.nanotrack.grid.NanoGridBranch`)
implement it.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np

__all__ = ["BranchFrame", "AnnBranch", "argmax2d"]


class BranchFrame(Protocol):
    """What a branch computed for one frame; every map is N x N float64 on the branch's grid."""

    R: np.ndarray  # the raw response: what representation-fusion drives the CANN with
    S_A: np.ndarray  # the normalised, windowed response, peak 1: what estimation-fusion blends
    score: np.ndarray  # the appearance score per cell (SiamFC: R; NanoTrack: its target probability)


@runtime_checkable
class AnnBranch(Protocol):
    """One tracked object's ANN branch (module docstring)."""

    n: int  # N, cells per side of the grid
    center: np.ndarray  # 0-based (row, col) image position of the target's centre
    target_sz: np.ndarray  # (h, w) in image pixels

    def init(self, image: np.ndarray, box: np.ndarray) -> None:
        """Take the template from the first frame's 1-based ``[x, y, w, h]`` box."""

    def respond(self, image: np.ndarray) -> BranchFrame:
        """The response of this frame's search region, centred on :attr:`center`."""

    def cell_size(self, frame: BranchFrame) -> float:
        """Image pixels per grid cell in this frame."""

    def footprint(self, frame: BranchFrame) -> float:
        """Image-pixel side of the grid in this frame (N cells)."""

    def cell_to_displacement(self, loc: np.ndarray | tuple[float, float], frame: BranchFrame) -> np.ndarray:
        """Image displacement (dy, dx) of grid cell ``loc`` from the grid's centre."""

    def apply(self, loc: np.ndarray | tuple[float, float], frame: BranchFrame) -> np.ndarray:
        """Move the target to grid cell ``loc``, update its size; returns the new box."""

    def fork(self) -> AnnBranch:
        """A second branch on the same template with a copy of this one's state."""

    def same_state(self, other: AnnBranch) -> bool:
        """Whether ``other`` would crop exactly the regions this branch crops (so shares its response)."""

    @property
    def box(self) -> np.ndarray:
        """The current estimate as a 1-based ``[x, y, w, h]`` box."""

    def box_of(self, center: np.ndarray, target_sz: np.ndarray) -> np.ndarray:
        """The box this branch reports for a 0-based (row, col) centre and an (h, w) size."""


def argmax2d(S: np.ndarray) -> tuple[int, int]:
    """(row, col) of the first maximum of a 2-D map."""
    i = int(np.argmax(S))
    return i // S.shape[1], i % S.shape[1]
