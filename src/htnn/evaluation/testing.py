"""Tiny fake trackers and a fake OTB-style dataset for testing the evaluation runner.

They live in the package (like ``numpy.testing``) so that worker processes of any backend can import
them by name: ``htnn.evaluation.testing:oracle``, ``htnn.evaluation.testing:load_fake_dataset``.

The fake frames are black with the target drawn as a white rectangle at its (integer) ground-truth box,
so :class:`OracleTracker` recovers the ground truth exactly from the pixels.
"""

from __future__ import annotations

import os
import time
from pathlib import Path

import cv2
import numpy as np

from htnn.datasets.base import Sequence
from htnn.trackers.base import Tracker

__all__ = [
    "OracleTracker",
    "ConstantTracker",
    "oracle",
    "constant",
    "offset",
    "write_fake_sequence",
    "make_fake_otb",
    "make_moving_sequences",
    "load_fake_dataset",
    "FakeDataset",
    "INTERRUPT_ENV",
]

#: When set to ``"x,y"``, fake trackers raise KeyboardInterrupt at ``init`` on a box starting there.
INTERRUPT_ENV = "HTNN_FAKE_INTERRUPT"


class _Counting(Tracker):
    """Base of the fakes: counts ``init`` calls in ``counter_file``; each ``update`` sleeps ``delay``
    seconds (a slow tracker without CPU cost) and then keeps the CPU busy for ``spin`` seconds (a
    compute-bound tracker, for timing parallel runs)."""

    def __init__(self, counter_file: str | None = None, delay: float = 0.0, spin: float = 0.0) -> None:
        self.counter_file = counter_file
        self.delay, self.spin = float(delay), float(spin)
        self.box = np.zeros(4)

    def _work(self) -> None:
        if self.delay > 0:
            time.sleep(self.delay)
        if self.spin > 0:
            end = time.process_time() + self.spin
            while time.process_time() < end:
                pass

    def init(self, image: np.ndarray, box: np.ndarray) -> None:
        box = np.asarray(box, dtype=np.float64)
        stop = os.environ.get(INTERRUPT_ENV)
        if stop and np.allclose([float(v) for v in stop.split(",")], box[:2]):
            raise KeyboardInterrupt(f"fake interrupt at box {box.tolist()}")
        if self.counter_file:
            with open(self.counter_file, "a") as f:  # one short O_APPEND write per init
                f.write(",".join(f"{v:g}" for v in box) + "\n")
        self.box = box.copy()


class OracleTracker(_Counting):
    """Returns the bounding box of the bright pixels (the exact ground truth on fake frames) + offset."""

    name = "oracle"

    def __init__(
        self, counter_file: str | None = None, dx: float = 0.0, dy: float = 0.0, **work: float
    ) -> None:
        super().__init__(counter_file, **work)
        self.offset = np.array([dx, dy, 0.0, 0.0])

    def update(self, image: np.ndarray) -> np.ndarray:
        self._work()
        ys, xs = np.nonzero(image[:, :, 0] > 127)
        if len(xs):
            self.box = np.array([xs.min(), ys.min(), xs.max() - xs.min() + 1, ys.max() - ys.min() + 1], float)
        return self.box + self.offset


class ConstantTracker(_Counting):
    """Returns the initial box in every frame."""

    name = "constant"

    def update(self, image: np.ndarray) -> np.ndarray:
        self._work()
        return self.box.copy()


def oracle(weights: str | None = None, **params) -> Tracker:
    """Factory of :class:`OracleTracker` (``weights`` ignored)."""
    return OracleTracker(**params)


def offset(weights: str | None = None, dx: float = 3.0, dy: float = 4.0, **params) -> Tracker:
    """Oracle shifted by (dx, dy): centre error exactly 5 px by default."""
    return OracleTracker(dx=dx, dy=dy, **params)


def constant(weights: str | None = None, **params) -> Tracker:
    """Factory of :class:`ConstantTracker` (``weights`` ignored)."""
    return ConstantTracker(**params)


