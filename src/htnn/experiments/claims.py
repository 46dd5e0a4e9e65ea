"""The paper's Results claims, each with the measured number, its interval and one verdict.

Every claim is a direction on a paired difference over sequences (tracker - baseline; the verdict rule is
:mod:`htnn.experiments.verdicts`), measured from the experiments' per-sequence results:

* method ordering: the paired experiment's stride-1 values (:mod:`htnn.experiments.paired`) on the
  native-rate (25-30 fps) sequences, as the paper excepts its one 10 fps benchmark (GOT-10k) from the
  claim (all sequences where none states a lower rate);
* baselines below ANN^SiamFC, VNE: the same values, all sequences;
* ablation: the same values for the four ablation steps; the size of each step is given beside its
  verdict as a change relative to CANN^DH's mean (the paper reports relative changes);
* drift: per sequence, the fraction of the 20 thresholds at which it counts as an instantaneous /
  accumulative failure (their sums are the paper's table entries), paired over sequences; the number is
  the difference in the threshold-averaged failure count over all sequences;
* lambda: on the sensitivity sweep's sequences, the arg-max of the Pr curve (its interval from resampling
  sequences) and the paired differences between the peak (the paper's lambda = 0.92) and each end;
* temporal continuity: per native-rate sequence, HTNN's Pr gain over ANN^SiamFC at stride 1 minus the
  gain at stride K (every phase pooled), paired; and the gain on the 25-30 fps sequences minus the gain on
  the 10 fps sequences (independent groups);
* never worse (the project's claim, not the paper's): adaptive fusion (and the NanoTrack family against
  ANN^NanoTrack) at every stride, the interval's lower end against -1 point.

A claim whose trackers or experiment did not run is listed with the verdict *not run* and the reason.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from htnn.evaluation.compare import (
    PairedDifference,
    bootstrap_interval,
    differences_by_group,
    group_difference,
    paired_difference,
)
from htnn.experiments.common import LABELS, ExperimentResult
from htnn.experiments.paired import ALL, DIFFERENCE_METRICS, NATIVE_RATE, DifferenceMetric, phases_wording
from htnn.experiments.tables import Table, write_json
from htnn.experiments.verdicts import AGREES, DISAGREES, NOT_RUN, unresolved, verdict
from htnn.files import atomic_write_text

__all__ = [
    "Claim",
    "Bootstrap",
    "PAPER_OTB100",
    "build_claims",
    "claims_table",
    "narrow_claims",
    "write_claims",
    "verdict_counts",
]

#: The paper's OTB100 row of the overall table: Pr, SR (%), VNE (px).
PAPER_OTB100 = {
    "htnn": (80.9, 75.3, 2.23),
    "cann_dh": (48.9, 44.6, 4.37),
    "flynet": (19.0, 11.1, 4.53),
    "hstnn": (76.4, 71.1, 3.23),
    "siamfc": (79.0, 73.8, 2.38),
    "cann_m": (18.6, 13.0, 5.33),
}
#: The paper's Overall ablation row: Pr / SR change relative to Direct Hybrid (%).
PAPER_ABLATION = {"htnn_rep_only": (39.4, 32.2), "htnn_est_only": (74.6, 56.3), "htnn": (77.3, 56.4)}
#: The paper's drift table, "All" row: instantaneous, accumulative, total failures.
PAPER_DRIFT = {
    "siamfc": (94.95, 414.05, 509.0),
    "htnn": (60.70, 428.30, 489.0),
    "cann_dh": (4.55, 713.45, 718.0),
}
#: The paper's lambda and the side of the grid it calls ANN-dominant.
PAPER_LAMBDA = 0.92
ANN_SIDE = 0.5

_M = {m.key: m for m in DIFFERENCE_METRICS}
_PR, _SR, _VNE = _M["precision"], _M["success_rate"], _M["vne"]

#: Section -> the paper's words the section's claims test.
SECTIONS = {
    "Method ordering": "HTNN achieves the best Pr and SR on eight out of nine datasets, with GOT-10k "
    "[10 fps] being the only exception",
    "Baselines below ANN^SiamFC": "CANN^DH, FlyNet, and HSTNN perform worse than ANN^SiamFC in most cases",
    "Stability (VNE)": "HTNN obtains the best VNE on most datasets",
    "Ablation": "each fusion improves on Direct Hybrid (Overall +39.4 % / +32.2 % Pr / SR with "
    "representation-fusion, +74.6 % / +56.3 % with estimation-fusion, the larger); the full HTNN "
    "(+77.3 % / +56.4 %) exceeds all ablated variants",
    "Drift": "Inst. drift ANN^SiamFC > HTNN > CANN^DH, Acc. drift ANN^SiamFC < HTNN < CANN^DH, Total drift "
    "ANN^SiamFC > HTNN < CANN^DH",
    "Sensitivity": "the lambda Precision curve is unimodal, its peak near the ANN-dominant side rather than "
    "at either endpoint",
    "Temporal continuity": "the gap between HTNN and ANN^SiamFC narrows as the effective frame rate "
    "decreases (towards GOT-10k's 10 fps)",
    "Never worse (project claim, not the paper's)": "adaptive fusion is never worse than its ANN branch "
    "by more than 1 point, at every stride",
}


@dataclass(frozen=True)
class Bootstrap:
    """Interval settings shared by every claim: level, resamples, seed."""

    confidence: float = 0.9
    resamples: int = 9999
    seed: int = 0


@dataclass(frozen=True)
class Claim:
    """One claim: what it states, the measure, the direction (+1: the measure is claimed above
    ``margin``, -1: below), and once measured the estimate, its interval and n, all in the measure's
    display units, with the verdict."""

    section: str
    statement: str
    short: str
    measure: str
    direction: int
    margin: float = 0.0
    estimate: float | None = None
    low: float | None = None
    high: float | None = None
    n: int | None = None
    verdict: str = NOT_RUN
    paper: str = ""
    note: str = ""
    decimals: int = 1
    signed: bool = True

    @property
    def measured(self) -> str:
        """``estimate [low, high]`` in the measure's units, ``-`` when not measured."""
        if self.estimate is None or self.low is None or self.high is None:
            return "-"
        f = f"{'+' if self.signed else ''}.{self.decimals}f"
        return f"{self.estimate:{f}} [{self.low:{f}}, {self.high:{f}}]"

    def measured_as(self, estimate: float, low: float, high: float, n: int, note: str = "") -> Claim:
        """This claim with its measured number, interval (display units) and verdict."""
        v = verdict(low, high, self.direction, n, self.margin)
        notes = "; ".join(t for t in (self.note, note) if t)
        return dataclasses.replace(self, estimate=estimate, low=low, high=high, n=n, verdict=v, note=notes)

    def not_run(self, why: str) -> Claim:
        return dataclasses.replace(self, verdict=NOT_RUN, note=why)


