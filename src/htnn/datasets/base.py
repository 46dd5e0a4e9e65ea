"""One sequence interface for every benchmark, and frame reading with clear errors."""

from __future__ import annotations

from collections.abc import Iterator
from collections.abc import Sequence as SequenceABC
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from htnn.images import to_uint8

__all__ = ["Sequence", "FrameError", "LayoutError", "read_frame"]


class FrameError(RuntimeError):
    """A frame could not be read or decoded; the message names the file."""


class LayoutError(RuntimeError):
    """A benchmark folder does not have the expected layout; the message says what was expected where."""


def read_frame(path: str | Path) -> np.ndarray:
    """Read an image file as H x W x 3 RGB uint8; grayscale images are replicated to three channels."""
    p = Path(path)
    if not p.is_file():
        raise FrameError(f"frame not found: {p}")
    data = np.fromfile(str(p), dtype=np.uint8)
    image = cv2.imdecode(data, cv2.IMREAD_UNCHANGED) if data.size else None
    if image is None:
        raise FrameError(f"frame cannot be decoded (corrupt or not an image): {p}")
    if image.dtype != np.uint8:
        try:  # 16-bit or float images: a fixed scale to 8 bits, the same for every frame
            image = to_uint8(image)
        except ValueError as exc:
            raise FrameError(f"frame cannot be converted to 8 bits ({exc}): {p}") from None
    if image.ndim == 2:
        return cv2.cvtColor(image, cv2.COLOR_GRAY2RGB)
    if image.shape[2] == 4:
        return cv2.cvtColor(image, cv2.COLOR_BGRA2RGB)
    if image.shape[2] == 1:
        return cv2.cvtColor(image[:, :, 0], cv2.COLOR_GRAY2RGB)
    return cv2.cvtColor(image, cv2.COLOR_BGR2RGB)


@dataclass
class Sequence(SequenceABC):
    """A tracking sequence: frames are read lazily, boxes are N x 4 ``x, y, w, h`` floats (NaN = absent).

    Attributes:
        name: the benchmark's sequence name.
        frame_paths: one image path per frame, in order.
        boxes: N x 4 ground truth in the annotation's own pixel convention; NaN rows where absent or
            unannotated (e.g. GOT-10k test frames after the first).
        attributes: the benchmark's attribute tags for the whole sequence (e.g. OTB's ``SV``, ``OCC``).
        fps: frame rate where the benchmark states one.
        extra: per-frame extra annotation arrays keyed by name (``absence``, ``cover``, ``occlusion``,
            ``out_of_view``, VOT tags, ...), each of length N.
        dataset: the benchmark's name.
    """

    name: str
    frame_paths: list[Path]
    boxes: np.ndarray
    attributes: tuple[str, ...] = ()
    fps: float | None = None
    extra: dict[str, np.ndarray] = field(default_factory=dict)
    dataset: str = ""

    def __post_init__(self) -> None:
        self.frame_paths = [p if isinstance(p, Path) else Path(p) for p in self.frame_paths]
        self.boxes = np.asarray(self.boxes, dtype=np.float64).reshape(-1, 4)
        if len(self.boxes) != len(self.frame_paths):
            raise LayoutError(
                f"sequence {self.name!r}: {len(self.frame_paths)} frames but {len(self.boxes)} boxes"
            )

    def __len__(self) -> int:
        return len(self.frame_paths)

    def __getitem__(self, index):  # type: ignore[override]
        if isinstance(index, slice):
            return [self.frame(i) for i in range(*index.indices(len(self)))]
        return self.frame(index)

    def __iter__(self) -> Iterator[np.ndarray]:
        for i in range(len(self)):
            yield self.frame(i)

    def frame(self, index: int) -> np.ndarray:
        """Frame ``index`` as H x W x 3 RGB uint8."""
        return read_frame(self.frame_paths[index])

    @property
    def init_box(self) -> np.ndarray:
        """The first frame's box (the tracker's initialisation)."""
        return self.boxes[0].copy()

    def subsample(self, stride: int, offset: int = 0) -> Sequence:
        """Every ``stride``-th frame from frame ``offset`` (frame-rate subsampling of the paper's continuity
        analysis; the ``stride`` offsets 0..stride-1 are the distinct phases of one subsampling)."""
        if stride < 1:
            raise ValueError(f"subsampling stride must be >= 1, got {stride}")
        if not 0 <= offset < stride:
            raise ValueError(f"subsampling offset must be in [0, {stride}) for stride {stride}, got {offset}")
        if stride == 1:
            return self
        if offset >= len(self) - 1:
            raise ValueError(f"{self.name}: {len(self)} frames leave nothing to track from offset {offset}")
        idx = np.arange(offset, len(self), stride)
        return Sequence(
            name=self.name,
            frame_paths=[self.frame_paths[i] for i in idx],
            boxes=self.boxes[idx],
            attributes=self.attributes,
            fps=None if self.fps is None else self.fps / stride,
            extra={k: np.asarray(v)[idx] for k, v in self.extra.items()},
            dataset=self.dataset,
        )
