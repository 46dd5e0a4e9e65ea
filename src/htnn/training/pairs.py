"""Exemplar-search training pairs drawn from tracking sequences (siamfc-pytorch's ``Pair`` dataset).

Each item picks one sequence and two of its frames at most ``max_frame_gap`` frames apart whose boxes are
valid, reads both frames and passes them with their boxes to a transform (see
:mod:`htnn.training.transforms`); optionally a fraction of the items are negative pairs, whose search
frame comes from another sequence (NanoTrack's recipe). All randomness of an item (frame choice and
augmentation) comes from a ``numpy.random.Generator`` seeded with ``(seed, epoch, index)``, so an item is
the same whatever the worker, process or resume point that loads it.
"""

from __future__ import annotations

from collections.abc import Callable
from collections.abc import Sequence as SequenceABC
from typing import Any

import numpy as np
from torch.utils.data import Dataset

from htnn.datasets.base import Sequence
from htnn.training.config import PairRunConfig
from htnn.training.sequences import training_sequences

__all__ = ["PairDataset", "pair_dataset", "valid_frame_mask", "noise_filter_mask", "sample_pair", "item_rng"]

#: A pair transform: (rng, image_z, image_x, box_z, box_x) -> whatever the DataLoader collates.
PairTransform = Callable[[np.random.Generator, np.ndarray, np.ndarray, np.ndarray, np.ndarray], Any]


def item_rng(seed: int, epoch: int, index: int) -> np.random.Generator:
    """The generator of item ``index`` in ``epoch`` (independent streams via numpy's SeedSequence)."""
    return np.random.default_rng([int(seed) & 0xFFFFFFFF, int(epoch), int(index)])


def valid_frame_mask(seq: Sequence) -> np.ndarray:
    """Frames whose box is finite with positive width and height and which are not marked absent."""
    boxes = np.asarray(seq.boxes, dtype=np.float64).reshape(-1, 4)
    mask = np.isfinite(boxes).all(axis=1) & (boxes[:, 2] > 0) & (boxes[:, 3] > 0)
    absence = seq.extra.get("absence") if seq.extra else None
    if absence is not None and len(absence) == len(mask):
        mask &= ~np.asarray(absence).astype(bool)
    return mask


def noise_filter_mask(
    boxes: np.ndarray, image_wh: tuple[int, int], cover: np.ndarray | None = None
) -> np.ndarray:
    """siamfc-pytorch's filter of noisy frames (``Pair._filter``).

    Keeps boxes of area >= 20, sides in [20, 500] px and in [1%, 50%] of the image side, aspect ratio in
    [1/4, 4] and, where GOT-10k ``cover`` (visible ratio, 0..8) is given, cover > max(1, 0.3 * max cover).
    """
    b = np.asarray(boxes, dtype=np.float64).reshape(-1, 4)
    size = np.asarray(image_wh, dtype=np.float64)[None, :]
    with np.errstate(invalid="ignore", divide="ignore"):
        wh = b[:, 2:]
        aspect = b[:, 2] / np.maximum(1.0, b[:, 3])
        mask = (
            (b[:, 2] * b[:, 3] >= 20)
            & np.all(wh >= 20, axis=1)
            & np.all(wh <= 500, axis=1)
            & np.all(wh / size >= 0.01, axis=1)
            & np.all(wh / size <= 0.5, axis=1)
            & (aspect >= 0.25)
            & (aspect <= 4)
        )
    if cover is not None and len(cover) == len(mask):
        c = np.asarray(cover, dtype=np.float64)
        mask &= c > max(1.0, float(np.nanmax(c)) * 0.3)
    return mask


