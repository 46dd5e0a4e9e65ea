"""The overall table (Pr, SR, VNE per method and benchmark) and the condition-wise radar charts."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from htnn.evaluation.metrics import PRECISION_THRESHOLD
from htnn.evaluation.reports import pyplot, save_figure
from htnn.experiments.common import (
    LABELS,
    LATEX_LABELS,
    ExperimentContext,
    ExperimentResult,
    mean_metric,
    run_roles,
)
from htnn.experiments.tables import Table, fmt, write_config, write_json, write_table
from htnn.files import atomic_write_text

__all__ = [
    "OVERALL_ROLES",
    "METRICS",
    "overall_table",
    "overall_by_benchmark",
    "overall_notes",
    "run_overall",
    "radar_radius",
    "radar_normalise",
    "run_radar",
]

#: The paper's column order.
OVERALL_ROLES = ("htnn", "cann_dh", "flynet", "hstnn", "siamfc", "cann_m")
#: (key, label, higher is better, display scale, digits)
METRICS = (
    ("precision", "Pr", True, 100.0, 1),
    ("success_rate", "SR", True, 100.0, 1),
    ("vne", "VNE", False, 1.0, 2),
)


def _best(values: list[float], higher: bool) -> int | None:
    v = np.array(values, dtype=np.float64)
    if not np.isfinite(v).any():
        return None
    v = np.where(np.isfinite(v), v, -np.inf if higher else np.inf)
    return int(np.argmax(v) if higher else np.argmin(v))


def overall_table(
    values: dict[str, dict[str, dict[str, float]]], roles: list[str], skipped: dict[str, str]
) -> Table:
    """``values[dataset][role][metric]`` (fractions for Pr/SR) -> the paper's layout, best in bold."""
    header = ["Dataset"] + [f"{LABELS[r]} {m[1]}" for r in roles for m in METRICS]
    arrows = {True: r"$\uparrow$", False: r"$\downarrow$"}
    latex_header = [r"\textbf{Dataset}"] + [
        f"{LATEX_LABELS[r]} {m[1]}{arrows[m[2]]}" for r in roles for m in METRICS
    ]
    rows, raw, bold = [], [], set()
    for i, (ds, per_role) in enumerate(values.items()):
        row = [ds]
        for r in roles:
            for key, _, _, scale, digits in METRICS:
                row.append(fmt(per_role.get(r, {}).get(key, float("nan")), digits, scale))
        for mi, (key, _, higher, _, _) in enumerate(METRICS):
            vals = [per_role.get(r, {}).get(key, float("nan")) for r in roles]
            b = _best(vals, higher)
            if b is not None:  # every method tied with the best is bold
                for j, v in enumerate(vals):
                    if np.isfinite(v) and round(v * METRICS[mi][3], METRICS[mi][4]) == round(
                        vals[b] * METRICS[mi][3], METRICS[mi][4]
                    ):
                        bold.add((i, 1 + j * len(METRICS) + mi))
        rows.append(row)
        for r in roles:
            v = per_role.get(r)
            raw.append(
                [ds, r, LABELS[r]]
                + (
                    [v.get("sequences", ""), v["precision"], v["success_rate"], v["auc"], v["vne"]]
                    if v
                    else ["", "", "", "", ""]
                )
                + [skipped.get(r, "")]
            )
    notes = ["Pr and SR in %, higher is better; VNE in pixels, lower is better; best in bold."]
    notes += [f"{skipped[r]} (column shows '-')." for r in roles if r in skipped]
    return Table(
        header,
        rows,
        bold,
        caption="Overall comparison: localization accuracy (Pr, SR) and stability (VNE).",
        notes=notes,
        latex_header=latex_header,
        raw=raw,
        raw_header=[
            "dataset",
            "tracker",
            "label",
            "sequences",
            "precision",
            "success_rate",
            "auc",
            "vne",
            "note",
        ],
    )


#: Precision in plain words, for notes a newcomer reads.
PLAIN_PRECISION = (
    f"precision (Pr: the share of frames whose predicted centre is within {PRECISION_THRESHOLD:g} px of "
    "the true one)"
)


def overall_by_benchmark(table: Table, roles: list[str]) -> list[Table]:
    """The overall table reshaped for a terminal: per benchmark (row of ``table``), one row per tracker
    with its Pr, SR and VNE, best marked as in ``table``. The wide layout (a column per tracker and
    metric) stays in the files; this one is a few columns wide whatever the number of trackers."""
    columns = {(r, m[1]): table.header.index(f"{LABELS[r]} {m[1]}") for r in roles for m in METRICS}
    header = ["Tracker", "Pr (%)", "SR (%)", "VNE (px)"]
    out = []
    for i, row in enumerate(table.rows):
        cells, bold = [], set()
        for k, r in enumerate(roles):
            cells.append([LABELS[r]] + [row[columns[(r, m[1])]] for m in METRICS])
            bold |= {(k, 1 + mi) for mi, m in enumerate(METRICS) if (i, columns[(r, m[1])]) in table.bold}
        last = i == len(table.rows) - 1
        out.append(
            Table(header, cells, bold, caption=f"Overall on {row[0]}", notes=table.notes if last else [])
        )
    return out