def _label(role: str) -> str:
    return LABELS.get(role, role)


#: Short names for the printed claims (the labels of the ablation and NanoTrack trackers are long).
SHORT_NAMES = {
    "htnn_rep_only": "Rep-fusion",
    "htnn_est_only": "Est-fusion",
    "htnn_adaptive": "HTNN-adapt",
    "nanotrack": "ANN^Nano",
    "htnn_nano": "HTNN^Nano",
    "htnn_adaptive_nano": "HTNN-adapt^Nano",
}


def _short(role: str) -> str:
    return SHORT_NAMES.get(role, _label(role))


def _measure(metric: DifferenceMetric) -> str:
    return f"{metric.heading} difference"


# ------------------------------------------------------------------------------------ data access


class _Paired:
    """The paired experiment's per-sequence values, or why they are missing."""

    def __init__(self, result: ExperimentResult | None, boot: Bootstrap) -> None:
        self.data = result.data if result is not None else None
        self.boot = boot

    def missing(self, roles: tuple[str, ...], stride: int | None = None) -> str | None:
        """Why ``roles`` have no values at ``stride`` (None when they have)."""
        if self.data is None:
            return "the paired experiment did not run (--skip paired)"
        stride = self.base if stride is None else stride
        if stride not in self.data["values"]:
            return f"stride {stride} not run (--strides)"
        for r in roles:
            if r not in self.data["values"][stride]:
                why = self.data["skipped"].get(r)
                return why or f"{_label(r)} not run" + (f" at stride {stride}" if stride != self.base else "")
        return None

    @property
    def base(self) -> int:
        return int(self.data["base_stride"]) if self.data else 1

    @property
    def phases(self) -> str:
        """How the strides above the base subsampled each sequence."""
        return phases_wording(bool(self.data.get("all_phases", True)) if self.data else True)

    def keys(self, stride: int, group: str) -> list[str]:
        return list(self.data["groups"][stride].get(group, [])) if self.data else []

    def difference(
        self, tracker: str, baseline: str, metric: str, stride: int | None = None, group: str = ALL
    ) -> PairedDifference | str:
        """``tracker - baseline`` on ``metric`` over ``group`` at ``stride``, or why there is none."""
        stride = self.base if stride is None else stride
        why = self.missing((tracker, baseline), stride)
        if why:
            return why
        values = self.data["values"][stride]  # type: ignore[index]
        b = self.boot
        rows = differences_by_group(
            values,
            tracker,
            baseline,
            {group: self.keys(stride, group)},
            b.confidence,
            b.resamples,
            b.seed,
            (metric,),
        )
        if not rows or metric not in rows[0]:
            return f"no sequence with a finite {metric} for both {_label(tracker)} and {_label(baseline)}"
        return rows[0][metric]  # type: ignore[return-value]

    def gains(self, stride: int, keys: list[str]) -> dict[str, float]:
        """HTNN's Pr gain over ANN^SiamFC per sequence key at ``stride`` (finite values only)."""
        v = self.data["values"][stride]  # type: ignore[index]
        out = {}
        for k in keys:
            if k in v["htnn"] and k in v["siamfc"]:
                g = v["htnn"][k]["precision"] - v["siamfc"][k]["precision"]
                if np.isfinite(g):
                    out[k] = float(g)
        return out


