"""Resuming a run exactly where it stopped: the run folder, the resume state and the generator states.

Every training item is a pure function of ``(seed, epoch, index)`` (see
:func:`htnn.training.pairs.item_rng`), so a run that resumes at the same position with the same weights,
optimizer and global generator states repeats the uninterrupted run bit for bit.

The resume state ``train_state.pt`` holds only tensors, numbers, strings, lists and dicts (the numpy and
Python generator states as lists) and is read with ``torch.load(weights_only=True)``: a file that would
need to unpickle anything else is refused (:class:`TrainStateError`), since unpickling can run code.
"""

from __future__ import annotations

import dataclasses
import logging
import pickle
import random
import re
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from htnn.files import atomic_torch_save
from htnn.siamfc.checkpoints import CheckpointError
from htnn.training.config import RunConfig

__all__ = [
    "STATE_NAME",
    "TrainStateError",
    "open_run",
    "seed_everything",
    "rng_states",
    "set_rng_states",
    "module_state",
    "save_train_state",
    "load_train_state",
    "restore_train_state",
    "warn_config_changes",
]

log = logging.getLogger(__name__)

STATE_NAME = "train_state.pt"


class TrainStateError(CheckpointError):
    """A resume state that cannot be read, or could only be read by unpickling arbitrary objects."""


def open_run(cfg: RunConfig, main: bool = True) -> Path:
    """The output folder of ``cfg``, created by the main process.

    Raises FileExistsError when it already holds a resume state and ``cfg.resume`` is off (checked on
    every process, so that all of them stop).
    """
    out = Path(cfg.out)
    state_path = out / STATE_NAME
    if state_path.exists() and not cfg.resume:
        raise FileExistsError(
            f"{state_path} exists: pass resume=True (--resume) or choose another output folder"
        )
    if main:
        out.mkdir(parents=True, exist_ok=True)
    return out


def seed_everything(seed: int) -> None:
    """Seed Python's, numpy's and torch's global generators (the weights' initialisation draws from them)."""
    random.seed(seed)
    np.random.seed(seed % 2**32)
    torch.manual_seed(seed)


def rng_states() -> dict[str, Any]:
    """torch, numpy, Python (and CUDA) generator states as tensors, lists and numbers (weights_only-safe)."""
    _, key, pos, has_gauss, cached_gaussian = np.random.get_state(legacy=True)
    version, internal, gauss_next = random.getstate()
    states: dict[str, Any] = {
        "torch": torch.get_rng_state(),
        "numpy": {
            "key": [int(k) for k in key],
            "pos": int(pos),
            "has_gauss": int(has_gauss),
            "cached_gaussian": float(cached_gaussian),
        },
        "python": [version, list(internal), gauss_next],
    }
    if torch.cuda.is_available():
        states["cuda"] = torch.cuda.get_rng_state_all()
    return states


def set_rng_states(states: dict[str, Any]) -> None:
    """Restore the generator states saved by :func:`rng_states`."""
    torch.set_rng_state(states["torch"])
    n = states["numpy"]
    key = np.asarray(n["key"], dtype=np.uint32)
    np.random.set_state(("MT19937", key, n["pos"], n["has_gauss"], n["cached_gaussian"]))
    version, internal, gauss_next = states["python"]
    random.setstate((version, tuple(internal), gauss_next))
    if "cuda" in states and torch.cuda.is_available():
        torch.cuda.set_rng_state_all(states["cuda"])


def module_state(module: nn.Module) -> dict[str, torch.Tensor]:
    """A CPU copy of ``module``'s state dict (a snapshot the training can no longer change)."""
    return {k: v.detach().cpu().clone() for k, v in module.state_dict().items()}


def save_train_state(
    path: Path, model: nn.Module, optimizer: torch.optim.Optimizer, cfg: RunConfig, **entries: Any
) -> None:
    """Write the resume state atomically: weights, optimizer, generator states, config and ``entries``
    (the position, scheduler, ...), all of types that load with ``weights_only=True``."""
    state = {
        "model": module_state(model),
        "optimizer": optimizer.state_dict(),
        **entries,
        "rng": rng_states(),
        "config": dataclasses.asdict(cfg),
    }
    atomic_torch_save(state, path)


def load_train_state(path: Path) -> dict[str, Any]:
    """The resume state at ``path``, read with ``torch.load(weights_only=True)``.

    Raises :class:`TrainStateError` naming the file when it holds pickled objects other than tensors,
    numbers, strings, lists and dicts (unpickling them could run arbitrary code), cannot be read, or lacks
    the model, optimizer and generator states.
    """
    try:
        state = torch.load(path, map_location="cpu", weights_only=True)
    except pickle.UnpicklingError as exc:
        found = re.search(r"Unsupported global: GLOBAL (\S+)", str(exc))
        if found is None:  # not a pickle at all, or a truncated one
            why = re.search(r"WeightsUnpickler error:\s*(\S.*)", str(exc))
            detail = why.group(1) if why else str(exc).splitlines()[0]
            raise TrainStateError(f"{path}: cannot be read as a resume state ({detail})") from exc
        raise TrainStateError(
            f"{path}: refused to load the resume state: it holds a pickled object ({found.group(1)}), not "
            "only tensors, numbers, strings, lists and dicts, and unpickling it could run arbitrary code; "
            "resume only from a train_state.pt written by htnn training, or start afresh in another folder"
        ) from exc
    except Exception as exc:  # torch raises many types for truncated or foreign files
        raise TrainStateError(
            f"{path}: cannot be read as a resume state ({type(exc).__name__}: {exc})"
        ) from exc
    missing = [k for k in ("model", "optimizer", "rng") if not isinstance(state, dict) or k not in state]
    if missing:
        raise TrainStateError(f"{path}: not a resume state (no {', '.join(missing)})")
    return state


def restore_train_state(
    path: Path, cfg: RunConfig, model: nn.Module, optimizer: torch.optim.Optimizer
) -> dict[str, Any]:
    """Load the resume state at ``path`` into ``model``, ``optimizer`` and the global generators.

    Warns where ``cfg`` differs from the saved config in fields outside ``cfg.RESUME_FREE``; returns the
    state for the trainer's own entries (position, scheduler, ...).
    """
    state = load_train_state(path)
    warn_config_changes(state.get("config", {}), cfg)
    model.load_state_dict(state["model"], strict=True)
    optimizer.load_state_dict(state["optimizer"])
    set_rng_states(state["rng"])
    return state


def warn_config_changes(saved: dict[str, Any], cfg: RunConfig) -> None:
    """Warn about fields that changed since the run started and change what it computes."""
    now = dataclasses.asdict(cfg)
    free = cfg.RESUME_FREE
    changed = sorted(k for k in now if k not in free and k in saved and saved[k] != now[k])
    if changed:
        log.warning(
            "resuming with a changed configuration (%s): the run will not reproduce an uninterrupted one",
            ", ".join(f"{k}: {saved[k]!r} -> {now[k]!r}" for k in changed),
        )
