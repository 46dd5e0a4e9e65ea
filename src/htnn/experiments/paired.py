"""Paired differences between trackers over the same sequences, with bootstrap intervals, by group and
stride.

Every tracker is compared against ANN^SiamFC (the NanoTrack family against ANN^NanoTrack), the ablation
steps against each other (CANN^DH -> + representation-fusion, + estimation-fusion -> HTNN) and adaptive
fusion against HTNN. For each metric (Pr@20px, SR@IoU0.5, AUC, VNE) a table cell gives the mean over
sequences of tracker - baseline, its percentile bootstrap interval over sequences
(:mod:`htnn.evaluation.compare`, seeded), on how many sequences the tracker is higher / lower, and how many
sequences of this spread a difference of this size needs before an interval of this level excludes 0
(:func:`htnn.evaluation.compare.sequences_to_resolve`). A mean moves by points when one sequence swings;
the interval says how far.

Groups: all sequences; each source benchmark (``Sequence.dataset``: OTB, VOT2015, DTB70, UAV123_10fps in
the dev set); each frame-rate group: the sequences stating a rate below 20 fps (UAV123@10fps's 10 fps)
and the native-rate rest (:data:`NATIVE_RATE`: OTB, VOT and DTB70 state none and record at 25-30 fps).

Strides: the native-rate sequences subsampled by each stride K > 1 over *every* phase (first frames
0 .. K-1). The K phases of a sequence are pooled into one value per sequence (the mean over its phases),
so each sequence stays one paired sample: its phases share the target, the scene and the difficulty, and
counting them as K sequences would narrow the interval as if the benchmark had K times as many
independent sequences; the pooled value is also less noisy than any single phase.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from htnn.evaluation.compare import PairedDifference, differences_by_group
from htnn.evaluation.metrics import SequenceMetrics
from htnn.evaluation.reports import mean_finite
from htnn.experiments.ablation import ABLATION_ROLES, NANOTRACK_ABLATION_ROLES
from htnn.experiments.cache import Selection
from htnn.experiments.common import LABELS, NANOTRACK_ROLES, ExperimentContext, ExperimentResult
from htnn.experiments.overall import OVERALL_ROLES
from htnn.experiments.tables import Table, write_config, write_json, write_table
from htnn.experiments.verdicts import AGREES, DISAGREES, verdict

__all__ = [
    "DifferenceMetric",
    "DIFFERENCE_METRICS",
    "METRIC_KEYS",
    "ALL",
    "NATIVE_RATE",
    "PAIRED_ROLES",
    "STRIDE_ROLES",
    "MARGIN_PAIRS",
    "DifferenceRow",
    "phases_wording",
    "is_low_rate",
    "frame_rate_group",
    "comparison_pairs",
    "sequence_groups",
    "phase_selections",
    "pooled_values",
    "TrackedValues",
    "track_values",
    "difference_rows",
    "difference_table",
    "margin_table",
    "narrow_summary",
    "evaluation_differences",
    "run_paired",
]


@dataclass(frozen=True)
class DifferenceMetric:
    """A compared metric: its key in :class:`SequenceMetrics`, its label, the unit of its differences
    (``scale`` x the stored value: points for fractions) and whether higher is better."""

    key: str
    label: str
    unit: str
    scale: float
    higher_is_better: bool
    decimals: int

    @property
    def heading(self) -> str:
        """The column heading: what the number is and which way is better."""
        better = "" if self.higher_is_better else ", lower is better"
        return f"{self.label} ({self.unit}{better})"


DIFFERENCE_METRICS = (
    DifferenceMetric("precision", "Pr@20px", "pts", 100.0, True, 1),
    DifferenceMetric("success_rate", "SR@IoU0.5", "pts", 100.0, True, 1),
    DifferenceMetric("auc", "AUC", "pts", 100.0, True, 1),
    DifferenceMetric("vne", "VNE", "px", 1.0, False, 2),
)
METRIC_KEYS = tuple(m.key for m in DIFFERENCE_METRICS)
_METRIC = {m.key: m for m in DIFFERENCE_METRICS}

#: The group of every sequence.
ALL = "all"
#: The group of the sequences recorded at their benchmark's native 25-30 fps (no stated rate, or >= 20).
NATIVE_RATE = "25-30 fps"
#: A stated frame rate below this is a low-rate group of its own (UAV123@10fps: "10 fps").
LOW_RATE_FPS = 20.0

#: ANN^SiamFC and every tracker compared against it: the overall table's methods, the ablation's two
#: single-fusion steps and adaptive fusion.
PAIRED_ROLES = (
    "siamfc",
    *(r for r in OVERALL_ROLES if r != "siamfc"),
    *ABLATION_ROLES[1:3],
    "htnn_adaptive",
)
#: Trackers run at the strides (every phase): the ANN branch, HTNN and adaptive fusion of each family.
STRIDE_ROLES = ("siamfc", "htnn", "htnn_adaptive", "nanotrack", "htnn_nano", "htnn_adaptive_nano")
#: (tracker, baseline) pairs of the never-worse table.
MARGIN_PAIRS = (
    ("htnn_adaptive", "siamfc"),
    ("htnn_adaptive", "htnn"),
    ("htnn", "siamfc"),
    ("htnn_nano", "nanotrack"),
    ("htnn_adaptive_nano", "nanotrack"),
    ("htnn_adaptive_nano", "htnn_nano"),
)
#: Per family: the ANN baseline, the trackers compared against it, the four ablation steps (Direct
#: Hybrid, + representation-fusion, + estimation-fusion, full), and (adaptive fusion, the hybrid it adapts).
_FAMILIES = (
    ("siamfc", PAIRED_ROLES[1:], ABLATION_ROLES, ("htnn_adaptive", "htnn")),
    ("nanotrack", NANOTRACK_ROLES[1:], NANOTRACK_ABLATION_ROLES, ("htnn_adaptive_nano", "htnn_nano")),
)


@dataclass(frozen=True)
class DifferenceRow:
    """One metric's paired difference ``tracker - baseline`` on one group of sequences at one stride."""

    stride: int
    group: str
    tracker: str
    baseline: str
    metric: str
    difference: PairedDifference

    @property
    def to_resolve(self) -> int | None:
        """Sequences of this spread an interval of this level needs to tell a difference of this size
        from 0 (None for a zero difference)."""
        d = self.difference
        return d.sequences_to_resolve(abs(d.mean)) if abs(d.mean) > 1e-12 else None

    def as_dict(self) -> dict[str, Any]:
        """The row for JSON: the names of the two trackers, their means as ``tracker_mean`` /
        ``baseline_mean``, and the difference's fields."""
        d = dataclasses.asdict(self.difference)
        means = {"tracker_mean": d.pop("tracker"), "baseline_mean": d.pop("baseline")}
        return {
            "stride": self.stride,
            "group": self.group,
            "tracker": self.tracker,
            "baseline": self.baseline,
            "metric": self.metric,
            **means,
            **d,
            "sequences_to_resolve": self.to_resolve,
        }


