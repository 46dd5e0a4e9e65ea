"""UAV123, UAV123@10fps and UAV20L (Mueller, Smith, Ghanem).

Layout: ``<root>/data_seq/<V>/<folder>/000001.jpg`` + ``<root>/anno/<V>/<seq>.txt`` with ``<V>`` one of
``UAV123``, ``UAV123_10fps``; UAV20L annotations live in ``anno/UAV20L/`` and use the frames of
``data_seq/UAV123/``. ``NaN,NaN,NaN,NaN`` rows (target fully occluded or out of view) stay NaN.

Several UAV123 sequences share one folder (bird1_1, bird1_2, bird1_3 are parts of ``bird1``); the
official sequence -> (folder, start, end) table below is the got10k toolkit's
``got10k/datasets/uav123.json`` (which reproduces the UAV123 toolkit's ``configSeqs.m``). The
UAV123@10fps ranges are the 30 fps ones mapped by ``f -> (f - 1) // 3 + 1`` (every third frame); this
reproduces every entry of the UAV123_10fps ``configSeqs.m`` (e.g. bird1_2 259-493, uav1_3 825-1157,
wakeboard7 1-67). An annotation file not in the table falls back to "all frames of the folder of the
same name", clipped to the shorter of frames and boxes with a warning.
"""

from __future__ import annotations

from pathlib import Path

from htnn.datasets._common import BenchmarkDataset, read_boxes, select_frames, sequence_frames
from htnn.datasets.base import LayoutError, Sequence

__all__ = [
    "UAV123",
    "UAV123_10fps",
    "UAV20L",
    "UAV123_ATTRIBUTES",
    "UAV123_ATTRIBUTE_DESCRIPTIONS",
    "UAV123_SEQUENCES",
    "UAV123_10FPS_SEQUENCES",
    "UAV20L_SEQUENCES",
    "load_uav_sequence",
]

UAV123_ATTRIBUTES: tuple[str, ...] = (
    "ARC", "BC", "CM", "FM", "FOC", "IV", "LR", "OV", "POC", "SOB", "SV", "VC",
)  # fmt: skip

UAV123_ATTRIBUTE_DESCRIPTIONS: dict[str, str] = {
    "ARC": "Aspect Ratio Change: the ratio of the first and current aspect ratios is outside [0.5, 2]",
    "BC": "Background Clutter: the background near the target has similar appearance",
    "CM": "Camera Motion: abrupt motion of the camera",
    "FM": "Fast Motion: the ground-truth box moves more than 20 pixels between consecutive frames",
    "FOC": "Full Occlusion: the target is fully occluded",
    "IV": "Illumination Variation: the illumination of the target changes significantly",
    "LR": "Low Resolution: at least one ground-truth box has fewer than 400 pixels",
    "OV": "Out-of-View: some portion of the target leaves the view",
    "POC": "Partial Occlusion: the target is partially occluded",
    "SOB": "Similar Object: there are objects of similar shape or type near the target",
    "SV": "Scale Variation: the ratio of the first and current boxes is outside [0.5, 2]",
    "VC": "Viewpoint Change: the viewpoint affects the target appearance significantly",
}