def write_fake_sequence(
    root: str | Path, name: str, boxes: np.ndarray, size: int = 16, attributes: tuple[str, ...] = ()
) -> Path:
    """Write an OTB-style folder ``root/name/img/0001.png ...`` + ``groundtruth_rect.txt``."""
    d = Path(root) / name
    (d / "img").mkdir(parents=True, exist_ok=True)
    boxes = np.asarray(boxes, dtype=np.float64)
    for i, (x, y, w, h) in enumerate(boxes):
        img = np.zeros((size, size, 3), np.uint8)
        if np.isfinite([x, y, w, h]).all():
            img[int(y) : int(y + h), int(x) : int(x + w)] = 255
        cv2.imwrite(str(d / "img" / f"{i + 1:04d}.png"), img)
    np.savetxt(d / "groundtruth_rect.txt", boxes, fmt="%g", delimiter=",")
    if attributes:
        (d / "attributes.txt").write_text(",".join(attributes) + "\n")
    return d


def make_fake_otb(root: str | Path) -> dict[str, np.ndarray]:
    """Three 16 x 16 sequences: ``diag`` (5x5 box moving (1, 1) px per frame, 10 frames), ``still``
    (static 5x3 box, 8 frames) and ``zigzag`` (4x4 box, 12 frames). Returns name -> ground truth."""
    t = np.arange(10, dtype=float)
    diag = np.stack([1 + t, 1 + t, np.full(10, 5.0), np.full(10, 5.0)], axis=1)
    still = np.tile([4.0, 6.0, 5.0, 3.0], (8, 1))
    zx = np.array([2, 4, 7, 9, 11, 9, 6, 4, 2, 3, 5, 8], float)
    zy = np.array([3, 3, 4, 6, 8, 10, 11, 9, 7, 5, 4, 3], float)
    zigzag = np.stack([zx, zy, np.full(12, 4.0), np.full(12, 4.0)], axis=1)
    seqs = {"diag": (diag, ("FM",)), "still": (still, ("FM", "OCC")), "zigzag": (zigzag, ("OCC",))}
    for name, (gt, attrs) in seqs.items():
        write_fake_sequence(root, name, gt, attributes=attrs)
    return {name: gt for name, (gt, _) in seqs.items()}


def make_moving_sequences(root: str | Path, count: int, frames: int = 8) -> list[str]:
    """``count`` 16 x 16 sequences ``move00``, ``move01``, ... of ``frames`` frames: a 4 x 4 box starting
    at a different place in each, moving one pixel right per frame (wrapping). Returns the names."""
    names = []
    for k in range(count):
        t = np.arange(frames, dtype=float)
        x0, y0 = 1 + k % 5, 1 + (3 * k) % 9
        gt = np.stack([1 + (x0 + t) % 10, np.full(frames, y0), np.full(frames, 4.0), np.full(frames, 4.0)], 1)
        names.append(f"move{k:02d}")
        write_fake_sequence(root, names[-1], gt)
    return names


class FakeDataset:
    """Sequences of a folder written by :func:`write_fake_sequence`, indexable by position or name."""

    def __init__(self, root: str | Path, name: str = "fake") -> None:
        self.root = Path(root)
        self.name = name
        self._names = sorted(p.name for p in self.root.iterdir() if (p / "groundtruth_rect.txt").is_file())

    @property
    def names(self) -> list[str]:
        return list(self._names)

    def __len__(self) -> int:
        return len(self._names)

    def __getitem__(self, index: int | str) -> Sequence:
        name = self._names[index] if isinstance(index, int) else index
        if name not in self._names:
            raise KeyError(f"no sequence {name!r} under {self.root}")
        d = self.root / name
        gt = np.loadtxt(d / "groundtruth_rect.txt", delimiter=",", ndmin=2)
        attrs = (
            (d / "attributes.txt").read_text().strip().split(",") if (d / "attributes.txt").exists() else []
        )
        return Sequence(
            name=name,
            frame_paths=sorted((d / "img").glob("*.png")),
            boxes=gt,
            attributes=tuple(a for a in attrs if a),
            dataset=self.name,
        )


def load_fake_dataset(root: str | Path, **options) -> FakeDataset:
    """Loader with the signature of ``htnn.datasets.registry.load_dataset`` minus the name."""
    return FakeDataset(root, **options)