def overall_notes(
    values: dict[str, dict[str, dict[str, float]]], display: Callable[[str], str] = str
) -> list[str]:
    """One plain-language note per benchmark: the trackers ranked by precision, with their numbers, what
    the best one did, and how the hybrid HTNN compares with ANN^SiamFC, the network it is built on.
    ``display`` names a benchmark (``ExperimentContext.display``)."""
    notes = []
    for ds, per in values.items():
        order = sorted(per, key=lambda r: -np.nan_to_num(per[r]["precision"], nan=-1))
        if not order:
            continue
        ranked = ", ".join(f"{LABELS[r]} {fmt(per[r]['precision'], 1, 100)} %" for r in order)
        text = (
            f"On the {display(ds)} benchmark ({per[order[0]].get('sequences', 0)} sequences) the trackers "
            f"rank by {PLAIN_PRECISION} as: {ranked}. Higher is better: {LABELS[order[0]]} kept its "
            f"predicted centre within {PRECISION_THRESHOLD:g} px of the target in the most frames."
        )
        gap = (
            per.get("htnn", {}).get("precision", np.nan) - per.get("siamfc", {}).get("precision", np.nan)
        ) * 100
        if np.isfinite(gap):
            side = "above" if gap > 0 else "below"
            text += (
                f" The hybrid HTNN is {abs(gap):.1f} points {side} ANN^SiamFC, the network it builds on "
                "(a difference of a few points on a few sequences can be chance)."
                if round(gap, 1)
                else " The hybrid HTNN is level with ANN^SiamFC, the network it builds on."
            )
        notes.append(text)
    return notes


def _summaries(ctx: ExperimentContext, roles: tuple[str, ...]) -> tuple[dict, dict, dict, dict]:
    specs, metrics = run_roles(ctx, roles)
    skipped = {r: ctx.missing_reason(r) for r, s in specs.items() if s is None}
    values: dict[str, dict[str, dict[str, float]]] = {}
    for label, sel, names in ctx.row_groups(totals=True):
        values[label] = {}
        for r in roles:
            if specs[r] is None:
                continue
            m = [metrics[(r, sel.name)][n] for n in names]
            values[label][r] = {
                "sequences": len(m),
                **{k: mean_metric(m, k) for k in ("precision", "success_rate", "auc", "vne")},
            }
    return specs, metrics, skipped, values


def run_overall(ctx: ExperimentContext, roles: tuple[str, ...] = OVERALL_ROLES) -> ExperimentResult:
    """Pr / SR / VNE of every method on every benchmark (paper's overall table)."""
    out = ctx.dir("overall")
    specs, _, skipped, values = _summaries(ctx, roles)
    table = ctx.displayed(overall_table(values, list(roles), skipped))
    md = write_table(out, "overall", table)
    ran = [r for r in roles if specs[r] is not None]
    printed = [t.text() for t in overall_by_benchmark(table, ran)]
    write_json(out / "overall.json", {"values": values, "skipped": skipped})
    write_config(
        out,
        ctx.base_config(
            "overall", [(s, sel) for s in specs.values() if s is not None for sel in ctx.selections]
        ),
    )
    notes = overall_notes(values, ctx.display)
    return ExperimentResult(
        "overall", "Overall performance", out, [md], [], notes, {"values": values}, printed=printed
    )


# ----------------------------------------------------------------------------------- radar

#: Gap scale of the log radius: a gap of ``RADAR_EPS`` (1 % of the best) already costs half the
#: log-range of the first decade.
RADAR_EPS = 0.01


def radar_radius(gap: np.ndarray | float, eps: float = RADAR_EPS) -> np.ndarray:
    """Log-scaled gap-to-best radius: ``1 - log(1 + gap/eps) / log(1 + 1/eps)``, 1 at the best (gap 0),
    0 at a gap of 100 % of the best, clipped to [0, 1]."""
    g = np.clip(np.asarray(gap, dtype=np.float64), 0.0, 1.0)
    return 1.0 - np.log1p(g / eps) / math.log1p(1.0 / eps)


