"""TrackingNet (Müller et al.): ``<root>/TRAIN_<k>/frames/<seq>/<i>.jpg`` + ``TRAIN_<k>/anno/<seq>.txt``.

Frames are numbered from 0 without padding (``0.jpg``, ``1.jpg``, ..., ``10.jpg``) and are sorted
numerically. ``TEST/anno/<seq>.txt`` holds only the first box: the other rows are NaN. The training set
comes in chunks ``TRAIN_0`` ... ``TRAIN_11`` (the ``chunks`` option picks some). TrackingNet videos are
YouTube clips at 30 fps.
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path

from htnn.datasets._common import BenchmarkDataset, pad_initial_box, read_boxes, sequence_frames
from htnn.datasets.base import LayoutError, Sequence

__all__ = ["TrackingNet", "TRACKINGNET_TRAIN_CHUNKS", "load_trackingnet_sequence"]

TRACKINGNET_TRAIN_CHUNKS: tuple[int, ...] = tuple(range(12))


def load_trackingnet_sequence(
    name: str, frame_dir: Path, anno: Path, *, test: bool = False, dataset: str = "TrackingNet"
) -> Sequence:
    """One TrackingNet sequence; with ``test`` (or a one-row annotation) boxes after the first are NaN."""
    label = f"{dataset} sequence {name!r}"
    required = (("annotation file", anno), ("frame folder", frame_dir))
    frames = sequence_frames(label, frame_dir, "0.jpg, 1.jpg", required)
    boxes = pad_initial_box(read_boxes(anno), len(frames), label, frame_dir, anno, test=test)
    return Sequence(name=name, frame_paths=frames, boxes=boxes, fps=30.0, dataset=dataset)


class TrackingNet(BenchmarkDataset):
    """TrackingNet sequences of the test set or of training chunks.

    Args:
        root: folder holding ``TRAIN_<k>/`` and/or ``TEST/``.
        subset: ``"test"`` (default) or ``"train"``.
        chunks: for ``train``, a chunk number or numbers (default: every ``TRAIN_<k>`` present).
    """

    name = "TrackingNet"

    def __init__(
        self, root: str | Path, subset: str = "test", chunks: int | Iterable[int] | None = None
    ) -> None:
        super().__init__(root)
        if subset not in ("train", "test"):
            raise ValueError(f"unknown TrackingNet subset {subset!r}; use train or test")
        self.subset = subset
        self._check_root()
        if subset == "test":
            if chunks is not None:
                raise ValueError("TrackingNet chunks apply to the train subset only")
            folders = [self.root / "TEST"]
        else:
            if chunks is None:
                present = [p for p in self.root.glob("TRAIN_*") if p.name[6:].isdigit() and p.is_dir()]
                folders = sorted(present, key=lambda p: int(p.name[6:]))
            else:
                ids = [chunks] if isinstance(chunks, int) else list(chunks)
                for k in ids:
                    if k not in TRACKINGNET_TRAIN_CHUNKS:
                        raise ValueError(f"TrackingNet train chunk must be 0-11, got {k!r}")
                folders = [self.root / f"TRAIN_{k}" for k in ids]
        self.chunks = [f.name for f in folders]
        for folder in folders:
            anno_dir = folder / "anno"
            if not anno_dir.is_dir():
                raise LayoutError(
                    f"TrackingNet: expected annotation folder {anno_dir} (and {folder / 'frames'})"
                )
            for anno in sorted(anno_dir.glob("*.txt")):
                self._entries.setdefault(anno.stem, (folder / "frames" / anno.stem, anno))
        self._require_sequences(
            f"no TrackingNet {subset} sequence under {self.root}: expected "
            f"{'TEST' if subset == 'test' else 'TRAIN_<k>'}/anno/<seq>.txt and .../frames/<seq>/0.jpg"
        )

    def _load(self, name: str, entry: object) -> Sequence:
        frame_dir, anno = entry  # type: ignore[misc]
        return load_trackingnet_sequence(name, frame_dir, anno, test=self.subset == "test", dataset=self.name)
