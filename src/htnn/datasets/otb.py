"""OTB-2013 / OTB-50 / OTB-100 (Wu, Lim, Yang): ``<root>/<Seq>/img/0001.jpg`` + ``groundtruth_rect.txt``.

Sources of the data tables below:

* sequence lists: the got10k toolkit's ``got10k/datasets/otb.py`` (``tb50``, ``tb100``, ``2013`` lists);
* frame ranges: the OTB toolkit's TB-100 configuration as reproduced in pytracking's
  ``pytracking/evaluation/otbdataset.py`` (``startFrame``/``endFrame``; Tiger1 is 1-354 with
  ``initOmit`` 5, i.e. frames 6-354) and ``jwlim/tracker_benchmark`` ``MakeSequenceConfigVer10.m``
  (OTB-2013: David 300-770, Football1 1-74, Freeman3 1-460, Freeman4 1-283, Tiger1 1-354);
* attributes: ``jwlim/tracker_benchmark`` ``matlab/util/MakeSequenceConfigVer10.m`` and
  ``MakeSequenceConfigVer11.m`` (the official benchmark's per-sequence attribute sets).

Two-target sequences are named ``<Seq>-<k>`` after their ``groundtruth_rect.<k>.txt`` (Jogging-1,
Jogging-2, Skating2-1, Skating2-2, Human4-2); ``Jogging.1``, ``Jogging_1`` are accepted as aliases.
"""

from __future__ import annotations

from pathlib import Path

from htnn.datasets._common import BenchmarkDataset, read_boxes, select_frames, sequence_frames
from htnn.datasets.base import LayoutError, Sequence

__all__ = [
    "OTB",
    "OTB50",
    "OTB100",
    "OTB2013",
    "OTB_ATTRIBUTES",
    "OTB_ATTRIBUTE_DESCRIPTIONS",
    "OTB_SEQUENCES",
    "OTB2013_NAMES",
    "OTB50_NAMES",
    "OTB100_NAMES",
]

OTB_ATTRIBUTES: tuple[str, ...] = ("IV", "SV", "OCC", "DEF", "MB", "FM", "IPR", "OPR", "OV", "BC", "LR")

OTB_ATTRIBUTE_DESCRIPTIONS: dict[str, str] = {
    "IV": "Illumination Variation: the illumination in the target region is significantly changed",
    "SV": "Scale Variation: the ratio of the first and current bounding boxes is outside [1/2, 2]",
    "OCC": "Occlusion: the target is partially or fully occluded",
    "DEF": "Deformation: non-rigid object deformation",
    "MB": "Motion Blur: the target region is blurred due to the motion of target or camera",
    "FM": "Fast Motion: the motion of the ground truth is larger than 20 pixels",
    "IPR": "In-Plane Rotation: the target rotates in the image plane",
    "OPR": "Out-of-Plane Rotation: the target rotates out of the image plane",
    "OV": "Out-of-View: some portion of the target leaves the view",
    "BC": "Background Clutters: the background near the target has similar colour or texture",
    "LR": "Low Resolution: the number of pixels inside the ground-truth box is less than 400",
}