# sequence -> (folder under data_seq/UAV123, start frame, end frame), 1-based inclusive, 30 fps.
UAV123_SEQUENCES: dict[str, tuple[str, int, int]] = {
    "bike1": ("bike1", 1, 3085),
    "bike2": ("bike2", 1, 553),
    "bike3": ("bike3", 1, 433),
    "bird1_1": ("bird1", 1, 253),
    "bird1_2": ("bird1", 775, 1477),
    "bird1_3": ("bird1", 1573, 2437),
    "boat1": ("boat1", 1, 901),
    "boat2": ("boat2", 1, 799),
    "boat3": ("boat3", 1, 901),
    "boat4": ("boat4", 1, 553),
    "boat5": ("boat5", 1, 505),
    "boat6": ("boat6", 1, 805),
    "boat7": ("boat7", 1, 535),
    "boat8": ("boat8", 1, 685),
    "boat9": ("boat9", 1, 1399),
    "building1": ("building1", 1, 469),
    "building2": ("building2", 1, 577),
    "building3": ("building3", 1, 829),
    "building4": ("building4", 1, 787),
    "building5": ("building5", 1, 481),
    "car1_1": ("car1", 1, 751),
    "car1_2": ("car1", 751, 1627),
    "car1_3": ("car1", 1627, 2629),
    "car2": ("car2", 1, 1321),
    "car3": ("car3", 1, 1717),
    "car4": ("car4", 1, 1345),
    "car5": ("car5", 1, 745),
    "car6_1": ("car6", 1, 487),
    "car6_2": ("car6", 487, 1807),
    "car6_3": ("car6", 1807, 2953),
    "car6_4": ("car6", 2953, 3925),
    "car6_5": ("car6", 3925, 4861),
    "car7": ("car7", 1, 1033),
    "car8_1": ("car8", 1, 1357),
    "car8_2": ("car8", 1357, 2575),
    "car9": ("car9", 1, 1879),
    "car10": ("car10", 1, 1405),
    "car11": ("car11", 1, 337),
    "car12": ("car12", 1, 499),
    "car13": ("car13", 1, 415),
    "car14": ("car14", 1, 1327),
    "car15": ("car15", 1, 469),
    "car16_1": ("car16", 1, 415),
    "car16_2": ("car16", 415, 1993),
    "car17": ("car17", 1, 1057),
    "car18": ("car18", 1, 1207),
    "group1_1": ("group1", 1, 1333),
    "group1_2": ("group1", 1333, 2515),
    "group1_3": ("group1", 2515, 3925),
    "group1_4": ("group1", 3925, 4873),
    "group2_1": ("group2", 1, 907),
    "group2_2": ("group2", 907, 1771),
    "group2_3": ("group2", 1771, 2683),
    "group3_1": ("group3", 1, 1567),
    "group3_2": ("group3", 1567, 2827),
    "group3_3": ("group3", 2827, 4369),
    "group3_4": ("group3", 4369, 5527),
    "person1": ("person1", 1, 799),
    "person2_1": ("person2", 1, 1189),
    "person2_2": ("person2", 1189, 2623),
    "person3": ("person3", 1, 643),
    "person4_1": ("person4", 1, 1501),
    "person4_2": ("person4", 1501, 2743),
    "person5_1": ("person5", 1, 877),
    "person5_2": ("person5", 877, 2101),
    "person6": ("person6", 1, 901),
    "person7_1": ("person7", 1, 1249),
    "person7_2": ("person7", 1249, 2065),
    "person8_1": ("person8", 1, 1075),
    "person8_2": ("person8", 1075, 1525),
    "person9": ("person9", 1, 661),
    "person10": ("person10", 1, 1021),
    "person11": ("person11", 1, 721),
    "person12_1": ("person12", 1, 601),
    "person12_2": ("person12", 601, 1621),
    "person13": ("person13", 1, 883),
    "person14_1": ("person14", 1, 847),
    "person14_2": ("person14", 847, 1813),
    "person14_3": ("person14", 1813, 2923),
    "person15": ("person15", 1, 1339),
    "person16": ("person16", 1, 1147),
    "person17_1": ("person17", 1, 1501),
    "person17_2": ("person17", 1501, 2347),
    "person18": ("person18", 1, 1393),
    "person19_1": ("person19", 1, 1243),
    "person19_2": ("person19", 1243, 2791),
    "person19_3": ("person19", 2791, 4357),
    "person20": ("person20", 1, 1783),
    "person21": ("person21", 1, 487),
    "person22": ("person22", 1, 199),
    "person23": ("person23", 1, 397),
    "truck1": ("truck1", 1, 463),
    "truck2": ("truck2", 1, 385),
    "truck3": ("truck3", 1, 535),
    "truck4_1": ("truck4", 1, 577),
    "truck4_2": ("truck4", 577, 1261),
    "uav1_1": ("uav1", 1, 1555),
    "uav1_2": ("uav1", 1555, 2377),
    "uav1_3": ("uav1", 2473, 3469),
    "uav2": ("uav2", 1, 133),
    "uav3": ("uav3", 1, 265),
    "uav4": ("uav4", 1, 157),
    "uav5": ("uav5", 1, 139),
    "uav6": ("uav6", 1, 109),
    "uav7": ("uav7", 1, 373),
    "uav8": ("uav8", 1, 301),
    "wakeboard1": ("wakeboard1", 1, 421),
    "wakeboard2": ("wakeboard2", 1, 733),
    "wakeboard3": ("wakeboard3", 1, 823),
    "wakeboard4": ("wakeboard4", 1, 697),
    "wakeboard5": ("wakeboard5", 1, 1675),
    "wakeboard6": ("wakeboard6", 1, 1165),
    "wakeboard7": ("wakeboard7", 1, 199),
    "wakeboard8": ("wakeboard8", 1, 1543),
    "wakeboard9": ("wakeboard9", 1, 355),
    "wakeboard10": ("wakeboard10", 1, 469),
    "car1_s": ("car1_s", 1, 1475),
    "car2_s": ("car2_s", 1, 320),
    "car3_s": ("car3_s", 1, 1300),
    "car4_s": ("car4_s", 1, 830),
    "person1_s": ("person1_s", 1, 1600),
    "person2_s": ("person2_s", 1, 250),
    "person3_s": ("person3_s", 1, 505),
}

