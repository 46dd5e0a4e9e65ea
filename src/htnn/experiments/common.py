"""Shared machinery of the paper's Results experiments: context, result cache, tables, figures.

The result cache (``CACHE/<hash>/``) is a folder of the result store's tracker directories
(:class:`htnn.evaluation.store.TrackerResults`), one per *configuration hash*
(:func:`htnn.evaluation.store.config_hash`: tracker name, factory, the registry tracker's settings with
every default resolved, weights sha256, dataset name/options/stride, seed), so a cached run and an
``htnn eval`` run of one configuration are the same files. Every experiment asks the cache for (tracker
spec, dataset spec, sequences); only missing sequences are tracked, in one parallel batch, while the cache
holds its folder's lock. Result directories of ``htnn eval`` runs (``OUT/results/<tracker>/``) whose
``config.json`` hash matches are imported (copied) instead of re-tracked.
Parameters equal to the tracker's defaults are dropped (:func:`canonical_params`), so a sensitivity point at
the default value *is* the default run: for factories with ``DEFAULTS`` this is what makes the hashes equal;
registry trackers hash equal anyway through their resolved settings, and the drop keeps the recorded
parameters to the ones that differ.
"""

from __future__ import annotations

import dataclasses
import os
import sys
import textwrap
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from htnn.evaluation.backends import execute, progress_bar
from htnn.evaluation.metrics import SequenceMetrics
from htnn.evaluation.reports import csv_text, evaluate_tracker, mean_finite, pyplot, save_figure
from htnn.evaluation.specs import DatasetSpec, TrackerSpec, WorkItem, import_object
from htnn.evaluation.store import (
    OutputLock,
    TrackerResults,
    config_hash,
    index_by_hash,
    json_text,
    remove_stale_temporaries,
    tracker_config,
    tracker_record,
    weights_sha256,
)
from htnn.files import atomic_write_text

__all__ = [
    "LABELS",
    "LATEX_LABELS",
    "HYBRID_ROLES",
    "NANOTRACK_ROLES",
    "Selection",
    "ExperimentContext",
    "ExperimentResult",
    "ResultCache",
    "canonical_params",
    "mean_metric",
    "TERMINAL_WIDTH",
    "Table",
    "write_table",
    "save_figure",
    "pyplot",
    "write_config",
]

#: Display names of the paper's methods (Markdown / CSV).
LABELS: dict[str, str] = {
    "htnn": "HTNN",
    "cann_dh": "CANN^DH",
    "flynet": "FlyNet",
    "hstnn": "HSTNN",
    "siamfc": "ANN^SiamFC",
    "cann_m": "CANN^M",
    "htnn_rep_only": "W/ Representation-fusion",
    "htnn_est_only": "W/ Estimation-fusion",
    "htnn_adaptive": "HTNN adaptive",
    "nanotrack": "ANN^NanoTrack",
    "htnn_nano": "HTNN^NanoTrack",
    "cann_dh_nano": "CANN^DH-NanoTrack",
    "htnn_nano_rep_only": "W/ Representation-fusion (NanoTrack)",
    "htnn_nano_est_only": "W/ Estimation-fusion (NanoTrack)",
    "htnn_adaptive_nano": "HTNN adaptive (NanoTrack)",
}
LATEX_LABELS: dict[str, str] = {
    "htnn": r"\textbf{HTNN}",
    "cann_dh": r"$\textbf{CANN}^{\mathrm{DH}}$",
    "flynet": r"\textbf{FlyNet}",
    "hstnn": r"\textbf{HSTNN}",
    "siamfc": r"$\textbf{ANN}^{\mathrm{SiamFC}}$",
    "cann_m": r"$\textbf{CANN}^{\mathrm{M}}$",
    "htnn_rep_only": r"\textbf{W/ Representation-fusion}",
    "htnn_est_only": r"\textbf{W/ Estimation-fusion}",
    "htnn_adaptive": r"\textbf{HTNN adaptive}",
    "nanotrack": r"$\textbf{ANN}^{\mathrm{NanoTrack}}$",
    "htnn_nano": r"$\textbf{HTNN}^{\mathrm{NanoTrack}}$",
    "cann_dh_nano": r"$\textbf{CANN}^{\mathrm{DH}}$\textbf{-NanoTrack}",
    "htnn_nano_rep_only": r"\textbf{W/ Representation-fusion (NanoTrack)}",
    "htnn_nano_est_only": r"\textbf{W/ Estimation-fusion (NanoTrack)}",
    "htnn_adaptive_nano": r"\textbf{HTNN adaptive (NanoTrack)}",
}
#: Trackers of the HTNN family over SiamFC (one pipeline; the SiamFC weights and ``--set`` parameters apply).
HYBRID_ROLES = ("htnn", "siamfc", "cann_m", "cann_dh", "htnn_rep_only", "htnn_est_only", "htnn_adaptive")
#: NanoTrack and the family over it: the bundled NanoTrack network; SiamFC's weights and --set do not apply.
NANOTRACK_ROLES = (
    "nanotrack",
    "htnn_nano",
    "cann_dh_nano",
    "htnn_nano_rep_only",
    "htnn_nano_est_only",
    "htnn_adaptive_nano",
)


