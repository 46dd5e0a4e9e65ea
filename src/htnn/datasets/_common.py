"""Shared machinery of the benchmark loaders: annotation parsing, frame listing, the collection base class."""

from __future__ import annotations

import math
import re
import warnings
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path, PurePath

import numpy as np

from htnn.datasets.base import LayoutError, Sequence

__all__ = [
    "IMAGE_EXTENSIONS",
    "LayoutWarning",
    "BenchmarkDataset",
    "text_lines",
    "read_numbers",
    "read_boxes",
    "read_flags",
    "list_images",
    "sequence_frames",
    "frame_number",
    "select_frame_range",
    "fit_length",
    "match_counts",
    "select_frames",
    "pad_initial_box",
]

IMAGE_EXTENSIONS = (".jpg", ".jpeg", ".png", ".bmp")

_SPLIT = re.compile(r"[,;\s]+")


class LayoutWarning(UserWarning):
    """A benchmark folder deviates from its official layout in a way the loader resolved (e.g. clipping)."""


def _parse_number(token: str) -> float:
    return float(token)  # float() accepts 'NaN', 'nan', 'inf', '1e3', '722.5'


def text_lines(path: Path, what: str) -> list[tuple[int, str]]:
    """The non-blank lines of a text file, stripped, with their 1-based line numbers.

    Every annotation reader goes through here, so that an unreadable file raises the same
    :class:`LayoutError` naming the file (``cannot read <what> file <path>: <reason>``) and a malformed
    line can be reported by its number in the file.
    """
    try:
        text = Path(path).read_text(encoding="utf-8-sig", errors="replace")
    except OSError as exc:
        raise LayoutError(f"cannot read {what} file {path}: {exc}") from exc
    stripped = (line.strip() for line in text.splitlines())
    return [(lineno, line) for lineno, line in enumerate(stripped, start=1) if line]


def read_numbers(path: Path, widths: tuple[int, ...] = (4,), what: str = "annotation") -> list[list[float]]:
    """Rows of numbers of a text file (comma, tab, semicolon or whitespace delimited; blank lines skipped).

    Raises :class:`LayoutError` naming the file, the 1-based line number and the text of a line that is
    not ``widths`` numbers.
    """
    path = Path(path)
    rows: list[list[float]] = []
    expected = " or ".join(str(w) for w in widths)
    for lineno, stripped in text_lines(path, what):
        tokens = [t for t in _SPLIT.split(stripped) if t]
        try:
            values = [_parse_number(t) for t in tokens]
        except ValueError:
            raise LayoutError(
                f"{path}, line {lineno}: malformed {what} line {stripped!r} (expected {expected} numbers)"
            ) from None
        if len(values) not in widths:
            raise LayoutError(
                f"{path}, line {lineno}: malformed {what} line {stripped!r} "
                f"(expected {expected} numbers, got {len(values)})"
            )
        rows.append(values)
    return rows


def read_boxes(path: Path, what: str = "ground-truth") -> np.ndarray:
    """An N x 4 float array of ``x, y, w, h`` boxes from a text file; ``NaN`` entries stay NaN."""
    rows = read_numbers(path, (4,), what)
    return np.asarray(rows, dtype=np.float64).reshape(-1, 4)


def read_flags(path: Path, what: str = "flag") -> np.ndarray:
    """Per-frame integer flags: one value per line, or all values comma-separated on one line (LaSOT)."""
    path = Path(path)
    values: list[int] = []
    for lineno, line in text_lines(path, what):
        for token in (t for t in _SPLIT.split(line) if t):
            try:
                value = float(token)
            except ValueError:
                value = math.nan
            if not (math.isfinite(value) and value.is_integer() and abs(value) < 2**62):
                raise LayoutError(
                    f"{path}, line {lineno}: malformed {what} value {token!r} in line {line!r} "
                    "(expected an integer)"
                )
            values.append(int(value))
    return np.asarray(values, dtype=np.int64)


def fit_length(flags: np.ndarray, n: int, path: Path, what: str = "flag") -> np.ndarray:
    """Pad a per-frame flag array with zeros up to ``n`` (the VOT convention for short tag files).

    A longer array raises naming both counts.
    """
    if len(flags) > n:
        raise LayoutError(f"{path}: {len(flags)} {what} values but the sequence has {n} frames")
    if len(flags) < n:
        flags = np.concatenate([flags, np.zeros(n - len(flags), dtype=flags.dtype)])
    return flags


_DIGITS = re.compile(r"(\d+)")


