"""Fake trackers with known errors for testing the experiments (importable by worker processes).

They read the target from the fake frames of :mod:`htnn.evaluation.testing` (white rectangle on black) and
then spoil chosen frames: ``bad_every=K`` shifts every frame ``i >= 1`` with ``i % K == 0`` by ``dx`` pixels
(40 by default: outside the 20 px precision threshold and zero overlap); ``jump_at=J`` shifts every frame
from ``J`` on by ``dx`` (an abrupt jump); ``drift_rate=R`` shifts frame ``i`` by ``R * i`` (slow drift).
Each ``init`` appends a line to the file named by ``$HTNN_FAKE_COUNTER`` when set (counting tracker runs);
each ``update`` sleeps ``$HTNN_FAKE_DELAY`` seconds when set (a slow tracker, so a test sees any re-tracking
in the time it takes; the delay is no parameter, so it changes no configuration hash).
With ``record=True`` the tracker keeps ``diagnostics`` with small synthetic S_A / S_C / S_H maps.
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from htnn.experiments.sensitivity import PAPER_DEFAULTS
from htnn.trackers.base import Tracker

__all__ = [
    "COUNTER_ENV",
    "DELAY_ENV",
    "FakeTracker",
    "fake",
    "fake_htnn",
    "FAKE_FACTORIES",
    "FAKE_NANOTRACK_FACTORIES",
    "count_inits",
]

COUNTER_ENV = "HTNN_FAKE_COUNTER"
DELAY_ENV = "HTNN_FAKE_DELAY"


@dataclass
class _Diag:
    frame: int
    S_A: np.ndarray
    S_C: np.ndarray
    S_H: np.ndarray


def _bump(n: int, r: float, c: float) -> np.ndarray:
    y, x = np.mgrid[0:n, 0:n]
    return np.exp(-((y - r) ** 2 + (x - c) ** 2) / 8.0)


class FakeTracker(Tracker):
    """Oracle on the fake frames, spoiled as the module docstring says."""

    name = "fake"

    def __init__(
        self,
        bad_every: int = 0,
        jump_at: int = 0,
        drift_rate: float = 0.0,
        dx: float = 40.0,
        record: bool = False,
    ) -> None:
        self.bad_every, self.jump_at, self.drift_rate, self.dx = int(bad_every), int(jump_at), drift_rate, dx
        self.record = record
        self.diagnostics: list[_Diag] = []

    def init(self, image: np.ndarray, box: np.ndarray) -> None:
        path = os.environ.get(COUNTER_ENV)
        if path:
            with open(path, "a") as f:
                f.write("init\n")
        self.i = 0
        self.box = np.asarray(box, float).copy()
        self.diagnostics = []

    def update(self, image: np.ndarray) -> np.ndarray:
        delay = float(os.environ.get(DELAY_ENV) or 0.0)
        if delay > 0:
            time.sleep(delay)
        self.i += 1
        ys, xs = np.nonzero(image[:, :, 0] > 127)
        if len(xs):
            self.box = np.array([xs.min(), ys.min(), xs.max() - xs.min() + 1, ys.max() - ys.min() + 1], float)
        shift = self.drift_rate * self.i
        if self.bad_every and self.i % self.bad_every == 0:
            shift += self.dx
        if self.jump_at and self.i >= self.jump_at:
            shift += self.dx
        out = self.box + np.array([shift, 0.0, 0.0, 0.0])
        if self.record:
            n = 17
            off = min(shift / 4.0, 8.0)
            self.diagnostics.append(
                _Diag(self.i, _bump(n, 8, 8 + off), _bump(n, 8, 8), _bump(n, 8, 8 + off / 2))
            )
        return out


def fake(weights: str | None = None, **params: Any) -> Tracker:
    """Factory of :class:`FakeTracker` (``weights`` ignored)."""
    return FakeTracker(**params)


def fake_htnn(weights: str | None = None, bad_every: int = 0, record: bool = False, **params: Any) -> Tracker:
    """An HTNN stand-in taking the paper's parameters: perfect at the defaults; otherwise every
    ``max(1, 6 - round(10 * |lambda - 0.92|))``-th frame is spoiled (lambda), or every 2nd (any other)."""
    unknown = set(params) - set(PAPER_DEFAULTS)
    if unknown:
        raise KeyError(f"unknown tracker parameter(s) {sorted(unknown)}")
    every = bad_every
    for k, v in params.items():
        if float(v) != PAPER_DEFAULTS[k]:
            every = 2 if k != "lambda" else max(1, 6 - round(10 * abs(float(v) - 0.92)))
    return FakeTracker(bad_every=every, record=record)


fake_htnn.DEFAULTS = dict(PAPER_DEFAULTS)  # type: ignore[attr-defined]


def _role(every: int = 0, **kw: Any):
    def factory(weights: str | None = None, record: bool = False, **params: Any) -> Tracker:
        return FakeTracker(bad_every=every, record=record, **{**kw, **params})

    return factory


fake_siamfc = _role(2)
fake_cann_dh = _role(3)
fake_cann_m = _role(1)
fake_rep_only = _role(4)
fake_est_only = _role(6)
fake_adaptive = _role(5)
fake_perfect = _role(0)

#: role -> import path of its fake (quality: htnn perfect > est_only > adaptive > rep_only > cann_dh > siamfc
#: > cann_m).
FAKE_FACTORIES = {
    "htnn": "htnn.experiments.fakes:fake_htnn",
    "siamfc": "htnn.experiments.fakes:fake_siamfc",
    "cann_dh": "htnn.experiments.fakes:fake_cann_dh",
    "cann_m": "htnn.experiments.fakes:fake_cann_m",
    "htnn_rep_only": "htnn.experiments.fakes:fake_rep_only",
    "htnn_est_only": "htnn.experiments.fakes:fake_est_only",
    "htnn_adaptive": "htnn.experiments.fakes:fake_adaptive",
}
#: The NanoTrack family's fakes: each as good as its SiamFC counterpart (HTNN^NanoTrack perfect).
FAKE_NANOTRACK_FACTORIES = {
    "nanotrack": "htnn.experiments.fakes:fake_siamfc",
    "htnn_nano": "htnn.experiments.fakes:fake_perfect",
    "cann_dh_nano": "htnn.experiments.fakes:fake_cann_dh",
    "htnn_nano_rep_only": "htnn.experiments.fakes:fake_rep_only",
    "htnn_nano_est_only": "htnn.experiments.fakes:fake_est_only",
    "htnn_adaptive_nano": "htnn.experiments.fakes:fake_adaptive",
}


def count_inits(path: str | os.PathLike) -> int:
    """Lines written to the counter file (0 when absent)."""
    try:
        with open(path) as f:
            return sum(1 for _ in f)
    except FileNotFoundError:
        return 0