def _paired_claim(claim: Claim, found: PairedDifference | str, scale: float, note: str = "") -> Claim:
    if isinstance(found, str):
        return claim.not_run(found)
    return claim.measured_as(found.mean * scale, found.low * scale, found.high * scale, found.n, note)


# ------------------------------------------------------------------------------------ claims


def _versus_claims(
    paired: _Paired,
    section: str,
    pairs: tuple[tuple[str, str], ...],
    metrics: tuple[DifferenceMetric, ...],
    direction: int,
    group: str = ALL,
) -> list[Claim]:
    """``tracker``'s metric claimed higher (``direction`` +1) or lower (-1) than ``baseline``'s on the
    sequences of ``group``, for each pair and metric, with the paper's OTB100 difference beside it."""
    column = {"precision": 0, "success_rate": 1, "vne": 2}
    sign, word = (">", "higher") if direction > 0 else ("<", "lower")
    out = []
    for tracker, baseline in pairs:
        for metric in metrics:
            paper = PAPER_OTB100[tracker][column[metric.key]] - PAPER_OTB100[baseline][column[metric.key]]
            claim = Claim(
                section,
                f"{_label(tracker)}'s {metric.label} is {word} than {_label(baseline)}'s",
                f"{_short(tracker)} {sign} {_short(baseline)}, {metric.label}",
                _measure(metric),
                direction,
                paper=f"{paper:+.{metric.decimals}f} (OTB100)",
                decimals=metric.decimals,
            )
            found = paired.difference(tracker, baseline, metric.key, group=group)
            note = "" if group == ALL else f"{group} sequences"
            out.append(_paired_claim(claim, found, metric.scale, note))
    return out