@dataclass(frozen=True)
class Selection:
    """One benchmark of an experiment: the dataset spec and the sequences reported (None: all)."""

    dataset: DatasetSpec
    sequences: tuple[str, ...] | None = None

    @property
    def name(self) -> str:
        """The dataset's name: the key of results, hashes and file names."""
        return self.dataset.name

    @property
    def label(self) -> str:
        """How tables, plot titles and notes name the benchmark (:attr:`DatasetSpec.display_name`)."""
        return self.dataset.display_name

    def names(self) -> list[str]:
        """The selected sequence names (validated against the dataset)."""
        return self.dataset.select(self.sequences)

    def with_stride(self, stride: int) -> Selection:
        return Selection(dataclasses.replace(self.dataset, stride=stride), self.sequences)

    def with_phase(self, stride: int, offset: int, sequences: Iterable[str]) -> Selection:
        """``sequences`` subsampled by ``stride`` from frame ``offset`` (one phase of the subsampling)."""
        ds = dataclasses.replace(self.dataset, stride=stride, stride_offset=offset)
        return Selection(ds, tuple(sequences))

    def describe(self) -> dict[str, Any]:
        d = self.dataset
        return {
            "name": d.name,
            "root": str(d.root),
            "options": d.options,
            "stride": d.stride,
            "loader": d.loader_path(),
            "sequences": self.names(),
        }


def canonical_params(spec: TrackerSpec, defaults: dict[str, Any] | None = None) -> TrackerSpec:
    """``spec`` without the parameters that equal the tracker's defaults (so equal configs hash equal).

    Registry trackers of the HTNN family compare through :func:`htnn.trackers.registry.make_config`;
    other factories use ``defaults`` (or the factory's ``DEFAULTS`` attribute) where given.
    """
    if not spec.params:
        return spec
    kept: dict[str, Any] = {}
    if spec.factory is None and (spec.name in HYBRID_ROLES or spec.name in NANOTRACK_ROLES[1:]):
        from htnn.trackers.registry import make_config

        base = make_config(spec.name)
        for k, v in spec.params.items():
            try:
                same = make_config(spec.name, **{k: v}) == base
            except (KeyError, TypeError, ValueError):
                same = False
            if not same:
                kept[k] = v
    else:
        fn = spec.factory
        if isinstance(fn, str):
            try:
                fn = import_object(fn)
            except ValueError:
                fn = None
        dflt = defaults if defaults is not None else getattr(fn, "DEFAULTS", None)
        if not dflt:
            return spec
        for k, v in spec.params.items():
            if k not in dflt or not _equal(dflt[k], v):
                kept[k] = v
    return dataclasses.replace(spec, params=kept)


def _equal(a: Any, b: Any) -> bool:
    if isinstance(a, (int, float)) and isinstance(b, (int, float)) and not isinstance(a, bool):
        return float(a) == float(b)
    return a == b


