"""The real development sequences of ``../shared/data``: 29 in four benchmarks' layouts (OTB, VOT2015,
DTB70, UAV123@10fps).

A folder with one annotation per target (OTB's Jogging) gives one sequence per target (``Jogging-1``,
``Jogging-2``), as OTB-100 counts them. Each sequence's ``dataset`` names the benchmark it comes from (the
top folder: ``OTB``, ``VOT2015``, ``DTB70``, ``UAV123_10fps``), whatever layout it is read in (DTB70's
folders are OTB-style), so tables can be split by source. ``Dudek`` there is a 20-frame copy of the
official 1,145 frames, kept as a smoke test for the loaders and not counted as a benchmark entry
(:data:`SMOKE_TEST_ONLY`). They are research data with research-use terms: never copied into the
repository, reached in place.
"""

from __future__ import annotations

import dataclasses
import os
import warnings
from pathlib import Path

from htnn.datasets._common import BenchmarkDataset
from htnn.datasets.base import Sequence
from htnn.datasets.sequence_folder import open_sequence

__all__ = [
    "shared_root",
    "shared_weights",
    "dev_sequence_dirs",
    "dev_sequence_entries",
    "dev_sequences",
    "open_source_sequence",
    "DevData",
    "SMOKE_TEST_ONLY",
]

#: Folders of ``../shared/data`` that are not benchmark entries (truncated copies kept for loader tests).
SMOKE_TEST_ONLY = frozenset({"Dudek"})


def shared_root() -> Path | None:
    """``../shared`` beside the repository (or ``$HTNN_SHARED``), where present."""
    env = os.environ.get("HTNN_SHARED")
    if env:
        return Path(env) if Path(env).is_dir() else None
    here = Path(__file__).resolve()
    for parent in here.parents:
        if (parent / "pyproject.toml").is_file():
            cand = parent.parent / "shared"
            return cand if cand.is_dir() else None
    cand = Path.cwd().parent / "shared"
    return cand if cand.is_dir() else None


def shared_weights() -> Path | None:
    """The original SiamFC weights in ``../shared/weights``, where present."""
    root = shared_root()
    if root is None:
        return None
    p = root / "weights" / "siamfc_original" / "siamfc_alexnet_original.pth"
    return p if p.is_file() else None


def dev_sequence_dirs(root: Path | None = None) -> list[Path]:
    """Folders of the development sequences, in a fixed order (OTB, VOT2015, DTB70, UAV123@10fps).

    ``root`` is a data folder laid out like ``../shared/data``; default ``../shared/data``.
    """
    if root is None:
        shared = shared_root()
        if shared is None:
            return []
        root = shared / "data"
    base = Path(root)
    dirs: list[Path] = []
    otb = base / "OTB"
    if otb.is_dir():
        dirs += sorted(d for d in otb.iterdir() if (d / "img").is_dir())
    vot = base / "VOT2015"
    if (vot / "list.txt").is_file():
        dirs += [
            vot / n.strip() for n in (vot / "list.txt").read_text().split() if (vot / n.strip()).is_dir()
        ]
    dtb = base / "DTB70"
    if dtb.is_dir():
        dirs += sorted(d for d in dtb.iterdir() if (d / "img").is_dir())
    uav = base / "UAV123_10fps" / "data_seq" / "UAV123_10fps"
    if uav.is_dir():
        dirs += sorted(d for d in uav.iterdir() if d.is_dir())
    return dirs


def dev_sequence_entries(root: Path | None = None) -> list[tuple[str, Path, int | None]]:
    """(sequence name, folder, target) of every benchmark entry: one per target of a multi-target
    folder, the smoke-test copies left out."""
    entries: list[tuple[str, Path, int | None]] = []
    for folder in dev_sequence_dirs(root):
        if folder.name in SMOKE_TEST_ONLY:
            continue
        targets = sorted(
            int(p.name.split(".")[1])
            for p in folder.glob("groundtruth_rect.*.txt")
            if p.name.split(".")[1].isdigit()
        )
        if targets and not (folder / "groundtruth_rect.txt").is_file():
            entries += [(f"{folder.name}-{k}", folder, k) for k in targets]
        else:
            entries.append((folder.name, folder, None))
    return entries


def open_source_sequence(root: Path, folder: Path, target: int | None) -> Sequence:
    """The sequence in ``folder`` (one ``target`` of a multi-target folder), its ``dataset`` the source
    benchmark: the first folder of its path under the data folder ``root``."""
    seq = open_sequence(folder, target=target)
    try:
        source = Path(folder).relative_to(root).parts[0]
    except ValueError:  # a folder outside root keeps the name of its layout
        return seq
    return dataclasses.replace(seq, dataset=source)


def dev_sequences(root: Path | None = None, names: list[str] | None = None) -> list[Sequence]:
    """The development sequences as :class:`Sequence` objects (optionally only ``names``)."""
    shared = shared_root()
    base = Path(root) if root is not None else (shared / "data" if shared is not None else Path("."))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        seqs = [open_source_sequence(base, folder, k) for _, folder, k in dev_sequence_entries(root)]
    if names:
        wanted = set(names)
        seqs = [s for s in seqs if s.name in wanted]
        missing = wanted - {s.name for s in seqs}
        if missing:
            raise KeyError(f"development sequences not found: {', '.join(sorted(missing))}")
    return seqs


class DevData(BenchmarkDataset):
    """The mixed-layout development set (``../shared/data``) as one benchmark: ``load_dataset("dev", root)``.

    ``root`` is the data folder (``../shared/data``); sequences keep their own benchmark's conventions.
    """

    name = "dev"

    def __init__(self, root: str | Path | None = None) -> None:
        if root is None:
            shared = shared_root()
            root = (shared / "data") if shared is not None else Path("../shared/data")
        super().__init__(root)
        self._check_root()
        for name, folder, target in dev_sequence_entries(self.root):
            self._entries[name] = (folder, target)

    def _load(self, name: str, entry: object) -> Sequence:
        folder, target = entry  # type: ignore[misc]
        return open_source_sequence(self.root, Path(folder), target)