UAV123_10FPS_SEQUENCES: dict[str, tuple[str, int, int]] = {
    name: (folder, (start - 1) // 3 + 1, (end - 1) // 3 + 1)
    for name, (folder, start, end) in UAV123_SEQUENCES.items()
}

# UAV20L sequence -> end frame (start 1, folder = name under data_seq/UAV123).
_UAV20L_END: dict[str, int] = {
    "bike1": 3085,
    "bird1": 2437,
    "car1": 2629,
    "car3": 1717,
    "car6": 4861,
    "car8": 2575,
    "car9": 1879,
    "car16": 1993,
    "group1": 4873,
    "group2": 2683,
    "group3": 5527,
    "person2": 2623,
    "person4": 2743,
    "person5": 2101,
    "person7": 2065,
    "person14": 2923,
    "person17": 2347,
    "person19": 4357,
    "person20": 1783,
    "uav1": 3469,
}
UAV20L_SEQUENCES: dict[str, tuple[str, int, int]] = {n: (n, 1, e) for n, e in _UAV20L_END.items()}

_VARIANTS: dict[str, tuple[str, str, dict[str, tuple[str, int, int]], float]] = {
    # version -> (anno subfolder, data_seq subfolder, table, fps)
    "UAV123": ("UAV123", "UAV123", UAV123_SEQUENCES, 30.0),
    "UAV123_10fps": ("UAV123_10fps", "UAV123_10fps", UAV123_10FPS_SEQUENCES, 10.0),
    "UAV20L": ("UAV20L", "UAV123", UAV20L_SEQUENCES, 30.0),
}


def load_uav_sequence(
    name: str,
    frame_dir: Path,
    anno: Path,
    frame_range: tuple[int, int] | None,
    *,
    dataset: str = "UAV123",
    fps: float = 30.0,
) -> Sequence:
    """One UAV123-style sequence: frames of ``frame_dir`` (the official range if given) + ``anno`` boxes."""
    label = f"{dataset} sequence {name!r}"
    required = (("annotation file", anno), ("frame folder", frame_dir))
    images = sequence_frames(label, frame_dir, "000001.jpg", required)
    boxes = read_boxes(anno)
    if frame_range is not None and len(boxes) != frame_range[1] - frame_range[0] + 1:
        start, end = frame_range
        raise LayoutError(
            f"{label}: official range {start}-{end} is {end - start + 1} frames but {anno} has "
            f"{len(boxes)} boxes"
        )
    frames, boxes = select_frames(images, boxes, frame_range, label, anno, clip=True)
    return Sequence(name=name, frame_paths=frames, boxes=boxes, fps=fps, dataset=dataset)


class UAV123(BenchmarkDataset):
    """UAV123 (default), UAV123@10fps or UAV20L sequences present under ``root``.

    Args:
        root: folder holding ``data_seq/`` and ``anno/``.
        version: ``"UAV123"``, ``"UAV123_10fps"`` or ``"UAV20L"`` (case-insensitive; ``10fps`` and
            ``20L`` also accepted).

    Sequences are those with an annotation file, in the official table's order (files not in the table
    follow, sorted); official ones without an annotation file are listed in :attr:`missing`.
    """

    name = "UAV123"

    def __init__(self, root: str | Path, version: str = "UAV123") -> None:
        super().__init__(root)
        aliases = {"uav123": "UAV123", "uav123_10fps": "UAV123_10fps", "uav123@10fps": "UAV123_10fps",
                   "10fps": "UAV123_10fps", "uav20l": "UAV20L", "20l": "UAV20L"}  # fmt: skip
        key = aliases.get(str(version).lower())
        if key is None:
            raise ValueError(f"unknown UAV123 version {version!r}; use UAV123, UAV123_10fps or UAV20L")
        self.version = key
        self.name = key
        anno_sub, data_sub, table, self.fps = _VARIANTS[key]
        self._check_root()
        anno_dir = self.root / "anno" / anno_sub
        data_dir = self.root / "data_seq" / data_sub
        if not anno_dir.is_dir():
            raise LayoutError(f"{key}: expected annotation folder {anno_dir} (and frames in {data_dir})")
        present = {p.stem: p for p in anno_dir.glob("*.txt")}
        for seq, (folder, start, end) in table.items():
            if seq in present:
                self._entries[seq] = (data_dir / folder, present[seq], (start, end))
            else:
                self._missing[seq] = f"expected annotation file {anno_dir / (seq + '.txt')}"
        for seq in sorted(set(present) - set(table)):
            self._entries[seq] = (data_dir / seq, present[seq], None)
        self._require_sequences(f"no {key} sequence under {self.root}: expected {anno_dir}/<seq>.txt files")

    def _load(self, name: str, entry: object) -> Sequence:
        frame_dir, anno, frame_range = entry  # type: ignore[misc]
        return load_uav_sequence(name, frame_dir, anno, frame_range, dataset=self.name, fps=self.fps)


class UAV123_10fps(UAV123):  # noqa: N801 - the benchmark's own name
    """UAV123@10fps: ``data_seq/UAV123_10fps/`` + ``anno/UAV123_10fps/``."""

    def __init__(self, root: str | Path) -> None:
        super().__init__(root, version="UAV123_10fps")


class UAV20L(UAV123):
    """UAV20L (long-term): ``anno/UAV20L/`` with the frames of ``data_seq/UAV123/``."""

    def __init__(self, root: str | Path) -> None:
        super().__init__(root, version="UAV20L")