def sample_pair(rng: np.random.Generator, valid: np.ndarray, max_frame_gap: int) -> tuple[int, int]:
    """Two frame indices among ``valid`` (sorted indices) at most ``max_frame_gap`` frames apart.

    The exemplar frame is uniform over ``valid``; the search frame is uniform over the other valid frames
    within the gap (either direction, as the original SiamFC), or the exemplar frame itself if none is.
    """
    valid = np.asarray(valid)
    if len(valid) == 0:
        raise ValueError("sample_pair: no valid frames")
    iz = int(valid[rng.integers(len(valid))])
    lo = int(np.searchsorted(valid, iz - max_frame_gap, side="left"))
    hi = int(np.searchsorted(valid, iz + max_frame_gap, side="right"))
    candidates = valid[lo:hi]
    candidates = candidates[candidates != iz]
    if len(candidates) == 0:
        return iz, iz
    return iz, int(candidates[rng.integers(len(candidates))])


class PairDataset(Dataset):
    """Random exemplar/search frame pairs over a collection of :class:`~htnn.datasets.base.Sequence`.

    Args:
        sequences: any indexable collection of Sequences (e.g. a dataset from the registry).
        transform: called as ``transform(rng, image_z, image_x, box_z, box_x)``; without one an item is
            ``(image_z, image_x, box_z, box_x)``.
        max_frame_gap: largest frame distance between the two frames (siamfc-pytorch: 100).
        pairs_per_seq: items per usable sequence per epoch (the default epoch length).
        pairs_per_epoch: epoch length overriding ``pairs_per_seq``; item ``i`` uses sequence ``i mod S``.
        seed: base seed; item ``i`` of epoch ``e`` draws from :func:`item_rng` ``(seed, e, i)``.
        noise_filter: also apply siamfc-pytorch's :func:`noise_filter_mask` (reads each sequence's first
            frame once, lazily, for the image size); sequences it leaves with < 2 frames are replaced by
            another one drawn from the item's generator.
        negative_fraction: chance that an item is a negative pair (NanoTrack's recipe): its search frame is
            a random frame of another sequence (of the same one where there is no other). Above 0 the
            transform is called with the keyword ``negative`` (True for those items); at 0 it is called
            as before and the items draw exactly what they drew before.

    Sequences with fewer than two valid frames (finite, positive-size, not absent) are skipped. Indices
    ``>= len(self)`` are read as ``epoch * len(self) + index`` (see :meth:`global_index`), which lets a
    sampler carry the epoch to persistent workers; :meth:`set_epoch` sets the epoch for plain indices.
    """

    def __init__(
        self,
        sequences: SequenceABC[Sequence],
        transform: PairTransform | None = None,
        max_frame_gap: int = 100,
        pairs_per_seq: int = 1,
        pairs_per_epoch: int | None = None,
        seed: int = 0,
        noise_filter: bool = False,
        negative_fraction: float = 0.0,
    ) -> None:
        super().__init__()
        if max_frame_gap < 1:
            raise ValueError(f"max_frame_gap must be >= 1, got {max_frame_gap}")
        if not 0.0 <= negative_fraction <= 1.0:
            raise ValueError(f"negative_fraction must lie in [0, 1], got {negative_fraction}")
        self.negative_fraction = float(negative_fraction)
        self.sequences = sequences
        self.transform = transform
        self.max_frame_gap = int(max_frame_gap)
        self.seed = int(seed)
        self.noise_filter = bool(noise_filter)
        self.epoch = 0
        self._valid: list[np.ndarray] = []
        self._seq_index: list[int] = []
        for i in range(len(sequences)):
            seq = sequences[i]
            idx = np.flatnonzero(valid_frame_mask(seq))
            if len(idx) >= 2:
                self._seq_index.append(i)
                self._valid.append(idx)
        if not self._seq_index:
            raise ValueError(f"none of the {len(sequences)} sequences has two frames with valid boxes")
        self._filtered: dict[int, np.ndarray] = {}
        n = len(self._seq_index)
        self._len = int(pairs_per_epoch) if pairs_per_epoch is not None else n * int(pairs_per_seq)
        if self._len < 1:
            raise ValueError(f"an epoch needs at least one pair, got {self._len}")

    @property
    def num_sequences(self) -> int:
        """Usable sequences (two or more valid frames)."""
        return len(self._seq_index)

    def __len__(self) -> int:
        return self._len

    def set_epoch(self, epoch: int) -> None:
        self.epoch = int(epoch)

    def global_index(self, epoch: int, index: int) -> int:
        """The index that addresses item ``index`` of ``epoch`` regardless of :meth:`set_epoch`."""
        return int(epoch) * self._len + int(index)

    def _frames_of(self, k: int) -> np.ndarray:
        valid = self._valid[k]
        if not self.noise_filter:
            return valid
        if k not in self._filtered:
            seq = self.sequences[self._seq_index[k]]
            h, w = seq.frame(int(valid[0])).shape[:2]
            cover = seq.extra.get("cover") if seq.extra else None
            keep = noise_filter_mask(seq.boxes, (w, h), cover)
            self._filtered[k] = valid[keep[valid]]
        return self._filtered[k]

    def pair_indices(self, index: int) -> tuple[int, int, int, np.random.Generator]:
        """(sequence index, exemplar frame, search frame, the item's generator) of item ``index``."""
        if index >= self._len:
            epoch, index = divmod(int(index), self._len)
        else:
            epoch = self.epoch
        rng = item_rng(self.seed, epoch, index)
        k = index % len(self._seq_index)
        frames = self._frames_of(k)
        tries = 0
        while len(frames) < 2:
            tries += 1
            if tries > 100:
                raise RuntimeError("noise filter leaves fewer than 2 frames in 100 randomly drawn sequences")
            k = int(rng.integers(len(self._seq_index)))
            frames = self._frames_of(k)
        iz, ix = sample_pair(rng, frames, self.max_frame_gap)
        return self._seq_index[k], iz, ix, rng

    def other_frame(self, rng: np.random.Generator, sequence: int) -> tuple[int, int]:
        """(sequence index, frame) of a random usable frame of a sequence other than ``sequence`` (any
        sequence where it is the only one)."""
        others = [k for k, i in enumerate(self._seq_index) if i != sequence] or list(
            range(self.num_sequences)
        )
        for _ in range(100):
            k = others[int(rng.integers(len(others)))]
            frames = self._frames_of(k)
            if len(frames):
                return self._seq_index[k], int(frames[rng.integers(len(frames))])
        raise RuntimeError("noise filter leaves no frame in 100 randomly drawn sequences")

    def __getitem__(self, index: int) -> Any:
        s, iz, ix, rng = self.pair_indices(int(index))
        negative = self.negative_fraction > 0 and bool(rng.random() < self.negative_fraction)
        sx = s
        if negative:
            sx, ix = self.other_frame(rng, s)
        seq, seq_x = self.sequences[s], self.sequences[sx]
        z, x = seq.frame(iz), seq_x.frame(ix)
        box_z, box_x = np.asarray(seq.boxes[iz], np.float64), np.asarray(seq_x.boxes[ix], np.float64)
        if self.transform is None:
            return z, x, box_z, box_x
        if self.negative_fraction > 0:
            return self.transform(rng, z, x, box_z, box_x, negative=negative)
        return self.transform(rng, z, x, box_z, box_x)


def pair_dataset(
    cfg: PairRunConfig,
    transform: PairTransform,
    sequences: SequenceABC[Sequence] | None = None,
    negative_fraction: float = 0.0,
) -> PairDataset:
    """The pairs of a run: ``cfg``'s sampling settings over ``sequences`` (loaded from ``cfg.data`` unless
    given), each pair through ``transform``; ``negative_fraction`` of them negative pairs."""
    return PairDataset(
        training_sequences(cfg, sequences),
        transform=transform,
        max_frame_gap=cfg.max_frame_gap,
        pairs_per_seq=cfg.pairs_per_seq,
        pairs_per_epoch=cfg.pairs_per_epoch,
        seed=cfg.seed,
        noise_filter=cfg.noise_filter,
        negative_fraction=negative_fraction,
    )
