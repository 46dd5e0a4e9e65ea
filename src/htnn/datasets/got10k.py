"""GOT-10k (Huang, Zhao, Huang): ``<root>/{train,val,test}/<seq>/00000001.jpg`` + ``groundtruth.txt``.

Per sequence: ``absence.label``, ``cover.label`` (0-8, visible fraction in eighths), ``cut_by_image.label``
(one value per line) and ``meta_info.ini``; per subset a ``list.txt``. Test sequences ship only the first
box: the other rows are NaN. Frames with ``absence == 1`` get NaN boxes (the toolkit evaluates only
visible frames); the flags are kept in ``extra``. The annotation rate is 10 fps.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from htnn.datasets._common import (
    BenchmarkDataset,
    pad_initial_box,
    read_boxes,
    read_flags,
    sequence_frames,
    text_lines,
)
from htnn.datasets.base import LayoutError, Sequence

__all__ = ["GOT10k", "GOT10K_SUBSETS", "GOT10K_META_ATTRIBUTES", "read_meta_info", "load_got10k_sequence"]

GOT10K_SUBSETS: tuple[str, ...] = ("train", "val", "test")

# meta_info.ini keys that become ``key=value`` sequence attributes.
GOT10K_META_ATTRIBUTES: tuple[str, ...] = (
    "object_class",
    "motion_class",
    "major_class",
    "root_class",
    "motion_adverb",
)

_LABELS = ("absence", "cover", "cut_by_image")


def read_meta_info(path: Path) -> dict[str, str]:
    """The ``key: value`` pairs of a GOT-10k ``meta_info.ini`` (the ``[METAINFO]`` header is skipped)."""
    meta: dict[str, str] = {}
    for _, line in text_lines(path, "GOT-10k meta"):
        if line.startswith(("[", "#", ";")):
            continue
        sep = ":" if ":" in line and ("=" not in line or line.index(":") < line.index("=")) else "="
        key, _, value = line.partition(sep)
        meta[key.strip()] = value.strip()
    return meta


def load_got10k_sequence(
    name: str, seq_dir: Path, *, dataset: str = "GOT-10k", nan_absent: bool = True
) -> Sequence:
    """One GOT-10k-style sequence folder (frames, ``groundtruth.txt``, optional label and meta files)."""
    label = f"{dataset} sequence {name!r}"
    anno = seq_dir / "groundtruth.txt"
    frames = sequence_frames(
        label, seq_dir, "00000001.jpg", (("sequence folder", seq_dir), ("groundtruth file", anno))
    )
    n = len(frames)
    boxes = pad_initial_box(read_boxes(anno), n, label, seq_dir, anno)
    extra: dict[str, np.ndarray] = {}
    for key in _LABELS:
        path = seq_dir / f"{key}.label"
        if path.is_file():
            flags = read_flags(path, f"{key} label")
            if len(flags) != n:
                raise LayoutError(f"{label}: {n} frames but {len(flags)} values in {path}")
            extra[key] = flags
    if nan_absent and "absence" in extra:
        boxes = boxes.copy()
        boxes[extra["absence"] == 1] = np.nan
    attributes: tuple[str, ...] = ()
    meta_path = seq_dir / "meta_info.ini"
    if meta_path.is_file():
        meta = read_meta_info(meta_path)
        attributes = tuple(f"{k}={meta[k]}" for k in GOT10K_META_ATTRIBUTES if meta.get(k))
    return Sequence(
        name=name,
        frame_paths=frames,
        boxes=boxes,
        attributes=attributes,
        fps=10.0,
        extra=extra,
        dataset=dataset,
    )


class GOT10k(BenchmarkDataset):
    """A GOT-10k subset.

    Args:
        root: folder holding ``train/``, ``val/`` and ``test/``.
        subset: ``"train"``, ``"val"`` or ``"test"`` (default).
        nan_absent: NaN boxes where ``absence.label`` is 1 (default True).

    Sequences are listed by ``<root>/<subset>/list.txt``; without one, every subfolder that holds a
    ``groundtruth.txt`` is a sequence. Attributes are ``key=value`` strings of ``meta_info.ini``
    (object_class, motion_class, major_class, root_class, motion_adverb); :meth:`meta` gives all keys.
    """

    name = "GOT-10k"

    def __init__(self, root: str | Path, subset: str = "test", nan_absent: bool = True) -> None:
        super().__init__(root)
        if subset not in GOT10K_SUBSETS:
            raise ValueError(f"unknown GOT-10k subset {subset!r}; use one of {GOT10K_SUBSETS}")
        self.subset = subset
        self.nan_absent = nan_absent
        self._check_root()
        subset_dir = self.root / subset
        if not subset_dir.is_dir():
            raise LayoutError(f"GOT-10k: expected subset folder {subset_dir}")
        list_file = subset_dir / "list.txt"
        if list_file.is_file():
            names = [ln.strip() for ln in list_file.read_text().splitlines() if ln.strip()]
            for seq in names:
                seq_dir = subset_dir / seq
                if seq_dir.is_dir():
                    self._entries[seq] = seq_dir
                else:
                    self._missing[seq] = f"listed in {list_file} but expected folder {seq_dir} is absent"
        else:
            self._add_subfolders(subset_dir, lambda d: (d / "groundtruth.txt").is_file())
        self._require_sequences(
            f"no GOT-10k {subset} sequence under {subset_dir}: expected list.txt and "
            f"<seq>/00000001.jpg + <seq>/groundtruth.txt"
        )

    def meta(self, name: str) -> dict[str, str]:
        """All ``meta_info.ini`` entries of sequence ``name`` (empty if it has none)."""
        path = self._entries[name] / "meta_info.ini"  # type: ignore[operator]
        return read_meta_info(path) if path.is_file() else {}

    def _load(self, name: str, entry: object) -> Sequence:
        return load_got10k_sequence(name, entry, dataset=self.name, nan_absent=self.nan_absent)  # type: ignore[arg-type]
