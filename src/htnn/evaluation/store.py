"""The result store: tracking results on disk, keyed by the configuration that produced them.

Layout (the got10k toolkit's ``ExperimentOTB`` result layout), one *tracker directory* per configuration:

* ``<seq>.txt``: one ``x,y,w,h`` line per frame (``%.3f``, comma-separated);
* ``times/<seq>_time.txt``: per-frame seconds (``%.8f``);
* ``config.json``: the configuration (:func:`tracker_config`) with its hash (:func:`config_hash`).

``htnn eval`` keeps them at ``OUT/results/<label>/`` (:class:`ResultStore`); the experiments' cache at
``CACHE/<hash>/``. A sequence is saved atomically, times first and boxes last, so a sequence is complete
exactly when both files hold one line per frame (:meth:`TrackerResults.is_complete`): an interrupted run
loses no finished sequence and never leaves a half-written file under its final name. A run killed while
writing leaves at most a hidden temporary file (``.<file>.<8 random characters>.tmp``, the pattern of
:func:`htnn.files.atomic_write`); :func:`remove_stale_temporaries` deletes those at the start of the next
run, which holds the folder's :class:`OutputLock`, so no live writer can own them.

The configuration hash covers the tracker (name, factory, parameters; for registry trackers every
setting with its defaults resolved and the sha256 of parameter files), the weights' sha256, the dataset's
name, options, stride and phase, and the seed; *not* the dataset root, so data may move. A default changed
in the code is therefore a different configuration.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import re
import shutil
import sys
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np

from htnn.evaluation.specs import DatasetSpec, TrackerSpec, check_plain_name
from htnn.files import atomic_write_bytes, atomic_write_text, sha256_file

__all__ = [
    "ConfigMismatchError",
    "OutputBusyError",
    "LOCK_FILE",
    "json_text",
    "tracker_config",
    "config_hash",
    "config_differences",
    "weights_sha256",
    "tracker_record",
    "result_paths",
    "TrackerResults",
    "ResultStore",
    "OutputLock",
    "is_stale_temporary",
    "remove_stale_temporaries",
    "index_by_run",
    "run_identity",
]

#: The lock file in a locked folder (kept after the run; the lock is the ``flock`` on it, not the file).
LOCK_FILE = ".htnn.lock"
#: Temporary names of :func:`htnn.files.atomic_write`: ``tempfile.mkstemp(prefix=".<name>.",
#: suffix=".tmp")``, whose random part is 8 characters of ``[a-z0-9_]``.
_TEMPORARY = re.compile(r"^\..+\.[a-z0-9_]{8}\.tmp$")


class ConfigMismatchError(RuntimeError):
    """Existing results in an output directory were produced by a different configuration."""


class OutputBusyError(RuntimeError):
    """Another run holds the output folder's lock."""


# ----------------------------------------------------------------------------- configuration and hash


def _json_default(o: Any) -> Any:
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    return str(o)


def json_text(obj: Any) -> str:
    """``obj`` as the package's JSON files hold it: indented, keys in insertion order, numpy values as
    Python ones, paths as strings, no NaN/Infinity (ValueError instead), a final newline."""
    return json.dumps(obj, indent=2, sort_keys=False, default=_json_default, allow_nan=False) + "\n"


def weights_sha256(path: str | os.PathLike | None) -> str | None:
    """sha256 of a weights file, or of a weights folder's files (name and digest of each, sorted: NanoTrack's
    published layout); None when nothing is given or it does not exist."""
    if path is None:
        return None
    p = Path(path)
    if p.is_dir():
        files = sorted(f for f in p.iterdir() if f.is_file() and not f.name.startswith("."))
        listing = "".join(f"{f.name}\t{sha256_file(f)}\n" for f in files)
        return hashlib.sha256(listing.encode()).hexdigest()
    if not p.is_file():
        return None
    return sha256_file(p)


def _resolved(spec: TrackerSpec) -> dict[str, Any] | None:
    """The registry tracker's full settings, defaults resolved (None for custom factories), plus the
    sha256 of every parameter naming a file (an HSTNN head, say), so neither a changed default nor a
    retrained file reuses old results."""
    if spec.factory is not None:
        return None
    from htnn.trackers.registry import resolved_parameters

    resolved = resolved_parameters(spec.base or spec.name, spec.params)
    files = {
        k: sha256_file(v)
        for k, v in sorted(spec.params.items())
        if isinstance(v, str | os.PathLike) and k != "weights" and Path(v).is_file()
    }
    if resolved is not None and files:
        resolved = {**resolved, "file_sha256": files}
    return resolved


