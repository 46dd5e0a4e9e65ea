"""Need for Speed (Kiani Galoogahi et al.): ``<seq>/<fps>/<seq>/00001.jpg`` + ``<seq>/<fps>/<seq>.txt``.

Annotation lines are ``track_id xmin ymin xmax ymax frame_num lost occluded generated "label"``, made at
240 fps; boxes become ``x, y, w, h`` with ``w = xmax - xmin``, ``h = ymax - ymin`` (the got10k toolkit's
convention). The 30 fps frames are every 8th of the 240 fps ones: when an annotation has about 8 times as
many rows as there are frames (``|rows / frames - 8| < 1``), rows 0, 8, 16, ... are taken; a remaining
difference of one frame is trimmed from the end of the longer side (both rules as in the got10k
toolkit's ``NfS`` loader, the de facto convention). ``lost``, ``occluded``, ``generated`` and the
240 fps ``frame_num`` of each kept row come in ``extra``; boxes are kept as annotated.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from htnn.datasets._common import BenchmarkDataset, sequence_frames, text_lines
from htnn.datasets.base import LayoutError, Sequence

__all__ = ["NfS", "NfS30", "NfS240", "read_nfs_annotation", "load_nfs_sequence"]


def read_nfs_annotation(path: Path) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Boxes (N x 4 ``x, y, w, h``) and per-row ``frame_num``/``lost``/``occluded``/``generated``."""
    path = Path(path)
    rows: list[list[float]] = []
    for lineno, stripped in text_lines(path, "NfS annotation"):
        tokens = stripped.split(None, 9)
        try:
            if len(tokens) < 9:
                raise ValueError
            rows.append([float(t) for t in tokens[1:9]])
        except ValueError:
            raise LayoutError(
                f"{path}, line {lineno}: malformed NfS annotation line {stripped!r} (expected "
                f'track_id xmin ymin xmax ymax frame_num lost occluded generated "label")'
            ) from None
    data = np.asarray(rows, dtype=np.float64).reshape(-1, 8)
    boxes = np.column_stack([data[:, 0], data[:, 1], data[:, 2] - data[:, 0], data[:, 3] - data[:, 1]])
    extra = {
        "frame_num": data[:, 4].astype(np.int64),
        "lost": data[:, 5].astype(np.int64),
        "occluded": data[:, 6].astype(np.int64),
        "generated": data[:, 7].astype(np.int64),
    }
    return boxes, extra


def load_nfs_sequence(
    name: str, frame_dir: Path, anno: Path, *, fps: int = 240, dataset: str = "NfS"
) -> Sequence:
    """One NfS sequence at ``fps`` (30 or 240), frame/box counts reconciled as the module docstring says."""
    label = f"{dataset} sequence {name!r}"
    required = (("annotation file", anno), ("frame folder", frame_dir))
    frames = sequence_frames(label, frame_dir, "00001.jpg", required)
    boxes, extra = read_nfs_annotation(anno)
    n_rows = len(boxes)
    if n_rows != len(frames) and abs(n_rows / len(frames) - 8) < 1:
        boxes = boxes[0::8]
        extra = {k: v[0::8] for k, v in extra.items()}
    if abs(len(boxes) - len(frames)) == 1:
        n = min(len(boxes), len(frames))
        boxes, frames = boxes[:n], frames[:n]
        extra = {k: v[:n] for k, v in extra.items()}
    if len(boxes) != len(frames):
        raise LayoutError(
            f"{label}: {len(frames)} frames in {frame_dir} but {n_rows} annotation rows in {anno}"
        )
    return Sequence(name=name, frame_paths=frames, boxes=boxes, fps=float(fps), extra=extra, dataset=dataset)


class NfS(BenchmarkDataset):
    """NfS sequences at 30 or 240 fps (every ``<root>/<seq>/<fps>/<seq>.txt`` present)."""

    name = "NfS"

    def __init__(self, root: str | Path, fps: int = 240) -> None:
        super().__init__(root)
        if fps not in (30, 240):
            raise ValueError(f"NfS fps must be 30 or 240, got {fps!r}")
        self.fps = int(fps)
        self.name = f"NfS{self.fps}"
        self._check_root()
        self._add_subfolders(self.root, lambda d: (d / str(self.fps) / f"{d.name}.txt").is_file())
        self._require_sequences(
            f"no NfS sequence under {self.root}: expected <root>/<seq>/{self.fps}/<seq>/00001.jpg "
            f"and <root>/<seq>/{self.fps}/<seq>.txt"
        )

    def _load(self, name: str, entry: object) -> Sequence:
        fps_dir = Path(entry) / str(self.fps)  # type: ignore[arg-type]
        return load_nfs_sequence(
            name, fps_dir / name, fps_dir / f"{name}.txt", fps=self.fps, dataset=self.name
        )


class NfS30(NfS):
    """NfS at 30 fps."""

    def __init__(self, root: str | Path) -> None:
        super().__init__(root, fps=30)


class NfS240(NfS):
    """NfS at 240 fps."""

    def __init__(self, root: str | Path) -> None:
        super().__init__(root, fps=240)
