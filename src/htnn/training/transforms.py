"""SiamFC training augmentation, after siamfc-pytorch's ``SiamFCTransforms`` (paper appendix).

Both frames of a pair go through the same steps (defaults in brackets):

1. **Context crop.** A square around the target with SiamFC's context (side ``s_z = sqrt((w+p)(h+p))``,
   ``p = 0.5 (w+h)``), scaled so the target context maps to ``exemplar_size`` [127] pixels, is cut
   out ``search_size + 2 * crop_margin`` [239 + 16 = 255] pixels wide with
   :func:`htnn.siamfc.crops.crop_and_resize` (frame-mean border, random interpolation).
2. **Random stretch.** The crop is resized by ``1 + U(-max_stretch, max_stretch)`` [0.05] (random
   interpolation): a random scale jitter of the target.
3. **Centre crop** to ``search_size + crop_margin`` [247] pixels (mean-colour padding if the stretch
   shrank the crop below that).
4. **Random crop** to ``search_size`` [239] pixels: a random translation of the target of up to
   ``crop_margin / 2`` [4] pixels either way (the "random crop perturbation around the target").
5. The exemplar is then the **centre crop** of ``exemplar_size`` [127] pixels; the search crop stays
   ``search_size`` wide.

Outputs are float32 tensors ``3 x 127 x 127`` and ``3 x search_size x search_size``, RGB, 0..255, with no
normalisation (what the SiamFC weights expect). siamfc-pytorch trains with 239-pixel search crops, which
give ``(239 - 127) / 8 + 1 = 15 x 15`` responses (tracking uses 255 -> 17 x 17); set ``search_size=255``
for 17 x 17 training responses (the context crop is then 271 pixels).

NanoTrack's augmentation (:func:`jittered_crop`, after pysot's ``Augmentation``) is one crop instead: the
context region around the target, shifted by a random number of output pixels and scaled by a random
factor per axis, with the target's box carried into the crop's coordinates for the box regression.
"""

from __future__ import annotations

from collections.abc import Sequence as SequenceABC

import cv2
import numpy as np
import torch
from numpy.random import Generator

from htnn.siamfc.crops import context_size, crop_and_resize

__all__ = [
    "Image",
    "Box",
    "SiamFCTrainTransform",
    "INTERPOLATIONS",
    "box_center_yx",
    "random_stretch",
    "center_crop",
    "random_crop",
    "jittered_crop",
    "image_tensor",
    "response_size",
]

#: The pair transforms' inputs: an H x W x C image and a 1-based ``x, y, w, h`` box.
Image = np.ndarray
Box = SequenceABC[float]

#: Interpolations drawn at random for every crop and stretch (as siamfc-pytorch).
INTERPOLATIONS = (cv2.INTER_LINEAR, cv2.INTER_CUBIC, cv2.INTER_AREA, cv2.INTER_NEAREST, cv2.INTER_LANCZOS4)


def response_size(exemplar_size: int = 127, search_size: int = 239, total_stride: int = 8) -> int:
    """Side of the response map for the AlexNet backbone: (search - exemplar) / stride + 1."""
    return (search_size - exemplar_size) // total_stride + 1


def box_center_yx(box: SequenceABC[float]) -> np.ndarray:
    """0-based ``(cy, cx)`` of a 1-based ``x, y, w, h`` box (siamfc-pytorch and the SiamFC tracker)."""
    x, y, w, h = (float(v) for v in box[:4])
    return np.array([y - 1 + (h - 1) / 2, x - 1 + (w - 1) / 2], dtype=np.float64)


def _interp(rng: np.random.Generator, random_interpolation: bool) -> int:
    return (
        int(INTERPOLATIONS[rng.integers(len(INTERPOLATIONS))]) if random_interpolation else cv2.INTER_LINEAR
    )


def random_stretch(
    rng: np.random.Generator, image: np.ndarray, max_stretch: float = 0.05, random_interpolation: bool = True
) -> np.ndarray:
    """Resize by ``1 + U(-max_stretch, max_stretch)`` (both axes alike), values clipped to 0..255."""
    interp = _interp(rng, random_interpolation)
    scale = 1.0 + rng.uniform(-max_stretch, max_stretch)
    size = (max(1, round(image.shape[1] * scale)), max(1, round(image.shape[0] * scale)))
    out = cv2.resize(image, size, interpolation=interp)
    return np.clip(out, 0.0, 255.0, out=out)


def center_crop(image: np.ndarray, size: int) -> np.ndarray:
    """The central ``size x size`` window (siamfc-pytorch's rounding), padded with the mean colour."""
    h, w = image.shape[:2]
    i = round((h - size) / 2.0)
    j = round((w - size) / 2.0)
    npad = max(0, -i, -j, i + size - h, j + size - w)
    if npad > 0:
        avg = tuple(float(v) for v in np.mean(image, axis=(0, 1)))
        image = cv2.copyMakeBorder(image, npad, npad, npad, npad, cv2.BORDER_CONSTANT, value=avg)
        i += npad
        j += npad
    return image[i : i + size, j : j + size]


def random_crop(rng: np.random.Generator, image: np.ndarray, size: int) -> np.ndarray:
    """A ``size x size`` window at a uniformly random offset (the image must be at least that large)."""
    h, w = image.shape[:2]
    if h < size or w < size:
        raise ValueError(f"random_crop: image {w}x{h} smaller than the crop {size}")
    i = int(rng.integers(0, h - size + 1))
    j = int(rng.integers(0, w - size + 1))
    return image[i : i + size, j : j + size]