#: The methods HTNN is claimed to beat, in the paper's column order.
OTHER_METHODS = ("cann_dh", "flynet", "hstnn", "siamfc", "cann_m")


def _ordering_claims(paired: _Paired) -> list[Claim]:
    """On the native-rate sequences where a low-rate group exists: the paper makes this claim for its
    regular-rate benchmarks and excepts the 10 fps one (GOT-10k)."""
    pairs = tuple(("htnn", other) for other in OTHER_METHODS)
    group = NATIVE_RATE if (paired.data or {}).get("rate_groups") else ALL
    return _versus_claims(paired, "Method ordering", pairs, (_PR, _SR), +1, group)


def _baseline_claims(paired: _Paired) -> list[Claim]:
    pairs = tuple((other, "siamfc") for other in ("cann_dh", "flynet", "hstnn"))
    return _versus_claims(paired, "Baselines below ANN^SiamFC", pairs, (_PR, _SR), -1)


def _vne_claims(paired: _Paired) -> list[Claim]:
    pairs = tuple(("htnn", other) for other in OTHER_METHODS)
    return _versus_claims(paired, "Stability (VNE)", pairs, (_VNE,), -1)


def _relative_note(found: PairedDifference | str, paper: float | None) -> str:
    """The difference relative to the baseline's mean (%), with the paper's relative size against it."""
    if isinstance(found, str) or not found.baseline > 0:
        return ""
    rel = [100 * v / found.baseline for v in (found.mean, found.low, found.high)]
    text = f"relative to CANN^DH's mean {rel[0]:+.1f} % [{rel[1]:+.1f}, {rel[2]:+.1f}]"
    if paper is not None:
        where = "inside" if rel[1] <= paper <= rel[2] else "above" if paper > rel[2] else "below"
        text += f"; the paper's {paper:+.1f} % is {where} that interval"
    return text


def _ablation_claims(paired: _Paired) -> list[Claim]:
    steps = (
        ("htnn_rep_only", "cann_dh", "representation-fusion improves on CANN^DH"),
        ("htnn_est_only", "cann_dh", "estimation-fusion improves on CANN^DH"),
        ("htnn_est_only", "htnn_rep_only", "estimation-fusion improves more than representation-fusion"),
        ("htnn", "htnn_rep_only", "the full HTNN exceeds representation-fusion alone"),
        ("htnn", "htnn_est_only", "the full HTNN exceeds estimation-fusion alone"),
    )
    out = []
    for tracker, baseline, statement in steps:
        for col, metric in ((0, _PR), (1, _SR)):
            size = PAPER_ABLATION.get(tracker) if baseline == "cann_dh" else None
            claim = Claim(
                "Ablation",
                f"{statement} ({metric.label})",
                f"{_short(tracker)} > {_short(baseline)}, {metric.label}",
                _measure(metric),
                +1,
                paper=f"{size[col]:+.1f} % of CANN^DH" if size else "",
                decimals=metric.decimals,
            )
            found = paired.difference(tracker, baseline, metric.key)
            note = _relative_note(found, size[col] if size else None) if baseline == "cann_dh" else ""
            out.append(_paired_claim(claim, found, metric.scale, note))
    return out