# name -> (start frame, end frame, attributes); 1-based inclusive official range (TB-100 toolkit).
# Folder and annotation file follow from the name: "Jogging-1" -> Jogging/groundtruth_rect.1.txt.
OTB_SEQUENCES: dict[str, tuple[int, int, str]] = {
    "Basketball": (1, 725, "IV OPR OCC DEF BC"),
    "Biker": (1, 142, "OPR SV OCC MB FM OV LR"),
    "Bird1": (1, 408, "DEF FM OV"),
    "Bird2": (1, 99, "OPR OCC DEF FM IPR"),
    "BlurBody": (1, 334, "SV DEF MB FM IPR"),
    "BlurCar1": (247, 988, "MB FM"),
    "BlurCar2": (1, 585, "SV MB FM"),
    "BlurCar3": (3, 359, "MB FM"),
    "BlurCar4": (18, 397, "MB FM"),
    "BlurFace": (1, 493, "MB FM IPR"),
    "BlurOwl": (1, 631, "SV MB FM IPR"),
    "Board": (1, 698, "OPR SV MB FM OV BC"),
    "Bolt": (1, 350, "OPR OCC DEF IPR"),
    "Bolt2": (1, 293, "DEF BC"),
    "Box": (1, 1161, "IV OPR SV OCC MB IPR OV BC"),
    "Boy": (1, 602, "OPR SV MB FM IPR"),
    "Car1": (1, 1020, "IV SV BC LR"),
    "Car2": (1, 913, "IV BC"),
    "Car24": (1, 3059, "IV SV BC"),
    "Car4": (1, 659, "IV SV"),
    "CarDark": (1, 393, "IV BC"),
    "CarScale": (1, 252, "OPR SV OCC FM IPR"),
    "ClifBar": (1, 472, "SV OCC MB FM IPR OV BC"),
    "Coke": (1, 291, "IV OPR OCC FM IPR"),
    "Couple": (1, 140, "OPR SV DEF FM BC"),
    "Coupon": (1, 327, "OCC BC"),
    "Crossing": (1, 120, "SV DEF BC"),
    "Crowds": (1, 347, "IV DEF BC"),
    "Dancer": (1, 225, "OPR SV DEF IPR"),
    "Dancer2": (1, 150, "DEF"),
    "David": (300, 770, "IV OPR SV OCC DEF MB IPR"),
    "David2": (1, 537, "OPR IPR"),
    "David3": (1, 252, "OPR OCC DEF BC"),
    "Deer": (1, 71, "MB FM IPR BC"),
    "Diving": (1, 215, "SV DEF IPR"),
    "Dog": (1, 127, "OPR SV DEF"),
    "Dog1": (1, 1350, "OPR SV IPR"),
    "Doll": (1, 3872, "IV OPR SV OCC IPR"),
    "DragonBaby": (1, 113, "OPR SV OCC MB FM IPR OV"),
    "Dudek": (1, 1145, "OPR SV OCC DEF FM IPR OV BC"),
    "FaceOcc1": (1, 892, "OCC"),
    "FaceOcc2": (1, 812, "IV OPR OCC IPR"),
    "Fish": (1, 476, "IV"),
    "FleetFace": (1, 707, "OPR SV DEF MB FM IPR"),
    "Football": (1, 362, "OPR OCC IPR BC"),
    "Football1": (1, 74, "OPR IPR BC"),
    "Freeman1": (1, 326, "OPR SV IPR"),
    "Freeman3": (1, 460, "OPR SV IPR LR"),
    "Freeman4": (1, 283, "OPR SV OCC IPR LR"),
    "Girl": (1, 500, "OPR SV OCC IPR"),
    "Girl2": (1, 1500, "OPR SV OCC DEF MB"),
    "Gym": (1, 767, "OPR SV DEF IPR"),
    "Human2": (1, 1128, "IV OPR SV MB"),
    "Human3": (1, 1698, "OPR SV OCC DEF BC"),
    "Human4-2": (1, 667, "IV SV OCC DEF"),
    "Human5": (1, 713, "SV OCC DEF"),
    "Human6": (1, 792, "OPR SV OCC DEF FM OV"),
    "Human7": (1, 250, "IV SV OCC DEF MB FM"),
    "Human8": (1, 128, "IV SV DEF"),
    "Human9": (1, 305, "IV SV DEF MB FM"),
    "Ironman": (1, 166, "IV OPR SV OCC MB FM IPR OV BC"),
    "Jogging-1": (1, 307, "OPR OCC DEF"),
    "Jogging-2": (1, 307, "OPR OCC DEF"),
    "Jump": (1, 122, "OPR SV OCC DEF MB IPR"),
    "Jumping": (1, 313, "MB FM"),
    "KiteSurf": (1, 84, "IV OPR OCC IPR"),
    "Lemming": (1, 1336, "IV OPR SV OCC FM OV"),
    "Liquor": (1, 1741, "IV OPR SV OCC MB FM OV BC"),
    "Man": (1, 134, "IV"),
    "Matrix": (1, 100, "IV OPR SV OCC FM IPR BC"),
    "Mhyang": (1, 1490, "IV OPR DEF BC"),
    "MotorRolling": (1, 164, "IV SV MB FM IPR BC"),
    "MountainBike": (1, 228, "OPR IPR BC"),
    "Panda": (1, 1000, "OPR SV OCC DEF IPR OV LR"),
    "RedTeam": (1, 1918, "OPR SV OCC IPR LR"),
    "Rubik": (1, 1997, "OPR SV OCC IPR"),
    "Shaking": (1, 365, "IV OPR SV IPR BC"),
    "Singer1": (1, 351, "IV OPR SV OCC"),
    "Singer2": (1, 366, "IV OPR DEF IPR BC"),
    "Skater": (1, 160, "OPR SV DEF IPR"),
    "Skater2": (1, 435, "OPR SV DEF FM IPR"),
    "Skating1": (1, 400, "IV OPR SV OCC DEF BC"),
    "Skating2-1": (1, 473, "OPR SV OCC DEF FM"),
    "Skating2-2": (1, 473, "OPR SV OCC DEF FM"),
    "Skiing": (1, 81, "IV OPR SV DEF IPR LR"),
    "Soccer": (1, 392, "IV OPR SV OCC MB FM IPR BC"),
    "Subway": (1, 175, "OCC DEF BC"),
    "Surfer": (1, 376, "OPR SV FM IPR LR"),
    "Suv": (1, 945, "OCC IPR OV"),
    "Sylvester": (1, 1345, "IV OPR IPR"),
    "Tiger1": (6, 354, "IV OPR OCC DEF MB FM IPR"),
    "Tiger2": (1, 365, "IV OPR OCC DEF MB FM IPR OV"),
    "Toy": (1, 271, "OPR SV FM IPR"),
    "Trans": (1, 124, "IV SV OCC DEF"),
    "Trellis": (1, 569, "IV OPR SV IPR BC"),
    "Twinnings": (1, 472, "OPR SV"),
    "Vase": (1, 271, "SV FM IPR"),
    "Walking": (1, 412, "SV OCC DEF LR"),
    "Walking2": (1, 500, "SV OCC"),
    "Woman": (1, 597, "IV OPR SV OCC DEF MB FM"),
}