def radar_normalise(
    table: dict[str, dict[str, float]], higher: bool, eps: float = RADAR_EPS
) -> tuple[dict[str, dict[str, float]], dict[str, float]]:
    """Normalise ``table[method][attribute]`` per attribute by the best method.

    The relative gap to the best is ``1 - v / best`` (higher is better) or ``1 - best / v`` (lower is
    better, e.g. VNE); the radius is :func:`radar_radius` of it. Returns (radii, best raw value per
    attribute); a missing/NaN value gets radius 0.
    """
    attrs = sorted({a for row in table.values() for a in row})
    radii: dict[str, dict[str, float]] = {m: {} for m in table}
    best: dict[str, float] = {}
    for a in attrs:
        vals = {m: table[m].get(a, float("nan")) for m in table}
        finite = [v for v in vals.values() if np.isfinite(v)]
        if not finite:
            best[a] = float("nan")
            for m in table:
                radii[m][a] = 0.0
            continue
        b = max(finite) if higher else min(finite)
        best[a] = b
        for m, v in vals.items():
            if not np.isfinite(v):
                radii[m][a] = 0.0
                continue
            if higher:
                gap = 0.0 if b <= 0 else 1.0 - v / b
            else:
                gap = 0.0 if v <= 0 else 1.0 - b / v
            radii[m][a] = float(radar_radius(gap, eps))
    return radii, best


def _attribute_values(metrics: dict[str, object], sequences: dict[str, tuple[str, ...]], key: str) -> dict:
    attrs = sorted({a for t in sequences.values() for a in t})
    out = {}
    for a in attrs:
        sel = [metrics[s] for s, t in sequences.items() if a in t]
        out[a] = mean_metric(sel, key)
    return out


def run_radar(ctx: ExperimentContext, roles: tuple[str, ...] = OVERALL_ROLES) -> ExperimentResult:
    """Condition-wise radar charts of Pr, SR and VNE over each benchmark's attributes."""
    plt = pyplot()
    out = ctx.dir("radar")
    specs, metrics, skipped, _ = _summaries(ctx, roles)
    ran = [r for r in roles if specs[r] is not None]
    figures, tables, notes, data = [], [], [], {}
    for sel in ctx.selections:
        seq_attrs = {n: sel.dataset.sequence(n).attributes for n in sel.names()}
        attrs = sorted({a for t in seq_attrs.values() for a in t})
        if len(attrs) < 3:
            notes.append(f"{sel.label}: {len(attrs)} attribute(s) annotated; a radar chart needs 3, skipped")
            continue
        counts = {a: sum(a in t for t in seq_attrs.values()) for a in attrs}
        fig, axes = plt.subplots(1, 3, figsize=(15, 5.2), subplot_kw={"projection": "polar"})
        ds_data = {}
        rows = []
        for ax, (key, label, higher, scale, digits) in zip(axes, METRICS, strict=True):
            raw = {r: _attribute_values(metrics[(r, sel.name)], seq_attrs, key) for r in ran}
            radii, best = radar_normalise(raw, higher)
            ds_data[key] = {"raw": raw, "radius": radii, "best": best}
            theta = np.linspace(0, 2 * np.pi, len(attrs), endpoint=False)
            for r in ran:
                rr = [radii[r][a] for a in attrs]
                ax.plot(np.r_[theta, theta[:1]], rr + rr[:1], label=LABELS[r], lw=1.6 if r == "htnn" else 1.0)
                ax.fill(np.r_[theta, theta[:1]], rr + rr[:1], alpha=0.06)
            ax.set_xticks(theta)
            ax.set_xticklabels([f"{a}\n({fmt(best[a], digits, scale)})" for a in attrs], fontsize=7)
            ax.set_ylim(0, 1)
            ax.set_yticks([0.25, 0.5, 0.75, 1.0])
            ax.set_yticklabels([])
            ax.set_title(f"{label} ({'higher' if higher else 'lower'} is better)", fontsize=10)
            for a in attrs:
                rows.append(
                    [sel.name, key, a, counts[a]] + [raw[r][a] for r in ran] + [radii[r][a] for r in ran]
                )
        axes[-1].legend(loc="upper left", bbox_to_anchor=(1.05, 1.0), fontsize=8)
        fig.suptitle(f"Condition-wise comparison on {sel.label} (radius: log-scaled gap to the best)")
        figures.append(save_figure(fig, out / f"radar_{sel.name}.png"))
        data[sel.name] = ds_data
        header = (
            ["dataset", "metric", "attribute", "sequences"]
            + [f"{r}" for r in ran]
            + [f"radius_{r}" for r in ran]
        )
        t = Table(
            header,
            [[str(v) if not isinstance(v, float) else f"{v:.4f}" for v in row] for row in rows],
            raw=rows,
        )
        atomic_write_text(out / f"radar_{sel.name}.csv", t.csv())
    for r in roles:
        if r in skipped:
            notes.append(skipped[r])
    notes.append(
        "Radius = 1 - log(1 + g/0.01) / log(1 + 100), g = 1 - value/best (Pr, SR) or 1 - best/value (VNE): "
        "1 at the best method, 0 at a 100 % gap; the number under each attribute is the raw best score."
    )
    write_json(out / "radar.json", data)
    write_config(
        out,
        {
            **ctx.base_config("radar", [(specs[r], sel) for r in ran for sel in ctx.selections]),
            "radius": {"eps": RADAR_EPS},
        },
    )
    return ExperimentResult("radar", "Condition-wise performance", out, tables, figures, notes, data)
