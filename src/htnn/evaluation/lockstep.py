"""Lock-step tracking: several sequences at once, their search crops through the network in one batch.

One thread per sequence runs the tracker's ordinary ``init`` / ``update`` loop. The sequences' trackers
share one SiamFC network, whose ``features`` call is replaced by a :class:`Lockstep` batcher: a call waits
until every sequence still running has made its call (a *round*), then the round's images go through the
network together, grouped by size (a template crop meets the others' search crops), and each caller gets
its own rows back. A convolution computes every image of a batch on its own, so the boxes are the
one-at-a-time path's to the last digit (a test checks it); a frame's recorded time is its round's.

Trackers without a SiamFC branch (NanoTrack, FlyNet, HSTNN) are tracked one sequence after another.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from typing import Any

import torch

__all__ = ["Lockstep", "batched_network", "shared_network"]


class Lockstep:
    """Batches the calls of ``participants`` threads to ``fn`` (images N x C x H x W -> features).

    Each participant calls :meth:`join` before its first call and :meth:`leave` after its last one; a
    round runs as soon as every participant still joined is waiting in a call.
    """

    def __init__(self, fn: Callable[[torch.Tensor], torch.Tensor]) -> None:
        self._fn = fn
        self._cond = threading.Condition()
        self._live = 0
        self._waiting: dict[int, torch.Tensor] = {}
        self._done: dict[int, torch.Tensor | BaseException] = {}
        self._tickets = 0
        self.rounds = 0  # network calls made (one per round and image size)

    def join(self) -> None:
        with self._cond:
            self._live += 1

    def leave(self) -> None:
        with self._cond:
            self._live -= 1
            self._run_round_if_complete()

    def __call__(self, images: torch.Tensor) -> torch.Tensor:
        with self._cond:
            ticket = self._tickets
            self._tickets += 1
            self._waiting[ticket] = images
            self._run_round_if_complete()
            while ticket not in self._done:
                self._cond.wait()
            out = self._done.pop(ticket)
        if isinstance(out, BaseException):
            raise out
        return out

    def _run_round_if_complete(self) -> None:
        # Every other participant is blocked in a call, so running the network under the lock holds
        # nobody up.
        if not self._waiting or len(self._waiting) < self._live:
            return
        waiting, self._waiting = self._waiting, {}
        by_size: dict[tuple[int, ...], list[int]] = {}
        for ticket, images in waiting.items():
            by_size.setdefault(tuple(images.shape[1:]), []).append(ticket)
        for tickets in by_size.values():
            parts = [waiting[t] for t in tickets]
            try:
                out = self._fn(torch.cat(parts) if len(parts) > 1 else parts[0])
                for ticket, rows in zip(tickets, out.split([len(p) for p in parts]), strict=True):
                    self._done[ticket] = rows
            except Exception as exc:  # every caller of this group gets the error
                for ticket in tickets:
                    self._done[ticket] = exc
            self.rounds += 1
        self._cond.notify_all()


class _BatchedNetwork:
    """A SiamFC network whose ``features`` go through a :class:`Lockstep`; everything else is the
    network's own."""

    def __init__(self, net: Any, lockstep: Lockstep) -> None:
        self._net = net
        self._lockstep = lockstep

    def features(self, images: torch.Tensor) -> torch.Tensor:
        return self._lockstep(images)

    def __getattr__(self, name: str) -> Any:
        return getattr(self._net, name)


def shared_network(trackers: list[Any]) -> Any | None:
    """The one SiamFC network every tracker's branch uses, or None (another branch, or several
    networks)."""
    from htnn.siamfc.branch import SiamFCBranch

    branches = [getattr(t, "branch", None) for t in trackers]
    if not branches or not all(isinstance(b, SiamFCBranch) for b in branches):
        return None
    nets = {id(b.net): b.net for b in branches}
    return next(iter(nets.values())) if len(nets) == 1 else None


def batched_network(trackers: list[Any]) -> Lockstep | None:
    """Route the trackers' network calls through one :class:`Lockstep` (None where they share no SiamFC
    network: track them one at a time)."""
    net = shared_network(trackers)
    if net is None:
        return None
    lockstep = Lockstep(net.features)
    for tracker in trackers:
        tracker.branch.net = _BatchedNetwork(net, lockstep)
    return lockstep
