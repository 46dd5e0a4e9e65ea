"""One-parameter-at-a-time sensitivity sweeps of HTNN and the lambda unimodality verdict."""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from htnn.evaluation.reports import pyplot, save_figure
from htnn.experiments.cache import Selection
from htnn.experiments.common import ExperimentContext, ExperimentResult, mean_metric
from htnn.experiments.tables import Table, fmt, write_config, write_json, write_table
from htnn.trackers.registry import parameter_default

__all__ = [
    "PAPER_DEFAULTS",
    "FULL_GRIDS",
    "QUICK_GRIDS",
    "SYMBOLS",
    "parse_grids",
    "unimodal_verdict",
    "sweep_selections",
    "run_sensitivity",
]

#: The swept parameters, by the paper's symbols.
SWEPT = ("tau_c", "A", "k", "a", "nu_A", "nu_M", "nu_AM", "lambda")
#: Their defaults (the paper's values, read from the parameter dataclasses); sweeps are centred on them.
PAPER_DEFAULTS: dict[str, float] = {name: float(parameter_default(name)) for name in SWEPT}
#: Default grids, log-centred (nu_A covers both the paper's 0.008 and the first author's earlier public
#: code's ~0.078).
FULL_GRIDS: dict[str, list[float]] = {
    "tau_c": [0.35, 0.5, 0.71, 1.0, 1.4],
    "A": [1.0, 1.5, 2.01, 2.5, 3.0],
    "k": [0.02, 0.04, 0.08, 0.16, 0.32],
    "a": [0.2, 0.3, 0.4, 0.5, 0.6],
    "nu_A": [0.001, 0.003, 0.008, 0.025, 0.078],
    "nu_M": [0.2, 0.33, 0.47, 0.6, 0.8],
    "nu_AM": [0.4, 0.75, 1.1, 1.45, 1.8],
    "lambda": [0.0, 0.2, 0.4, 0.6, 0.8, 0.92, 1.0],
}
#: Three values per parameter (five for lambda, which needs an interior peak to be judged).
QUICK_GRIDS: dict[str, list[float]] = {
    "tau_c": [0.5, 0.71, 1.0],
    "A": [1.5, 2.01, 2.5],
    "k": [0.04, 0.08, 0.16],
    "a": [0.3, 0.4, 0.5],
    "nu_A": [0.0008, 0.008, 0.078],
    "nu_M": [0.3, 0.47, 0.65],
    "nu_AM": [0.7, 1.1, 1.5],
    "lambda": [0.0, 0.5, 0.8, 0.92, 1.0],
}
SYMBOLS = {
    "tau_c": r"$\tau_c$",
    "A": "$A$",
    "k": "$k$",
    "a": "$a$",
    "nu_A": r"$\nu_A$",
    "nu_M": r"$\nu_M$",
    "nu_AM": r"$\nu_{AM}$",
    "lambda": r"$\lambda$",
}


def parse_grids(items: list[str] | None) -> dict[str, list[float]]:
    """``["tau_c=0.5,0.71,1", "lambda=0:1:11"]`` -> grids; ``lo:hi:n`` is ``np.linspace(lo, hi, n)``."""
    out: dict[str, list[float]] = {}
    for item in items or ():
        if "=" not in item:
            raise ValueError(f"--grid expects PARAM=V1,V2,... or PARAM=LO:HI:N, got {item!r}")
        key, spec = item.split("=", 1)
        spec = spec.strip()
        if spec.count(":") == 2:
            lo, hi, n = spec.split(":")
            vals = np.linspace(float(lo), float(hi), int(n)).round(10).tolist()
        else:
            vals = [float(v) for v in spec.split(",") if v.strip()]
        if not vals:
            raise ValueError(f"empty grid for {key!r}")
        out[key.strip()] = vals
    return out


