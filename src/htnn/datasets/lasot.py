"""LaSOT (Fan et al.): ``<root>/<class>/<class>-<N>/img/00000001.jpg`` + ``groundtruth.txt``.

Per sequence also ``full_occlusion.txt`` and ``out_of_view.txt`` (0/1 comma-separated on one line) and
``nlp.txt`` (a language description). Boxes are kept as annotated (the official toolkit evaluates every
frame; rows of a fully occluded target are typically ``0,0,0,0``, which the metrics skip as zero-area);
the flags come in ``extra``. LaSOT states no frame rate for evaluation (the videos are 30 fps).

The official test split (280 sequences, 4 per class) is from the got10k toolkit's
``got10k/datasets/lasot.json`` (which reproduces the LaSOT ``testing_set.txt``); the training split is
the other 16 sequences of each of the 70 classes. A flat layout ``<root>/<class>-<N>/`` (as some test-set
archives unpack) is accepted too.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from htnn.datasets._common import (
    BenchmarkDataset,
    fit_length,
    match_counts,
    read_boxes,
    read_flags,
    sequence_frames,
)
from htnn.datasets.base import LayoutError, Sequence

__all__ = [
    "LaSOT",
    "LASOT_ATTRIBUTES",
    "LASOT_ATTRIBUTE_DESCRIPTIONS",
    "LASOT_CLASSES",
    "LASOT_TEST_SEQUENCES",
    "LASOT_TRAIN_SEQUENCES",
    "load_lasot_sequence",
]

LASOT_ATTRIBUTES: tuple[str, ...] = (
    "IV", "POC", "DEF", "MB", "CM", "ROT", "BC", "VC", "SV", "FOC", "FM", "OV", "LR", "ARC",
)  # fmt: skip

LASOT_ATTRIBUTE_DESCRIPTIONS: dict[str, str] = {
    "IV": "Illumination Variation: the illumination in the target region changes",
    "POC": "Partial Occlusion: the target is partially occluded",
    "DEF": "Deformation: the target is deformable during tracking",
    "MB": "Motion Blur: the target region is blurred due to the motion of target or camera",
    "CM": "Camera Motion: the camera moves",
    "ROT": "Rotation: the target rotates in the image",
    "BC": "Background Clutter: the background near the target has similar appearance",
    "VC": "Viewpoint Change: the viewpoint affects the target appearance significantly",
    "SV": "Scale Variation: the ratio of the first and current boxes is outside [0.5, 2]",
    "FOC": "Full Occlusion: the target is fully occluded",
    "FM": "Fast Motion: the target moves more than its box size between frames",
    "OV": "Out-of-View: the target completely leaves the view",
    "LR": "Low Resolution: the target box is smaller than 1000 pixels",
    "ARC": "Aspect Ratio Change: the ratio of the first and current aspect ratios is outside [0.5, 2]",
}

# class -> the sequence numbers of the official test split (got10k toolkit lasot.json).
_TEST_SPLIT: dict[str, tuple[int, int, int, int]] = {
    "airplane": (1, 9, 13, 15),
    "basketball": (1, 6, 7, 11),
    "bear": (2, 4, 6, 17),
    "bicycle": (2, 7, 9, 18),
    "bird": (2, 3, 15, 17),
    "boat": (3, 4, 12, 17),
    "book": (3, 10, 11, 19),
    "bottle": (1, 12, 14, 18),
    "bus": (2, 5, 17, 19),
    "car": (2, 6, 9, 17),
    "cat": (1, 3, 18, 20),
    "cattle": (2, 7, 12, 13),
    "spider": (14, 16, 18, 20),
    "coin": (3, 6, 7, 18),
    "crab": (3, 6, 12, 18),
    "surfboard": (12, 4, 5, 8),
    "cup": (1, 4, 7, 17),
    "deer": (4, 8, 10, 14),
    "dog": (1, 7, 15, 19),
    "guitar": (3, 8, 10, 16),
    "person": (1, 5, 10, 12),
    "pig": (2, 10, 13, 18),
    "rubicCube": (1, 6, 14, 19),
    "swing": (10, 14, 17, 20),
    "drone": (13, 15, 2, 7),
    "pool": (12, 15, 3, 7),
    "rabbit": (10, 13, 17, 19),
    "racing": (10, 15, 16, 20),
    "robot": (1, 19, 5, 8),
    "sepia": (13, 16, 6, 8),
    "sheep": (3, 5, 7, 9),
    "skateboard": (16, 19, 3, 8),
    "tank": (14, 16, 6, 9),
    "tiger": (12, 18, 4, 6),
    "train": (1, 11, 20, 7),
    "truck": (16, 3, 6, 7),
    "turtle": (16, 5, 8, 9),
    "umbrella": (17, 19, 2, 9),
    "yoyo": (15, 17, 19, 7),
    "zebra": (10, 14, 16, 17),
    "elephant": (1, 12, 16, 18),
    "goldfish": (3, 7, 8, 10),
    "hat": (1, 2, 5, 18),
    "kite": (4, 6, 10, 15),
    "motorcycle": (1, 3, 9, 18),
    "mouse": (1, 8, 9, 17),
    "flag": (3, 9, 5, 2),
    "frog": (3, 4, 20, 9),
    "gametarget": (1, 2, 7, 13),
    "hand": (2, 3, 9, 16),
    "helmet": (5, 11, 19, 13),
    "licenseplate": (6, 12, 13, 15),
    "electricfan": (1, 10, 18, 20),
    "chameleon": (3, 6, 11, 20),
    "crocodile": (3, 4, 10, 14),
    "gecko": (1, 5, 16, 19),
    "fox": (2, 3, 5, 20),
    "giraffe": (2, 10, 13, 15),
    "gorilla": (4, 6, 9, 13),
    "hippo": (1, 7, 9, 20),
    "horse": (1, 4, 12, 15),
    "kangaroo": (2, 5, 11, 14),
    "leopard": (1, 7, 16, 20),
    "lion": (1, 5, 12, 20),
    "lizard": (1, 3, 6, 13),
    "microphone": (2, 6, 14, 16),
    "monkey": (3, 4, 9, 17),
    "shark": (2, 3, 5, 6),
    "squirrel": (8, 11, 13, 19),
    "volleyball": (1, 13, 18, 19),
}

LASOT_CLASSES: tuple[str, ...] = tuple(_TEST_SPLIT)
LASOT_TEST_SEQUENCES: tuple[str, ...] = tuple(f"{c}-{n}" for c, ns in _TEST_SPLIT.items() for n in ns)
LASOT_TRAIN_SEQUENCES: tuple[str, ...] = tuple(
    f"{c}-{n}" for c, ns in _TEST_SPLIT.items() for n in range(1, 21) if n not in ns
)
_SUBSETS = {"test": LASOT_TEST_SEQUENCES, "train": LASOT_TRAIN_SEQUENCES}


def _seq_number(name: str) -> tuple[str, int]:
    cls, _, num = name.rpartition("-")
    return cls, int(num) if num.isdigit() else 0


def load_lasot_sequence(
    name: str,
    seq_dir: Path,
    *,
    dataset: str = "LaSOT",
    attributes: tuple[str, ...] = (),
    clip: bool = False,
) -> Sequence:
    """One LaSOT-style sequence folder (``img/``, ``groundtruth.txt``, optional occlusion/out-of-view)."""
    label = f"{dataset} sequence {name!r}"
    img_dir = seq_dir / "img"
    anno = seq_dir / "groundtruth.txt"
    required = (("image folder", img_dir), ("groundtruth file", anno))
    images = sequence_frames(label, img_dir, "img/00000001.jpg", required)
    frames, boxes = match_counts(images, read_boxes(anno), label, anno, clip=clip)
    extra: dict[str, np.ndarray] = {}
    for key in ("full_occlusion", "out_of_view"):
        path = seq_dir / f"{key}.txt"
        if path.is_file():
            extra[key] = fit_length(read_flags(path, key), len(frames), path, key)
    return Sequence(
        name=name, frame_paths=frames, boxes=boxes, attributes=attributes, extra=extra, dataset=dataset
    )


class LaSOT(BenchmarkDataset):
    """LaSOT sequences of a split.

    Args:
        root: folder holding ``<class>/<class>-<N>/`` (or flat ``<class>-<N>/``) sequence folders.
        subset: ``"test"`` (default; the official 280), ``"train"`` (the official 1120) or ``"all"``
            (every sequence folder present, official or not).
        attribute_dir: optional folder of per-sequence attribute files ``<seq>.txt`` holding 14
            comma-separated 0/1 flags in :data:`LASOT_ATTRIBUTES` order (as the LaSOT toolkit ships).
        clip: clip mismatched frame/box counts (with a warning) instead of raising.

    Absent official sequences are skipped (see :attr:`missing`); :meth:`nlp` reads ``nlp.txt``.
    """

    name = "LaSOT"

    def __init__(
        self,
        root: str | Path,
        subset: str = "test",
        attribute_dir: str | Path | None = None,
        clip: bool = False,
    ) -> None:
        super().__init__(root)
        if subset not in ("test", "train", "all"):
            raise ValueError(f"unknown LaSOT subset {subset!r}; use test, train or all")
        self.subset = subset
        self.clip = clip
        self.attribute_dir = None if attribute_dir is None else Path(attribute_dir)
        self._check_root()
        if subset == "all":
            found: dict[str, Path] = {}
            for path in self.root.glob("*/*/groundtruth.txt"):
                found.setdefault(path.parent.name, path.parent)
            for path in self.root.glob("*/groundtruth.txt"):
                found.setdefault(path.parent.name, path.parent)
            for seq in sorted(found, key=_seq_number):
                self._entries[seq] = found[seq]
        else:
            for seq in _SUBSETS[subset]:
                cls = seq.rpartition("-")[0]
                nested, flat = self.root / cls / seq, self.root / seq
                if nested.is_dir():
                    self._entries[seq] = nested
                elif flat.is_dir():
                    self._entries[seq] = flat
                else:
                    self._missing[seq] = f"expected sequence folder {nested}"
        self._require_sequences(
            f"no LaSOT {subset} sequence under {self.root}: expected "
            f"<root>/<class>/<class>-<N>/img/00000001.jpg and groundtruth.txt"
        )

    def nlp(self, name: str) -> str:
        """The language description (``nlp.txt``) of sequence ``name``, or '' if it has none."""
        path = self._entries[name] / "nlp.txt"  # type: ignore[operator]
        return path.read_text(encoding="utf-8", errors="replace").strip() if path.is_file() else ""

    def _attributes(self, name: str) -> tuple[str, ...]:
        if self.attribute_dir is None:
            return ()
        path = self.attribute_dir / f"{name}.txt"
        if not path.is_file():
            return ()
        flags = read_flags(path, "attribute")
        if len(flags) != len(LASOT_ATTRIBUTES):
            raise LayoutError(f"{path}: expected {len(LASOT_ATTRIBUTES)} attribute flags, got {len(flags)}")
        return tuple(a for a, f in zip(LASOT_ATTRIBUTES, flags, strict=True) if f)

    def _load(self, name: str, entry: object) -> Sequence:
        return load_lasot_sequence(
            name,
            entry,
            dataset=self.name,
            attributes=self._attributes(name),
            clip=self.clip,  # type: ignore[arg-type]
        )