def _drift_claims(drift: ExperimentResult | None, boot: Bootstrap) -> list[Claim]:
    kinds = (("instantaneous", "Inst.", 0), ("accumulative", "Acc.", 1), ("total", "Total", 2))
    # (kind, other, direction of HTNN - other): the paper's orderings
    claimed = (
        ("instantaneous", "siamfc", -1),
        ("instantaneous", "cann_dh", +1),
        ("accumulative", "siamfc", +1),
        ("accumulative", "cann_dh", -1),
        ("total", "siamfc", -1),
        ("total", "cann_dh", -1),
    )
    names = {k: (short, col) for k, short, col in kinds}
    out = []
    for kind, other, direction in claimed:
        short, col = names[kind]
        relation = "fewer" if direction < 0 else "more"
        paper = PAPER_DRIFT["htnn"][col] - PAPER_DRIFT[other][col]
        claim = Claim(
            "Drift",
            f"HTNN has {relation} {kind}-drift failures than {_label(other)}",
            f"HTNN {'<' if direction < 0 else '>'} {_short(other)}, {short} drift",
            f"{short} drift failures difference (count over all sequences, lower is better)",
            direction,
            paper=f"{paper:+.2f} (all benchmarks)",
            decimals=2,
        )
        if drift is None:
            out.append(claim.not_run("the drift experiment did not run (--skip drift)"))
            continue
        failures = drift.data["failures"]
        keys = list(failures["htnn"])
        rows = differences_by_group(
            failures, "htnn", other, {ALL: keys}, boot.confidence, boot.resamples, boot.seed, (kind,)
        )
        found = rows[0][kind]
        n = found.n  # type: ignore[union-attr]
        out.append(_paired_claim(claim, found, float(n)))  # type: ignore[arg-type]
    return out


def _lambda_claims(sens: ExperimentResult | None, boot: Bootstrap) -> list[Claim]:
    argmax = Claim(
        "Sensitivity",
        f"the lambda curve peaks inside the grid on the ANN-dominant side (lambda > {ANN_SIDE:g})",
        "lambda peak interior, lambda > 0.5",
        "arg-max lambda of the mean Pr@20px curve",
        +1,
        margin=ANN_SIDE,
        paper=f"{PAPER_LAMBDA:g}",
        decimals=2,
        signed=False,
    )
    vs_ann = Claim(
        "Sensitivity",
        "a nonzero CANN share beats pure ANN decoding: Pr@20px at the peak above Pr@20px at lambda = 1",
        "Pr(lambda peak) > Pr(lambda = 1)",
        "Pr@20px (pts) at the peak - at the ANN end",
        +1,
    )
    vs_cann = Claim(
        "Sensitivity",
        "the peak beats pure CANN decoding: Pr@20px at the peak above Pr@20px at lambda = 0",
        "Pr(lambda peak) > Pr(lambda = 0)",
        "Pr@20px (pts) at the peak - at the CANN end",
        +1,
    )
    claims = (argmax, vs_ann, vs_cann)
    if sens is None:
        return [c.not_run("the sensitivity experiment did not run (--skip sensitivity)") for c in claims]
    curve = sens.data["curves"].get("lambda")
    if curve is None:
        return [c.not_run("lambda was not swept (--params)") for c in claims]
    xs = np.asarray(curve["values"], dtype=float)
    order = np.argsort(xs)
    xs = xs[order]
    per_point = [curve["per_sequence"][i] for i in order]
    keys = [k for k in per_point[0] if all(np.isfinite(p.get(k, np.nan)) for p in per_point)]
    y = np.array([[p[k] for p in per_point] for k in keys], dtype=float)  # sequences x grid
    where = f"{len(keys)} sweep sequences at stride {sens.data.get('stride', 1)}, grid {xs.tolist()}"
    unimodal = (sens.data.get("lambda_verdict") or {}).get("verdict", "")
    if len(xs) < 3 or len(keys) == 0:
        return [c.not_run(f"a lambda grid of >= 3 values with results is needed ({where})") for c in claims]
    interior = [i for i in range(1, len(xs) - 1) if xs[i] > ANN_SIDE]
    if not interior:
        return [c.not_run(f"no interior grid value above {ANN_SIDE:g} ({where})") for c in claims]
    peak = min(interior, key=lambda i: abs(xs[i] - PAPER_LAMBDA))
    low, high = _argmax_interval(xs, y, boot)
    mean_peak = float(xs[_last_argmax(y.mean(axis=0))])
    v = _argmax_verdict(low, high, xs, len(keys))
    out = [
        dataclasses.replace(
            argmax,
            estimate=mean_peak,
            low=low,
            high=high,
            n=len(keys),
            verdict=v,
            note=f"{where}; interval: resampled sequences' arg-max; on the means: {unimodal}",
        )
    ]
    for claim, end in ((vs_ann, len(xs) - 1), (vs_cann, 0)):
        d = paired_difference(y[:, peak], y[:, end], boot.confidence, boot.resamples, boot.seed)
        note = (
            f"peak lambda = {xs[peak]:g} (grid value nearest the paper's {PAPER_LAMBDA:g}), end {xs[end]:g}"
        )
        out.append(_paired_claim(claim, d, 100.0, f"{note}; {where}"))
    return out