def unimodal_verdict(x: Any, y: Any, tol: float = 0.0, ann_side: float = 0.5) -> dict[str, Any]:
    """Is ``y(x)`` unimodal with an interior peak on the ANN-dominant side (``x > ann_side``)?

    Unimodal: non-decreasing up to the (first) maximum and non-increasing after it, each step allowed to
    go the wrong way by at most ``tol``. Interior: the maximum is strictly above both end values of the
    grid (a plateau reaching an end, e.g. equal values at lambda = 0.96 and 1, is not an interior peak).
    """
    x, y = np.asarray(x, float), np.asarray(y, float)
    order = np.argsort(x)
    x, y = x[order], y[order]
    ok = np.isfinite(y)
    x, y = x[ok], y[ok]
    if len(y) < 3:
        return {
            "unimodal": False,
            "interior": False,
            "ann_side": False,
            "peak_x": None,
            "peak_y": None,
            "holds": False,
            "verdict": f"undetermined: {len(y)} valid points (need >= 3)",
        }
    p = int(np.argmax(y))
    d = np.diff(y)
    rising = bool(np.all(d[:p] >= -tol))
    falling = bool(np.all(d[p:] <= tol))
    uni = rising and falling
    interior = bool(0 < p < len(y) - 1 and y[p] > y[0] and y[p] > y[-1])
    side = bool(x[p] > ann_side)
    holds = uni and interior and side
    parts = [
        "unimodal" if uni else "not unimodal",
        "interior peak" if interior else "maximum reached at an end of the grid",
        f"peak at {x[p]:g} ({'ANN-dominant side' if side else 'CANN-dominant side'}, y = {y[p]:.4f})",
    ]
    return {
        "unimodal": uni,
        "interior": interior,
        "ann_side": side,
        "peak_x": float(x[p]),
        "peak_y": float(y[p]),
        "holds": holds,
        "tol": tol,
        "verdict": ("SUPPORTED: " if holds else "NOT SUPPORTED: ") + ", ".join(parts),
    }


def sweep_selections(
    ctx: ExperimentContext, sequences: list[str] | None = None, stride: int | None = None
) -> list[Selection]:
    """The benchmarks of the context restricted to ``sequences`` and subsampled by ``stride``."""
    out = []
    for sel in ctx.selections:
        ds = sel.dataset if stride is None else dataclasses.replace(sel.dataset, stride=stride)
        seqs = sel.sequences
        if sequences:
            seqs = tuple(s for s in sequences if s in sel.dataset.names())
            if not seqs:
                continue
        out.append(Selection(ds, seqs))
    if not out:
        raise KeyError(f"none of the sweep sequences {sequences} is in the benchmarks given")
    return out


