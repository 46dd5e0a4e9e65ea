"""Drift analysis: failure-count curves over the 20 displacement-ratio thresholds and the table."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from htnn.evaluation.drift import DRIFT_THRESHOLDS, DriftCounts, DriftParams, analyze_drift, drift_counts
from htnn.evaluation.metrics import absent_mask
from htnn.evaluation.reports import save_figure
from htnn.experiments.common import LABELS, ExperimentContext, ExperimentResult
from htnn.experiments.tables import Table, write_config, write_json, write_table

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = ["DRIFT_ROLES", "drift_table", "drift_orderings", "drift_figure", "drift_notes", "run_drift"]

#: The paper's column order ANN^SiamFC - HTNN - CANN^DH.
DRIFT_ROLES = ("siamfc", "htnn", "cann_dh")
#: Line style and marker per curve, in drawing order: every curve looks different even where two lie on
#: top of each other, and a later curve's hollow, larger marker leaves an earlier one visible inside it.
CURVE_STYLES = (
    {"linestyle": "-", "marker": "o", "markersize": 3},
    {"linestyle": "--", "marker": "s", "markersize": 6, "markerfacecolor": "none"},
    {"linestyle": ":", "marker": "^", "markersize": 8, "markerfacecolor": "none"},
)
#: What each drift type means, in plain words (notes and figure titles).
PLAIN_KINDS = {
    "instantaneous": "Instantaneous drift (a sudden jump off the target)",
    "accumulative": "Accumulative drift (a gradual slide off the target)",
}


def drift_table(counts: dict[str, dict[str, DriftCounts]]) -> Table:
    """``counts[dataset][role]`` -> Inst. / Acc. / Total drift (means over thresholds) + the All row."""
    header = ["Dataset"] + [f"{kind} {LABELS[r]}" for kind in ("Inst.", "Acc.", "Total") for r in DRIFT_ROLES]
    rows, raw, bold = [], [], set()
    totals = {r: np.zeros((2, len(DRIFT_THRESHOLDS))) for r in DRIFT_ROLES}
    items = list(counts.items())
    for _, per in items:
        for r in DRIFT_ROLES:
            totals[r] += np.stack([per[r].instantaneous, per[r].accumulative])
    all_rows = [
        (ds, {r: (per[r].mean_instantaneous, per[r].mean_accumulative) for r in DRIFT_ROLES})
        for ds, per in items
    ]
    if len(items) > 1:
        all_rows.append(
            ("All", {r: (float(totals[r][0].mean()), float(totals[r][1].mean())) for r in DRIFT_ROLES})
        )
    for i, (ds, per) in enumerate(all_rows):
        inst = [per[r][0] for r in DRIFT_ROLES]
        acc = [per[r][1] for r in DRIFT_ROLES]
        tot = [a + b for a, b in zip(inst, acc, strict=True)]
        row = [ds] + [f"{v:.2f}" for v in inst] + [f"{v:.2f}" for v in acc] + [f"{v:.1f}" for v in tot]
        for g, vals in enumerate((inst, acc, tot)):
            m = min(vals)
            for j, v in enumerate(vals):
                if v == m:
                    bold.add((i, 1 + g * 3 + j))
        rows.append(row)
        raw.append([ds] + inst + acc + tot)
    return Table(
        header,
        rows,
        bold,
        caption="Threshold-aggregated drift failures (mean count over 20 thresholds in [0, 3]; lower is "
        "better).",
        notes=[
            "Inst.: instantaneous drift; Acc.: accumulative drift; Total = Inst. + Acc. (failed sequences)."
        ],
        raw=raw,
        raw_header=["dataset"] + [f"{k}_{r}" for k in ("inst", "acc", "total") for r in DRIFT_ROLES],
    )


def drift_orderings(inst: dict[str, np.ndarray], acc: dict[str, np.ndarray]) -> dict[str, object]:
    """Check the paper's orderings on threshold curves: Inst. ANN > HTNN > CANN^DH, Acc. ANN < HTNN < CANN^DH.

    Returns, for each claim, whether it holds on the threshold means and the fraction of thresholds where
    it holds strictly / weakly.
    """
    a, h, d = "siamfc", "htnn", "cann_dh"
    out: dict[str, object] = {}
    for name, cur, sign in (("instantaneous", inst, 1), ("accumulative", acc, -1)):
        x, y, z = (np.asarray(cur[k], dtype=float) * sign for k in (a, h, d))
        strict = (x > y) & (y > z)
        weak = (x >= y) & (y >= z)
        mx, my, mz = x.mean(), y.mean(), z.mean()
        out[name] = {
            "claim": "ANN > HTNN > CANN^DH" if sign > 0 else "ANN < HTNN < CANN^DH",
            "holds_on_means": bool(mx > my > mz),
            "fraction_strict": float(strict.mean()),
            "fraction_weak": float(weak.mean()),
            "means": {k: float(np.mean(cur[k])) for k in (a, h, d)},
        }
    return out


def run_drift(ctx: ExperimentContext, params: DriftParams | None = None) -> ExperimentResult:
    """Drift failure curves (aggregated over every benchmark) and the per-dataset table."""
    out = ctx.dir("drift")
    specs = {r: ctx.spec(r) for r in DRIFT_ROLES}
    ctx.cache.ensure((specs[r], sel) for r in DRIFT_ROLES for sel in ctx.selections)
    counts: dict[str, dict[str, DriftCounts]] = {}
    per_seq: dict[str, dict] = {}
    failures: dict[str, dict[str, dict[str, float]]] = {r: {} for r in DRIFT_ROLES}
    for label, sel, names in ctx.row_groups():
        counts[label] = {}
        per_seq[label] = {}
        for r in DRIFT_ROLES:
            analyses = []
            for n in names:
                seq = sel.dataset.sequence(n)
                a = analyze_drift(
                    ctx.cache.boxes(specs[r], sel, n), seq.boxes, params, absent=absent_mask(seq)
                )
                analyses.append(a)
                inst, acc = a.failure_fractions()
                failures[r][ctx.sequence_key(sel, n)] = {
                    "instantaneous": inst,
                    "accumulative": acc,
                    "total": inst + acc,
                }
                per_seq[label].setdefault(n, {})[r] = {
                    "failed": a.failed,
                    "onset": a.onset,
                    "critical_ratio": a.critical_ratio if np.isfinite(a.critical_ratio) else None,
                }
            counts[label][r] = drift_counts(analyses)
    table = ctx.displayed(drift_table(counts))
    md = write_table(out, "drift", table)
    inst = {r: sum(counts[ds][r].instantaneous for ds in counts) for r in DRIFT_ROLES}
    acc = {r: sum(counts[ds][r].accumulative for ds in counts) for r in DRIFT_ROLES}
    fig = drift_figure(DRIFT_THRESHOLDS, inst, acc)
    fig_path = save_figure(fig, out / "drift_curves.png")
    verdict = drift_orderings(inst, acc)
    write_json(
        out / "drift.json",
        {
            "thresholds": DRIFT_THRESHOLDS,
            "instantaneous": inst,
            "accumulative": acc,
            "per_dataset": {ds: {r: c.as_dict() for r, c in per.items()} for ds, per in counts.items()},
            "per_sequence": per_seq,
            "failures": failures,
            "orderings": verdict,
        },
    )
    import dataclasses

    write_config(
        out,
        {
            **ctx.base_config("drift", [(specs[r], sel) for r in DRIFT_ROLES for sel in ctx.selections]),
            "drift_params": dataclasses.asdict(params or DriftParams()),
            "thresholds": DRIFT_THRESHOLDS,
        },
    )
    return ExperimentResult(
        "drift",
        "Drift analysis",
        out,
        [md],
        [fig_path],
        drift_notes(verdict),
        {"orderings": verdict, "counts": counts, "failures": failures},
        printed=[table.text()],
    )


def drift_figure(thresholds: np.ndarray, inst: dict[str, np.ndarray], acc: dict[str, np.ndarray]) -> Figure:
    """The drift failure curves: sequences failed by sudden (instantaneous) and by gradual
    (accumulative) drift against the displacement-ratio threshold, one curve per tracker.

    Every tracker keeps a visible curve where curves coincide (a tie is common on a few sequences): each
    has its own line style and marker (:data:`CURVE_STYLES`), and a curve identical to one drawn before
    it says so in the legend. Counts are whole sequences, so the y axis ticks at integers only."""
    from matplotlib.figure import Figure
    from matplotlib.ticker import MaxNLocator

    fig = Figure(figsize=(11, 4))
    axes = fig.subplots(1, 2)
    for ax, curves, kind in ((axes[0], inst, "instantaneous"), (axes[1], acc, "accumulative")):
        drawn: list[str] = []
        for role, style in zip(DRIFT_ROLES, CURVE_STYLES, strict=True):
            y = np.asarray(curves[role], dtype=float)
            same = [LABELS[r] for r in drawn if np.array_equal(np.asarray(curves[r], dtype=float), y)]
            label = LABELS[role] + (f" (identical to {', '.join(same)})" if same else "")
            ax.plot(thresholds, y, label=label, **style)
            drawn.append(role)
        ax.yaxis.set_major_locator(MaxNLocator(integer=True))
        ax.set(
            xlabel="Displacement-ratio threshold (tracker jump / true motion)",
            ylabel="Failed sequences (count)",
            title=PLAIN_KINDS[kind],
        )
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
    fig.tight_layout()
    return fig


def _compared(count: float, reference: float) -> str:
    """``fewer than`` / ``as many as`` / ``more than``: a failure count against another one."""
    if np.isclose(count, reference):
        return "as many as"
    return "fewer than" if count < reference else "more than"


def drift_notes(verdict: dict[str, Any]) -> list[str]:
    """The orderings of :func:`drift_orderings` in plain words: what the paper expects, the measured
    failure counts and how each tracker compares with the one before it, whether the paper's order holds,
    and how often it holds threshold by threshold (outright, and with ties counted as agreement)."""
    expected = {
        "instantaneous": "ANN^SiamFC to lose the target this way most often, HTNN less, CANN^DH least",
        "accumulative": "ANN^SiamFC to lose the target this way least often, HTNN more, CANN^DH most",
    }
    ann, hybrid, direct = DRIFT_ROLES
    notes = []
    for kind, v in verdict.items():
        means = v["means"]
        measured = ", ".join(f"{LABELS[r]} {m:.2f}" for r, m in means.items())
        head = f"{PLAIN_KINDS[kind]}: the paper expects {expected[kind]}."
        if not any(means.values()):
            notes.append(f"{head} Here no tracker lost a target this way ({measured} sequences).")
            continue
        comparison = (
            f"{LABELS[hybrid]} lost {_compared(means[hybrid], means[ann])} {LABELS[ann]}, and "
            f"{LABELS[direct]} {_compared(means[direct], means[hybrid])} {LABELS[hybrid]}"
        )
        verdict_text = "the paper's order holds" if v["holds_on_means"] else "the paper's order does not hold"
        notes.append(
            f"{head} Measured, in sequences lost this way (the mean over the {len(DRIFT_THRESHOLDS)} "
            f"thresholds that decide how large a jump counts as sudden): {measured}. {comparison}, so "
            f"{verdict_text}. Threshold by threshold, the order held outright at {v['fraction_strict']:.0%} "
            f"of the thresholds, and held once ties count as agreement at {v['fraction_weak']:.0%}."
        )
    return notes
