"""Checkpoints in the siamfc-pytorch key layout, with strict key/shape checks and the head sidecar.

A checkpoint ``NAME.pth`` is a state_dict (or a dict holding one under ``"model"``/``"state_dict"``) with
keys ``backbone.conv1.0.weight`` ...; the optional sidecar ``NAME.head.json`` gives the head's
``out_scale`` and ``out_bias`` (the network's real output score: its sign gates background motion out
of the CANN's drive) and is read automatically when present. Which file runs where none is named:
:mod:`htnn.weights`.
"""

from __future__ import annotations

import functools
import json
import math
import os
from pathlib import Path
from typing import Any

import torch

from htnn.siamfc.head import SiamFCHead
from htnn.siamfc.network import SiamNet, resolve_precision

__all__ = [
    "CheckpointError",
    "load_siamfc",
    "shared_siamfc",
    "load_state_dict_strict",
    "read_checkpoint",
    "read_model_checkpoint",
    "head_sidecar_path",
    "read_head_sidecar",
]


class CheckpointError(RuntimeError):
    """A checkpoint could not be read or does not fit the network; the message names the file and keys."""


def head_sidecar_path(path: str | Path) -> Path:
    p = Path(path)
    name = p.name[: -len(".pth")] if p.name.endswith(".pth") else p.stem
    return p.with_name(name + ".head.json")


def read_head_sidecar(path: str | Path) -> dict[str, float]:
    """The head settings of the sidecar beside ``path`` ({} when there is none)."""
    side = head_sidecar_path(path)
    if not side.is_file():
        return {}
    try:
        data = json.loads(side.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise CheckpointError(f"head sidecar {side} is not valid JSON: {exc}") from exc
    out: dict[str, float] = {}
    for key in ("out_scale", "out_bias"):
        if key in data:
            value = data[key]
            if not isinstance(value, (int, float)) or not math.isfinite(value):
                raise CheckpointError(f"head sidecar {side}: {key} must be a finite number, got {value!r}")
            out[key] = float(value)
    return out


def _extract_state_dict(obj: object, path: Path) -> dict[str, torch.Tensor]:
    if isinstance(obj, dict) and obj and all(isinstance(v, torch.Tensor) for v in obj.values()):
        return obj  # type: ignore[return-value]
    if isinstance(obj, dict):
        for key in ("model", "state_dict", "net"):
            if key in obj and isinstance(obj[key], dict):
                return _extract_state_dict(obj[key], path)
    raise CheckpointError(f"{path}: not a state_dict (expected a dict of tensors, got {type(obj).__name__})")


def load_state_dict_strict(module: torch.nn.Module, state: dict[str, torch.Tensor], source: str) -> None:
    """Load with strict key and shape checking; the error lists every missing, unexpected, mis-shaped key."""
    expected = module.state_dict()
    missing = sorted(set(expected) - set(state))
    unexpected = sorted(set(state) - set(expected))
    misshaped = sorted(
        f"{k}: checkpoint {tuple(state[k].shape)} vs model {tuple(expected[k].shape)}"
        for k in set(expected) & set(state)
        if tuple(state[k].shape) != tuple(expected[k].shape)
    )
    nonfinite = sorted(
        k for k, v in state.items() if k in expected and v.is_floating_point() and not torch.isfinite(v).all()
    )
    problems = []
    if missing:
        problems.append(f"missing keys: {', '.join(missing)}")
    if unexpected:
        problems.append(f"unexpected keys: {', '.join(unexpected)}")
    if misshaped:
        problems.append(f"mis-shaped keys: {'; '.join(misshaped)}")
    if nonfinite:
        problems.append(f"non-finite values in: {', '.join(nonfinite)}")
    if problems:
        raise CheckpointError(f"{source} does not fit {type(module).__name__}: " + " | ".join(problems))
    module.load_state_dict(state, strict=True)


def read_checkpoint(path: str | os.PathLike, what: str = "weights file") -> Any:
    """The object saved at ``path``, read onto the CPU with ``torch.load(weights_only=True)`` (tensors,
    numbers, strings, lists and dicts only: unpickling anything else could run code).

    Raises CheckpointError ``"{what} not found"`` for a missing file and naming the file for one that
    cannot be read.
    """
    p = Path(path)
    if not p.is_file():
        raise CheckpointError(f"{what} not found: {p}")
    try:
        return torch.load(p, map_location="cpu", weights_only=True)
    except Exception as exc:  # torch raises many types for corrupt files
        first_line = str(exc).strip().splitlines()[0] if str(exc).strip() else ""
        raise CheckpointError(
            f"{p}: not a PyTorch checkpoint of tensors ({type(exc).__name__}: {first_line[:120]})"
        ) from exc


def read_model_checkpoint(path: str | os.PathLike, model: str, file_format: str) -> dict[str, Any]:
    """A ``{"format", "config", "state_dict", ...}`` checkpoint of ``model`` (FlyNet, HSTNN head) in
    ``file_format``, read with :func:`read_checkpoint`."""
    p = Path(path)
    obj = read_checkpoint(p, f"{model} checkpoint")
    if not isinstance(obj, dict) or "state_dict" not in obj:
        raise CheckpointError(
            f"{p}: not a {model} checkpoint (expected keys 'format', 'config', 'state_dict')"
        )
    if obj.get("format") != file_format:
        raise CheckpointError(f"{p}: format {obj.get('format')!r}, expected {file_format!r}")
    return obj


def load_siamfc(
    path: str | Path,
    out_scale: float | None = None,
    out_bias: float | None = None,
) -> SiamNet:
    """A SiamNet from a siamfc-pytorch layout checkpoint (head: argument > sidecar > default)."""
    p = Path(path)
    state = _extract_state_dict(read_checkpoint(p), p)
    side = read_head_sidecar(p)
    head = SiamFCHead(
        out_scale=out_scale if out_scale is not None else side.get("out_scale", 1e-3),
        out_bias=out_bias if out_bias is not None else side.get("out_bias", 0.0),
    )
    net = SiamNet(head=head)
    # Accept head-less layouts only: siamfc-pytorch has no head parameters.
    load_state_dict_strict(net, state, str(p))
    return net


def shared_siamfc(
    path: str | Path, out_scale: float | None = None, out_bias: float | None = None, precision: str = "auto"
) -> SiamNet:
    """:func:`load_siamfc` prepared for ``precision``, loaded once per process and shared by the trackers
    built from it (inference never changes a network; a changed file on disk is loaded anew).

    An evaluation builds one tracker per sequence, and an int8 network costs seconds of calibration."""
    p = Path(path)
    stat = p.stat()  # size and mtime in the key: a file rewritten in place is a new network
    return _shared_network(
        str(p.resolve()), stat.st_size, stat.st_mtime_ns, out_scale, out_bias, resolve_precision(precision)
    )


@functools.lru_cache(maxsize=4)
def _shared_network(
    path: str, size: int, mtime_ns: int, out_scale: float | None, out_bias: float | None, precision: str
) -> SiamNet:
    return load_siamfc(path, out_scale=out_scale, out_bias=out_bias).prepare_inference(precision)