# ------------------------------------------------------------------------------------ groups


def is_low_rate(seq: Any) -> bool:
    """The sequence states a frame rate below :data:`LOW_RATE_FPS` (UAV123@10fps)."""
    return seq.fps is not None and float(seq.fps) < LOW_RATE_FPS


def frame_rate_group(seq: Any) -> str:
    """``"10 fps"`` (the stated rate) for a low-rate sequence, :data:`NATIVE_RATE` otherwise."""
    return f"{float(seq.fps):g} fps" if is_low_rate(seq) else NATIVE_RATE


def comparison_pairs(roles: Iterable[str]) -> list[tuple[str, str]]:
    """The (tracker, baseline) pairs among ``roles``: each family's trackers against its ANN baseline,
    the ablation steps against each other, adaptive fusion against its hybrid (pairs whose two trackers
    are both in ``roles``)."""
    have = set(roles)
    pairs: list[tuple[str, str]] = []
    for baseline, compared, (direct, rep, est, full), (adaptive, hybrid) in _FAMILIES:
        pairs += [(r, baseline) for r in compared if r in have and baseline in have]
        steps = ((rep, direct), (est, direct), (full, direct), (est, rep), (full, rep), (full, est))
        pairs += [(t, b) for t, b in (*steps, (adaptive, hybrid)) if t in have and b in have]
    return list(dict.fromkeys(pairs))


