"""Paired comparison of two trackers over the same sequences, by group, with bootstrap intervals.

A mean over sequences moves by points when one sequence swings, so a difference between
two trackers is reported with its uncertainty: the per-sequence differences d_s = m_s(tracker) -
m_s(baseline) (same sequences, same frames) are resampled over sequences (scipy's bootstrap, percentile
interval; pairing removes the between-sequence variance that both trackers share), and with how many
sequences of the same spread an interval of that level would be +-D wide (:func:`sequences_to_resolve`: what
a difference of D needs before a benchmark can tell it from 0). Groups are the
attribute values of a CSV with a ``name`` column (the generated benchmark's ``attributes.csv``: ``fps``,
``camera_motion``, ...) and/or the benchmark's own tags (OTB's ``OCC``, GOT-10k's ``motion_class=...``).
"""

from __future__ import annotations

import csv
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

__all__ = [
    "METRICS",
    "PairedDifference",
    "GroupDifference",
    "bootstrap_interval",
    "paired_difference",
    "group_difference",
    "differences_by_group",
    "sequences_to_resolve",
    "load_per_sequence",
    "load_groups",
    "compare",
    "format_table",
    "format_resolution",
]

#: Metrics compared (columns of the runner's ``per_sequence.csv``).
METRICS = ("precision", "success_rate")
#: Their names in the tables.
METRIC_LABELS = {"precision": "Pr", "success_rate": "SR", "auc": "AUC", "vne": "VNE"}


@dataclass(frozen=True)
class PairedDifference:
    """Mean of tracker - baseline over ``n`` sequences, with a ``confidence`` bootstrap interval;
    ``lower`` / ``higher``: how many of the sequences the tracker is below / above the baseline on;
    ``sd``: the standard deviation of the per-sequence differences (ddof 1; 0 for one sequence)."""

    n: int
    baseline: float
    tracker: float
    mean: float
    low: float
    high: float
    confidence: float
    lower: int = 0
    higher: int = 0
    sd: float = 0.0

    @property
    def standard_error(self) -> float:
        """Standard error of the mean difference, sd / sqrt(n)."""
        return self.sd / float(np.sqrt(self.n))

    def sequences_to_resolve(self, delta: float) -> int:
        """Sequences of this spread for the interval at this confidence to be +-``delta`` wide
        (:func:`sequences_to_resolve`; ``delta`` in the metric's units, 0.005 for half a point)."""
        return sequences_to_resolve(self.sd, delta, self.confidence)

    def below(self, tolerance_points: float) -> bool:
        """The mean difference falls below the baseline by more than ``tolerance_points`` (x 100)."""
        return round(100 * self.mean, 9) < -tolerance_points


def bootstrap_interval(
    data: tuple[np.ndarray, ...],
    statistic: Callable[..., Any],
    confidence: float = 0.9,
    resamples: int = 9999,
    seed: int = 0,
    paired: bool = False,
) -> tuple[float, float]:
    """Percentile bootstrap interval of ``statistic`` over the samples in ``data`` (scipy's bootstrap,
    seeded: the same data and seed give the same interval). ``statistic(*samples, axis=-1)`` must be
    vectorised over leading batch axes; ``paired`` resamples the samples' elements together, otherwise
    each sample is resampled on its own (independent groups)."""
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"confidence must be in (0, 1), got {confidence}")
    from scipy.stats import bootstrap

    res = bootstrap(
        data,
        statistic,
        confidence_level=confidence,
        n_resamples=resamples,
        method="percentile",
        paired=paired,
        random_state=np.random.default_rng(seed),
    )
    return float(res.confidence_interval.low), float(res.confidence_interval.high)


def _finite_values(values: Sequence[float]) -> np.ndarray:
    v = np.asarray(values, dtype=np.float64)
    if not np.isfinite(v).all():
        raise ValueError("per-sequence values must be finite (drop sequences without a metric first)")
    return v