def jittered_crop(
    rng: np.random.Generator,
    image: np.ndarray,
    box: SequenceABC[float],
    side: float,
    out_size: int,
    max_shift: float,
    max_stretch: float,
) -> tuple[np.ndarray, np.ndarray]:
    """A square crop around the target with a random shift and a random scale per axis (NanoTrack's
    augmentation, after pysot's ``Augmentation``); returns the crop and the box inside it.

    The region, ``side`` image pixels a side before the jitter, has each side scaled by
    ``1 + U(-max_stretch, max_stretch)`` (height and width drawn apart, then the shifts) and its centre
    moved by ``U(-max_shift, max_shift)`` output pixels per axis from the target's centre; it is resized
    to ``out_size`` (bilinear, frame-mean border). ``box`` is 1-based ``x, y, w, h``; the returned box is
    its corners ``(x1, y1, x2, y2)`` in the crop's pixel coordinates, where the region's centre is
    ``(out_size - 1) / 2`` (the convention of NanoTrack's grid points and regression). Returns float32
    ``out_size x out_size x C`` and a float64 array of 4.
    """
    stretch_y, stretch_x = 1.0 + rng.uniform(-max_stretch, max_stretch, 2)
    shift_y, shift_x = rng.uniform(-max_shift, max_shift, 2)
    scale = np.array([side * stretch_y, side * stretch_x]) / out_size  # image pixels per crop pixel (y, x)
    centre = box_center_yx(box) + np.array([shift_y, shift_x]) * scale
    crop = crop_and_resize(image, centre, (side * stretch_y, side * stretch_x), out_size)
    x, y, w, h = (float(v) for v in box[:4])
    # A side at continuous image coordinate X lies at crop pixel (out - 1) / 2 + (X - 0.5 - centre) / scale.
    half = (out_size - 1) / 2.0
    x1, x2 = half + (np.array([x - 1.0, x - 1.0 + w]) - 0.5 - centre[1]) / scale[1]
    y1, y2 = half + (np.array([y - 1.0, y - 1.0 + h]) - 0.5 - centre[0]) / scale[0]
    return crop, np.array([x1, y1, x2, y2], dtype=np.float64)


def image_tensor(image: np.ndarray) -> torch.Tensor:
    """An H x W x C image as a float32 C x H x W tensor (values unchanged)."""
    return torch.from_numpy(np.ascontiguousarray(image, dtype=np.float32)).permute(2, 0, 1).contiguous()


class SiamFCTrainTransform:
    """The pair transform of the module docstring: ``(rng, z_img, x_img, box_z, box_x) -> (z, x)``.

    Args:
        exemplar_size: exemplar crop side (127).
        search_size: search crop side (239 as siamfc-pytorch, giving 15 x 15 responses; 255 gives 17 x 17).
        crop_margin: slack of the centre/random crops; the translation jitter is +-crop_margin/2 (8).
        context: SiamFC context amount (0.5).
        max_stretch: random stretch range (0.05).
        random_interpolation: draw the interpolation of every resize at random (siamfc-pytorch); False
            uses bilinear throughout.

    Boxes are ``x, y, w, h`` in the 1-based convention of siamfc-pytorch and the SiamFC tracker.
    """

    def __init__(
        self,
        exemplar_size: int = 127,
        search_size: int = 239,
        crop_margin: int = 8,
        context: float = 0.5,
        max_stretch: float = 0.05,
        random_interpolation: bool = True,
    ) -> None:
        if exemplar_size > search_size:
            raise ValueError(f"exemplar_size {exemplar_size} exceeds search_size {search_size}")
        if crop_margin < 0 or max_stretch < 0:
            raise ValueError("crop_margin and max_stretch must be non-negative")
        self.exemplar_size = int(exemplar_size)
        self.search_size = int(search_size)
        self.crop_margin = int(crop_margin)
        self.context = float(context)
        self.max_stretch = float(max_stretch)
        self.random_interpolation = bool(random_interpolation)

    @property
    def instance_size(self) -> int:
        """Side of the context crop before stretch and random crop (search_size + 2 * crop_margin)."""
        return self.search_size + 2 * self.crop_margin

    def context_crop(
        self, rng: np.random.Generator, image: np.ndarray, box: SequenceABC[float]
    ) -> np.ndarray:
        """Step 1: the ``instance_size`` crop centred on the target at the exemplar's scale."""
        center = box_center_yx(box)
        w, h = float(box[2]), float(box[3])
        size = context_size((h, w), self.context) * self.instance_size / self.exemplar_size
        avg = tuple(float(v) for v in np.mean(image, axis=(0, 1), dtype=np.float64))
        interp = _interp(rng, self.random_interpolation)
        return crop_and_resize(image, center, size, self.instance_size, avg, interpolation=interp)

    def _augment(self, rng: np.random.Generator, image: np.ndarray, box: SequenceABC[float]) -> np.ndarray:
        patch = self.context_crop(rng, image, box)
        patch = random_stretch(rng, patch, self.max_stretch, self.random_interpolation)
        patch = center_crop(patch, self.search_size + self.crop_margin)
        return random_crop(rng, patch, self.search_size)

    def __call__(
        self, rng: Generator | None, image_z: Image, image_x: Image, box_z: Box, box_x: Box
    ) -> tuple[torch.Tensor, torch.Tensor]:
        rng = rng if rng is not None else np.random.default_rng()
        z = center_crop(self._augment(rng, image_z, box_z), self.exemplar_size)
        x = self._augment(rng, image_x, box_x)
        return image_tensor(z), image_tensor(x)
