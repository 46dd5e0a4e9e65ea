"""One sequence folder in any supported benchmark layout, recognised from what it holds.

:func:`open_sequence` lives apart from the benchmark registry so that a benchmark made of such folders
(:class:`htnn.datasets.devdata.DevData`) can use it while the registry lists that benchmark: neither module
imports the other.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from htnn.datasets._common import list_images
from htnn.datasets.base import LayoutError, Sequence
from htnn.datasets.got10k import load_got10k_sequence
from htnn.datasets.lasot import load_lasot_sequence
from htnn.datasets.nfs import load_nfs_sequence
from htnn.datasets.otb import OTB_SEQUENCES, load_otb_sequence
from htnn.datasets.tcolor128 import load_tcolor128_sequence
from htnn.datasets.trackingnet import load_trackingnet_sequence
from htnn.datasets.uav123 import UAV123_10FPS_SEQUENCES, UAV123_SEQUENCES, load_uav_sequence
from htnn.datasets.vot import load_vot_sequence

__all__ = ["open_sequence"]


def _count_rows(path: Path) -> int:
    with open(path, encoding="utf-8", errors="replace") as fh:
        return sum(1 for line in fh if line.strip())


def _otb_anno(folder: Path, target: int | None) -> tuple[Path, str] | None:
    if target is not None:
        anno = folder / f"groundtruth_rect.{target}.txt"
        return (anno, f"{folder.name}-{target}") if anno.is_file() else None
    plain = folder / "groundtruth_rect.txt"
    if plain.is_file() and plain.stat().st_size > 0:
        return plain, folder.name
    for anno in sorted(folder.glob("groundtruth_rect.*.txt")):
        k = anno.name[len("groundtruth_rect.") : -len(".txt")]
        if k.isdigit() and anno.read_text(errors="replace").strip():
            return anno, f"{folder.name}-{k}"
    return None


def open_sequence(path: str | Path, target: int | None = None, box_mode: str = "area") -> Sequence:
    """A single sequence folder in any supported benchmark layout, recognised from what it holds.

    Tried in order:

    * UAV123 family: ``.../data_seq/<V>/<seq>/`` with ``.../anno/<V>/<seq>.txt`` (official range if the
      table has ``<seq>`` as a whole-folder sequence);
    * TrackingNet: ``.../frames/<seq>/`` with ``.../anno/<seq>.txt``;
    * NfS: ``.../<fps>/<seq>/`` with ``.../<fps>/<seq>.txt`` (or the ``<seq>/`` folder holding ``240/``);
    * OTB / DTB70: ``img/`` + ``groundtruth_rect.txt`` (``target`` picks ``groundtruth_rect.<k>.txt``;
      official OTB frame ranges apply to known names);
    * TColor128: ``img/`` + ``<Seq>_gt.txt``; LaSOT: ``img/`` + ``groundtruth.txt``;
    * GOT-10k: ``groundtruth.txt`` with ``absence.label``/``meta_info.ini``, or only a first box;
    * VOT: ``groundtruth.txt`` (polygons -> boxes by ``box_mode``) with frames in the folder or ``color/``;
    * a plain folder of images (also in ``img/`` or ``color/``) without annotation: boxes are NaN.
    """
    p = Path(path).expanduser()
    if not p.exists():
        raise LayoutError(f"sequence folder {p} does not exist")
    if not p.is_dir():
        raise LayoutError(f"expected a sequence folder, got the file {p}")
    name = p.name

    # UAV123 / UAV123@10fps / UAV20L
    if p.parent.parent.name == "data_seq":
        variant = p.parent.name
        anno = p.parents[2] / "anno" / variant / f"{name}.txt"
        if anno.is_file():
            table = UAV123_10FPS_SEQUENCES if variant == "UAV123_10fps" else UAV123_SEQUENCES
            entry = table.get(name)
            frame_range = (entry[1], entry[2]) if entry is not None and entry[0] == name else None
            fps = 10.0 if variant == "UAV123_10fps" else 30.0
            return load_uav_sequence(name, p, anno, frame_range, dataset=variant, fps=fps)
        parts = sorted(anno.parent.glob(f"{name}_*.txt"))
        if parts:
            raise LayoutError(
                f"{p} holds several {variant} sequences ({', '.join(q.stem for q in parts)}) and there is "
                f"no {anno}: load one by name, e.g. load_dataset('uav123', {str(p.parents[2])!r})"
                f"[{parts[0].stem!r}]"
            )

    # TrackingNet
    if p.parent.name == "frames":
        anno = p.parent.parent / "anno" / f"{name}.txt"
        if anno.is_file():
            test = p.parent.parent.name == "TEST"
            return load_trackingnet_sequence(name, p, anno, test=test, dataset="TrackingNet")

    # NfS
    if p.parent.name in ("30", "240") and (p.parent / f"{name}.txt").is_file():
        fps = int(p.parent.name)
        return load_nfs_sequence(name, p, p.parent / f"{name}.txt", fps=fps, dataset=f"NfS{fps}")
    for fps in (240, 30):
        if (p / str(fps) / f"{name}.txt").is_file() and (p / str(fps) / name).is_dir():
            return load_nfs_sequence(name, p / str(fps) / name, p / str(fps) / f"{name}.txt", fps=fps,
                                     dataset=f"NfS{fps}")  # fmt: skip

    if (p / "img").is_dir():
        found = _otb_anno(p, target)
        if found is not None:
            anno, seq_name = found
            frame_range = None
            if seq_name in OTB_SEQUENCES:
                start, end, _ = OTB_SEQUENCES[seq_name]
                frame_range = (start, end)
            return load_otb_sequence(seq_name, p, anno, frame_range, dataset="OTB")
        if (p / f"{name}_gt.txt").is_file():
            return load_tcolor128_sequence(name, p, dataset="TColor128")
        if (p / "groundtruth.txt").is_file():
            return load_lasot_sequence(name, p, dataset="LaSOT")

    gt = p / "groundtruth.txt"
    if gt.is_file():
        got_markers = (p / "absence.label").is_file() or (p / "meta_info.ini").is_file()
        if got_markers or (_count_rows(gt) == 1 and len(list_images(p)) > 1):
            return load_got10k_sequence(name, p, dataset="GOT-10k")
        return load_vot_sequence(name, p, box_mode=box_mode, dataset="VOT")

    for folder in (p, p / "img", p / "color"):
        if folder.is_dir():
            frames = list_images(folder)
            if frames:
                boxes = np.full((len(frames), 4), np.nan)
                return Sequence(name=name, frame_paths=frames, boxes=boxes, dataset="folder")
    raise LayoutError(
        f"{p} is not a sequence folder: expected images (in it, img/ or color/) and optionally an "
        f"annotation (groundtruth_rect.txt, groundtruth.txt, <name>_gt.txt, or ../../anno/<V>/{name}.txt)"
    )