def sequence_groups(ctx: ExperimentContext) -> tuple[dict[str, list[str]], dict[str, list[str]]]:
    """``(groups, native_groups)``: sequence keys (:meth:`ExperimentContext.sequence_key`) of every group
    of the reported sequences (all, then each source benchmark and each frame-rate group where there is
    more than one), and of the native-rate sequences (all of them under :data:`NATIVE_RATE`, then each
    source) that the strides subsample."""
    keys: list[str] = []
    sources: dict[str, list[str]] = {}
    rates: dict[str, list[str]] = {}
    native_sources: dict[str, list[str]] = {}
    for sel in ctx.selections:
        for name in sel.names():
            seq = sel.dataset.sequence(name)
            key = ctx.sequence_key(sel, name)
            source = seq.dataset or sel.name
            source = f"{sel.name}/{source}" if len(ctx.selections) > 1 else source
            keys.append(key)
            sources.setdefault(source, []).append(key)
            rates.setdefault(frame_rate_group(seq), []).append(key)
            if not is_low_rate(seq):
                native_sources.setdefault(source, []).append(key)
    groups = {ALL: keys}
    for split in (sources, rates):
        if len(split) > 1:
            groups.update(split)
    native = {NATIVE_RATE: [k for ks in native_sources.values() for k in ks]}
    if len(native_sources) > 1:
        native.update(native_sources)
    return groups, native


def phase_selections(ctx: ExperimentContext, stride: int, all_phases: bool = True) -> list[Selection]:
    """The native-rate sequences of every benchmark subsampled by ``stride``, one selection per phase
    (first frame 0 .. stride-1, or only 0 without ``all_phases``); a sequence too short for a phase
    (nothing to track after its first frame) is left out of that phase."""
    out = []
    for sel in ctx.selections:
        full = dataclasses.replace(sel.dataset, stride=1, stride_offset=0)
        lengths = {n: len(full.sequence(n)) for n in sel.names() if not is_low_rate(full.sequence(n))}
        for offset in range(stride if all_phases else 1):
            names = [n for n, length in lengths.items() if offset < length - 1]
            if names:
                out.append(sel.with_phase(stride, offset, names))
    return out


def pooled_values(
    ctx: ExperimentContext, phases: Iterable[tuple[Selection, dict[str, SequenceMetrics]]]
) -> dict[str, dict[str, float]]:
    """Per sequence key, each metric's mean over the phases holding the sequence (finite values only):
    one value per sequence (module docstring). A single phase gives its own values."""
    runs: dict[str, list[SequenceMetrics]] = {}
    for sel, metrics in phases:
        for name, m in metrics.items():
            runs.setdefault(ctx.sequence_key(sel, name), []).append(m)
    return {k: {m: mean_finite(getattr(r, m) for r in rs) for m in METRIC_KEYS} for k, rs in runs.items()}


def difference_rows(
    values: Mapping[int, Mapping[str, Mapping[str, Mapping[str, float]]]],
    groups: Mapping[int, Mapping[str, list[str]]],
    confidence: float = 0.9,
    resamples: int = 9999,
    seed: int = 0,
) -> list[DifferenceRow]:
    """Every :func:`comparison_pairs` pair at every stride (``values[stride][role][key][metric]``) on
    every group of that stride (``groups[stride][label] = keys``), each metric a row."""
    rows = []
    for stride, per_role in values.items():
        for tracker, baseline in comparison_pairs(per_role):
            found = differences_by_group(
                per_role, tracker, baseline, groups[stride], confidence, resamples, seed, METRIC_KEYS
            )
            for r in found:
                rows += [
                    DifferenceRow(stride, str(r["group"]), tracker, baseline, m, r[m])  # type: ignore[arg-type]
                    for m in METRIC_KEYS
                    if m in r
                ]
    return rows