def tracker_config(
    spec: TrackerSpec, dataset: DatasetSpec, seed: int, weights_sha: str | None
) -> dict[str, Any]:
    """What keys a tracker's results. For registry trackers the resolved settings stand for the
    parameters (kept as ``params_given``, not hashed): spelling out a default is the same run."""
    tracker = spec.describe()
    resolved = _resolved(spec)
    given = None
    if resolved is not None:
        given = tracker.pop("params")
    return {
        "tracker": tracker,
        "resolved": resolved,
        **({"params_given": given} if given is not None else {}),
        "weights_sha256": weights_sha,
        "dataset": {
            "name": dataset.name,
            "options": dict(sorted(dataset.options.items())),
            "stride": dataset.stride,
            **({"stride_offset": dataset.stride_offset} if dataset.stride_offset else {}),
        },
        "seed": seed,
    }


def config_hash(cfg: dict[str, Any]) -> str:
    """16 hex digits of the sha256 of the configuration's canonical JSON (``params_given`` left out)."""
    keyed = {k: v for k, v in cfg.items() if k != "params_given"}
    return hashlib.sha256(json.dumps(keyed, sort_keys=True, default=_json_default).encode()).hexdigest()[:16]


def _flatten(cfg: object, prefix: str = "") -> dict[str, object]:
    if isinstance(cfg, dict):
        flat: dict[str, object] = {}
        for k, v in cfg.items():
            flat.update(_flatten(v, f"{prefix}.{k}" if prefix else str(k)))
        return flat
    return {prefix: cfg}


def config_differences(old: dict[str, Any], new: dict[str, Any], limit: int = 6) -> list[str]:
    """``"key: old -> new"`` for each setting (dotted path) that differs between two stored configs."""
    a, b = (
        _flatten({k: v for k, v in old.items() if k not in ("hash", "params_given")}),
        _flatten(json.loads(json_text({k: v for k, v in new.items() if k != "params_given"}))),
    )
    keys = [k for k in sorted(set(a) | set(b)) if a.get(k, "<absent>") != b.get(k, "<absent>")]
    shown = [f"{k}: {a.get(k, '<absent>')!r} -> {b.get(k, '<absent>')!r}" for k in keys[:limit]]
    return shown + ([f"... and {len(keys) - limit} more"] if len(keys) > limit else [])


def tracker_record(spec: TrackerSpec, cfg: dict[str, Any], digest: str) -> dict[str, Any]:
    """A tracker's entry in a run's ``config.json``: its description, weights and configuration hash."""
    return {
        **spec.describe(),
        "weights": spec.weights,
        "weights_sha256": cfg["weights_sha256"],
        "hash": digest,
    }


# ----------------------------------------------------------------------------- one tracker directory


def result_paths(tracker_dir: str | os.PathLike, sequence: str) -> tuple[Path, Path]:
    """``(boxes file, times file)`` of one sequence (``sequence`` must be a plain file name)."""
    check_plain_name(sequence, "sequence name")
    d = Path(tracker_dir)
    return d / f"{sequence}.txt", d / "times" / f"{sequence}_time.txt"


def _count_lines(path: Path) -> int:
    with open(path, "rb") as f:
        return sum(1 for line in f if line.strip())