# OTB-2013 (CVPR 2013, benchmark v1.0) ranges that differ from TB-100.
_OTB2013_RANGES: dict[str, tuple[int, int]] = {"Tiger1": (1, 354)}

OTB2013_NAMES: tuple[str, ...] = (
    "Basketball", "Bolt", "Boy", "Car4", "CarDark", "CarScale", "Coke", "Couple", "Crossing", "David",
    "David2", "David3", "Deer", "Dog1", "Doll", "Dudek", "FaceOcc1", "FaceOcc2", "Fish", "FleetFace",
    "Football", "Football1", "Freeman1", "Freeman3", "Freeman4", "Girl", "Ironman", "Jogging-1",
    "Jogging-2", "Jumping", "Lemming", "Liquor", "Matrix", "Mhyang", "MotorRolling", "MountainBike",
    "Shaking", "Singer1", "Singer2", "Skating1", "Skiing", "Soccer", "Subway", "Suv", "Sylvester",
    "Tiger1", "Tiger2", "Trellis", "Walking", "Walking2", "Woman",
)  # fmt: skip

OTB50_NAMES: tuple[str, ...] = (
    "Basketball", "Biker", "Bird1", "BlurBody", "BlurCar2", "BlurFace", "BlurOwl", "Bolt", "Box", "Car1",
    "Car4", "CarDark", "CarScale", "ClifBar", "Couple", "Crowds", "David", "Deer", "Diving", "DragonBaby",
    "Dudek", "Football", "Freeman4", "Girl", "Human3", "Human4-2", "Human6", "Human9", "Ironman", "Jump",
    "Jumping", "Liquor", "Matrix", "MotorRolling", "Panda", "RedTeam", "Shaking", "Singer2", "Skating1",
    "Skating2-1", "Skating2-2", "Skiing", "Soccer", "Surfer", "Sylvester", "Tiger2", "Trellis", "Walking",
    "Walking2", "Woman",
)  # fmt: skip

