"""Temporal-continuity boundary: precision under frame-rate subsampling, and HTNN's gain vs VSE."""

from __future__ import annotations

import numpy as np

from htnn.evaluation.reports import pyplot, save_figure
from htnn.experiments.cache import Selection
from htnn.experiments.common import ExperimentContext, ExperimentResult, mean_metric
from htnn.experiments.tables import Table, fmt, write_config, write_json, write_table

__all__ = ["CONTINUITY_ROLES", "linear_fit", "run_continuity"]

CONTINUITY_ROLES = ("siamfc", "htnn")
#: GOT-10k's frame rate (the paper's dashed line).
GOT10K_FPS = 10.0


def linear_fit(x: np.ndarray, y: np.ndarray) -> dict[str, float]:
    """Least-squares line ``y = slope * x + intercept`` and Pearson r over the finite points."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    ok = np.isfinite(x) & np.isfinite(y)
    x, y = x[ok], y[ok]
    if len(x) < 2 or np.ptp(x) == 0:
        return {"slope": float("nan"), "intercept": float("nan"), "r": float("nan"), "n": int(len(x))}
    slope, intercept = np.polyfit(x, y, 1)
    r = float(np.corrcoef(x, y)[0, 1]) if np.ptp(y) > 0 else float("nan")
    return {"slope": float(slope), "intercept": float(intercept), "r": r, "n": int(len(x))}


def run_continuity(
    ctx: ExperimentContext, strides: tuple[int, ...] = (1, 2, 3, 6), source: str | None = None
) -> ExperimentResult:
    """Left: Pr of ANN^SiamFC and HTNN on ``source`` (default: the first benchmark) subsampled by each
    stride. Right: HTNN's Pr gain over ANN^SiamFC per sequence against its ground-truth VSE, over every
    benchmark at stride 1 and the subsampled source, with a least-squares fit."""
    plt = pyplot()
    out = ctx.dir("continuity")
    specs = {r: ctx.spec(r) for r in CONTINUITY_ROLES}
    src = next((s for s in ctx.selections if s.name == source), None) if source else ctx.selections[0]
    if src is None:
        raise KeyError(f"continuity source {source!r} is not one of the benchmarks given")
    strides = tuple(sorted(set(int(s) for s in strides)))
    if not strides or min(strides) < 1:
        raise ValueError(f"strides must be >= 1, got {strides}")
    sub = {s: src.with_stride(s) for s in strides}
    requests: list[tuple] = [
        (specs[r], sel) for r in CONTINUITY_ROLES for sel in list(sub.values()) + ctx.selections
    ]
    ctx.cache.ensure(requests)

    fps0 = [src.dataset.sequence(n).fps for n in src.names()]
    # an fps axis only when every sequence states its frame rate (mixed sources: relative rate 1/stride)
    base_fps = float(np.median(fps0)) if fps0 and all(fps0) else None
    rows, raw, stride_data = [], [], {}
    for s, sel in sub.items():
        m = {r: ctx.cache.metrics(specs[r], sel) for r in CONTINUITY_ROLES}
        pa, ph = mean_metric(m["siamfc"], "precision"), mean_metric(m["htnn"], "precision")
        sa, sh = mean_metric(m["siamfc"], "success_rate"), mean_metric(m["htnn"], "success_rate")
        vse = mean_metric(m["htnn"], "vse")
        fps = base_fps / s if base_fps else float("nan")
        stride_data[s] = {
            "fps": fps,
            "pr_siamfc": pa,
            "pr_htnn": ph,
            "sr_siamfc": sa,
            "sr_htnn": sh,
            "vse": vse,
            "per_sequence": {
                n: {"vse": m["htnn"][n].vse, "gain": m["htnn"][n].precision - m["siamfc"][n].precision}
                for n in sel.names()
            },
        }
        rows.append(
            [
                str(s),
                fmt(fps, 1),
                fmt(pa, 1, 100),
                fmt(ph, 1, 100),
                f"{(ph - pa) * 100:+.1f}",
                fmt(sa, 1, 100),
                fmt(sh, 1, 100),
                fmt(vse, 2),
            ]
        )
        raw.append([s, fps, pa, ph, ph - pa, sa, sh, vse])
    table = Table(
        ["Stride", "FPS", "ANN^SiamFC Pr", "HTNN Pr", "Gain (pts)", "ANN^SiamFC SR", "HTNN SR", "mean VSE"],
        rows,
        caption=f"Frame-rate subsampling of {src.label} ({len(src.names())} sequences): mean Pr / SR in %.",
        notes=[
            "FPS: "
            + ("median native fps / stride." if base_fps else "unknown (the source states no frame rate).")
        ],
        raw=raw,
        raw_header=["stride", "fps", "pr_siamfc", "pr_htnn", "gain", "sr_siamfc", "sr_htnn", "vse"],
    )
    md1 = write_table(out, "subsampling", table)

    # VSE scatter: every sequence of every benchmark (stride 1) + the subsampled source
    points = []  # (label, vse, gain)
    ds_rows, ds_raw = [], []
    for label, sel, names in ctx.row_groups():
        m = {r: ctx.cache.metrics(specs[r], sel) for r in CONTINUITY_ROLES}
        v = [m["htnn"][n].vse for n in names]
        g = [m["htnn"][n].precision - m["siamfc"][n].precision for n in names]
        shown = ctx.display(label)
        points += [(f"{shown} (stride {sel.dataset.stride})", a, b) for a, b in zip(v, g, strict=True)]
        ds_rows.append([shown, str(len(v)), fmt(np.nanmean(v), 2), f"{np.nanmean(g) * 100:+.1f}"])
        ds_raw.append([label, len(v), float(np.nanmean(v)), float(np.nanmean(g))])
    for s, d in stride_data.items():
        if s == 1 and src in ctx.selections:
            continue
        points += [(f"{src.label} (stride {s})", p["vse"], p["gain"]) for p in d["per_sequence"].values()]
    fit = linear_fit(np.array([p[1] for p in points]), np.array([p[2] for p in points]))
    ds_table = Table(
        ["Dataset", "Sequences", "mean VSE (px)", "HTNN - ANN^SiamFC Pr (pts)"],
        ds_rows,
        caption="Sequence discontinuity (ground-truth VSE) and HTNN's Pr gain per benchmark (stride 1).",
        notes=[
            f"Per-sequence fit over {fit['n']} points (all benchmarks at stride 1 and the subsampled "
            f"source): gain = {fit['slope'] * 100:+.2f} pts/px * VSE {fit['intercept'] * 100:+.1f} pts, "
            f"Pearson r = {fit['r']:.2f}."
        ],
        raw=ds_raw,
        raw_header=["dataset", "sequences", "vse", "gain"],
    )
    md2 = write_table(out, "vse_gain", ds_table)

    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    xs = [stride_data[s]["fps"] if base_fps else 1.0 / s for s in strides]
    axes[0].plot(xs, [stride_data[s]["pr_siamfc"] * 100 for s in strides], "o-", label="ANN^SiamFC")
    axes[0].plot(xs, [stride_data[s]["pr_htnn"] * 100 for s in strides], "s-", label="HTNN")
    for x, s in zip(xs, strides, strict=True):
        axes[0].annotate(
            f"1/{s}",
            (x, stride_data[s]["pr_htnn"] * 100),
            fontsize=7,
            textcoords="offset points",
            xytext=(0, 5),
        )
    if base_fps:
        axes[0].set_xscale("log")
        axes[0].axvline(GOT10K_FPS, ls="--", c="gray", lw=1)
        axes[0].set_xlabel("Effective frame rate (fps)")
    else:
        axes[0].set_xlabel("Relative frame rate (1 / stride)")
    axes[0].set(ylabel="Precision at 20 px (%)", title=f"Frame-rate subsampling of {src.label}")
    axes[0].legend(fontsize=8)
    axes[0].grid(True, alpha=0.3)
    labels = sorted({p[0] for p in points})
    for lab in labels:
        sel_pts = [p for p in points if p[0] == lab]
        axes[1].scatter([p[1] for p in sel_pts], [p[2] * 100 for p in sel_pts], s=14, label=lab, alpha=0.8)
    if np.isfinite(fit["slope"]):
        xx = np.linspace(
            min(p[1] for p in points if np.isfinite(p[1])), max(p[1] for p in points if np.isfinite(p[1])), 50
        )
        axes[1].plot(
            xx, (fit["slope"] * xx + fit["intercept"]) * 100, "k--", lw=1, label=f"fit (r={fit['r']:.2f})"
        )
    axes[1].axhline(0, c="gray", lw=0.8)
    axes[1].set(
        xlabel="Sequence discontinuity VSE (px)",
        ylabel="HTNN - ANN^SiamFC Pr (pts)",
        title="Gain vs discontinuity",
    )
    axes[1].legend(fontsize=7)
    axes[1].grid(True, alpha=0.3)
    fig.tight_layout()
    fig_path = save_figure(fig, out / "continuity.png")
    write_json(out / "continuity.json", {"strides": stride_data, "fit": fit, "points": points})
    sels: list[Selection] = list(sub.values()) + ctx.selections
    write_config(
        out,
        {
            **ctx.base_config("continuity", [(specs[r], s) for r in CONTINUITY_ROLES for s in sels]),
            "strides": list(strides),
            "source": src.name,
            "vse": {"window": _vse_defaults()[0], "order": _vse_defaults()[1]},
        },
    )
    gains = [stride_data[s]["pr_htnn"] - stride_data[s]["pr_siamfc"] for s in strides]
    narrowing = all(b <= a + 1e-12 for a, b in zip(gains, gains[1:], strict=False))
    notes = [
        "HTNN Pr gain by stride: "
        + ", ".join(f"{s}: {g * 100:+.1f}" for s, g in zip(strides, gains, strict=True))
        + " pts -> the gap "
        + ("narrows monotonically" if narrowing else "does not narrow monotonically")
        + " as the frame rate drops",
        f"gain vs VSE slope {fit['slope'] * 100:+.2f} pts/px (r = {fit['r']:.2f}, n = {fit['n']})",
    ]
    return ExperimentResult(
        "continuity",
        "Temporal-continuity boundary",
        out,
        [md1, md2],
        [fig_path],
        notes,
        {"strides": stride_data, "fit": fit, "gains": gains},
        printed=[table.text(), ds_table.text()],
    )


def _vse_defaults() -> tuple[int, int]:
    from htnn.evaluation.metrics import VSE_ORDER, VSE_WINDOW

    return VSE_WINDOW, VSE_ORDER
