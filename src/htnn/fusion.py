"""HTNN's two fusion stages and the motion cue (paper: Architecture of HTNN; docs/architecture.md,
Conventions).

- Motion cue M: smoothed absolute frame difference over the response footprint.
- Representation-fusion (paper Eq. representation_fusion): I_ext = ReLU(nu_A R + nu_M M + nu_AM (R o M)),
  with R the chosen scale's raw response (its sign, from the network's output bias, gates background motion).
- Estimation-fusion (paper Eq. estimation_fusion): S_H = lambda S_A + (1 - lambda) S_C, decoded by argmax.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import cv2
import numpy as np

from htnn.validation import check_choice, check_integer, check_number

__all__ = [
    "FusionParams",
    "hann_window",
    "normalise_ann_response",
    "normalise_cann_state",
    "motion_crop",
    "smooth_motion",
    "motion_cue",
    "representation_fusion",
    "estimation_fusion",
]


@dataclass(frozen=True)
class FusionParams:
    """Fusion weights and motion-cue settings, defaults from the paper's implementation details.

    Attributes:
        nu_A: nu_A, weight of the raw ANN response R in the CANN drive.
        nu_M: nu_M, weight of the motion cue M in the drive.
        nu_AM: nu_AM, weight of the product R o M in the drive.
        lam: lambda, the estimation-fusion weight of S_A (1 - lambda goes to S_C).
        motion_sigma: standard deviation (cells of the 85-cell grid) of the Gaussian smoothing of M; 5.5
            has the spread of a 19 x 19 box mean.
        motion_filter: ``"gaussian"`` (paper) or ``"box"`` (a 19 x 19 box mean, as the first author's earlier
            public code had).
        motion_box: side of the box filter in cells of the 85-cell grid when ``motion_filter="box"``.
    """

    nu_A: float = 0.008
    nu_M: float = 0.47
    nu_AM: float = 1.10
    lam: float = 0.92
    motion_sigma: float = 5.5
    motion_filter: str = "gaussian"
    motion_box: int = 19

    def __post_init__(self) -> None:
        for name in ("nu_A", "nu_M", "nu_AM"):
            check_number("fusion", name, getattr(self, name), 0.0)
        check_number("fusion", "lambda", self.lam, 0.0, 1.0)
        check_number("fusion", "motion_sigma", self.motion_sigma, 0.0, 100.0)
        check_choice("fusion", "motion_filter", self.motion_filter, ("gaussian", "box"))
        check_integer("fusion", "motion_box", self.motion_box, 1, 999)

    def with_(self, **changes: object) -> FusionParams:
        return replace(self, **changes)


def hann_window(n: int) -> np.ndarray:
    """The n x n Hann window normalised to unit sum (SiamFC's cosine window)."""
    h = np.outer(np.hanning(n), np.hanning(n))
    return (h / h.sum()).astype(np.float64)


def normalise_ann_response(R: np.ndarray, window: np.ndarray, influence: float = 0.176) -> np.ndarray:
    """S_A: R shifted to min 0, unit sum, blended with the unit-sum Hann window, divided by its peak."""
    S = R.astype(np.float64) - R.min()
    S /= S.sum() + 1e-16
    S = (1.0 - influence) * S + influence * window
    return S / S.max()


def normalise_cann_state(U: np.ndarray) -> np.ndarray:
    """S_C = U / max(U); a state with no positive value maps to zeros."""
    m = float(U.max())
    return U / m if m > 0 else np.zeros_like(U)


def motion_crop(
    gray: np.ndarray,
    center_yx: tuple[float, float],
    side: float,
    n: int,
    warp: np.ndarray | None = None,
) -> np.ndarray:
    """Crop a ``side``-pixel square of a gray frame at ``center_yx`` into n x n, zero outside the image.
    ``warp`` (2 x 3, x/y pixels): the square is placed in another frame's coordinates and mapped into this
    one through it (a camera's affine motion, :func:`htnn.adaptive.global_affine`)."""
    scale = side / n
    half = (n - 1) / 2.0
    M = np.array(
        [[scale, 0.0, center_yx[1] - scale * half], [0.0, scale, center_yx[0] - scale * half]],
        dtype=np.float64,
    )
    if warp is not None:
        W = np.asarray(warp, np.float64)
        M = np.hstack([W[:, :2] @ M[:, :2], W[:, :2] @ M[:, 2:] + W[:, 2:]])
    return cv2.warpAffine(
        gray,
        M,
        (n, n),
        flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
        borderMode=cv2.BORDER_CONSTANT,
        borderValue=0.0,
    )


def motion_cue(prev_crop: np.ndarray, curr_crop: np.ndarray, params: FusionParams, n: int = 85) -> np.ndarray:
    """M = smooth(|I_k - I_{k-1}| / 255) on the n x n grid; both crops cover the same image region."""
    diff = np.abs(curr_crop.astype(np.float32) - prev_crop.astype(np.float32)) * (1.0 / 255.0)
    return smooth_motion(diff, params, n)


def smooth_motion(diff: np.ndarray, params: FusionParams, n: int | None = None) -> np.ndarray:
    """The motion cue's smoothing (Gaussian of ``motion_sigma`` or box of ``motion_box`` cells of the paper's
    85-cell grid, zero outside the map) on a map of an n-cell grid (default: the map's own side)."""
    diff = np.asarray(diff, np.float32)
    cells = (diff.shape[0] if n is None else n) / 85.0  # settings are in cells of the paper's 85-cell grid
    if params.motion_filter == "box":
        size = max(1, int(round(params.motion_box * cells)))
        return cv2.blur(diff, (size, size), borderType=cv2.BORDER_CONSTANT)
    sigma = params.motion_sigma * cells
    if sigma <= 0:
        return diff
    return cv2.GaussianBlur(diff, (0, 0), sigmaX=sigma, sigmaY=sigma, borderType=cv2.BORDER_CONSTANT)


def representation_fusion(R: np.ndarray, M: np.ndarray, params: FusionParams) -> np.ndarray:
    """I_ext = ReLU(nu_A R + nu_M M + nu_AM (R o M)) (paper Eq. representation_fusion)."""
    drive = params.nu_A * R + params.nu_M * M + params.nu_AM * (R * M)
    return np.maximum(drive, 0.0)


def estimation_fusion(S_A: np.ndarray, S_C: np.ndarray, lam: float) -> np.ndarray:
    """S_H = lambda S_A + (1 - lambda) S_C (paper Eq. estimation_fusion)."""
    return lam * S_A + (1.0 - lam) * S_C
