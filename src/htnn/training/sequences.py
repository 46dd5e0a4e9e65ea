"""The sequences a run trains on, by dataset name (any loader of :mod:`htnn.datasets.registry`)."""

from __future__ import annotations

import logging
import math
from collections.abc import Sequence as SequenceABC
from pathlib import Path

import numpy as np

from htnn.datasets.base import LayoutError, Sequence
from htnn.training.config import RunConfig

__all__ = ["load_sequences", "training_sequences"]

log = logging.getLogger(__name__)


def _read_boxes(path: Path) -> np.ndarray:
    rows = []
    for line in path.read_text().splitlines():
        line = line.strip()
        if line:
            rows.append(
                [float(v) if v.lower() != "nan" else math.nan for v in line.replace("\t", ",").split(",")]
            )
    return np.asarray(rows, dtype=np.float64).reshape(-1, 4)


def _got10k_fallback(root: str | Path, subset: str | None) -> list[Sequence]:
    """Minimal GOT-10k reader (``root/<subset>/<seq>/NNNNNNNN.jpg``, ``groundtruth.txt``, ``list.txt``)."""
    root = Path(root)
    base = root / subset if subset and (root / subset).is_dir() else root
    listing = base / "list.txt"
    if listing.is_file():
        names = [n.strip() for n in listing.read_text().splitlines() if n.strip()]
    else:
        names = sorted(p.name for p in base.iterdir() if (p / "groundtruth.txt").is_file())
    if not names:
        raise LayoutError(f"{base}: no GOT-10k sequences (expected <seq>/groundtruth.txt and list.txt)")
    seqs = []
    for name in names:
        d = base / name
        frames = sorted(p for p in d.iterdir() if p.suffix.lower() in (".jpg", ".jpeg", ".png"))
        boxes = _read_boxes(d / "groundtruth.txt")
        extra: dict[str, np.ndarray] = {}
        for key in ("absence", "cover"):
            f = d / f"{key}.label"
            if f.is_file():
                extra[key] = np.loadtxt(f, dtype=np.float64, ndmin=1)
        seqs.append(Sequence(name=name, frame_paths=frames, boxes=boxes, extra=extra, dataset="got10k"))
    return seqs


def _is_got10k(name: str) -> bool:
    return name.lower().replace("-", "").replace("_", "") == "got10k"


def load_sequences(dataset: str, root: str | Path, subset: str | None = "train") -> SequenceABC[Sequence]:
    """Sequences of ``dataset`` under ``root`` via :func:`htnn.datasets.registry.load_dataset`.

    ``subset`` goes to the GOT-10k loader (other loaders take none). A minimal built-in GOT-10k reader is used
    only where the registry is not importable.
    """
    try:
        from htnn.datasets.registry import load_dataset
    except ImportError:
        if not _is_got10k(dataset):
            raise
        log.warning("htnn.datasets.registry not available; reading %s with the built-in GOT-10k reader", root)
        return _got10k_fallback(root, subset)
    if subset is not None and _is_got10k(dataset):
        return load_dataset(dataset, root, subset=subset)
    return load_dataset(dataset, root)


def training_sequences(
    cfg: RunConfig, sequences: SequenceABC[Sequence] | None = None
) -> SequenceABC[Sequence]:
    """``sequences`` where given, else those of ``cfg.dataset`` under ``cfg.data`` (``cfg.subset``)."""
    if sequences is not None:
        return sequences
    if not cfg.data:
        raise ValueError(f"no training data: set {type(cfg).__name__}.data (--data)")
    return load_sequences(cfg.dataset, cfg.data, cfg.subset)
