"""The CANN state carried with the target's predicted displacement before it integrates a frame.

The state lives on a grid recentred on each estimate, so it carries the target's position but not its
motion: a target displaced by d between frames meets a bump still at the old position, and the one-step
analysis gives a lag that grows with |d| / a and becomes total once d leaves the bump's reach. Part of d
is known before the frame is integrated: the camera's translation (:mod:`htnn.adaptive.camera`) moves a
target at rest in the world by exactly that much, and under the nearly-constant-velocity model the
target's own motion is predicted by its recent velocity. The state is moved by the predicted
displacement, in whole cells, so the CANN only has to absorb the prediction error. This only matters
where the drive is weak or overlaps the bump: a strong remote drive re-forms the bump at its peak anyway.
"""

from __future__ import annotations

import numpy as np
import torch

from htnn.cann import shift_state

__all__ = ["VelocityEstimate", "transport_state"]


class VelocityEstimate:
    """The target's own image velocity (pixels per frame): a running mean of its decoded displacement
    less the camera's shift, with time constant ``memory`` frames (>= 1)."""

    def __init__(self, memory: float) -> None:
        self.memory = memory
        self.value = np.zeros(2)

    def reset(self) -> None:
        self.value = np.zeros(2)

    def observe(self, displacement: np.ndarray, camera: tuple[float, float] | None) -> None:
        own = displacement - (np.asarray(camera) if camera is not None else 0.0)
        self.value += (own - self.value) / self.memory


def transport_state(U: np.ndarray, move: np.ndarray, cell_px: float) -> np.ndarray:
    """``U`` (1 x N x N) moved by ``move`` (dy, dx image pixels) rounded to whole cells of ``cell_px``."""
    di, dj = (int(round(v / cell_px)) for v in move)
    if di or dj:
        return shift_state(torch.from_numpy(U), di, dj).numpy()
    return U
