"""Ablation of representation- and estimation-fusion, as relative changes against Direct Hybrid."""

from __future__ import annotations

import numpy as np

from htnn.experiments.common import LABELS, ExperimentContext, ExperimentResult, mean_metric, run_roles
from htnn.experiments.tables import Table, fmt, write_config, write_json, write_table

__all__ = [
    "ABLATION_ROLES",
    "NANOTRACK_ABLATION_ROLES",
    "relative_change",
    "weighted_overall",
    "ablation_table",
    "run_ablation",
]

#: Direct Hybrid, + representation-fusion, + estimation-fusion, full HTNN (the paper's column order).
ABLATION_ROLES = ("cann_dh", "htnn_rep_only", "htnn_est_only", "htnn")
#: The same steps over the NanoTrack branch.
NANOTRACK_ABLATION_ROLES = ("cann_dh_nano", "htnn_nano_rep_only", "htnn_nano_est_only", "htnn_nano")
KEYS = (("precision", "Pr"), ("success_rate", "SR"))


def relative_change(value: float, reference: float) -> float:
    """``(value - reference) / reference`` (NaN when the reference is 0 or undefined)."""
    if not np.isfinite(value) or not np.isfinite(reference) or reference == 0:
        return float("nan")
    return (value - reference) / reference


def weighted_overall(values: dict[str, dict[str, dict[str, float]]], counts: dict[str, int]) -> dict:
    """Video-number-weighted average of each model's absolute performance across datasets:
    ``values[dataset][role][key]`` and ``counts[dataset]`` -> ``{role: {key: mean}}``."""
    out: dict[str, dict[str, float]] = {}
    roles = dict.fromkeys(r for per in values.values() for r in per)  # first-seen order: stable files
    for r in roles:
        out[r] = {}
        for key, _ in KEYS:
            num = den = 0.0
            for ds, per in values.items():
                v = per.get(r, {}).get(key, float("nan"))
                if np.isfinite(v):
                    num += counts[ds] * v
                    den += counts[ds]
            out[r][key] = num / den if den else float("nan")
    return out


def ablation_table(
    values: dict[str, dict[str, dict[str, float]]],
    counts: dict[str, int],
    roles: tuple[str, ...] = ABLATION_ROLES,
) -> Table:
    """Rows per dataset + the weighted Overall row; Direct Hybrid absolute (%), others relative (%)."""
    base, others = roles[0], roles[1:]
    header = ["Dataset", f"{LABELS[base]} Pr", f"{LABELS[base]} SR"] + [
        f"{LABELS[r]} {lab}" for r in others for _, lab in KEYS
    ]
    rows, raw, bold = [], [], set()
    all_rows = list(values.items()) + [("Overall", weighted_overall(values, counts))]
    for i, (ds, per) in enumerate(all_rows):
        row = [ds] + [fmt(per[base][k], 1, 100) for k, _ in KEYS]
        rel = {r: {k: relative_change(per[r][k], per[base][k]) for k, _ in KEYS} for r in others}
        for r in others:
            for k, _ in KEYS:
                v = rel[r][k]
                row.append("-" if not np.isfinite(v) else f"{v * 100:+.1f}%")
        for ki, (k, _) in enumerate(KEYS):
            vals = np.array([rel[r][k] for r in others])
            if np.isfinite(vals).any():  # ties (at the displayed precision) are all bold
                top = round(float(np.nanmax(vals)) * 100, 1)
                for b, v in enumerate(vals):
                    if np.isfinite(v) and round(float(v) * 100, 1) == top:
                        bold.add((i, 3 + b * len(KEYS) + ki))
        rows.append(row)
        raw.append(
            [ds, counts.get(ds, sum(counts.values()))]
            + [per[r][k] for r in roles for k, _ in KEYS]
            + [rel[r][k] for r in others for k, _ in KEYS]
        )
    raw_header = ["dataset", "sequences"] + [f"{r}_{k}" for r in roles for k, _ in KEYS]
    raw_header += [f"{r}_{k}_rel" for r in others for k, _ in KEYS]
    return Table(
        header,
        rows,
        bold,
        caption=f"Ablation: Direct Hybrid ({LABELS[base]}) absolute Pr/SR in %, the others relative change.",
        notes=[
            "Representation-fusion: the CANN driven by I_ext; estimation-fusion: the estimate decoded from "
            "S_H.",
            "Overall: video-number-weighted average of each model's absolute Pr/SR over the datasets, "
            "then the relative change against Direct Hybrid.",
        ],
        raw=raw,
        raw_header=raw_header,
    )


def run_ablation(
    ctx: ExperimentContext, roles: tuple[str, ...] = ABLATION_ROLES, name: str = "ablation"
) -> ExperimentResult:
    """The ablation table over every benchmark of the context (``roles``: Direct Hybrid first, the full
    hybrid last), written under ``OUT/name``."""
    out = ctx.dir(name)
    specs, metrics = run_roles(ctx, roles)
    groups = ctx.row_groups()
    values = {
        label: {
            r: {k: mean_metric([metrics[(r, sel.name)][n] for n in names], k) for k, _ in KEYS} for r in roles
        }
        for label, sel, names in groups
    }
    counts = {label: len(names) for label, _, names in groups}
    table = ctx.displayed(ablation_table(values, counts, roles))
    md = write_table(out, name, table)
    overall = weighted_overall(values, counts)
    write_json(out / f"{name}.json", {"values": values, "counts": counts, "overall": overall})
    write_config(out, ctx.base_config(name, [(specs[r], sel) for r in roles for sel in ctx.selections]))
    order = sorted(roles, key=lambda r: -np.nan_to_num(overall[r]["precision"], nan=-1))
    notes = ["Overall Pr ordering: " + " > ".join(LABELS[r] for r in order)]
    title = "Ablation study" if roles == ABLATION_ROLES else f"Ablation study over {LABELS[roles[-1]]}"
    data = {"values": values, "overall": overall}
    return ExperimentResult(name, title, out, [md], [], notes, data, printed=[table.text()])