OTB100_NAMES: tuple[str, ...] = tuple(OTB_SEQUENCES)

_VERSIONS: dict[object, str] = {
    **dict.fromkeys(("otb100", "tb100", "otb2015", "2015", 100, 2015), "otb100"),
    **dict.fromkeys(("otb50", "tb50", 50), "otb50"),
    **dict.fromkeys(("otb2013", "cvpr2013", "2013", 2013), "otb2013"),
}
_VERSION_NAMES = {"otb100": OTB100_NAMES, "otb50": OTB50_NAMES, "otb2013": OTB2013_NAMES}


def _alias(name: str) -> str:
    return name.lower().replace(".", "-").replace("_", "-")


def _split_target(name: str) -> tuple[str, str]:
    """Folder and annotation file name of an OTB sequence name (``Jogging-2`` -> Jogging, .2.txt)."""
    if "-" in name:
        folder, k = name.rsplit("-", 1)
        return folder, f"groundtruth_rect.{k}.txt"
    return name, "groundtruth_rect.txt"


def _is_empty(path: Path) -> bool:
    try:
        return path.stat().st_size == 0 or (path.stat().st_size < 64 and not path.read_text().strip())
    except OSError:
        return True


def _official_range(name: str, version: str | None) -> tuple[int, int] | None:
    if name not in OTB_SEQUENCES:
        return None
    if version == "otb2013" and name in _OTB2013_RANGES:
        return _OTB2013_RANGES[name]
    start, end, _ = OTB_SEQUENCES[name]
    return start, end


def otb_attributes(name: str) -> tuple[str, ...]:
    """The official attribute tags of an OTB sequence in :data:`OTB_ATTRIBUTES` order (empty if unknown)."""
    entry = OTB_SEQUENCES.get(name)
    if entry is None:
        return ()
    tags = set(entry[2].split())
    return tuple(a for a in OTB_ATTRIBUTES if a in tags)


def load_otb_sequence(
    name: str,
    seq_dir: Path,
    anno_path: Path,
    frame_range: tuple[int, int] | None,
    *,
    dataset: str = "OTB",
    clip: bool = False,
) -> Sequence:
    """One OTB-style sequence: ``seq_dir/img/*`` frames and the boxes of ``anno_path``.

    With an official ``frame_range`` the frames are selected by :func:`select_frame_range`; without,
    frame and box counts must match (or are clipped to the shorter one with a warning if ``clip``).
    """
    label = f"{dataset} sequence {name!r}"
    img_dir = seq_dir / "img"
    required = (("image folder", img_dir), ("groundtruth file", anno_path))
    images = sequence_frames(label, img_dir, "img/0001.jpg", required)
    frames, boxes = select_frames(images, read_boxes(anno_path), frame_range, label, anno_path, clip=clip)
    return Sequence(
        name=name, frame_paths=frames, boxes=boxes, attributes=otb_attributes(name), dataset=dataset
    )


