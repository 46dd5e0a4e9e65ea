"""VOT short-term challenges (VOT2015 ... VOT2019): ``<root>/list.txt``, ``<seq>/[color/]00000001.jpg``.

``groundtruth.txt`` holds one region per frame: an 8-number rotated polygon ``x1,y1,...,x4,y4`` or a
4-number box ``x,y,w,h`` (``NaN`` rows stay NaN). Per-frame tag files ``<tag>.tag`` or ``<tag>.label``
(``camera_motion``, ``illum_change``, ``occlusion``, ``size_change``, ``motion_change``; one 0/1 per line,
short files padded with 0 as the VOT toolkit does) come in ``extra`` under the tag name, and every tag
that is set in some frame is a sequence attribute. The raw regions are in ``extra["polygon"]`` (N x 8,
boxes as their four corners).

Polygon -> axis-aligned box (``box_mode``):

* ``"area"`` (default): the VOT toolkit's area-preserving box as computed by the got10k toolkit
  (``VOT._corner2rect``) and pysot (``get_axis_aligned_bbox``): centre = mean of the four vertices,
  the min/max box scaled by ``s = sqrt(A_poly / A_minmax)`` with ``A_poly = |p1 - p2| * |p2 - p3|``,
  plus one pixel (``w = s * (x2 - x1) + 1``), placed at ``cx - w / 2, cy - h / 2``;
* ``"area_exact"``: the same without the extra pixel (area exactly preserved);
* ``"minmax"``: the bounding box of the vertices ``x1, y1, x2 - x1, y2 - y1``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from htnn.datasets._common import BenchmarkDataset, fit_length, read_flags, read_numbers, sequence_frames
from htnn.datasets.base import LayoutError, Sequence

__all__ = [
    "VOT",
    "VOT2015",
    "VOT2019",
    "VOT_TAGS",
    "BOX_MODES",
    "polygon_to_box",
    "box_to_polygon",
    "load_vot_sequence",
]

VOT_TAGS: tuple[str, ...] = ("camera_motion", "illum_change", "occlusion", "size_change", "motion_change")
BOX_MODES: tuple[str, ...] = ("area", "area_exact", "minmax")


def polygon_to_box(polygons: np.ndarray, mode: str = "area") -> np.ndarray:
    """Axis-aligned ``x, y, w, h`` boxes of N x 8 polygons (see the module docstring for ``mode``)."""
    if mode not in BOX_MODES:
        raise ValueError(f"unknown box mode {mode!r}; use one of {BOX_MODES}")
    poly = np.asarray(polygons, dtype=np.float64).reshape(-1, 8)
    with np.errstate(all="ignore"):  # NaN or infinite corners give NaN boxes below
        return _polygon_to_box(poly, mode)


def _polygon_to_box(poly: np.ndarray, mode: str) -> np.ndarray:
    xs, ys = poly[:, 0::2], poly[:, 1::2]
    x1, x2 = xs.min(axis=1), xs.max(axis=1)
    y1, y2 = ys.min(axis=1), ys.max(axis=1)
    if mode == "minmax":
        out = np.column_stack([x1, y1, x2 - x1, y2 - y1])
        out[~((out[:, 2] > 0) & (out[:, 3] > 0) & np.isfinite(out).all(axis=1))] = np.nan
        return out
    cx, cy = xs.mean(axis=1), ys.mean(axis=1)
    a_poly = np.linalg.norm(poly[:, 0:2] - poly[:, 2:4], axis=1) * np.linalg.norm(
        poly[:, 2:4] - poly[:, 4:6], axis=1
    )
    a_box = (x2 - x1) * (y2 - y1)
    s = np.sqrt(a_poly / a_box)
    pad = 1.0 if mode == "area" else 0.0
    w = s * (x2 - x1) + pad
    h = s * (y2 - y1) + pad
    out = np.column_stack([cx - w / 2, cy - h / 2, w, h])
    # a polygon of zero area (all corners on one line or point: VOT's mark of an absent target) or with
    # non-finite corners is no box: NaN, skipped by the metrics like any absent ground truth
    out[~((a_box > 0) & (a_poly > 0) & np.isfinite(out).all(axis=1))] = np.nan
    return out


def box_to_polygon(boxes: np.ndarray) -> np.ndarray:
    """The four corners (N x 8, clockwise from top-left) of ``x, y, w, h`` boxes."""
    b = np.asarray(boxes, dtype=np.float64).reshape(-1, 4)
    x, y, w, h = b.T
    return np.column_stack([x, y, x + w, y, x + w, y + h, x, y + h])


def load_vot_sequence(name: str, seq_dir: Path, *, box_mode: str = "area", dataset: str = "VOT") -> Sequence:
    """One VOT-style sequence folder (frames in ``color/`` or the folder itself, ``groundtruth.txt``)."""
    label = f"{dataset} sequence {name!r}"
    anno = seq_dir / "groundtruth.txt"
    frame_dir = seq_dir / "color" if (seq_dir / "color").is_dir() else seq_dir
    required = (("sequence folder", seq_dir), ("groundtruth file", anno))
    frames = sequence_frames(label, frame_dir, "00000001.jpg", required)
    rows = read_numbers(anno, (4, 8), "VOT region")
    polygons = np.full((len(rows), 8), np.nan)
    boxes = np.full((len(rows), 4), np.nan)
    for i, row in enumerate(rows):
        if len(row) == 8:
            polygons[i] = row
            boxes[i] = polygon_to_box(np.asarray(row), box_mode)[0]
        else:
            boxes[i] = row
            polygons[i] = box_to_polygon(np.asarray(row))[0]
    if len(boxes) != len(frames):
        raise LayoutError(f"{label}: {len(frames)} frames in {frame_dir} but {len(boxes)} regions in {anno}")
    extra: dict[str, np.ndarray] = {"polygon": polygons}
    tag_files = sorted(list(seq_dir.glob("*.tag")) + list(seq_dir.glob("*.label")), key=lambda p: p.name)
    for path in tag_files:
        if path.stem in extra:
            continue
        extra[path.stem] = fit_length(read_flags(path, "tag"), len(frames), path, "tag")
    attributes = tuple(k for k in sorted(extra) if k != "polygon" and np.any(extra[k]))
    return Sequence(
        name=name, frame_paths=frames, boxes=boxes, attributes=attributes, extra=extra, dataset=dataset
    )


class VOT(BenchmarkDataset):
    """A VOT challenge folder.

    Args:
        root: folder holding ``list.txt`` and one folder per sequence (without ``list.txt``, every
            subfolder with a ``groundtruth.txt``).
        version: a label such as ``2019`` or ``2015`` (used as the dataset name only; the layouts of the
            short-term challenges share one loader).
        box_mode: polygon -> box conversion, ``"area"`` (default), ``"area_exact"`` or ``"minmax"``.
    """

    name = "VOT"

    def __init__(self, root: str | Path, version: int | str | None = None, box_mode: str = "area") -> None:
        super().__init__(root)
        if box_mode not in BOX_MODES:
            raise ValueError(f"unknown box mode {box_mode!r}; use one of {BOX_MODES}")
        self.box_mode = box_mode
        self.version = version
        if version is not None:
            self.name = f"VOT{version}"
        self._check_root()
        list_file = self.root / "list.txt"
        if list_file.is_file():
            for seq in (ln.strip() for ln in list_file.read_text().splitlines()):
                if not seq:
                    continue
                if (self.root / seq).is_dir():
                    self._entries[seq] = self.root / seq
                else:
                    self._missing[seq] = f"listed in {list_file} but expected folder {self.root / seq}"
        else:
            self._add_subfolders(self.root, lambda d: (d / "groundtruth.txt").is_file())
        self._require_sequences(
            f"no {self.name} sequence under {self.root}: expected list.txt and "
            f"<seq>/00000001.jpg (or <seq>/color/00000001.jpg) + <seq>/groundtruth.txt"
        )

    def _load(self, name: str, entry: object) -> Sequence:
        return load_vot_sequence(name, entry, box_mode=self.box_mode, dataset=self.name)  # type: ignore[arg-type]


class VOT2019(VOT):
    """VOT2019 short-term (``<seq>/color/00000001.jpg``, 8-number polygons, ``.tag`` files)."""

    def __init__(self, root: str | Path, box_mode: str = "area") -> None:
        super().__init__(root, version=2019, box_mode=box_mode)


class VOT2015(VOT):
    """VOT2015 (``<seq>/00000001.jpg``, 8-number polygons)."""

    def __init__(self, root: str | Path, box_mode: str = "area") -> None:
        super().__init__(root, version=2015, box_mode=box_mode)
