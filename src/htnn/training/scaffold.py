"""The epoch loop every trainer shares, and what it records: log rows, losses, progress, the result.

:func:`run_epochs` runs SiamFC's, FlyNet's and NanoTrack's epochs from any position (epoch, batch within
the epoch, iteration), saving the resume state (:mod:`htnn.training.resume`) where it must; the HSTNN
trainer, counted in iterations only, uses the same :class:`StepLog`. A one-process trainer (FlyNet,
NanoTrack) opens its run with :func:`start_run`, restores where it stopped with :func:`resume_position`
and runs its epochs with :func:`run_single_process`. The rest of the loop's pieces:
:mod:`htnn.training.sampling` (the epoch's items from any batch on) and :mod:`htnn.training.device`
(device and torchrun processes).
"""

from __future__ import annotations

import contextlib
import csv
import hashlib
import io
import logging
import math
import time
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
import torch
from torch import nn
from torch.utils.data import Dataset

from htnn.files import atomic_write_text
from htnn.training.config import PairRunConfig, RunConfig
from htnn.training.device import pick_device
from htnn.training.resume import STATE_NAME, open_run, restore_train_state, seed_everything
from htnn.training.sampling import EpochSampler, make_loader

__all__ = [
    "LOG_NAME",
    "CONFIG_NAME",
    "EPOCH_LOG_FIELDS",
    "TrainResult",
    "Position",
    "start_run",
    "resume_position",
    "CsvLog",
    "StepLog",
    "progress_bar",
    "saved_on_interrupt",
    "EpochHooks",
    "run_epochs",
    "run_single_process",
    "parameter_digest",
]

log = logging.getLogger(__name__)

LOG_NAME = "log.csv"
CONFIG_NAME = "config.json"
#: The columns of ``log.csv`` for epoch-based runs (:func:`run_epochs`).
EPOCH_LOG_FIELDS = ("iteration", "epoch", "batch", "loss", "lr", "seconds")


@dataclass
class TrainResult:
    """What a call of a trainer did (on every process; files are written by the main one)."""

    out: Path
    epoch: int | None  # completed epochs (None: a run counted in iterations only)
    iteration: int  # optimizer steps in total
    start_iteration: int  # steps already done when this call started (resume)
    losses: list[float]  # this call's per-iteration losses (mean over processes)
    seconds_per_iteration: float  # median wall time of this call's iterations
    checkpoint: Path | None  # the final weights


@dataclass
class Position:
    """Where a run stands: completed epochs, batches done in the current epoch, optimizer steps in total."""

    epoch: int = 0
    batch: int = 0
    iteration: int = 0


# --- the run folder and the resume state ------------------------------------------------------------
def start_run(cfg: RunConfig) -> tuple[torch.device, Path, Path]:
    """A one-process run's device, output folder (:func:`htnn.training.resume.open_run`, ``cfg`` written
    to its ``config.json``) and resume-state path, with the global generators seeded from ``cfg.seed``."""
    device = pick_device(cfg.device)
    out = open_run(cfg)
    atomic_write_text(out / CONFIG_NAME, cfg.to_json() + "\n")
    seed_everything(cfg.seed)
    return device, out, out / STATE_NAME


def resume_position(
    cfg: RunConfig,
    state_path: Path,
    model: nn.Module,
    optimizer: torch.optim.Optimizer,
    announce: bool = True,
) -> tuple[Position, dict[str, Any] | None]:
    """Where a run starts, and the resume state it starts from (None for a fresh run).

    With ``cfg.resume`` and a state at ``state_path``, the model, optimizer and generators are restored
    (:func:`htnn.training.resume.restore_train_state`) and the saved position is returned with the state
    (for the trainer's own entries: the scheduler, ...); otherwise the start. ``announce`` logs which.
    """
    if not (cfg.resume and state_path.is_file()):
        if cfg.resume and announce:
            log.info("no %s yet: starting a fresh run", state_path)
        return Position(), None
    state = restore_train_state(state_path, cfg, model, optimizer)
    pos = Position(int(state["epoch"]), int(state["batch"]), int(state["iteration"]))
    if announce:
        log.info(
            "resuming %s at epoch %d, batch %d, iteration %d",
            state_path.parent,
            pos.epoch + 1,
            pos.batch,
            pos.iteration,
        )
    return pos, state