def paired_difference(
    tracker: Sequence[float],
    baseline: Sequence[float],
    confidence: float = 0.9,
    resamples: int = 9999,
    seed: int = 0,
) -> PairedDifference:
    """Mean per-sequence difference with a percentile bootstrap interval over sequences.

    With one sequence, or every difference equal, the interval is the point (nothing to resample)."""
    a = np.asarray(tracker, dtype=np.float64)
    b = np.asarray(baseline, dtype=np.float64)
    if a.shape != b.shape or a.ndim != 1:
        raise ValueError(f"need two equal-length 1-D sequences of values, got {a.shape} and {b.shape}")
    if a.size == 0:
        raise ValueError("no sequences to compare")
    a, b = _finite_values(a), _finite_values(b)
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"confidence must be in (0, 1), got {confidence}")
    d = a - b
    mean = float(d.mean())
    if d.size < 2 or np.ptp(d) == 0.0:
        low = high = mean
    else:
        low, high = bootstrap_interval((d,), np.mean, confidence, resamples, seed)
    lower, higher = int((d < 0).sum()), int((d > 0).sum())
    means = float(b.mean()), float(a.mean())
    sd = float(d.std(ddof=1)) if d.size > 1 else 0.0
    return PairedDifference(d.size, *means, mean, low, high, confidence, lower, higher, sd)


@dataclass(frozen=True)
class GroupDifference:
    """Mean of group ``a`` - mean of group ``b`` (different sequences, so nothing to pair), with a
    ``confidence`` bootstrap interval that resamples each group on its own."""

    n_a: int
    n_b: int
    mean_a: float
    mean_b: float
    mean: float
    low: float
    high: float
    confidence: float

    @property
    def n(self) -> int:
        """Sequences in both groups."""
        return self.n_a + self.n_b


def _mean_difference(u: np.ndarray, v: np.ndarray, axis: int = -1) -> np.ndarray:
    return u.mean(axis=axis) - v.mean(axis=axis)


def group_difference(
    a: Sequence[float], b: Sequence[float], confidence: float = 0.9, resamples: int = 9999, seed: int = 0
) -> GroupDifference:
    """Difference of the means of two independent groups of per-sequence values (e.g. HTNN's gain on
    the 25-30 fps sequences against its gain on the 10 fps ones), with a two-sample percentile bootstrap
    interval. A group of one value has no spread to resample (it enters as a fixed mean); two groups
    without spread give the point."""
    x, y = _finite_values(a), _finite_values(b)
    if x.ndim != 1 or y.ndim != 1 or not x.size or not y.size:
        raise ValueError(f"need two non-empty 1-D groups of values, got {x.shape} and {y.shape}")
    mean = float(x.mean() - y.mean())
    if (x.size < 2 or np.ptp(x) == 0.0) and (y.size < 2 or np.ptp(y) == 0.0):
        low = high = mean
    else:
        samples = tuple(np.repeat(v, 2) if v.size < 2 else v for v in (x, y))  # scipy wants 2 a sample
        low, high = bootstrap_interval(samples, _mean_difference, confidence, resamples, seed)
    return GroupDifference(x.size, y.size, float(x.mean()), float(y.mean()), mean, low, high, confidence)


def sequences_to_resolve(sd: float, delta: float, confidence: float = 0.9) -> int:
    """The fewest sequences n at which the normal-theory interval of a mean difference, mean +- z sd /
    sqrt(n) with z the two-sided ``confidence`` quantile, is at most +-``delta`` wide: ceil((z sd /
    delta)^2), at least 1. A difference of ``delta`` is told from 0 at that level from about that many
    sequences of per-sequence spread ``sd`` on (half the time: the mean itself scatters by sd / sqrt(n))."""
    if not (np.isfinite(sd) and sd >= 0.0):
        raise ValueError(f"sd must be finite and >= 0, got {sd}")
    if not (np.isfinite(delta) and delta > 0.0):
        raise ValueError(f"delta must be > 0, got {delta}")
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"confidence must be in (0, 1), got {confidence}")
    from scipy.stats import norm

    z = float(norm.ppf(0.5 + confidence / 2.0))
    ratio = z * sd / delta
    if not ratio < 1e150:  # its square would overflow a float
        raise ValueError(f"delta {delta} is too small for sd {sd}: no finite number of sequences")
    # round away float noise before the ceiling (an exact square must not round up)
    return max(1, int(np.ceil(round(ratio**2, 9))))