class OTB(BenchmarkDataset):
    """OTB sequences under ``root`` (``<root>/<Seq>/img/0001.jpg`` + ``groundtruth_rect[.k].txt``).

    Args:
        root: folder holding one subfolder per sequence.
        version: ``"otb100"`` (aliases ``tb100``, ``2015``, 100), ``"otb50"`` (``tb50``, 50),
            ``"otb2013"`` (``cvpr2013``, 2013) for an official list, or ``None`` (default) for every
            subfolder with ``img/`` and a ``groundtruth_rect*.txt`` (any OTB-style folder; official
            ranges and attributes are applied to sequences whose name is known).
        strict: raise in the constructor if an official sequence is absent (default: skip it; asking
            for it by name raises :class:`LayoutError`).
        clip: for sequences without an official range, clip mismatched frame/box counts to the
            shorter one with a warning instead of raising.

    Official ranges: frames are selected by the number in their file name (Diving: 231 images, 215
    boxes -> frames 1-215); a copy with fewer frames than the range (e.g. a 20-frame Dudek) is clipped
    with a :class:`~htnn.datasets._common.LayoutWarning`.
    """

    name = "OTB"

    def __init__(
        self, root: str | Path, version: str | int | None = None, strict: bool = False, clip: bool = False
    ) -> None:
        super().__init__(root)
        key = version.lower() if isinstance(version, str) else version
        if key is not None and key not in _VERSIONS:
            raise ValueError(f"unknown OTB version {version!r}; use otb100, otb50, otb2013 or None")
        self.version = None if key is None else _VERSIONS[key]
        if self.version is not None:
            self.name = self.version.upper()
        self.clip = clip
        self._check_root()
        if self.version is None:
            self._scan()
        else:
            self._official(strict)
        self._require_sequences(
            f"no {self.name} sequence found under {self.root}: expected <root>/<Seq>/img/0001.jpg "
            f"and <root>/<Seq>/groundtruth_rect.txt"
        )
        self._aliases = {_alias(n): n for n in self._entries}

    def _official(self, strict: bool) -> None:
        for name in _VERSION_NAMES[self.version]:
            folder, anno = _split_target(name)
            seq_dir = self.root / folder
            if not seq_dir.is_dir():
                self._missing[name] = f"expected sequence folder {seq_dir}"
                continue
            self._entries[name] = (seq_dir, seq_dir / anno, _official_range(name, self.version))
        if strict and self._missing:
            first = next(iter(self._missing.items()))
            raise LayoutError(
                f"{self.name}: {len(self._missing)} official sequences absent from {self.root} "
                f"(first: {first[0]!r}, {first[1]})"
            )

    def _scan(self) -> None:
        for seq_dir in sorted(p for p in self.root.iterdir() if p.is_dir()):
            if not (seq_dir / "img").is_dir():
                continue
            plain = seq_dir / "groundtruth_rect.txt"
            if plain.is_file() and not _is_empty(plain):
                self._entries[seq_dir.name] = (seq_dir, plain, _official_range(seq_dir.name, None))
            numbered = sorted(seq_dir.glob("groundtruth_rect.*.txt"), key=lambda p: (len(p.name), p.name))
            for anno in numbered:
                k = anno.name[len("groundtruth_rect.") : -len(".txt")]
                if not k.isdigit() or _is_empty(anno):
                    continue  # e.g. Human4's empty groundtruth_rect.1.txt
                name = f"{seq_dir.name}-{k}"
                self._entries[name] = (seq_dir, anno, _official_range(name, None))

    def _resolve(self, name: str) -> str | None:
        if name in self._entries:
            return name
        return self._aliases.get(_alias(name))

    def __getitem__(self, index: int | str) -> Sequence:
        if isinstance(index, str) and self._resolve(index) is None:
            canonical = {_alias(n): n for n in self._missing}.get(_alias(index))
            if canonical is not None:
                raise LayoutError(f"{self.name} sequence {index!r}: {self._missing[canonical]}")
        return super().__getitem__(index)

    def _load(self, name: str, entry: object) -> Sequence:
        seq_dir, anno, frame_range = entry  # type: ignore[misc]
        return load_otb_sequence(name, seq_dir, anno, frame_range, dataset=self.name, clip=self.clip)


class OTB100(OTB):
    """OTB-100 (TB-100, OTB-2015): the 100 official targets present under ``root``."""

    def __init__(self, root: str | Path, strict: bool = False, clip: bool = False) -> None:
        super().__init__(root, version="otb100", strict=strict, clip=clip)


class OTB50(OTB):
    """OTB-50 (TB-50): the 50 official targets present under ``root``."""

    def __init__(self, root: str | Path, strict: bool = False, clip: bool = False) -> None:
        super().__init__(root, version="otb50", strict=strict, clip=clip)


class OTB2013(OTB):
    """OTB-2013 (CVPR 2013, 51 targets) present under ``root``."""

    def __init__(self, root: str | Path, strict: bool = False, clip: bool = False) -> None:
        super().__init__(root, version="otb2013", strict=strict, clip=clip)