class CsvLog:
    """``log.csv``, one row per iteration; rows past ``iteration`` (written after the resume state was last
    saved) are dropped on opening, so that a resumed run's log reads as the uninterrupted run's."""

    def __init__(self, path: Path, fields: Sequence[str], iteration: int) -> None:
        self.fields = tuple(fields)
        rows: list[dict[str, str]] = []
        if path.is_file():
            with path.open(newline="") as f:
                rows = [r for r in csv.DictReader(f) if r.get("iteration", "").isdigit()]
            rows = [r for r in rows if int(r["iteration"]) <= iteration]
        kept = io.StringIO(newline="")
        writer = csv.writer(kept)
        writer.writerow(self.fields)
        for r in rows:
            writer.writerow([r.get(k, "") for k in self.fields])
        atomic_write_text(path, kept.getvalue())
        self._file = path.open("a", newline="")
        self._writer = csv.writer(self._file)

    def write(self, *values: object) -> None:
        """Append one row (flushed: the log is current if the run dies)."""
        self._writer.writerow(values)
        self._file.flush()

    def close(self) -> None:
        self._file.close()


def progress_bar(total: int, initial: int, desc: str, enabled: bool) -> Any:
    """A tqdm bar, or None when disabled."""
    if not enabled:
        return None
    from tqdm import tqdm

    return tqdm(total=total, initial=initial, desc=desc, dynamic_ncols=True, leave=False)


@dataclass
class StepLog:
    """This call's record of its iterations: losses, step times, the log rows (``log`` None on processes
    that write no files) and the progress bar."""

    log: CsvLog | None
    bar: Any = None
    losses: list[float] = field(default_factory=list)
    times: list[float] = field(default_factory=list)

    def add(self, loss: float, seconds: float, row: Sequence[object], where: str, **postfix: str) -> None:
        """Record one iteration; a non-finite ``loss`` raises FloatingPointError naming ``where``."""
        if not math.isfinite(loss):
            raise FloatingPointError(f"non-finite loss {loss} at {where}")
        self.losses.append(loss)
        self.times.append(seconds)
        if self.log is not None:
            self.log.write(*row)
        if self.bar is not None:
            self.bar.update(1)
            self.bar.set_postfix(loss=f"{loss:.4f}", **postfix)

    def close_bar(self) -> None:
        """Close the progress bar of the epoch that ended."""
        if self.bar is not None:
            self.bar.close()
            self.bar = None

    @property
    def seconds_per_iteration(self) -> float:
        """Median wall time of this call's iterations (NaN before the first)."""
        return float(np.median(self.times)) if self.times else math.nan

    def result(self, out: Path, epoch: int | None, iteration: int, checkpoint: Path | None) -> TrainResult:
        """What this call did, having reached ``iteration`` steps in total (each step of this call
        recorded one loss, so it started at ``iteration - len(losses)``)."""
        return TrainResult(
            out=out,
            epoch=epoch,
            iteration=iteration,
            start_iteration=iteration - len(self.losses),
            losses=self.losses,
            seconds_per_iteration=self.seconds_per_iteration,
            checkpoint=checkpoint,
        )

    def __enter__(self) -> StepLog:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close_bar()
        if self.log is not None:
            self.log.close()


@contextlib.contextmanager
def saved_on_interrupt(save: Callable[[], None], state_path: Path, announce: bool = True) -> Iterator[None]:
    """On Ctrl-C write the resume state (``save``), say where, and let the interrupt go on."""
    try:
        yield
    except KeyboardInterrupt:
        save()
        if announce:
            log.warning("interrupted: resume state written to %s", state_path)
        raise


class EpochHooks(NamedTuple):
    """What a trainer adds to :func:`run_epochs`.

    ``start_epoch(epoch)`` sets up the 0-based ``epoch`` and returns its learning rate (for the log);
    ``step(batch)`` runs one optimizer step and returns the loss; ``end_epoch(done)`` runs after ``done``
    epochs are complete (the schedule's step, the epoch's checkpoint); ``save_state()`` writes the resume
    state at the current position.
    """

    start_epoch: Callable[[int], float]
    step: Callable[[Any], float]
    end_epoch: Callable[[int], None]
    save_state: Callable[[], None]


