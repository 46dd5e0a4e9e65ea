"""What an evaluation runs, as plain data any process can rebuild: trackers, datasets, work items.

A spec holds names, parameters and paths only (no tracker or dataset object), so it pickles to any worker
of any backend, which rebuilds the tracker and reloads the dataset itself. The ``--set`` /
``--variant`` / ``--dataset-opt`` values of the command line are parsed here too, and every name that
becomes a file or folder name under ``--out`` (sequence names, tracker labels) is checked here by
:func:`check_plain_name`: a name from a dataset's listing or the command line can never address a path
outside the output folder.
"""

from __future__ import annotations

import functools
import importlib
import json
import math
import os
from collections.abc import Callable, Iterable
from collections.abc import Sequence as SequenceABC
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

__all__ = [
    "UnsafeNameError",
    "plain_name_problem",
    "check_plain_name",
    "parse_value",
    "parse_assignments",
    "parse_variant",
    "require_unique_labels",
    "import_object",
    "callable_path",
    "TrackerSpec",
    "DatasetSpec",
    "WorkItem",
]

#: Longest accepted name (bytes, UTF-8): the longest file made from it, ``<name>_time.txt``, stays well
#: inside the 255-byte limit of common file systems.
MAX_NAME_BYTES = 200


class UnsafeNameError(ValueError):
    """A sequence name or tracker label that cannot serve as a file name under the output folder."""


def plain_name_problem(name: object) -> str | None:
    """Why ``name`` cannot be a file name under the output folder, or None when it can.

    Plain: a non-empty string without a path separator (``/``, ``\\``), not ``.`` or ``..``, not starting
    with ``.`` (hidden names are the package's own temporary and lock files), without NUL or other control
    characters, at most :data:`MAX_NAME_BYTES` bytes. Result files are ``<label>/<name>.txt``, so these
    rules are what keeps every result inside the output folder.
    """
    if not isinstance(name, str) or not name.strip():
        return "it is empty"
    if name in (".", ".."):
        return "it names a folder, not a file"
    if any(sep in name for sep in {"/", "\\", os.sep, os.altsep or "/"}):
        return "it holds a path separator"
    if name.startswith("."):
        return "hidden names (leading '.') are reserved for the package's temporary and lock files"
    if any(ord(c) < 32 or ord(c) == 127 for c in name):
        return "it holds a control character"
    if len(name.encode("utf-8", "surrogateescape")) > MAX_NAME_BYTES:
        return f"it is longer than {MAX_NAME_BYTES} bytes"
    return None


def check_plain_name(name: object, what: str, source: str | None = None) -> str:
    """``name`` when it is a plain file name (:func:`plain_name_problem`), else :class:`UnsafeNameError`
    naming it, what it is (``what``) and where it came from (``source``)."""
    problem = plain_name_problem(name)
    if problem:
        where = f" ({source})" if source else ""
        raise UnsafeNameError(f"{what} {name!r}{where} cannot be used as a file name: {problem}")
    return name  # type: ignore[return-value]


# ----------------------------------------------------------------------------- command-line values


def parse_value(text: str) -> Any:
    """``--set`` value: bool (true/false/yes/no/on/off), None (none/null), int, finite float, else the
    string. A number that is not finite (``inf``, ``nan``, ``1e309``) raises ValueError: no tracker or
    dataset parameter takes one, and it would otherwise fail later, far from the command line."""
    low = text.strip().lower()
    if low in ("true", "yes", "on"):
        return True
    if low in ("false", "no", "off"):
        return False
    if low in ("none", "null"):
        return None
    try:
        return int(text)
    except ValueError:
        pass
    try:
        number = float(text)
    except ValueError:
        return text
    if not math.isfinite(number):
        raise ValueError(f"{text.strip()!r} is not a finite number")
    return number


def parse_assignments(items: Iterable[str] | None) -> dict[str, Any]:
    """``["a=1", "b=x"]`` -> ``{"a": 1, "b": "x"}``; raises ValueError naming the item at fault."""
    out: dict[str, Any] = {}
    for item in items or ():
        if "=" not in item:
            raise ValueError(f"expected PARAM=VALUE, got {item!r}")
        key, value = item.split("=", 1)
        if not key.strip():
            raise ValueError(f"empty parameter name in {item!r}")
        try:
            out[key.strip()] = parse_value(value)
        except ValueError as exc:
            raise ValueError(f"parameter {key.strip()!r} in {item!r}: {exc}") from None
    return out


def require_unique_labels(labels: SequenceABC[str]) -> None:
    """Refuse a tracker label given twice (its result directory and summary rows would be overwritten)."""
    seen: set[str] = set()
    for label in labels:
        if label in seen:
            raise ValueError(f"tracker names must be unique: {label!r} given twice, in {list(labels)}")
        seen.add(label)


