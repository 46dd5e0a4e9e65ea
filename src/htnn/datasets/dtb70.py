"""DTB70 (Li, Yeung): ``<root>/<Seq>/img/00001.jpg`` + ``groundtruth_rect.txt`` (comma-separated).

DTB70 has no official frame-range table: frames and boxes must pair one to one (a mismatch raises
naming both counts, or is clipped with a warning when ``clip=True``). Sequence-level attribute tags are
not shipped with the data; :data:`DTB70_ATTRIBUTES` names the paper's 11 attributes.
"""

from __future__ import annotations

from pathlib import Path

from htnn.datasets._common import BenchmarkDataset
from htnn.datasets.base import Sequence
from htnn.datasets.otb import load_otb_sequence

__all__ = ["DTB70", "DTB70_ATTRIBUTES", "DTB70_ATTRIBUTE_DESCRIPTIONS"]

DTB70_ATTRIBUTES: tuple[str, ...] = ("SV", "ARV", "OCC", "DEF", "FCM", "IPR", "OPR", "OV", "BC", "SOA", "MB")

DTB70_ATTRIBUTE_DESCRIPTIONS: dict[str, str] = {
    "SV": "Scale Variation",
    "ARV": "Aspect Ratio Variation",
    "OCC": "Occlusion",
    "DEF": "Deformation",
    "FCM": "Fast Camera Motion",
    "IPR": "In-Plane Rotation",
    "OPR": "Out-of-Plane Rotation",
    "OV": "Out-of-View",
    "BC": "Background Clutter",
    "SOA": "Similar Objects Around",
    "MB": "Motion Blur",
}


class DTB70(BenchmarkDataset):
    """Every DTB70 sequence under ``root`` (subfolders with ``img/`` and ``groundtruth_rect.txt``)."""

    name = "DTB70"

    def __init__(self, root: str | Path, clip: bool = False) -> None:
        super().__init__(root)
        self.clip = clip
        self._check_root()
        self._add_subfolders(
            self.root, lambda d: (d / "img").is_dir() and (d / "groundtruth_rect.txt").is_file()
        )
        self._require_sequences(
            f"no DTB70 sequence under {self.root}: expected <root>/<Seq>/img/00001.jpg and "
            f"<root>/<Seq>/groundtruth_rect.txt"
        )

    def _load(self, name: str, entry: object) -> Sequence:
        seq_dir: Path = entry  # type: ignore[assignment]
        seq = load_otb_sequence(
            name, seq_dir, seq_dir / "groundtruth_rect.txt", None, dataset=self.name, clip=self.clip
        )
        seq.attributes = ()
        return seq