# ------------------------------------------------------------------------------------ tables


def _interval(d: PairedDifference, metric: DifferenceMetric) -> str:
    f = f"+.{metric.decimals}f"
    s = metric.scale
    return f"{d.mean * s:{f}} [{d.low * s:{f}}, {d.high * s:{f}}]"


def _cell(row: DifferenceRow) -> str:
    d = row.difference
    resolve = row.to_resolve if row.to_resolve is not None else "-"
    return f"{_interval(d, _METRIC[row.metric])} ({d.higher}/{d.lower}; {resolve})"


def _pair_label(tracker: str, baseline: str) -> str:
    return f"{LABELS.get(tracker, tracker)} - {LABELS.get(baseline, baseline)}"


CELL_NOTE = (
    "Each cell: mean over the sequences of tracker - baseline [{level} bootstrap interval over sequences] "
    "(sequences where the tracker's value is higher / lower; sequences of this spread a difference of "
    "this size needs for the interval to exclude 0, '-' for no difference). Pr@20px (centre error < 20 "
    "px), SR@IoU0.5 (IoU > 0.5) and AUC (area under the success curve) in points (x 100), higher is "
    "better; VNE (velocity norm error) in px, lower is better: a negative VNE difference favours the "
    "tracker."
)


def difference_table(
    rows: list[DifferenceRow], caption: str, stride_column: bool = False, notes: Iterable[str] = ()
) -> Table:
    """Markdown / CSV: one row per (stride, group, pair), a cell per metric (:data:`CELL_NOTE`)."""
    by_pair: dict[tuple[int, str, str, str], dict[str, DifferenceRow]] = {}
    for r in rows:
        by_pair.setdefault((r.stride, r.group, r.tracker, r.baseline), {})[r.metric] = r
    header = ["Stride"] * stride_column + ["Group", "Tracker - baseline", "n"]
    header += [m.heading for m in DIFFERENCE_METRICS]
    out, raw = [], []
    for (stride, group, tracker, baseline), cells in by_pair.items():
        first = next(iter(cells.values())).difference
        lead = [str(stride)] * stride_column + [group, _pair_label(tracker, baseline), str(first.n)]
        out.append(lead + [_cell(cells[m]) if m in cells else "-" for m in METRIC_KEYS])
    level = f"{rows[0].difference.confidence:.0%}" if rows else "90%"
    for r in rows:
        d = r.difference
        raw.append(
            [r.stride, r.group, r.tracker, r.baseline, r.metric, d.n, d.baseline, d.tracker, d.mean]
            + [d.low, d.high, d.confidence, d.higher, d.lower, d.sd, r.to_resolve or ""]
        )
    return Table(
        header,
        out,
        caption=caption,
        notes=[CELL_NOTE.format(level=level), *notes],
        raw=raw,
        raw_header=[
            "stride",
            "group",
            "tracker",
            "baseline",
            "metric",
            "n",
            "baseline_mean",
            "tracker_mean",
            "difference",
            "low",
            "high",
            "confidence",
            "sequences_higher",
            "sequences_lower",
            "sd",
            "sequences_to_resolve",
        ],
    )


def phases_wording(all_phases: bool) -> str:
    """How the strides above the base subsampled each sequence, as the tables and claims say it."""
    return "every phase, pooled per sequence" if all_phases else "the first phase only"