class TrackerResults:
    """One tracker directory: every sequence's boxes and times, and the configuration they belong to."""

    def __init__(self, directory: str | os.PathLike) -> None:
        self.directory = Path(directory)

    def __repr__(self) -> str:
        return f"TrackerResults({str(self.directory)!r})"

    @property
    def config_file(self) -> Path:
        return self.directory / "config.json"

    def paths(self, sequence: str) -> tuple[Path, Path]:
        """``(boxes file, times file)`` of ``sequence``."""
        return result_paths(self.directory, sequence)

    def is_complete(self, sequence: str, frames: int) -> bool:
        """Both files of ``sequence`` exist with ``frames`` lines each."""
        boxes, times = self.paths(sequence)
        try:
            return _count_lines(boxes) == frames and _count_lines(times) == frames
        except OSError:
            return False

    def load(self, sequence: str) -> tuple[np.ndarray, np.ndarray | None]:
        """``(N x 4 boxes, N seconds or None when the times file is absent)`` of ``sequence``."""
        box_file, time_file = self.paths(sequence)
        boxes = np.loadtxt(box_file, delimiter=",", ndmin=2)
        times = np.loadtxt(time_file, ndmin=1) if time_file.is_file() else None
        return boxes, times

    def save(self, sequence: str, boxes: np.ndarray, times: np.ndarray) -> None:
        """Write ``sequence``'s times, then its boxes, each atomically (the boxes file last: its presence
        with the right line count marks the sequence complete)."""
        box_file, time_file = self.paths(sequence)
        atomic_write_text(time_file, "".join(f"{t:.8f}\n" for t in times))
        atomic_write_text(box_file, "".join(",".join(f"{v:.3f}" for v in b) + "\n" for b in boxes))

    def copy_sequence(self, source: TrackerResults, sequence: str) -> None:
        """Copy ``sequence``'s files from another tracker directory (times first, each atomically)."""
        for src, dst in zip(reversed(source.paths(sequence)), reversed(self.paths(sequence)), strict=True):
            atomic_write_bytes(dst, src.read_bytes())

    def stored_config(self) -> dict[str, Any] | None:
        """The stored ``config.json`` (None when absent or unreadable)."""
        try:
            stored = json.loads(self.config_file.read_text())
        except (OSError, ValueError):
            return None
        return stored if isinstance(stored, dict) else None

    def prepare(self, cfg: dict[str, Any], digest: str, force: bool = False, hint: str = "") -> None:
        """Make this directory hold results of configuration ``digest`` and record it in config.json.

        Results of another configuration (or results without a config.json) raise
        :class:`ConfigMismatchError` naming what changed; with ``force`` the directory is deleted whole
        first (:meth:`remove`). ``hint`` ends the error message (what the user can do).
        """
        stored = self.stored_config()
        old = stored.get("hash") if stored else None
        has_results = self.directory.is_dir() and any(self.directory.glob("*.txt"))
        if self.config_file.is_file() and old != digest:
            if not force:
                changed = config_differences(stored, cfg) if stored else []
                raise ConfigMismatchError(
                    f"{self.directory} holds results of another configuration (hash {old}, now {digest}"
                    + (f"; changed: {'; '.join(changed)}" if changed else "")
                    + f"){'; ' + hint if hint else ''}"
                )
            self.remove()
        elif not self.config_file.is_file() and has_results:
            if not force:
                raise ConfigMismatchError(
                    f"{self.directory} holds results without a config.json{'; ' + hint if hint else ''}"
                )
            self.remove()
        self.directory.mkdir(parents=True, exist_ok=True)
        text = json_text({"hash": digest, **cfg})
        try:
            unchanged = self.config_file.read_text() == text
        except OSError:
            unchanged = False
        if not unchanged:
            atomic_write_text(self.config_file, text)

    def remove(self) -> None:
        """Delete this tracker directory and everything in it. A symbolic link is refused (it would
        reach outside the store)."""
        if self.directory.is_symlink():
            raise OSError(f"refusing to delete {self.directory}: it is a symbolic link")
        if self.directory.exists():
            shutil.rmtree(self.directory)


# ----------------------------------------------------------------------------- an output folder


class ResultStore:
    """``OUT/results/<label>/``: the tracker directories of one ``htnn eval`` output folder."""

    def __init__(self, out: str | os.PathLike) -> None:
        self.out = Path(out)
        self.results_dir = self.out / "results"

    def tracker(self, label: str) -> TrackerResults:
        """The tracker directory of ``label`` (a plain file name: :func:`check_plain_name`)."""
        check_plain_name(label, "tracker label")
        return TrackerResults(self.results_dir / label)

    def lock(self) -> OutputLock:
        """The output folder's lock (:class:`OutputLock`)."""
        return OutputLock(self.out)

    def temporary_folders(self) -> list[Path]:
        """Folders this store writes into, where a killed run may have left temporary files."""
        folders = [self.out]
        if self.results_dir.is_dir():
            for d in sorted(p for p in self.results_dir.iterdir() if p.is_dir() and not p.is_symlink()):
                folders += [d, d / "times"]
        export = self.out / "export"
        if export.is_dir() and not export.is_symlink():
            folders += [export, *sorted(p for p in export.rglob("*") if p.is_dir() and not p.is_symlink())]
        return folders


# ----------------------------------------------------------------------------- temporary files