def parse_variant(text: str) -> tuple[str, str, dict[str, Any]]:
    """``"LABEL=NAME:P=V,P=V"`` -> ``(LABEL, NAME, {P: V, ...})``: a registry tracker under its own label
    with its own parameters (``"LABEL=NAME"`` for none), so two settings of one tracker can run side by
    side. Raises ValueError naming the part at fault; the label must be a plain file name."""
    from htnn.trackers.registry import tracker_names

    label, sep, rest = text.partition("=")
    name, _, assignments = rest.partition(":")
    label, name = label.strip(), name.strip()
    if not sep or not label or not name:
        raise ValueError(f"expected a variant LABEL=NAME[:PARAM=VALUE,...], got {text!r}")
    check_plain_name(label, "variant label", f"--variant {text!r}")
    if name not in tracker_names():
        raise ValueError(f"variant {label!r}: unknown tracker {name!r}; known: {', '.join(tracker_names())}")
    try:
        params = parse_assignments(a for a in assignments.split(",") if a.strip())
    except ValueError as exc:
        raise ValueError(f"variant {label!r}: {exc}") from None
    return label, name, params


# ----------------------------------------------------------------------------- import paths


def import_object(path: str) -> Any:
    """The object at ``"module:attribute"`` (dotted attributes allowed); ValueError naming the path when
    it is malformed or cannot be imported."""
    module, _, attr = path.partition(":")
    if not module or not attr:
        raise ValueError(f"expected an import path 'module:attribute', got {path!r}")
    try:
        obj: Any = importlib.import_module(module)
        for part in attr.split("."):
            obj = getattr(obj, part)
    except (ImportError, AttributeError) as exc:
        raise ValueError(f"cannot import {path!r}: {exc}") from None
    return obj


def callable_path(fn: Callable) -> str:
    """``"module:qualname"`` of a module-level callable (how a callable factory is recorded)."""
    return f"{fn.__module__}:{fn.__qualname__}"


# ----------------------------------------------------------------------------- specs


@dataclass(frozen=True)
class TrackerSpec:
    """How to build one tracker in any process.

    ``factory`` is ``None`` (``name``, or ``base`` where given, is a ``htnn.trackers.registry`` name), an
    import path ``"module:attr"``, or a module-level callable; it is called as
    ``factory(weights=..., **params)`` (``weights`` only when given). ``name`` labels the result
    directory; ``base`` lets a labelled variant of a registry tracker (``parse_variant``) run beside it.
    """

    name: str
    factory: str | Callable[..., Any] | None = None
    params: dict[str, Any] = field(default_factory=dict)
    weights: str | None = None
    base: str | None = None

    def factory_callable(self) -> Callable[..., Any] | None:
        """The factory (imported where given as a path); None for registry trackers."""
        if self.factory is None:
            return None
        return import_object(self.factory) if isinstance(self.factory, str) else self.factory

    def build(self) -> Any:
        kwargs = dict(self.params)
        fn = self.factory_callable()
        if fn is None:
            from htnn.trackers.registry import build_tracker

            return build_tracker(self.base or self.name, weights=self.weights, **kwargs)
        if self.weights is not None:
            kwargs["weights"] = self.weights
        return fn(**kwargs)

    def describe(self) -> dict[str, Any]:
        fac = self.factory
        if fac is None:
            fac_s = f"registry:{self.base or self.name}"
        elif isinstance(fac, str):
            fac_s = fac
        else:
            fac_s = callable_path(fac)
        return {"name": self.name, "factory": fac_s, "params": dict(sorted(self.params.items()))}