def margin_table(
    rows: list[DifferenceRow], margin_points: float = 1.0, all_phases: bool = True
) -> Table | None:
    """Is each :data:`MARGIN_PAIRS` tracker never worse than its baseline by more than
    ``margin_points`` (the lower ends of its Pr and SR intervals above -margin), and where is it better
    (a lower end above 0)? One row per stride and group (all sequences and the frame-rate groups); None
    when no such pair ran. ``all_phases``: the strides ran every phase (else the first only)."""
    index = {(r.stride, r.group, r.tracker, r.baseline, r.metric): r for r in rows}
    keys = list(dict.fromkeys((r.stride, r.group) for r in rows if r.group == ALL or _is_rate_group(r.group)))
    metrics = (_METRIC["precision"], _METRIC["success_rate"])
    out = []
    for tracker, baseline in MARGIN_PAIRS:
        for stride, group in keys:
            cells = [index.get((stride, group, tracker, baseline, m.key)) for m in metrics]
            found = [c.difference for c in cells if c is not None]
            if len(found) < len(metrics):
                continue
            verdicts = [verdict(d.low, d.high, 1, d.n, -margin_points / 100) for d in found]
            if all(v == AGREES for v in verdicts):
                never_worse = "yes"
            else:
                never_worse = "no" if DISAGREES in verdicts else "unresolved"
            better = [m.label for m, d in zip(metrics, found, strict=True) if d.low > 0]
            out.append(
                [_pair_label(tracker, baseline), str(stride), group, str(found[0].n)]
                + [_interval(d, m) for m, d in zip(metrics, found, strict=True)]
                + [never_worse, ", ".join(better) or "-"]
            )
    if not out:
        return None
    return Table(
        ["Tracker - baseline", "Stride", "Group", "n"]
        + [m.heading for m in metrics]
        + [f"Never worse by > {margin_points:g} pt", "Better (interval above 0)"],
        out,
        caption=f"Never worse than the baseline by more than {margin_points:g} point, and where better: "
        "mean difference tracker - baseline [interval].",
        notes=[
            f"Never worse: 'yes' when the lower ends of both the Pr and the SR interval are above "
            f"-{margin_points:g} point, 'no' when an interval lies wholly below it, else 'unresolved'.",
            f"Strides above 1: the native-rate sequences subsampled over {phases_wording(all_phases)}.",
        ],
    )


def _is_rate_group(label: str) -> bool:
    return label == NATIVE_RATE or label.endswith(" fps")


#: Printed-table widths (columns): metric, interval, up/down, sequences to resolve.
_PRINT_COLUMNS = (24, 26, 9, 9)


def narrow_summary(rows: list[DifferenceRow], title: str) -> str:
    """The rows as plain text under 100 columns, what ``htnn eval`` and ``htnn experiment`` print: a line
    naming each pair (role names, group, n), then a line per metric."""
    a, b, c, d = _PRINT_COLUMNS
    level = f"{rows[0].difference.confidence:.0%}" if rows else "90%"
    lines = [
        title,
        f"  {'metric':<{a}}{'difference [' + level + ' CI]':<{b}}{'up/down':>{c}}{'resolve':>{d}}",
    ]
    last = None
    for r in rows:
        m, diff = _METRIC[r.metric], r.difference
        if (r.stride, r.group, r.tracker, r.baseline) != last:
            last = (r.stride, r.group, r.tracker, r.baseline)
            lines.append(f"{r.tracker} - {r.baseline} ({r.group}, n = {diff.n})")
        heading = f"{m.label} {m.unit}" + ("" if m.higher_is_better else " (lower better)")
        up_down = f"{diff.higher}/{diff.lower}"
        lines.append(f"  {heading:<{a}}{_interval(diff, m):<{b}}{up_down:>{c}}{(r.to_resolve or '-'):>{d}}")
    lines.append("up/down: sequences where the tracker's value is higher / lower; resolve: sequences of this")
    lines.append("spread the difference needs for its interval to exclude 0; Pr, SR, AUC in points (x 100).")
    return "\n".join(lines)