def is_stale_temporary(path: Path) -> bool:
    """``path`` is a temporary file of :func:`htnn.files.atomic_write` (a regular file, hidden name
    ``.<target>.<8 characters>.tmp``)."""
    return bool(_TEMPORARY.match(path.name)) and path.is_file() and not path.is_symlink()


def remove_stale_temporaries(folders: Iterable[str | os.PathLike]) -> list[Path]:
    """Delete the atomic-write temporary files directly in ``folders`` (not below them); returns them.

    Only call this while holding the folders' :class:`OutputLock`: a live writer's temporary file looks
    the same as a killed one's.
    """
    removed = []
    for folder in folders:
        try:
            entries = list(Path(folder).iterdir())
        except OSError:
            continue
        for p in entries:
            if is_stale_temporary(p):
                p.unlink(missing_ok=True)
                removed.append(p)
    return removed


def run_identity(cfg: dict[str, Any]) -> str:
    """:func:`config_hash` of a configuration without its tracker's label: one tracker with the same
    settings, weights, data and seed, tracked under another name (an ``htnn eval --variant`` label), is the
    same run."""
    tracker = {k: v for k, v in cfg.get("tracker", {}).items() if k != "name"}
    return config_hash({**{k: v for k, v in cfg.items() if k != "hash"}, "tracker": tracker})


def index_by_run(bases: Iterable[str | os.PathLike]) -> dict[str, TrackerResults]:
    """Tracker directories found in ``bases`` (each a tracker directory or a folder of them, such as an
    ``htnn eval`` run's ``OUT/results``) by their :func:`run_identity`; the first found wins."""
    index: dict[str, TrackerResults] = {}
    for base in bases:
        base = Path(base)
        for cfg_file in sorted(base.glob("*/config.json")) + sorted(base.glob("config.json")):
            results = TrackerResults(cfg_file.parent)
            stored = results.stored_config()
            if stored and stored.get("hash"):
                index.setdefault(run_identity(stored), results)
    return index


# ----------------------------------------------------------------------------- the lock


@dataclasses.dataclass
class _Held:
    fd: int
    depth: int


class OutputLock:
    """An exclusive lock on a folder for one run: ``flock`` on ``<folder>/.htnn.lock``.

    A second process asking for the lock while a run holds it gets :class:`OutputBusyError` at once,
    naming the folder and the holder's PID and command (recorded in the lock file); it does not wait. The
    lock is per process and re-entrant (the same folder locked twice in one process nests), is released
    when the run ends or its process dies (the kernel drops a dead process's ``flock``), and the lock file
    stays behind, harmless. Without ``fcntl`` (not POSIX) nothing is locked.
    """

    _held: dict[Path, _Held] = {}

    def __init__(self, folder: str | os.PathLike) -> None:
        self.folder = Path(folder)
        self.path = self.folder / LOCK_FILE

    def __enter__(self) -> OutputLock:
        self.acquire()
        return self

    def __exit__(self, *exc: object) -> None:
        self.release()

    def _key(self) -> Path:
        return self.folder.resolve()

    def acquire(self) -> None:
        try:
            import fcntl
        except ImportError:  # pragma: no cover - not POSIX
            return
        try:
            self.folder.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise OSError(f"cannot create the output folder {self.folder}: {exc.strerror or exc}") from None
        key = self._key()
        held = OutputLock._held.get(key)
        if held is not None:
            held.depth += 1
            return
        try:
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT | getattr(os, "O_CLOEXEC", 0), 0o644)
        except OSError as exc:
            raise OSError(f"cannot write to the output folder {self.folder}: {exc.strerror or exc}") from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            holder = os.read(fd, 4096).decode("utf-8", "replace").split("\n")
            os.close(fd)
            pid = holder[0].strip() or "not yet recorded"
            command = holder[1].strip() if len(holder) > 1 and holder[1].strip() else "unknown command"
            raise OutputBusyError(
                f"{self.folder} is in use by another htnn run (PID {pid}: {command}); wait for it to end "
                "or choose another output folder"
            ) from None
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()}\n{' '.join(sys.argv)}\n".encode(), 0)
        OutputLock._held[key] = _Held(fd, 1)

    def release(self) -> None:
        key = self._key()
        held = OutputLock._held.get(key)
        if held is None:
            return
        held.depth -= 1
        if held.depth == 0:
            del OutputLock._held[key]
            os.close(held.fd)
