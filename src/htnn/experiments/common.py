"""What every Results experiment shares: the paper's roles and labels, the experiment context and result.

An experiment asks the context for its trackers' specs (:meth:`ExperimentContext.spec`) and the result
cache (:mod:`htnn.experiments.cache`) for their metrics; its tables go through
:mod:`htnn.experiments.tables`.
Parameters equal to the tracker's defaults are dropped (:func:`canonical_params`), so a sensitivity point at
the default value *is* the default run: for factories with ``DEFAULTS`` this is what makes the hashes equal;
registry trackers hash equal anyway through their resolved settings, and the drop keeps the recorded
parameters to the ones that differ.
"""

from __future__ import annotations

import dataclasses
import sys
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from htnn.evaluation.metrics import SequenceMetrics
from htnn.evaluation.reports import mean_finite
from htnn.evaluation.specs import TrackerSpec, import_object
from htnn.experiments.cache import ResultCache, Selection
from htnn.experiments.tables import Table

__all__ = [
    "LABELS",
    "LATEX_LABELS",
    "HYBRID_ROLES",
    "NANOTRACK_ROLES",
    "ExperimentContext",
    "ExperimentResult",
    "canonical_params",
    "mean_metric",
    "run_roles",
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
    :data:`~htnn.experiments.tables.TERMINAL_WIDTH` characters a line); the Markdown of ``tables`` may be
    wider and goes to files.
    ``summary`` is the short text ``experiment all`` prints after the experiment (the paired differences'
    narrow table), empty for the others.
    """

    name: str
    title: str
    out_dir: Path
    tables: list[str] = field(default_factory=list)
    figures: list[Path] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    data: dict[str, Any] = field(default_factory=dict)
    printed: list[str] = field(default_factory=list)
    summary: str = ""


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