def evaluation_differences(out: str | Path, seed: int = 0, resamples: int = 9999) -> str | None:
    """The paired differences of an ``htnn eval`` output folder (its ``per_sequence.csv``) for every
    :func:`comparison_pairs` pair among its trackers, written to ``OUT/paired_differences.md`` / ``.csv``;
    returns the narrow printed table (None when no pair ran)."""
    from htnn.evaluation.compare import load_per_sequence

    results = load_per_sequence([out], metrics=METRIC_KEYS)
    if not comparison_pairs(results):
        return None
    sequences = sorted({s for per in results.values() for s in per})
    rows = difference_rows({1: results}, {1: {ALL: sequences}}, resamples=resamples, seed=seed)
    caption = f"Paired differences over {len(sequences)} sequences: tracker - baseline."
    write_table(Path(out), "paired_differences", difference_table(rows, caption))
    return narrow_summary(rows, f"Paired differences over {len(sequences)} sequences, tracker - baseline:")


# ------------------------------------------------------------------------------------ experiment


def _complete(ctx: ExperimentContext, role: str, selections: list[Selection]) -> bool:
    """Whether ``role`` has complete cached results on every sequence of ``selections``."""
    spec = ctx.spec(role)
    if spec is None:
        return False
    for sel in selections:
        results = ctx.cache.results(spec, sel.dataset)
        if not all(results.is_complete(n, len(sel.dataset.sequence(n))) for n in sel.names()):
            return False
    return True


def _values(ctx: ExperimentContext, role: str, selections: list[Selection]) -> dict[str, dict[str, float]]:
    spec = ctx.spec(role)
    assert spec is not None
    return pooled_values(ctx, ((sel, ctx.cache.metrics(spec, sel)) for sel in selections))


@dataclass
class TrackedValues:
    """What :func:`track_values` ran: ``values[stride][role][key][metric]``, the specs, the trackers that
    could not run (role -> reason) and the selections tracked at each stride."""

    values: dict[int, dict[str, dict[str, dict[str, float]]]]
    specs: dict[str, Any]
    skipped: dict[str, str]
    selections: dict[int, list[Selection]]


def track_values(
    ctx: ExperimentContext, strides: Iterable[int], nanotrack: bool = False, all_phases: bool = True
) -> TrackedValues:
    """Track (cache first, one batch per stride) and evaluate :data:`PAIRED_ROLES` (and the NanoTrack
    family: tracked with ``nanotrack``, else only where the cache holds it complete) on the context's
    selections, and :data:`STRIDE_ROLES` on the phases of each other stride; per-sequence values pooled
    over phases."""
    base = ctx.selections[0].dataset.stride
    candidates = list(PAIRED_ROLES)
    candidates += [r for r in NANOTRACK_ROLES if nanotrack or _complete(ctx, r, ctx.selections)]
    specs = {r: ctx.spec(r) for r in candidates}
    skipped = {r: ctx.missing_reason(r) for r, s in specs.items() if s is None}
    ran = [r for r, s in specs.items() if s is not None]
    tracked = {base: list(ctx.selections)}
    tracked.update(
        {k: phase_selections(ctx, k, all_phases) for k in sorted({int(s) for s in strides} - {base})}
    )
    values = {}
    for stride, sels in tracked.items():
        roles = ran if stride == base else [r for r in STRIDE_ROLES if r in ran]
        if stride != base and not nanotrack:
            roles = [r for r in roles if r not in NANOTRACK_ROLES or _complete(ctx, r, sels)]
        ctx.cache.ensure((specs[r], sel) for r in roles for sel in sels)
        values[stride] = {r: _values(ctx, r, sels) for r in roles}
    return TrackedValues(values, specs, skipped, tracked)