class ResultCache:
    """Per-sequence tracking results keyed by the configuration hash (module docstring)."""

    def __init__(
        self,
        root: str | os.PathLike,
        imports: Iterable[str | os.PathLike] = (),
        seed: int = 0,
        workers: int = 1,
        backend: str = "local",
        progress: bool = False,
        address: str | None = None,
        batch: int = 1,
    ) -> None:
        self.root = Path(root)
        self.root.mkdir(parents=True, exist_ok=True)
        self.imports = [Path(p) for p in imports]
        self.seed = seed
        self.workers = workers
        self.backend = backend
        self.address = address
        self.batch = batch
        self.progress = progress
        self.tracked = 0  # sequences tracked by this cache object (tests, logs)
        self.imported = 0
        self._sha: dict[str, str | None] = {}
        self._import_index: dict[str, TrackerResults] | None = None

    # -------------------------------------------------------------------------------- keys
    def _weights_sha(self, weights: str | None) -> str | None:
        if weights is None:
            return None
        if weights not in self._sha:
            self._sha[weights] = weights_sha256(weights)
        return self._sha[weights]

    def config(self, spec: TrackerSpec, dataset: DatasetSpec) -> tuple[dict, str]:
        """The tracker configuration and its hash."""
        cfg = tracker_config(spec, dataset, self.seed, self._weights_sha(spec.weights))
        return cfg, config_hash(cfg)

    def results(self, spec: TrackerSpec, dataset: DatasetSpec) -> TrackerResults:
        """The tracker directory of ``spec`` on ``dataset``."""
        return TrackerResults(self.root / self.config(spec, dataset)[1])

    def directory(self, spec: TrackerSpec, dataset: DatasetSpec) -> Path:
        return self.results(spec, dataset).directory

    def describe(self, spec: TrackerSpec, dataset: DatasetSpec) -> dict[str, Any]:
        cfg, digest = self.config(spec, dataset)
        return tracker_record(spec, cfg, digest)

    # -------------------------------------------------------------------------------- imports
    def _try_import(self, digest: str, target: TrackerResults, seq: Any) -> bool:
        if self._import_index is None:
            self._import_index = index_by_hash(self.imports)
        source = self._import_index.get(digest)
        if source is None or not source.is_complete(seq.name, len(seq)):
            return False
        target.copy_sequence(source, seq.name)
        self.imported += 1
        return True

    # -------------------------------------------------------------------------------- running
    def ensure(self, requests: Iterable[tuple[TrackerSpec, Selection]]) -> int:
        """Track every missing (spec, sequence) of ``requests`` in one batch; returns the number tracked.

        Holds the cache folder's lock meanwhile: another process using the same cache is refused
        (:class:`htnn.evaluation.store.OutputBusyError`) instead of writing the same files."""
        with OutputLock(self.root):
            items: list[WorkItem] = []
            seen: set[tuple[str, str]] = set()
            total = 0
            prepared: set[str] = set()
            for spec, sel in requests:
                cfg, digest = self.config(spec, sel.dataset)
                target = TrackerResults(self.root / digest)
                if digest not in prepared:
                    target.prepare(cfg, digest)
                    remove_stale_temporaries([target.directory, target.directory / "times"])
                    prepared.add(digest)
                for name in sel.names():
                    if (digest, name) in seen:
                        continue
                    seen.add((digest, name))
                    total += 1
                    seq = sel.dataset.sequence(name)
                    if target.is_complete(name, len(seq)) or self._try_import(digest, target, seq):
                        continue
                    items.append(
                        WorkItem(spec, sel.dataset, name, str(target.directory), self.seed, frames=len(seq))
                    )
            if items:
                with progress_bar(total, total - len(items), "track", self.progress) as bar:
                    try:
                        execute(
                            items, self.backend, self.workers, bar, address=self.address, batch=self.batch
                        )
                    except BaseException:  # the local workers are stopped: what they were writing is stale
                        folders = [self.root / d for d in prepared]
                        remove_stale_temporaries(folders + [f / "times" for f in folders])
                        raise
                self.tracked += len(items)
        return len(items)

    # -------------------------------------------------------------------------------- reading
    def boxes(self, spec: TrackerSpec, sel: Selection, name: str) -> np.ndarray:
        return self.results(spec, sel.dataset).load(name)[0]

    def metrics(self, spec: TrackerSpec, sel: Selection) -> dict[str, SequenceMetrics]:
        """Per-sequence metrics (tracks what is missing first)."""
        self.ensure([(spec, sel)])
        sequences = [sel.dataset.sequence(name) for name in sel.names()]
        return evaluate_tracker(self.results(spec, sel.dataset), sequences, sel.dataset.skips_first_frame)


def mean_metric(metrics: dict[str, SequenceMetrics] | Iterable[SequenceMetrics], key: str) -> float:
    """Mean over sequences of a per-sequence metric (NaN values ignored; NaN if none)."""
    ms = metrics.values() if isinstance(metrics, dict) else metrics
    return mean_finite(getattr(m, key) for m in ms)


# ------------------------------------------------------------------------------------- context