def run_epochs(
    cfg: PairRunConfig,
    loader: Iterable[Any],
    sampler: EpochSampler,
    position: Position,
    steps: StepLog,
    batch_size: int,
    hooks: EpochHooks,
    desc: str = "epoch",
    progress: bool = True,
) -> None:
    """Train from ``position`` to the end of epoch ``cfg.epochs`` or to ``cfg.max_iterations`` steps.

    ``loader`` draws ``batch_size`` items per step through ``sampler``. After a full epoch ``position``
    moves on, then ``hooks.end_epoch`` and ``hooks.save_state`` run; the state is also saved every
    ``cfg.state_every`` iterations within an epoch and where the run stops mid-epoch. ``position`` is
    updated in place, so it is current whenever ``save_state`` reads it (Ctrl-C included).
    """
    pos = position
    limit = cfg.max_iterations
    batches_per_epoch = sampler.items_per_epoch // batch_size
    while pos.epoch < cfg.epochs and not (limit is not None and pos.iteration >= limit):
        lr = hooks.start_epoch(pos.epoch)
        sampler.set(pos.epoch, skip=pos.batch * batch_size)
        steps.bar = progress_bar(
            batches_per_epoch, pos.batch, f"{desc} {pos.epoch + 1}/{cfg.epochs}", progress
        )
        stopped = False
        for batch in loader:
            t0 = time.perf_counter()
            loss = hooks.step(batch)
            pos.iteration += 1
            pos.batch += 1
            dt = time.perf_counter() - t0
            row = (pos.iteration, pos.epoch + 1, pos.batch, f"{loss:.6f}", f"{lr:.6g}", f"{dt:.4f}")
            steps.add(loss, dt, row, f"epoch {pos.epoch + 1}, iteration {pos.iteration}", lr=f"{lr:.2e}")
            if cfg.state_every and pos.iteration % cfg.state_every == 0 and pos.batch < batches_per_epoch:
                hooks.save_state()
            if limit is not None and pos.iteration >= limit:
                stopped = pos.batch < batches_per_epoch
                break
        steps.close_bar()
        if stopped or pos.batch < batches_per_epoch:
            hooks.save_state()
            break
        pos.epoch += 1
        pos.batch = 0
        hooks.end_epoch(pos.epoch)
        hooks.save_state()


def run_single_process(
    cfg: PairRunConfig,
    dataset: Dataset,
    sampler: EpochSampler,
    position: Position,
    hooks: EpochHooks,
    device: torch.device,
    out: Path,
    desc: str,
) -> StepLog:
    """:func:`run_epochs` for a run in one process: its DataLoader, ``log.csv`` from ``position`` on, and
    the resume state saved on Ctrl-C. Returns the run's :class:`StepLog` (for :meth:`StepLog.result`)."""
    loader = make_loader(dataset, cfg.batch_size, sampler, cfg.num_workers, device)
    csv_log = CsvLog(out / LOG_NAME, EPOCH_LOG_FIELDS, position.iteration)
    with StepLog(csv_log) as steps, saved_on_interrupt(hooks.save_state, out / STATE_NAME):
        run_epochs(cfg, loader, sampler, position, steps, cfg.batch_size, hooks, desc, cfg.progress)
    return steps


def parameter_digest(net: nn.Module, buffers: bool = True) -> str:
    """SHA-256 over the parameters (and buffers: BN statistics) by name, dtype and bytes.

    Equal digests mean bitwise-equal models.
    """
    h = hashlib.sha256()
    tensors = net.state_dict() if buffers else dict(net.named_parameters())
    for name, t in sorted(tensors.items()):
        a = t.detach().cpu().contiguous()
        h.update(name.encode())
        h.update(str(a.dtype).encode())
        h.update(a.numpy().tobytes() if a.dtype != torch.bfloat16 else a.float().numpy().tobytes())
    return h.hexdigest()