def _write_tables(
    out: Path,
    rows: list[DifferenceRow],
    base: int,
    groups: Mapping[str, list[str]],
    native_count: int,
    all_phases: bool,
    margin_points: float,
) -> list[str]:
    """The Markdown / CSV / LaTeX tables of :func:`run_paired` (``base``: the reported stride); returns
    the Markdown of each."""
    at_base = [r for r in rows if r.stride == base]
    strided = [r for r in rows if r.stride != base]
    sections = (
        ("paired_all", [r for r in at_base if r.group == ALL], f"all {len(groups[ALL])} sequences"),
        (
            "paired_by_source",
            [r for r in at_base if r.group in _split(groups, "source")],
            "by source benchmark",
        ),
        ("paired_by_rate", [r for r in at_base if r.group in _split(groups, "rate")], "by frame-rate group"),
    )
    tables = [
        write_table(out, stem, difference_table(part, f"Paired differences, {title} (stride {base})."))
        for stem, part, title in sections
        if part
    ]
    if strided:
        listed = ", ".join(map(str, sorted({r.stride for r in strided})))
        how = phases_wording(all_phases)
        caption = (
            f"Paired differences at strides {listed}: the {native_count} native-rate ({NATIVE_RATE}) "
            f"sequences subsampled over {how}."
        )
        tables.append(write_table(out, "paired_strides", difference_table(strided, caption, True)))
    margin = margin_table(rows, margin_points, all_phases)
    if margin is not None:
        tables.append(write_table(out, "never_worse", margin))
    return tables


def run_paired(
    ctx: ExperimentContext,
    strides: tuple[int, ...] = (1, 2, 3, 6),
    nanotrack: bool = False,
    confidence: float = 0.9,
    resamples: int = 9999,
    all_phases: bool = True,
    margin_points: float = 1.0,
) -> ExperimentResult:
    """The paired-difference tables (module docstring) over the context's benchmarks and ``strides``.

    The NanoTrack family is tracked with ``nanotrack``; without it, each of its trackers joins every table
    where its results are already complete in the cache. A tracker that cannot run (no checkpoint) is
    listed in ``data["skipped"]`` with the reason."""
    out = ctx.dir("paired")
    seed = ctx.cache.seed
    groups, native = sequence_groups(ctx)
    base = ctx.selections[0].dataset.stride
    tracked = track_values(ctx, strides, nanotrack, all_phases)
    by_stride = {k: groups if k == base else native for k in tracked.values}
    rows = difference_rows(tracked.values, by_stride, confidence, resamples, seed)
    tables = _write_tables(out, rows, base, groups, len(native[NATIVE_RATE]), all_phases, margin_points)
    n_all = len(groups[ALL])
    printed = narrow_summary(
        [r for r in rows if r.stride == base and r.group == ALL],
        f"Paired differences over all {n_all} sequences (stride {base}), tracker - baseline:",
    )
    settings = {"all_phases": all_phases, "confidence": confidence, "resamples": resamples, "seed": seed}
    data = {
        "values": tracked.values,
        "groups": by_stride,
        "rate_groups": {g: groups[g] for g in _split(groups, "rate")},
        "base_stride": base,
        "strides": list(tracked.values),
        "skipped": tracked.skipped,
        **settings,
        "rows": rows,
    }
    write_json(out / "paired.json", {**data, "rows": [r.as_dict() for r in rows]})
    runs = [
        (tracked.specs[r], sel)
        for k, sels in tracked.selections.items()
        for r in tracked.values[k]
        for sel in sels
    ]
    write_config(out, {**ctx.base_config("paired", runs), "strides": list(tracked.values), **settings})
    notes = list(tracked.skipped.values())
    return ExperimentResult(
        "paired", "Paired differences with intervals", out, tables, [], notes, data, summary=printed or ""
    )


def _split(groups: Mapping[str, list[str]], kind: str) -> list[str]:
    """The group labels of one split of ``groups``: ``"rate"`` (frame-rate groups) or ``"source"``."""
    rates = [g for g in groups if _is_rate_group(g)]
    return rates if kind == "rate" else [g for g in groups if g != ALL and g not in rates]