def _last_argmax(curve: np.ndarray) -> np.ndarray:
    """Index of the largest grid value where ``curve`` (..., grid) is highest: a plateau reaching the grid's
    top end peaks at the end, not inside (as the sensitivity experiment's unimodality verdict reads it)."""
    return curve.shape[-1] - 1 - np.argmax(curve[..., ::-1], axis=-1)


def _argmax_interval(xs: np.ndarray, y: np.ndarray, boot: Bootstrap) -> tuple[float, float]:
    """Percentile interval of the grid value maximising the mean curve, resampling the rows (sequences)
    of ``y``."""
    if len(y) < 2:
        best = float(xs[_last_argmax(y.mean(axis=0))])
        return best, best

    def peak(index: np.ndarray, axis: int = -1) -> np.ndarray:
        rows = y[np.asarray(index, dtype=int)]  # (..., sequences, grid)
        return xs[_last_argmax(rows.mean(axis=-2))]

    return bootstrap_interval((np.arange(len(y)),), peak, boot.confidence, boot.resamples, boot.seed)


def _argmax_verdict(low: float, high: float, xs: np.ndarray, n: int) -> str:
    """*agrees* when the whole arg-max interval is interior and above :data:`ANN_SIDE`, *disagrees* when
    it lies wholly at or below it or wholly at the grid's top end, else unresolved."""
    if n >= 2 and low > max(ANN_SIDE, xs[0]) and high < xs[-1]:
        return AGREES
    if n >= 2 and (high <= ANN_SIDE or low >= xs[-1]):
        return DISAGREES
    return unresolved(n)


def _continuity_claims(paired: _Paired, strides: tuple[int, ...]) -> list[Claim]:
    out = []
    base = paired.base
    for k in [s for s in strides if s != base]:
        claim = Claim(
            "Temporal continuity",
            f"HTNN's Pr@20px gain over ANN^SiamFC is larger at the native rate than at 1/{k} of it "
            f"(stride {k}, {paired.phases})",
            f"HTNN gain narrows, stride 1 -> {k}",
            f"gain at stride 1 - gain at stride {k}, Pr@20px (pts)",
            +1,
        )
        why = paired.missing(("htnn", "siamfc"), k) or paired.missing(("htnn", "siamfc"))
        if why:
            out.append(claim.not_run(why))
            continue
        native = paired.keys(k, NATIVE_RATE)
        g1, gk = paired.gains(base, native), paired.gains(k, native)
        common = [key for key in native if key in g1 and key in gk]
        if not common:
            out.append(claim.not_run(f"no native-rate sequence with a Pr at strides 1 and {k}"))
            continue
        b = paired.boot
        d = paired_difference(
            [g1[c] for c in common], [gk[c] for c in common], b.confidence, b.resamples, b.seed
        )
        out.append(_paired_claim(claim, d, 100.0, f"{NATIVE_RATE} sequences"))
    out += _rate_group_claims(paired)
    return out