@dataclass
class ExperimentContext:
    """Everything an experiment needs: benchmarks, trackers' sources, cache and output folder.

    ``factories`` maps a role (``htnn``, ``siamfc``, ...) to a factory (import path or callable) replacing
    the registry tracker (tests, custom trackers); ``params`` are applied to every HTNN-family tracker over
    SiamFC, and their ``precision`` to HSTNN (it runs the SiamFC network).
    """

    selections: list[Selection]
    out: Path
    cache: ResultCache
    weights: str | None = None
    flynet_weights: str | None = None
    hstnn_head: str | None = None
    params: dict[str, Any] = field(default_factory=dict)
    factories: dict[str, str | Callable[..., Any]] = field(default_factory=dict)
    quick: bool = False
    argv: list[str] | None = None
    by_source: bool = False

    def spec(self, role: str, **params: Any) -> TrackerSpec | None:
        """The tracker spec of ``role`` with extra parameters, or None when it cannot run (no weights)."""
        if role in self.factories:
            fac = self.factories[role]
            merged = {**self.params, **params} if role in HYBRID_ROLES else dict(params)
            return canonical_params(TrackerSpec(role, fac, merged, None))
        if role in NANOTRACK_ROLES:
            return canonical_params(TrackerSpec(role, None, dict(params), None))
        if role == "flynet":
            if not self.flynet_weights:
                return None
            return TrackerSpec("flynet", None, dict(params), str(self.flynet_weights))
        if role == "hstnn":
            if not self.hstnn_head or not self.weights:
                return None
            # HSTNN runs the SiamFC network: the arithmetic chosen for the others applies to it too
            arithmetic = {"precision": self.params["precision"]} if "precision" in self.params else {}
            spec_params = {"head": str(self.hstnn_head), **arithmetic, **params}
            return TrackerSpec("hstnn", None, spec_params, str(self.weights))
        merged = {**self.params, **params}
        return canonical_params(
            TrackerSpec(role, None, merged, None if self.weights is None else str(self.weights))
        )

    def row_groups(self, totals: bool = False) -> list[tuple[str, Selection, list[str]]]:
        """Table rows: one per benchmark, or with ``by_source`` one per source benchmark of each
        sequence (``Sequence.dataset``, e.g. the mixed dev set's OTB / VOT / UAV123 sequences); ``totals``
        adds the whole benchmark after its sources."""
        out = []
        for sel in self.selections:
            names = sel.names()
            if not self.by_source:
                out.append((sel.name, sel, names))
                continue
            groups: dict[str, list[str]] = {}
            for n in names:
                groups.setdefault(sel.dataset.sequence(n).dataset or sel.name, []).append(n)
            prefix = f"{sel.name}/" if len(self.selections) > 1 else ""
            out += [(f"{prefix}{g}", sel, ns) for g, ns in groups.items()]
            if totals and len(groups) > 1:
                out.append((f"{sel.name} (all)", sel, names))
        return out

    def display(self, key: str) -> str:
        """A row label of :meth:`row_groups` (or a benchmark's name) as tables and notes show it: the
        benchmark's name replaced by its display name (:attr:`Selection.label`), so a generated benchmark
        is not shown as the GOT-10k layout it is read with. Data and file names keep ``key``."""
        for sel in self.selections:
            if key == sel.name or key.startswith((f"{sel.name}/", f"{sel.name} (")):
                return sel.label + key[len(sel.name) :]
        return key

    def displayed(self, table: Table) -> Table:
        """``table`` with its first column's row labels shown by :meth:`display` (the CSV keeps the
        names, which are what ``--dataset`` and the JSON files use)."""
        return dataclasses.replace(table, rows=[[self.display(row[0]), *row[1:]] for row in table.rows])

    def sequence_key(self, sel: Selection, name: str) -> str:
        """A sequence's name across every benchmark of the context: ``name``, or ``BENCHMARK:name`` when
        several benchmarks are given (two may share a name)."""
        return name if len(self.selections) == 1 else f"{sel.name}:{name}"

    def missing_reason(self, role: str) -> str:
        if role == "flynet":
            return "FlyNet skipped: no FlyNet checkpoint given (--flynet-weights)"
        if role == "hstnn":
            return "HSTNN skipped: no HSTNN head checkpoint given (--hstnn-head)"
        return f"{LABELS.get(role, role)} skipped"

    def dir(self, experiment: str) -> Path:
        d = self.out / experiment
        d.mkdir(parents=True, exist_ok=True)
        return d

    def base_config(self, experiment: str, specs: Iterable[tuple[TrackerSpec, Selection]] = ()) -> dict:
        from htnn import __version__

        trackers = []
        seen = set()
        for spec, sel in specs:
            d = self.cache.describe(spec, sel.dataset)
            key = (d["hash"], sel.name)
            if key not in seen:
                seen.add(key)
                trackers.append({**d, "dataset": sel.name, "stride": sel.dataset.stride})
        return {
            "experiment": experiment,
            "command": self.argv if self.argv is not None else sys.argv,
            "datasets": [s.describe() for s in self.selections],
            "weights": self.weights,
            "flynet_weights": self.flynet_weights,
            "hstnn_head": self.hstnn_head,
            "params": self.params,
            "quick": self.quick,
            "seed": self.cache.seed,
            "cache": str(self.cache.root),
            "trackers": trackers,
            "htnn_version": __version__,
        }