def frame_number(path: Path) -> int | None:
    """The frame number in an image file name (the last run of digits of its stem), or ``None``."""
    found = _DIGITS.findall((path if isinstance(path, PurePath) else Path(path)).stem)
    return int(found[-1]) if found else None


def list_images(folder: Path, extensions: Iterable[str] = IMAGE_EXTENSIONS) -> list[Path]:
    """Image files of ``folder`` sorted by frame number (numerically, so ``10.jpg`` follows ``9.jpg``)."""
    folder = Path(folder)
    exts = {e.lower() for e in extensions}
    try:
        files = [p for p in folder.iterdir() if p.suffix.lower() in exts and p.is_file()]
    except OSError as exc:
        raise LayoutError(f"cannot list frames in {folder}: {exc}") from exc
    numbers = {p: frame_number(p) for p in files}  # once per file: listings hold thousands of frames
    if files and None not in numbers.values():
        return sorted(files, key=lambda p: (numbers[p], p.name))
    return sorted(files, key=lambda p: p.name)


def sequence_frames(
    label: str, frame_dir: Path, first_frames: str, required: Iterable[tuple[str, Path]]
) -> list[Path]:
    """The image files of ``frame_dir`` in frame order, once every ``required`` path is present.

    This is the opening every sequence loader shares: ``required`` holds ``(what, path)`` pairs checked in
    the given order, ``what`` saying what the path should be (``"image folder"``, ``"groundtruth file"``):
    one whose ``what`` ends in ``folder`` must be a folder, any other a file. The first one absent raises
    :class:`LayoutError` naming it (``<label>: expected image folder <path>``), and so does a frame folder
    without images, naming the frame files expected there (``first_frames``, e.g. ``img/0001.jpg``).
    """
    for what, path in required:
        present = path.is_dir() if what.endswith("folder") else path.is_file()
        if not present:
            raise LayoutError(f"{label}: expected {what} {path}")
    frames = list_images(frame_dir)
    if not frames:
        raise LayoutError(f"{label}: expected frames {first_frames} ... in {frame_dir}, found no images")
    return frames


def select_frame_range(
    images: list[Path],
    boxes: np.ndarray,
    start: int,
    end: int,
    label: str,
    anno_path: Path,
) -> tuple[list[Path], np.ndarray, np.ndarray]:
    """Frames ``start..end`` (1-based, inclusive, by the number in the file name) with their boxes.

    Rule for the box rows: when the annotation has exactly one row per frame of the range, row 0 is frame
    ``start``; when it is longer and covers frames ``1..end`` (e.g. OTB ``Tiger1``, range 6-354 and 354
    rows), row ``k`` is frame ``k + 1``. Frames without an image or a box are dropped, and a
    :class:`LayoutWarning` says how many of the official range are left (e.g. a truncated copy).
    Returns the frame paths, the boxes and the 1-based frame numbers kept.
    """
    expected = end - start + 1
    n_rows = len(boxes)
    offset = 1 if (n_rows >= end and start > 1 and n_rows != expected) else start
    numbered = [(frame_number(p), p) for p in images]
    kept = [(n, p) for n, p in numbered if n is not None and start <= n <= end and 0 <= n - offset < n_rows]
    if not kept:
        raise LayoutError(
            f"{label}: no frame of the official range {start}-{end} has both an image and a box "
            f"({len(images)} images, {n_rows} boxes in {anno_path})"
        )
    if len(kept) < expected:
        warnings.warn(
            f"{label}: official range is frames {start}-{end} ({expected} frames) but only {len(kept)} "
            f"have both an image and a box ({len(images)} images, {n_rows} boxes in {anno_path}); clipped",
            LayoutWarning,
            stacklevel=3,
        )
    numbers = np.asarray([n for n, _ in kept], dtype=np.int64)
    return [p for _, p in kept], boxes[numbers - offset], numbers


def match_counts(
    images: list[Path], boxes: np.ndarray, label: str, anno_path: Path, clip: bool = False
) -> tuple[list[Path], np.ndarray]:
    """Pair frames and boxes one to one: equal counts pass, otherwise clip (with a warning) or raise."""
    if len(images) == len(boxes):
        return images, boxes
    message = f"{label}: {len(images)} frames but {len(boxes)} boxes in {anno_path}"
    if not clip:
        raise LayoutError(message)
    n = min(len(images), len(boxes))
    if n == 0:
        raise LayoutError(message)
    warnings.warn(f"{message}; clipped to the first {n}", LayoutWarning, stacklevel=3)
    return images[:n], boxes[:n]


