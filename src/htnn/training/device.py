"""Where a run trains: the device, and under ``torchrun`` the process group.

Launched by ``torchrun`` (``WORLD_SIZE > 1``), :func:`setup_distributed` joins the process group (nccl on
CUDA, gloo on CPU); :class:`Distributed` says which process this is, averages the loss over the
processes and gives every process rank 0's buffers.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import torch
import torch.distributed as dist
from torch import nn

__all__ = ["pick_device", "Distributed", "setup_distributed"]


def pick_device(name: str) -> torch.device:
    """``auto`` (CUDA when available), ``cpu`` or ``cuda``; CUDA is the process's ``LOCAL_RANK`` GPU."""
    if name == "auto":
        name = "cuda" if torch.cuda.is_available() else "cpu"
    if name == "cuda":
        local = int(os.environ.get("LOCAL_RANK", "0"))
        torch.cuda.set_device(local)
        return torch.device("cuda", local)
    return torch.device(name)


@dataclass
class Distributed:
    """This process among the ``world`` training processes (one, without torchrun)."""

    world: int = 1
    rank: int = 0
    local_rank: int = 0
    owns_group: bool = False

    @property
    def main(self) -> bool:
        """The process that writes the files (rank 0)."""
        return self.rank == 0

    def mean(self, value: torch.Tensor) -> float:
        """``value`` averaged over the processes."""
        if self.world > 1:
            dist.all_reduce(value)
            value = value / self.world
        return float(value)

    def broadcast_buffers(self, net: nn.Module) -> None:
        """Give every process rank 0's buffers (DDP syncs them before each forward, so the BN statistics
        of the last forward still differ)."""
        if self.world > 1:
            for b in net.buffers():
                dist.broadcast(b.data, src=0)

    def close(self) -> None:
        """Leave the process group this process joined."""
        if self.owns_group and dist.is_initialized():
            dist.destroy_process_group()


def setup_distributed(device: torch.device) -> Distributed:
    """Join the process group when launched by torchrun with ``WORLD_SIZE > 1``."""
    world = int(os.environ.get("WORLD_SIZE", "1"))
    if world <= 1:
        return Distributed()
    local_rank = int(os.environ.get("LOCAL_RANK", "0"))
    owns = False
    if not dist.is_initialized():
        dist.init_process_group(backend="nccl" if device.type == "cuda" else "gloo")
        owns = True
    return Distributed(
        world=dist.get_world_size(), rank=dist.get_rank(), local_rank=local_rank, owns_group=owns
    )
