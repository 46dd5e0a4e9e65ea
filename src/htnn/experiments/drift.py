"""Drift analysis: failure-count curves over the 20 displacement-ratio thresholds and the table."""

from __future__ import annotations

import numpy as np

from htnn.evaluation.drift import DRIFT_THRESHOLDS, DriftCounts, DriftParams, analyze_drift, drift_counts
from htnn.evaluation.metrics import absent_mask
from htnn.experiments.common import (
    LABELS,
    ExperimentContext,
    ExperimentResult,
    Table,
    pyplot,
    save_figure,
    write_config,
    write_json,
    write_table,
)

__all__ = ["DRIFT_ROLES", "drift_table", "drift_orderings", "run_drift"]

#: The paper's column order ANN^SiamFC - HTNN - CANN^DH.
DRIFT_ROLES = ("siamfc", "htnn", "cann_dh")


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
    plt = pyplot()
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
    table = drift_table(counts)
    md = write_table(out, "drift", table)
    inst = {r: sum(counts[ds][r].instantaneous for ds in counts) for r in DRIFT_ROLES}
    acc = {r: sum(counts[ds][r].accumulative for ds in counts) for r in DRIFT_ROLES}
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    for ax, cur, title in ((axes[0], inst, "Instantaneous drift"), (axes[1], acc, "Accumulative drift")):
        for r, style in zip(DRIFT_ROLES, ("o-", "s-", "^-"), strict=True):
            ax.plot(DRIFT_THRESHOLDS, cur[r], style, ms=3, label=LABELS[r])
        ax.set(xlabel="Displacement-ratio threshold", ylabel="Failures (all sequences)", title=title)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
    fig.tight_layout()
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
    notes = []
    for kind, v in verdict.items():
        means = ", ".join(f"{LABELS[r]} {m:.2f}" for r, m in v["means"].items())
        notes.append(
            f"{kind}: paper claims {v['claim']}; measured means {means} -> "
            f"{'holds' if v['holds_on_means'] else 'does NOT hold'} on the means "
            f"(strictly at {v['fraction_strict']:.0%} of thresholds, weakly at {v['fraction_weak']:.0%})"
        )
    data = {"orderings": verdict, "counts": counts, "failures": failures}
    return ExperimentResult("drift", "Drift analysis", out, [md], [fig_path], notes, data)