def select_frames(
    images: list[Path],
    boxes: np.ndarray,
    frame_range: tuple[int, int] | None,
    label: str,
    anno_path: Path,
    clip: bool = False,
) -> tuple[list[Path], np.ndarray]:
    """The frames of a sequence with their boxes: those of the official ``frame_range`` where the benchmark
    states one (:func:`select_frame_range`), otherwise every frame paired one to one with a box
    (:func:`match_counts`, clipping with a warning if ``clip``)."""
    if frame_range is None:
        return match_counts(images, boxes, label, anno_path, clip=clip)
    frames, boxes, _ = select_frame_range(images, boxes, *frame_range, label, anno_path)
    return frames, boxes


def pad_initial_box(
    boxes: np.ndarray, n_frames: int, label: str, frame_dir: Path, anno_path: Path, test: bool = False
) -> np.ndarray:
    """Boxes for ``n_frames`` frames from an annotation that may hold only the first frame's box.

    Test subsets (GOT-10k, TrackingNet) ship the initialisation box alone: a one-row annotation, or any
    annotation when ``test`` is set, gives its first box followed by NaN rows (unannotated frames, which
    the metrics skip). Otherwise frame and box counts must be equal; an empty annotation or a mismatch
    raises naming the counts and the files.
    """
    if len(boxes) == 0:
        raise LayoutError(f"{label}: {anno_path} holds no box")
    if len(boxes) == n_frames:
        return boxes
    if len(boxes) == 1 or test:
        return np.vstack([boxes[:1], np.full((n_frames - 1, 4), np.nan)])
    raise LayoutError(f"{label}: {n_frames} frames in {frame_dir} but {len(boxes)} boxes in {anno_path}")


class BenchmarkDataset:
    """A sized, iterable, indexable (by position or name) collection of :class:`Sequence` objects.

    Subclasses fill ``self._entries`` (name -> whatever ``_load`` needs) in the constructor, without
    decoding images, and implement ``_load(name, entry)``; each Sequence is built on access.
    """

    name: str = ""

    def __init__(self, root: str | Path) -> None:
        self.root = Path(root).expanduser()
        self._entries: dict[str, object] = {}
        self._missing: dict[str, str] = {}  # official names absent from root -> what was expected where

    def _check_root(self) -> None:
        if not self.root.is_dir():
            raise LayoutError(f"{self.name} root {self.root} does not exist or is not a folder")

    def _add_subfolders(self, parent: Path, is_sequence: Callable[[Path], bool]) -> None:
        """Enter every subfolder of ``parent`` that ``is_sequence`` accepts, by folder name, sorted.

        For benchmarks without a sequence list, where a folder is a sequence when it holds the
        annotation the loader reads; the entry is the folder itself.
        """
        for folder in sorted(p for p in parent.iterdir() if p.is_dir() and is_sequence(p)):
            self._entries[folder.name] = folder

    def _require_sequences(self, message: str) -> None:
        """Raise :class:`LayoutError` with ``message`` (what layout was expected where) if the constructor
        entered no sequence, so that an empty or misplaced root fails at once rather than at first use."""
        if not self._entries:
            raise LayoutError(message)

    @property
    def names(self) -> list[str]:
        """Names of the sequences present, in benchmark order."""
        return list(self._entries)

    @property
    def missing(self) -> list[str]:
        """Names of official sequences absent from ``root`` (skipped)."""
        return list(self._missing)

    def __len__(self) -> int:
        return len(self._entries)

    def __iter__(self) -> Iterator[Sequence]:
        for name in self.names:
            yield self[name]

    def __contains__(self, name: object) -> bool:
        return isinstance(name, str) and self._resolve(name) is not None

    def _resolve(self, name: str) -> str | None:
        if name in self._entries:
            return name
        return None

    def __getitem__(self, index: int | str) -> Sequence:
        if isinstance(index, str):
            key = self._resolve(index)
            if key is None:
                if index in self._missing:
                    raise LayoutError(f"{self.name} sequence {index!r}: {self._missing[index]}")
                raise KeyError(f"{self.name} has no sequence {index!r} under {self.root}")
            return self._load(key, self._entries[key])
        if isinstance(index, (int, np.integer)):
            names = self.names
            if not -len(names) <= int(index) < len(names):
                raise IndexError(f"{self.name} index {index} out of range ({len(names)} sequences)")
            key = names[int(index)]
            return self._load(key, self._entries[key])
        raise TypeError(f"{self.name} sequences are indexed by int or name, not {type(index).__name__}")

    def _load(self, name: str, entry: object) -> Sequence:  # pragma: no cover - abstract
        raise NotImplementedError

    def __repr__(self) -> str:
        return f"{type(self).__name__}(root={str(self.root)!r}, sequences={len(self)})"