@dataclass(frozen=True)
class DatasetSpec:
    """How to load the dataset in any process: ``loader(root, **options)`` or
    ``htnn.datasets.registry.load_dataset(name, root, **options)`` when ``loader`` is None."""

    name: str
    root: str
    options: dict[str, Any] = field(default_factory=dict)
    stride: int = 1
    loader: str | Callable[..., Any] | None = None
    #: first frame of the subsampling (0 <= stride_offset < stride): the phase of a frame-rate reduction
    stride_offset: int = 0

    def loader_path(self) -> str | None:
        """The loader as recorded in configurations: its import path, or None for the registry."""
        if self.loader is None or isinstance(self.loader, str):
            return self.loader
        return callable_path(self.loader)

    def key(self) -> str:
        return json.dumps(
            [self.name, str(self.root), self.options, self.loader_path()], sort_keys=True, default=str
        )

    @property
    def display_name(self) -> str:
        """How tables, plot titles and notes name this dataset: ``name``, except for a benchmark made
        by ``htnn generate`` (its ``manifest.json`` at the root), which is named as generated rather than
        after the GOT-10k layout it is read with. Only for display: hashes and folders use ``name``."""
        from htnn.datasets.generator import GENERATED_BENCHMARK_LABEL, is_generated_benchmark

        return GENERATED_BENCHMARK_LABEL if is_generated_benchmark(self.root) else self.name

    @property
    def skips_first_frame(self) -> bool:
        """Whether the metrics leave out frame 0 by default: GOT-10k's protocol scores only the frames
        after the initialisation; the other benchmarks score every frame."""
        return "got" in self.name.lower().replace("-", "")

    def load(self) -> Any:
        """The dataset collection (cached per process). A root that is not a folder, and a dataset with
        no sequence, raise errors naming the root."""
        k = self.key()
        if k not in _DATASETS:
            root = Path(self.root).expanduser()
            if not root.is_dir():
                what = "does not exist" if not root.exists() else "is not a folder"
                raise FileNotFoundError(f"{self.name} root {self.root} {what}")
            if self.loader is None:
                from htnn.datasets.registry import load_dataset as fn

                args: tuple[Any, ...] = (self.name, self.root)
            else:
                fn = import_object(self.loader) if isinstance(self.loader, str) else self.loader
                args = (self.root,)
            try:
                ds = fn(*args, **self.options)
            except TypeError as exc:  # an option the loader does not take
                given = ", ".join(f"{k}={v!r}" for k, v in self.options.items()) or "none"
                raise ValueError(f"{self.name} loader refused the dataset options ({given}): {exc}") from None
            if not len(list(ds.names)):
                raise ValueError(f"{self.name} root {self.root} holds no sequence")
            _DATASETS[k] = ds
        return _DATASETS[k]

    def sequence(self, name: str) -> Any:
        """Sequence ``name``, subsampled by ``stride``.

        The full-rate sequence is parsed once per process and kept (:func:`_full_rate_sequence`): an
        experiment asks for the same sequence at every stride, phase and tracker, and parsing its
        annotation and listing its frames costs far more than tracking from a warm result cache."""
        self.load()
        seq = _full_rate_sequence(self.key(), name)
        return seq.subsample(self.stride, self.stride_offset) if self.stride != 1 else seq

    def names(self) -> list[str]:
        """The dataset's sequence names, each checked by :func:`check_plain_name` (the error names the
        listing file a bad name came from)."""
        ds = self.load()
        names = list(ds.names)
        for n in names:
            if plain_name_problem(n):
                check_plain_name(n, f"{self.name} sequence name", _listing_source(ds, self.root, n))
        return names

    def missing(self) -> list[str]:
        """Sequences the dataset's listing names but its root lacks (the loader skips them)."""
        return list(getattr(self.load(), "missing", []) or [])

    def select(self, sequences: Iterable[str] | None) -> list[str]:
        """``sequences`` in the given order without repeats (every sequence when None or empty); a
        name the dataset lacks raises KeyError naming it."""
        all_names = self.names()
        wanted = list(dict.fromkeys(sequences or ()))
        if not wanted:
            return all_names
        unknown = [s for s in wanted if s not in all_names]
        if unknown:
            raise KeyError(f"{self.name} has no sequence(s) {', '.join(unknown)}")
        return wanted


_DATASETS: dict[str, Any] = {}

#: Full-rate sequences :meth:`DatasetSpec.sequence` keeps per process (least recently used dropped first).
SEQUENCE_CACHE_SIZE = 128


@functools.lru_cache(maxsize=SEQUENCE_CACHE_SIZE)
def _full_rate_sequence(dataset_key: str, name: str) -> Any:
    """Sequence ``name`` of the loaded dataset ``_DATASETS[dataset_key]``, its box and extra arrays made
    read-only: every caller shares it, so one writing into it fails loudly instead of changing what every
    later caller reads."""
    ds = _DATASETS[dataset_key]
    try:
        seq = ds[name]
    except (TypeError, IndexError):
        seq = ds[list(ds.names).index(name)]
    for arr in [getattr(seq, "boxes", None), *getattr(seq, "extra", {}).values()]:
        flags = getattr(arr, "flags", None)  # numpy arrays (a loader may hold other types)
        if flags is not None:
            flags.writeable = False
    return seq


def _listing_source(ds: Any, root: str, name: object) -> str:
    """Where a sequence name came from: the ``list.txt`` holding it where there is one, else the root."""
    base = Path(getattr(ds, "root", root))
    for listing in [base / "list.txt", *sorted(base.glob("*/list.txt"))]:
        try:
            lines = listing.read_text(encoding="utf-8", errors="replace").splitlines()
        except OSError:
            continue
        if any(line.strip() == name for line in lines):
            return f"listed in {listing}"
    return f"found by the dataset loader under {base}"


@dataclass(frozen=True)
class WorkItem:
    """One unit of work: track ``sequence`` with ``tracker`` and write the result files."""

    tracker: TrackerSpec
    dataset: DatasetSpec
    sequence: str
    tracker_dir: str
    seed: int = 0
    frames: int = 0  # the sequence's frame count where known (orders lock-step units, longest first)