def _rate_group_claims(paired: _Paired) -> list[Claim]:
    lows = [g for g in (paired.data or {}).get("rate_groups", {}) if g != NATIVE_RATE]
    template = Claim(
        "Temporal continuity",
        "HTNN's Pr@20px gain over ANN^SiamFC is larger on the 25-30 fps sequences than on the 10 fps ones",
        "HTNN gain 25-30 fps > 10 fps",
        "gain on 25-30 fps - gain on 10 fps, Pr@20px (pts)",
        +1,
    )
    why = paired.missing(("htnn", "siamfc"))
    if why or not lows:
        return [template.not_run(why or "no sequence states a frame rate below 20 fps")]
    out = []
    base, b = paired.base, paired.boot
    native = paired.gains(base, paired.keys(base, NATIVE_RATE))
    for group in lows:
        low = paired.gains(base, paired.keys(base, group))
        claim = dataclasses.replace(
            template,
            statement=template.statement.replace("10 fps", group),
            short=template.short.replace("10 fps", group),
            measure=template.measure.replace("10 fps", group),
        )
        if not native or not low:
            out.append(claim.not_run(f"no sequence with a Pr in both the {NATIVE_RATE} and {group} groups"))
            continue
        d = group_difference(list(native.values()), list(low.values()), b.confidence, b.resamples, b.seed)
        note = f"{d.n_a} vs {d.n_b} sequences (different sequences: each group resampled on its own)"
        out.append(claim.measured_as(100 * d.mean, 100 * d.low, 100 * d.high, d.n, note))
    return out


#: (tracker, baseline) of the never-worse claims.
NEVER_WORSE = (("htnn_adaptive", "siamfc"), ("htnn_nano", "nanotrack"), ("htnn_adaptive_nano", "nanotrack"))


def _never_worse_claims(paired: _Paired, strides: tuple[int, ...], margin_points: float = 1.0) -> list[Claim]:
    out = []
    base = paired.base
    for tracker, baseline in NEVER_WORSE:
        for k in strides:
            group = ALL if k == base else NATIVE_RATE
            for metric in (_PR, _SR):
                claim = Claim(
                    "Never worse (project claim, not the paper's)",
                    f"{_label(tracker)} is never worse than {_label(baseline)} by more than "
                    f"{margin_points:g} point on {metric.label} at stride {k}",
                    f"{_short(tracker)} >= {_short(baseline)} - 1 pt, {metric.label[:2]}, stride {k}",
                    _measure(metric),
                    +1,
                    margin=-margin_points,
                    decimals=metric.decimals,
                )
                found = paired.difference(tracker, baseline, metric.key, k, group)
                note = "all sequences" if k == base else f"{NATIVE_RATE} sequences, {paired.phases}"
                out.append(_paired_claim(claim, found, metric.scale, note))
    return out


def build_claims(
    results: Mapping[str, ExperimentResult],
    strides: tuple[int, ...] = (1, 2, 3, 6),
    boot: Bootstrap | None = None,
) -> list[Claim]:
    """Every claim (module docstring) from the results of the experiments that ran (by name)."""
    boot = boot or Bootstrap()
    paired = _Paired(results.get("paired"), boot)
    builders: list[Callable[[], list[Claim]]] = [
        lambda: _ordering_claims(paired),
        lambda: _baseline_claims(paired),
        lambda: _vne_claims(paired),
        lambda: _ablation_claims(paired),
        lambda: _drift_claims(results.get("drift"), boot),
        lambda: _lambda_claims(results.get("sensitivity"), boot),
        lambda: _continuity_claims(paired, tuple(strides)),
        lambda: _never_worse_claims(paired, tuple(strides)),
    ]
    return [c for build in builders for c in build()]


# ------------------------------------------------------------------------------------ output


