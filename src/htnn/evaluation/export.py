"""Server submissions from result files in the ``results/<tracker>/<seq>.txt`` layout.

* GOT-10k test (evaluation server; the got10k toolkit's ``ExperimentGOT10k`` layout): a zip whose root
  holds ``<seq>/<seq>_001.txt`` (one ``x,y,w,h`` line per frame, ``%.3f``) and ``<seq>/<seq>_time.txt``
  (per-frame seconds, ``%.8f``). The toolkit zips the tracker folder's contents (``compress('.')``).
* TrackingNet test (eval.ai server): a zip whose root holds ``<seq>.txt`` per sequence (``x,y,w,h``
  comma-separated).

Every requested sequence must have a result file: a missing one raises instead of leaving the submission
short, and the zip is checked to hold exactly the sequences
asked for. The zip holds only the files written for this export (a stale file in the unzipped folder is
never submitted) and is written atomically.
"""

from __future__ import annotations

import os
import zipfile
from collections.abc import Callable, Iterable
from pathlib import Path

import numpy as np

from htnn.evaluation.store import result_paths
from htnn.files import atomic_write, atomic_write_text

__all__ = ["FORMATS", "export_got10k", "export_trackingnet", "export_results"]

FORMATS = ("got10k", "trackingnet")
#: A folder argument: a path as text or any path object.
PathArg = str | os.PathLike


def _boxes_text(boxes: np.ndarray) -> str:
    return "".join(",".join(f"{v:.3f}" for v in b) + "\n" for b in np.asarray(boxes, dtype=np.float64))


def _zip(folder: Path, members: list[str], zip_path: Path) -> Path:
    """Zip ``members`` (paths relative to ``folder``, with their parent folders' entries) to ``zip_path``
    atomically, then check the archive holds exactly them."""
    folders = sorted({str(Path(m).parent) for m in members} - {"."})

    def write(f) -> None:
        with zipfile.ZipFile(f, "w", compression=zipfile.ZIP_DEFLATED) as zf:
            for d in folders:
                zf.write(folder / d, d)
            for m in members:
                zf.write(folder / m, m)

    atomic_write(zip_path, write)
    with zipfile.ZipFile(zip_path) as zf:
        files = {n for n in zf.namelist() if not n.endswith("/")}
    if files != set(members):
        lost = sorted(set(members) - files)
        raise RuntimeError(f"{zip_path} lacks {len(lost)} file(s) of the export: {', '.join(lost[:5])}")
    return zip_path


def _sequences(tracker_dir: Path, sequences: Iterable[str] | None) -> list[str]:
    """The sequences to export (every result file's when None); one without a boxes file raises."""
    names = list(sequences) if sequences is not None else sorted(p.stem for p in tracker_dir.glob("*.txt"))
    absent = [n for n in names if not result_paths(tracker_dir, n)[0].is_file()]
    if absent:
        shown = ", ".join(absent[:5]) + (", ..." if len(absent) > 5 else "")
        raise FileNotFoundError(
            f"cannot export {tracker_dir}: no results for {len(absent)} sequence(s): {shown}"
        )
    return names


def _load_boxes(box_file: Path) -> np.ndarray:
    return np.loadtxt(box_file, delimiter=",", ndmin=2)


def _write_got10k(src: Path, root: Path, seq: str) -> list[str]:
    """``<seq>/<seq>_001.txt`` (boxes) and ``<seq>/<seq>_time.txt`` (per-frame seconds, NaN if unknown)."""
    box_file, time_file = result_paths(src, seq)
    boxes = _load_boxes(box_file)
    atomic_write_text(root / seq / f"{seq}_001.txt", _boxes_text(boxes))
    times = np.loadtxt(time_file, ndmin=1) if time_file.is_file() else np.full(len(boxes), np.nan)
    atomic_write_text(root / seq / f"{seq}_time.txt", "".join(f"{t:.8f}\n" for t in times))
    return [f"{seq}/{seq}_001.txt", f"{seq}/{seq}_time.txt"]


def _write_trackingnet(src: Path, root: Path, seq: str) -> list[str]:
    """``<seq>.txt`` (boxes), at the root of the submission."""
    box_file, _ = result_paths(src, seq)
    atomic_write_text(root / f"{seq}.txt", _boxes_text(_load_boxes(box_file)))
    return [f"{seq}.txt"]


#: format -> writer of one sequence's submission files (returns their paths relative to the folder zipped)
_SEQUENCE_WRITERS: dict[str, Callable[[Path, Path, str], list[str]]] = {
    "got10k": _write_got10k,
    "trackingnet": _write_trackingnet,
}


def export_results(
    fmt: str,
    tracker_dir: PathArg,
    dest: PathArg,
    sequences: Iterable[str] | None = None,
    name: str | None = None,
) -> Path:
    """Export one tracker's results in ``fmt`` (``"got10k"`` or ``"trackingnet"``); returns the zip.

    The files are written to ``dest/<name>/`` (``name`` defaults to the tracker folder's name) and zipped
    to ``dest/<name>.zip``; the formats differ only in the files written per sequence.
    """
    if fmt not in _SEQUENCE_WRITERS:
        raise ValueError(f"unknown export format {fmt!r}; choose one of {', '.join(FORMATS)}")
    write_sequence = _SEQUENCE_WRITERS[fmt]
    src = Path(tracker_dir)
    name = name or src.name
    root = Path(dest) / name
    members: list[str] = []
    for seq in _sequences(src, sequences):
        members += write_sequence(src, root, seq)
    return _zip(root, members, Path(dest) / f"{name}.zip")


def export_got10k(
    tracker_dir: PathArg, dest: PathArg, sequences: Iterable[str] | None = None, name: str | None = None
) -> Path:
    """Write ``dest/<name>/<seq>/<seq>_001.txt`` + ``<seq>_time.txt`` and zip them to ``dest/<name>.zip``."""
    return export_results("got10k", tracker_dir, dest, sequences, name)


def export_trackingnet(
    tracker_dir: PathArg, dest: PathArg, sequences: Iterable[str] | None = None, name: str | None = None
) -> Path:
    """Write ``dest/<name>/<seq>.txt`` and zip them (files at the zip root) to ``dest/<name>.zip``."""
    return export_results("trackingnet", tracker_dir, dest, sequences, name)
