"""Temple Color 128 (Liang, Blasch, Ling): ``<Seq>/img/0001.jpg``, ``<Seq>_gt.txt``, ``<Seq>_frames.txt``.

``<Seq>_frames.txt`` holds the official ``start,end`` frame numbers (1-based, inclusive); frames are
selected by the number in their file name, as the got10k toolkit does (``img/%04d.jpg`` for
``start..end``), and the ground truth has one row per frame of that range.
"""

from __future__ import annotations

from pathlib import Path

from htnn.datasets._common import (
    BenchmarkDataset,
    read_boxes,
    read_numbers,
    select_frame_range,
    sequence_frames,
)
from htnn.datasets.base import LayoutError, Sequence

__all__ = ["TColor128", "load_tcolor128_sequence"]


def load_tcolor128_sequence(name: str, seq_dir: Path, *, dataset: str = "TColor128") -> Sequence:
    """One Temple-Color-128 sequence folder."""
    label = f"{dataset} sequence {name!r}"
    img_dir = seq_dir / "img"
    anno = seq_dir / f"{name}_gt.txt"
    range_file = seq_dir / f"{name}_frames.txt"
    images = sequence_frames(
        label, img_dir, "img/0001.jpg", (("image folder", img_dir), ("groundtruth file", anno))
    )
    boxes = read_boxes(anno)
    if range_file.is_file():
        rows = read_numbers(range_file, (2,), "frame range")
        if len(rows) != 1:
            raise LayoutError(f"{label}: expected one 'start,end' line in {range_file}, got {len(rows)}")
        start, end = int(rows[0][0]), int(rows[0][1])
        if end - start + 1 != len(boxes):
            raise LayoutError(
                f"{label}: range {start}-{end} in {range_file} is {end - start + 1} frames "
                f"but {anno} has {len(boxes)} boxes"
            )
    else:
        raise LayoutError(f"{label}: expected frame range file {range_file}")
    frames, boxes, _ = select_frame_range(images, boxes, start, end, label, anno)
    return Sequence(name=name, frame_paths=frames, boxes=boxes, fps=None, dataset=dataset)


class TColor128(BenchmarkDataset):
    """Every Temple-Color-128 sequence under ``root`` (subfolders holding ``<Seq>_gt.txt``)."""

    name = "TColor128"

    def __init__(self, root: str | Path) -> None:
        super().__init__(root)
        self._check_root()
        self._add_subfolders(self.root, lambda d: (d / f"{d.name}_gt.txt").is_file())
        self._require_sequences(
            f"no TColor128 sequence under {self.root}: expected <root>/<Seq>/img/0001.jpg, "
            f"<root>/<Seq>/<Seq>_gt.txt and <Seq>_frames.txt"
        )

    def _load(self, name: str, entry: object) -> Sequence:
        return load_tcolor128_sequence(name, entry, dataset=self.name)  # type: ignore[arg-type]