def load_per_sequence(
    paths: Iterable[str | Path], average: bool = False, metrics: Sequence[str] = METRICS
) -> dict[str, dict[str, dict[str, float]]]:
    """``{tracker: {sequence: {metric: value}}}`` of ``metrics`` (columns) from runner output folders or
    ``per_sequence.csv`` files. A (tracker, sequence) pair found in several files keeps the first file's
    value, or with ``average`` the mean over the files (e.g. the phases ``--stride-offset 0..K-1`` of one
    subsampling: one less noisy value per sequence, still one sample per sequence for the interval)."""
    values: dict[str, dict[str, list[dict[str, float]]]] = {}
    for p in paths:
        p = Path(p)
        f = p / "per_sequence.csv" if p.is_dir() else p
        if not f.is_file():
            raise FileNotFoundError(f"no per_sequence.csv at {f} (want an `htnn eval --out` folder)")
        with open(f, newline="") as fh:
            reader = csv.DictReader(fh)
            missing = {"tracker", "sequence", *metrics} - set(reader.fieldnames or ())
            if missing:
                raise ValueError(f"{f}: missing column(s) {', '.join(sorted(missing))}")
            for row in reader:
                runs = values.setdefault(row["tracker"], {}).setdefault(row["sequence"], [])
                if average or not runs:
                    runs.append({m: _number(row[m]) for m in metrics})
    return {
        t: {q: {m: float(np.mean([r[m] for r in runs])) for m in metrics} for q, runs in seqs.items()}
        for t, seqs in values.items()
    }


def _number(text: str) -> float:
    return float(text) if text not in ("", "nan", "None") else float("nan")


def load_groups(
    attributes_csv: str | Path | None = None,
    columns: Sequence[str] | None = None,
    tags: Mapping[str, Iterable[str]] | None = None,
) -> dict[str, set[str]]:
    """Group name -> sequence names: ``COLUMN=VALUE`` for each value of each chosen column of an
    attributes CSV (``name`` column required; all columns but ``name``/``n_frames`` when ``columns`` is
    None), plus one group per benchmark tag in ``tags`` (sequence -> its tags)."""
    groups: dict[str, set[str]] = {}
    if attributes_csv is not None:
        with open(attributes_csv, newline="") as fh:
            reader = csv.DictReader(fh)
            fields = reader.fieldnames or []
            if "name" not in fields:
                raise ValueError(f"{attributes_csv}: needs a 'name' column, has {', '.join(fields)}")
            chosen = list(columns) if columns else [c for c in fields if c not in ("name", "n_frames")]
            unknown = [c for c in chosen if c not in fields]
            if unknown:
                have = ", ".join(fields)
                raise ValueError(f"{attributes_csv}: no column(s) {', '.join(unknown)}; has {have}")
            for row in reader:
                for c in chosen:
                    groups.setdefault(f"{c}={row[c]}", set()).add(row["name"])
    for seq, seq_tags in (tags or {}).items():
        for t in seq_tags:
            groups.setdefault(t, set()).add(seq)
    return groups


def compare(
    results: Mapping[str, Mapping[str, Mapping[str, float]]],
    tracker: str,
    baseline: str,
    groups: Mapping[str, set[str]] | None = None,
    confidence: float = 0.9,
    resamples: int = 9999,
    seed: int = 0,
    metrics: Sequence[str] = METRICS,
) -> list[dict[str, object]]:
    """One row per group (``all`` first, the others in natural order): n and, per metric, the
    :class:`PairedDifference` over the sequences both trackers have a finite value for."""
    common = _common_sequences(results, tracker, baseline)
    ordered = sorted((groups or {}).items(), key=lambda kv: _natural(kv[0]))
    groups_in_order = {"all": set(common), **dict(ordered)}
    return differences_by_group(
        results, tracker, baseline, groups_in_order, confidence, resamples, seed, metrics
    )


def differences_by_group(
    results: Mapping[str, Mapping[str, Mapping[str, float]]],
    tracker: str,
    baseline: str,
    groups: Mapping[str, Iterable[str]],
    confidence: float = 0.9,
    resamples: int = 9999,
    seed: int = 0,
    metrics: Sequence[str] = METRICS,
) -> list[dict[str, object]]:
    """The rows of :func:`compare` for ``groups`` exactly as given (their order kept, no ``all`` row
    added): one per group holding a sequence both trackers ran, with each metric's difference over the
    sequences where both values are finite (a metric with none is left out of the row)."""
    common = set(_common_sequences(results, tracker, baseline))
    rows = []
    for gname, members in groups.items():
        seqs = [s for s in dict.fromkeys(members) if s in common]
        if not seqs:
            continue
        row: dict[str, object] = {"group": gname}
        for m in metrics:
            pairs = [(results[tracker][s][m], results[baseline][s][m]) for s in seqs]
            pairs = [(a, b) for a, b in pairs if np.isfinite(a) and np.isfinite(b)]
            if pairs:
                a, b = zip(*pairs, strict=True)
                row[m] = paired_difference(a, b, confidence, resamples, seed)
        rows.append(row)
    return rows