def run_sensitivity(
    ctx: ExperimentContext,
    grids: dict[str, list[float]] | None = None,
    params: list[str] | None = None,
    sequences: list[str] | None = None,
    stride: int | None = None,
    tol: float = 0.0,
    metric: str = "precision",
) -> ExperimentResult:
    """Sweep each parameter over its grid with the others at the defaults; lambda verdict printed."""
    plt = pyplot()
    out = ctx.dir("sensitivity")
    base = QUICK_GRIDS if ctx.quick else FULL_GRIDS
    grids = {**base, **(grids or {})}
    names = list(params) if params else list(PAPER_DEFAULTS)
    unknown = [p for p in names if p not in grids]
    if unknown:
        raise KeyError(f"no grid for parameter(s) {', '.join(unknown)}; give --grid NAME=V1,V2,...")
    sels = sweep_selections(ctx, sequences, stride)
    specs = {(p, v): ctx.spec("htnn", **{p: v}) for p in names for v in grids[p]}
    ctx.cache.ensure((s, sel) for s in specs.values() for sel in sels)
    n_seq = sum(len(sel.names()) for sel in sels)

    def score(spec: Any, key: str) -> float:
        # mean over every selected sequence of every benchmark
        vals = [m for sel in sels for m in ctx.cache.metrics(spec, sel).values()]
        return mean_metric(vals, key)

    def per_sequence(spec: Any, key: str) -> dict[str, float]:
        return {
            ctx.sequence_key(sel, n): float(getattr(m, key))
            for sel in sels
            for n, m in ctx.cache.metrics(spec, sel).items()
        }

    curves: dict[str, dict[str, list[float]]] = {}
    rows, raw = [], []
    for p in names:
        xs = list(grids[p])
        pr = [score(specs[(p, v)], "precision") for v in xs]
        sr = [score(specs[(p, v)], "success_rate") for v in xs]
        y = [score(specs[(p, v)], metric) for v in xs]
        curves[p] = {
            "values": xs,
            "precision": pr,
            "success_rate": sr,
            metric: y,
            "hash": [ctx.cache.directory(specs[(p, v)], sels[0].dataset).name for v in xs],
            "per_sequence": [per_sequence(specs[(p, v)], metric) for v in xs],
        }
        for v, a, b in zip(xs, pr, sr, strict=True):
            rows.append(
                [
                    p,
                    f"{v:g}",
                    "yes" if np.isclose(v, PAPER_DEFAULTS.get(p, np.nan)) else "",
                    fmt(a, 1, 100),
                    fmt(b, 1, 100),
                ]
            )
            raw.append([p, v, bool(np.isclose(v, PAPER_DEFAULTS.get(p, np.nan))), a, b])
    table = Table(
        ["Parameter", "Value", "Paper default", "Pr", "SR"],
        rows,
        caption=f"One-at-a-time sensitivity of HTNN on {n_seq} sequences"
        + (f" (stride {stride})" if stride and stride > 1 else "")
        + ": mean Pr / SR in %.",
        raw=raw,
        raw_header=["parameter", "value", "paper_default", "precision", "success_rate"],
    )
    md = write_table(out, "sensitivity", table)

    figures = []
    cols = min(4, len(names))
    rws = int(np.ceil(len(names) / cols))
    fig, axes = plt.subplots(rws, cols, figsize=(3.6 * cols, 2.9 * rws), squeeze=False)
    for ax, p in zip(axes.flat, names, strict=False):
        _plot_curve(ax, p, curves[p])
    for ax in list(axes.flat)[len(names) :]:
        ax.axis("off")
    fig.tight_layout()
    figures.append(save_figure(fig, out / "sensitivity.png"))
    for p in names:
        f1, a1 = plt.subplots(figsize=(4, 3))
        _plot_curve(a1, p, curves[p])
        f1.tight_layout()
        save_figure(f1, out / f"sensitivity_{p}.png")

    verdict = None
    notes = []
    if "lambda" in curves:
        verdict = unimodal_verdict(curves["lambda"]["values"], curves["lambda"][metric], tol=tol)
        line = f"lambda ({metric}): {verdict['verdict']}"
        print(line)
        notes.append(line)
    for p in names:
        y = np.array(curves[p]["precision"], float)
        if np.isfinite(y).any():
            notes.append(
                f"{p}: Pr range {np.nanmin(y) * 100:.1f}-{np.nanmax(y) * 100:.1f} over {curves[p]['values']}"
            )
    write_json(out / "sensitivity.json", {"curves": curves, "lambda_verdict": verdict, "metric": metric})
    write_config(
        out,
        {
            **ctx.base_config("sensitivity", [(s, sel) for s in specs.values() for sel in sels]),
            "grids": {p: grids[p] for p in names},
            "paper_defaults": PAPER_DEFAULTS,
            "sweep_datasets": [s.describe() for s in sels],
            "unimodal_tol": tol,
            "metric": metric,
        },
    )
    data = {
        "curves": curves,
        "lambda_verdict": verdict,
        "metric": metric,
        "stride": sels[0].dataset.stride,
        "sequences": n_seq,
    }
    return ExperimentResult(
        "sensitivity", "Parameter sensitivity", out, [md], figures, notes, data, printed=[table.text()]
    )


def _plot_curve(ax: Any, p: str, c: dict[str, list[float]]) -> None:
    xs = np.array(c["values"], float)
    ax.plot(xs, np.array(c["precision"]) * 100, "o-", ms=3, label="Pr")
    ax.plot(xs, np.array(c["success_rate"]) * 100, "s--", ms=3, label="SR", alpha=0.7)
    if p in PAPER_DEFAULTS:
        ax.axvline(PAPER_DEFAULTS[p], c="gray", ls=":", lw=1)
    if p == "nu_A" and xs.min() > 0 and xs.max() / xs.min() > 20:
        ax.set_xscale("log")
    ax.set_xlabel(SYMBOLS.get(p, p))
    ax.set_ylabel("Pr / SR (%)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7)