@dataclass
class ExperimentResult:
    """What an experiment wrote: its folder, Markdown tables, figures (paths) and notes for the report.

    ``printed`` holds the tables as a terminal shows them (:meth:`Table.text`: at most
    :data:`TERMINAL_WIDTH` characters a line); the Markdown of ``tables`` may be wider and goes to files.
    """

    name: str
    title: str
    out_dir: Path
    tables: list[str] = field(default_factory=list)
    figures: list[Path] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    data: dict[str, Any] = field(default_factory=dict)
    printed: list[str] = field(default_factory=list)


# ------------------------------------------------------------------------------------- tables

#: Widest line a table printed to a terminal may have (wider tables go to the Markdown / CSV files).
TERMINAL_WIDTH = 100
#: Marks a best cell in plain text, where Markdown has bold.
BEST_MARK = "*"


@dataclass
class Table:
    """A table with display cells, for Markdown / CSV / LaTeX; ``bold`` marks (row, col) cells."""

    header: list[str]
    rows: list[list[str]]
    bold: set[tuple[int, int]] = field(default_factory=set)
    caption: str = ""
    notes: list[str] = field(default_factory=list)
    latex_header: list[str] | None = None
    raw: list[list[Any]] | None = None  # numeric values for the CSV (defaults to the display cells)
    raw_header: list[str] | None = None

    def is_best(self, i: int, j: int) -> bool:
        """Whether cell (row ``i``, column ``j``) is marked best (an empty or ``-`` cell never is)."""
        return (i, j) in self.bold and self.rows[i][j] not in ("", "-")

    def markdown(self) -> str:
        def cell(i: int, j: int, v: str) -> str:
            return f"**{v}**" if self.is_best(i, j) else v

        lines = ["| " + " | ".join(self.header) + " |", "|" + "|".join("---" for _ in self.header) + "|"]
        for i, row in enumerate(self.rows):
            lines.append("| " + " | ".join(cell(i, j, v) for j, v in enumerate(row)) + " |")
        text = "\n".join(lines) + "\n"
        if self.caption:
            text = f"{self.caption}\n\n{text}"
        if self.notes:
            text += "\n" + "\n".join(f"- {n}" for n in self.notes) + "\n"
        return text

    def text(self, width: int = TERMINAL_WIDTH) -> str:
        """The table for a terminal: aligned columns, caption and notes wrapped, every line at most
        ``width`` characters (unless one cell alone is wider). Best cells end in :data:`BEST_MARK`.

        A table too wide for ``width`` is printed transposed (one line per column) when that fits, else in
        blocks of columns that each repeat the first one; the full table is in the Markdown/CSV files."""
        grid = [list(self.header)] + [
            [f"{v}{BEST_MARK}" if self.is_best(i, j) else v for j, v in enumerate(row)]
            for i, row in enumerate(self.rows)
        ]
        body = _aligned(grid, width)
        if body is None:
            body = _aligned([list(column) for column in zip(*grid, strict=True)], width)
        if body is None:
            body = _column_blocks(grid, width)
        lines = textwrap.wrap(self.caption, width) if self.caption else []
        lines += body
        notes = list(self.notes)
        if any(self.is_best(i, j) for i, j in self.bold if i < len(self.rows) and j < len(self.rows[i])):
            notes.append(f"{BEST_MARK}: best (bold in the Markdown table)")
        for note in notes:
            lines += textwrap.wrap(f"- {note}", width, subsequent_indent="  ")
        return "\n".join(lines) + "\n"

    def csv(self) -> str:
        return csv_text(self.raw_header or self.header, self.raw if self.raw is not None else self.rows)

    def latex(self) -> str:
        def esc(v: str) -> str:
            return v.replace("%", r"\%").replace("_", r"\_").replace("^", r"\^{}")

        head = self.latex_header or [esc(h) for h in self.header]
        out = [
            r"\begin{tabular}{l" + "c" * (len(self.header) - 1) + "}",
            r"\toprule",
            " & ".join(head) + r" \\",
        ]
        out.append(r"\midrule")
        for i, row in enumerate(self.rows):
            cells = [rf"\textbf{{{esc(v)}}}" if self.is_best(i, j) else esc(v) for j, v in enumerate(row)]
            out.append(" & ".join(cells) + r" \\")
        out += [r"\bottomrule", r"\end{tabular}"]
        if self.caption:
            out = [r"% " + self.caption] + out
        return "\n".join(out) + "\n"