def verdict_counts(claims: list[Claim]) -> dict[str, int]:
    """How many claims agree, disagree, are unresolved and did not run."""
    counts = {AGREES: 0, DISAGREES: 0, "unresolved": 0, NOT_RUN: 0}
    for c in claims:
        counts["unresolved" if c.verdict.startswith("unresolved") else c.verdict] += 1
    return counts


def claims_table(claims: list[Claim], confidence: float = 0.9) -> Table:
    """The claims as one table, a bold row heading each section with the paper's words."""
    level = f"{confidence:.0%}"
    header = ["#", "Claim", "Measure", "n", f"Measured [{level} CI]", "Verdict", "Paper", "Notes"]
    rows, raw, bold = [], [], set()
    section = None
    for i, c in enumerate(claims, start=1):
        if c.section != section:
            section = c.section
            bold.add((len(rows), 1))
            rows.append(["", f'{section} (paper: "{SECTIONS.get(section, "")}")', *[""] * 6])
        n = "-" if c.n is None else str(c.n)
        rows.append([str(i), c.statement, c.measure, n, c.measured, c.verdict, c.paper, c.note])
        raw.append(
            [i, c.section, c.statement, c.measure, c.direction, c.margin, c.estimate, c.low, c.high, c.n]
            + [confidence, c.verdict, c.paper, c.note]
        )
    counts = verdict_counts(claims)
    return Table(
        header,
        rows,
        bold,
        caption=f"The paper's claims against the measurement ({len(claims)} claims: "
        + ", ".join(f"{v} {k}" for k, v in counts.items())
        + ").",
        notes=[
            f"Verdict: 'agrees' when the {level} bootstrap interval excludes the margin (0 unless stated) in "
            "the paper's direction, 'disagrees' when it excludes it against that direction, 'unresolved at "
            "n = N' when it contains it (N sequences; one sequence is always unresolved), 'not run' when the "
            "trackers or the experiment did not run. Never a bare point estimate.",
            "Differences are tracker - baseline over the same sequences: Pr@20px, SR@IoU0.5 and AUC in "
            "points (higher is better), VNE in px (lower is better), drift in failure counts (lower is "
            "better).",
        ],
        raw=raw,
        raw_header=[
            "number",
            "section",
            "claim",
            "measure",
            "direction",
            "margin",
            "estimate",
            "low",
            "high",
            "n",
            "confidence",
            "verdict",
            "paper",
            "note",
        ],
    )


#: Printed widths: number, claim, interval, verdict.
_WIDTHS = (3, 50, 24)


def narrow_claims(claims: list[Claim], confidence: float = 0.9) -> str:
    """The claims as plain text under 100 columns: number, short claim, measured [interval], verdict."""
    a, b, c = _WIDTHS
    lines = [f"{'#':<{a}}{'claim':<{b}}{f'measured [{confidence:.0%} CI]':<{c}}verdict"]
    section = None
    for i, cl in enumerate(claims, start=1):
        if cl.section != section:
            section = cl.section
            lines.append(f"-- {section}")
        lines.append(f"{i:<{a}}{cl.short:<{b}.{b - 1}}{cl.measured:<{c}}{cl.verdict}")
    counts = verdict_counts(claims)
    lines.append(", ".join(f"{v} {k}" for k, v in counts.items()))
    return "\n".join(lines)


def write_claims(
    out: Path, claims: list[Claim], boot: Bootstrap, header: Mapping[str, Any] | None = None
) -> str:
    """``OUT/claims.csv`` and ``OUT/claims.json``; returns the Markdown table."""
    table = claims_table(claims, boot.confidence)
    atomic_write_text(out / "claims.csv", table.csv())
    write_json(
        out / "claims.json",
        {
            **(header or {}),
            "confidence": boot.confidence,
            "resamples": boot.resamples,
            "seed": boot.seed,
            "counts": verdict_counts(claims),
            "claims": [{**dataclasses.asdict(c), "measured": c.measured} for c in claims],
        },
    )
    return table.markdown()