def _common_sequences(
    results: Mapping[str, Mapping[str, Mapping[str, float]]], tracker: str, baseline: str
) -> list[str]:
    for name in (tracker, baseline):
        if name not in results:
            raise KeyError(f"no results of tracker {name!r}; found {', '.join(sorted(results))}")
    common = sorted(set(results[tracker]) & set(results[baseline]))
    if not common:
        raise ValueError(f"{tracker} and {baseline} share no sequence")
    return common


def _natural(group: str) -> tuple:
    """``fps=10`` before ``fps=120``: numeric values compare as numbers."""
    key, _, value = group.partition("=")
    try:
        return (key, 0, float(value), "")
    except ValueError:
        return (key, 1, 0.0, value)


def format_table(
    rows: list[dict[str, object]],
    tracker: str,
    baseline: str,
    decimals: int = 1,
    tolerance: float | None = None,
) -> str:
    """Markdown: per group, n, both means and the difference with its interval, in points (x 100), and on
    how many sequences the tracker's Pr is lower / higher. With ``tolerance`` (points), a difference below
    -tolerance is set in bold and a last line names the groups where that happens (the form of a
    criterion such as "at least the baseline's Pr and SR within half a point": ``tolerance=0.5``)."""
    conf = next((r[m].confidence for r in rows for m in METRICS if m in r), 0.9)  # type: ignore[union-attr]
    head = (
        f"| group | n | {baseline} Pr / SR | {tracker} Pr / SR | Pr difference [{conf:.0%} CI] | "
        f"SR difference [{conf:.0%} CI] | Pr lower / higher |"
    )
    lines = [head, "|---|---|---|---|---|---|---|"]
    failing = []
    for r in rows:
        pr, sr = r.get("precision"), r.get("success_rate")
        if not isinstance(pr, PairedDifference) or not isinstance(sr, PairedDifference):
            continue
        cells = []
        for label, d in zip((METRIC_LABELS[m] for m in METRICS), (pr, sr), strict=True):
            text = _fmt(d, decimals)
            if tolerance is not None and d.below(tolerance):
                text = f"**{text}**"
                failing.append(f"{r['group']} ({label} {100 * d.mean:+.{max(decimals, 2)}f})")
            cells.append(text)
        f = f".{decimals}f"
        lines.append(
            f"| {r['group']} | {pr.n} | {100 * pr.baseline:{f}} / {100 * sr.baseline:{f}} | "
            f"{100 * pr.tracker:{f}} / {100 * sr.tracker:{f}} | {cells[0]} | {cells[1]} | "
            f"{pr.lower} / {pr.higher} |"
        )
    if tolerance is not None:
        lines.append("")
        listed = ", ".join(failing) if failing else "none"
        lines.append(f"below {baseline} by more than {tolerance:g} points: {listed}")
    return "\n".join(lines)


def format_resolution(rows: list[dict[str, object]], delta_points: float, decimals: int = 1) -> str:
    """Markdown: per group and metric, the spread of the per-sequence differences, the mean's standard
    error and the sequences an interval of the table's level needs to be +-``delta_points`` wide (the
    observed mean difference as well, where it is not 0), all in points."""
    f = f".{decimals}f"
    lines = [
        f"| group | metric | n | SD of the differences | SE of the mean | sequences for +-{delta_points:g} | "
        "sequences for +-|mean difference| |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        for m in METRICS:
            d, label = r.get(m), METRIC_LABELS[m]
            if not isinstance(d, PairedDifference):
                continue
            at_mean = str(d.sequences_to_resolve(abs(d.mean))) if abs(d.mean) > 1e-12 else "-"
            lines.append(
                f"| {r['group']} | {label} | {d.n} | {100 * d.sd:{f}} | {100 * d.standard_error:{f}} | "
                f"{d.sequences_to_resolve(delta_points / 100.0)} | {at_mean} |"
            )
    return "\n".join(lines)


def _fmt(d: PairedDifference, decimals: int = 1) -> str:
    f = f"+.{decimals}f"
    return f"{100 * d.mean:{f}} [{100 * d.low:{f}}, {100 * d.high:{f}}]"