def _line_widths(grid: list[list[str]]) -> list[int]:
    """The width of each column of ``grid`` (its longest cell)."""
    return [max(len(row[j]) for row in grid) for j in range(len(grid[0]))]


def _format_rows(grid: list[list[str]], columns: list[int]) -> list[str]:
    """``grid``'s rows restricted to ``columns``: the first left-aligned, the others right-aligned."""
    widths = _line_widths(grid)
    return [
        "  ".join(
            row[j].ljust(widths[j]) if k == 0 else row[j].rjust(widths[j]) for k, j in enumerate(columns)
        ).rstrip()
        for row in grid
    ]


def _aligned(grid: list[list[str]], width: int) -> list[str] | None:
    """Every row of ``grid`` as one aligned line, or None when a line would exceed ``width``."""
    if not grid or not grid[0]:
        return []
    lines = _format_rows(grid, list(range(len(grid[0]))))
    return lines if max(len(line) for line in lines) <= width else None


def _column_blocks(grid: list[list[str]], width: int) -> list[str]:
    """``grid`` in blocks of as many columns as fit ``width``, each block led by the first column and
    the blocks separated by an empty line."""
    widths = _line_widths(grid)
    blocks: list[list[int]] = []
    used = widths[0]
    for j in range(1, len(widths)):
        if blocks and used + 2 + widths[j] <= width:
            blocks[-1].append(j)
            used += 2 + widths[j]
        else:
            blocks.append([0, j])
            used = widths[0] + 2 + widths[j]
    lines: list[str] = []
    for block in blocks:
        lines += ([""] if lines else []) + _format_rows(grid, block)
    return lines


def write_table(out_dir: Path, stem: str, table: Table) -> str:
    """Write ``stem.md``, ``stem.csv`` and ``stem.tex``; returns the Markdown."""
    md = table.markdown()
    atomic_write_text(out_dir / f"{stem}.md", md)
    atomic_write_text(out_dir / f"{stem}.csv", table.csv())
    atomic_write_text(out_dir / f"{stem}.tex", table.latex())
    return md


def write_config(out_dir: Path, cfg: dict[str, Any]) -> None:
    atomic_write_text(out_dir / "config.json", json_text(cfg))


def write_json(path: Path, obj: Any) -> None:
    atomic_write_text(path, json_text(_clean(obj)))


def _clean(obj: Any) -> Any:
    """JSON-safe copy: non-finite floats -> None, numpy -> Python."""
    if isinstance(obj, dict):
        return {str(k): _clean(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_clean(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _clean(obj.tolist())
    if isinstance(obj, np.generic):
        obj = obj.item()
    if isinstance(obj, float) and not np.isfinite(obj):
        return None
    return obj


def fmt(v: float, digits: int = 1, scale: float = 1.0) -> str:
    """Display a number, ``-`` for NaN/None."""
    if v is None or not np.isfinite(v):
        return "-"
    return f"{v * scale:.{digits}f}"


def run_roles(
    ctx: ExperimentContext, roles: Iterable[str], selections: Iterable[Selection] | None = None
) -> tuple[dict[str, TrackerSpec | None], dict[tuple[str, str], dict[str, SequenceMetrics]]]:
    """Track (in one parallel batch, cache first) and evaluate ``roles`` on every selection.

    Returns ``(specs, metrics)``: ``specs[role]`` is None for a tracker that cannot run;
    ``metrics[(role, dataset name)]`` maps sequence -> :class:`SequenceMetrics`.
    """
    sels = list(selections if selections is not None else ctx.selections)
    specs = {role: ctx.spec(role) for role in roles}
    ctx.cache.ensure((s, sel) for s in specs.values() if s is not None for sel in sels)
    metrics = {
        (role, sel.name): ctx.cache.metrics(s, sel)
        for role, s in specs.items()
        if s is not None
        for sel in sels
    }
    return specs, metrics
