"""The items of each epoch, in a seeded order, from any batch on (a run resuming mid-epoch)."""

from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence

import torch
from torch.utils.data import DataLoader, Dataset, Sampler
from torch.utils.data.distributed import DistributedSampler

__all__ = [
    "EpochOrder",
    "EpochSampler",
    "seeded_permutation",
    "seeded_sampler",
    "distributed_permutation",
    "in_order",
    "make_loader",
]


#: The order of an epoch's items: epoch -> indices into the epoch (0 .. epoch length - 1).
EpochOrder = Callable[[int], Sequence[int]]


class EpochSampler(Sampler[int]):
    """The items of the current epoch as the dataset's global indices ``epoch * epoch_len + i``, in the
    order ``order(epoch)``, the first ``skip`` dropped (a run resuming mid-epoch).

    :meth:`set` moves it to another epoch; it lives in the main process, so one DataLoader with
    persistent workers serves every epoch and the workers learn the epoch from the index.
    """

    def __init__(self, epoch_len: int, order: EpochOrder) -> None:
        self.epoch_len, self.order = epoch_len, order
        self.epoch, self.skip = 0, 0
        self._indices: Sequence[int] = order(0)

    def set(self, epoch: int, skip: int = 0) -> None:
        """Serve 0-based ``epoch`` next, its first ``skip`` items left out."""
        self.epoch, self.skip = epoch, skip
        self._indices = self.order(epoch)

    def __iter__(self) -> Iterator[int]:
        for i in self._indices[self.skip :]:
            yield self.epoch * self.epoch_len + int(i)

    def __len__(self) -> int:
        return max(0, len(self._indices) - self.skip)

    @property
    def items_per_epoch(self) -> int:
        """This process's items in a whole epoch (none skipped)."""
        return len(self._indices)


def seeded_permutation(length: int, seed: int) -> EpochOrder:
    """A fresh permutation of ``length`` items per epoch, from a generator seeded by ``(seed, epoch)``."""

    def order(epoch: int) -> list[int]:
        g = torch.Generator().manual_seed(int(seed) * 1_000_003 + int(epoch))
        return torch.randperm(length, generator=g).tolist()

    return order


def seeded_sampler(length: int, batch_size: int, seed: int) -> EpochSampler:
    """One process's sampler over epochs of ``length`` items in :func:`seeded_permutation` order; raises
    ValueError where an epoch holds no full batch of ``batch_size``."""
    if length // batch_size < 1:
        raise ValueError(f"an epoch of {length} pairs gives no full batch of {batch_size}")
    return EpochSampler(length, seeded_permutation(length, seed))


def distributed_permutation(dataset: Dataset, world: int, rank: int, seed: int) -> EpochOrder:
    """This process's share of the epoch's permutation (``DistributedSampler``: shuffled with
    ``seed + epoch``, cut to a multiple of ``world``, every ``world``-th item from ``rank``)."""
    base = DistributedSampler(dataset, num_replicas=world, rank=rank, shuffle=True, seed=seed, drop_last=True)

    def order(epoch: int) -> list[int]:
        base.set_epoch(epoch)
        return list(base)

    return order


def in_order(length: int) -> EpochOrder:
    """The items ``0 .. length - 1`` in order, every epoch."""
    return lambda epoch: range(length)


def make_loader(
    dataset: Dataset, batch_size: int, sampler: EpochSampler, num_workers: int, device: torch.device
) -> DataLoader:
    """The run's one DataLoader: full batches only, workers kept between epochs (their caches too)."""
    return DataLoader(
        dataset,
        batch_size=batch_size,
        sampler=sampler,
        num_workers=num_workers,
        persistent_workers=num_workers > 0,
        pin_memory=device.type == "cuda",
        drop_last=True,
    )
