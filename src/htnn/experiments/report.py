"""``htnn experiment all``: every Results experiment in turn, then ``OUT/report.md``.

The report opens with the claims table (:mod:`htnn.experiments.claims`: each of the paper's claims with
its measured difference, interval and verdict; also ``OUT/claims.csv`` and ``OUT/claims.json``), then what
the numbers were computed with (:mod:`htnn.experiments.provenance`), then every experiment's tables and
figures. From a warm cache nothing is tracked, so it re-renders in the time the bootstraps take.
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from htnn.experiments.cache import Selection
from htnn.experiments.claims import (
    Bootstrap,
    Claim,
    build_claims,
    narrow_claims,
    verdict_counts,
    write_claims,
)
from htnn.experiments.common import ExperimentContext, ExperimentResult
from htnn.experiments.provenance import cpu_description, parameters_statement, provenance_lines
from htnn.experiments.tables import write_json
from htnn.files import atomic_write_text

__all__ = ["EXPERIMENTS", "AllOptions", "run_experiment", "run_all", "write_report"]

EXPERIMENTS = (
    "overall",
    "radar",
    "continuity",
    "drift",
    "ablation",
    "paired",
    "sensitivity",
    "tune",
    "visual",
)


@dataclass
class AllOptions:
    """Options of the individual experiments (defaults: the paper's settings)."""

    strides: tuple[int, ...] = (1, 2, 3, 6)
    continuity_source: str | None = None
    confidence: float = 0.9
    resamples: int = 9999
    nanotrack: bool = False
    all_phases: bool = True
    sens_params: list[str] | None = None
    sens_grids: dict[str, list[float]] = field(default_factory=dict)
    sens_sequences: list[str] | None = None
    sens_stride: int | None = None
    unimodal_tol: float = 0.0
    tune_train: list[Selection] = field(default_factory=list)
    tune_params: list[str] = field(default_factory=list)
    tune_method: str = "grid"
    tune_grids: dict[str, list[float]] = field(default_factory=dict)
    tune_ranges: dict[str, tuple[float, float, bool]] = field(default_factory=dict)
    tune_trials: int = 20
    tune_objective: str = "precision"
    tune_evaluate_best: bool = False
    visual_sequence: str | None = None
    visual_start: int | None = None
    visual_frames: int = 6
    visual_max_end: int | None = None
    skip: tuple[str, ...] = ()


def run_experiment(name: str, ctx: ExperimentContext, opt: AllOptions) -> ExperimentResult:
    """Run one experiment by name."""
    if name == "overall":
        from htnn.experiments.overall import run_overall

        return run_overall(ctx)
    if name == "radar":
        from htnn.experiments.overall import run_radar

        return run_radar(ctx)
    if name == "continuity":
        from htnn.experiments.continuity import run_continuity

        return run_continuity(ctx, opt.strides, opt.continuity_source)
    if name == "drift":
        from htnn.experiments.drift import run_drift

        return run_drift(ctx)
    if name == "ablation":
        from htnn.experiments.ablation import run_ablation

        return run_ablation(ctx)
    if name == "paired":
        from htnn.experiments.paired import run_paired

        return run_paired(ctx, opt.strides, opt.nanotrack, opt.confidence, opt.resamples, opt.all_phases)
    if name == "sensitivity":
        from htnn.experiments.sensitivity import run_sensitivity

        return run_sensitivity(
            ctx, opt.sens_grids, opt.sens_params, opt.sens_sequences, opt.sens_stride, opt.unimodal_tol
        )
    if name == "tune":
        from htnn.experiments.tune import run_tune

        return run_tune(
            ctx,
            opt.tune_train,
            opt.tune_params or ["lambda"],
            opt.tune_method,
            {**opt.sens_grids, **opt.tune_grids},
            opt.tune_ranges,
            opt.tune_trials,
            opt.tune_objective,
            ctx.cache.seed,
            opt.tune_evaluate_best,
        )
    if name == "visual":
        from htnn.experiments.visual import run_visual

        return run_visual(
            ctx,
            opt.visual_frames,
            sequence=opt.visual_sequence,
            start=opt.visual_start,
            max_end=opt.visual_max_end,
        )
    raise KeyError(f"unknown experiment {name!r}; known: {', '.join(EXPERIMENTS)}")


def run_all(ctx: ExperimentContext, opt: AllOptions, log: Any = print) -> list[ExperimentResult]:
    """Every experiment (tune only with a training split), then ``OUT/report.md``."""
    results: list[ExperimentResult] = []
    timings: dict[str, float] = {}
    skipped: dict[str, str] = {n: "skipped (--skip)" for n in opt.skip}
    t_all = time.perf_counter()
    for name in EXPERIMENTS:
        if name in opt.skip:
            continue
        if name == "tune" and not opt.tune_train:
            skipped[name] = (
                "skipped: no training split disjoint from the reported one "
                "(--tune-sequences / --tune-dataset)"
            )
            continue
        t0 = time.perf_counter()
        before = ctx.cache.tracked
        res = run_experiment(name, ctx, opt)
        timings[name] = time.perf_counter() - t0
        res.data["tracked_sequences"] = ctx.cache.tracked - before
        log(f"[{name}] {timings[name]:.1f} s, {ctx.cache.tracked - before} sequence runs tracked")
        for n in res.notes:
            log(f"[{name}] {n}")
        if res.summary:
            log(res.summary)
        results.append(res)
    boot = Bootstrap(opt.confidence, opt.resamples, ctx.cache.seed)
    claims = build_claims({r.name: r for r in results}, opt.strides, boot)
    total = time.perf_counter() - t_all
    write_report(ctx, results, timings, skipped, total, claims, boot)
    log(parameters_statement(results))
    log(narrow_claims(claims, boot.confidence))
    return results


def write_report(
    ctx: ExperimentContext,
    results: list[ExperimentResult],
    timings: dict[str, float],
    skipped: dict[str, str],
    total: float,
    claims: list[Claim] | None = None,
    boot: Bootstrap | None = None,
) -> Path:
    """``OUT/report.md``: the claims table first, then what the numbers were computed with, then every
    experiment's tables inline and figures as relative PNG links."""
    out = Path(ctx.out)
    cmd = " ".join(ctx.argv) if ctx.argv else "(python API)"
    boot = boot or Bootstrap(seed=ctx.cache.seed)
    lines = ["# HTNN: the paper's Results experiments", ""]
    if claims is not None:
        n = sum(len(s.names()) for s in ctx.selections)
        lines += [
            "## Claims",
            "",
            f"Each claim of the paper's Results section, measured on {n} sequences "
            f"({', '.join(s.name for s in ctx.selections)}): the difference, its "
            f"{boot.confidence:.0%} percentile bootstrap interval over sequences ({boot.resamples} "
            f"resamples, seed {boot.seed}) and one verdict. Also `claims.csv`, `claims.json`.",
            "",
            write_claims(out, claims, boot, {"command": cmd}).strip(),
            "",
        ]
    lines += provenance_lines(ctx, results)
    lines += [
        f"Command: `{cmd}`",
        "",
        f"Wall time: {total:.0f} s; sequence runs tracked: {ctx.cache.tracked}, "
        f"imported: {ctx.cache.imported} "
        f"(cache `{ctx.cache.root}`).",
        "",
        "Benchmarks: "
        + "; ".join(
            f"{s.name} ({len(s.names())} sequences, stride {s.dataset.stride}, root `{s.dataset.root}`)"
            for s in ctx.selections
        ),
        "",
    ]
    for name, why in skipped.items():
        lines.append(f"- **{name}**: {why}")
    if skipped:
        lines.append("")
    for res in results:
        lines += [f"## {res.title}", ""]
        lines.append(
            f"Folder `{os.path.relpath(res.out_dir, out)}/` (config.json beside the outputs); "
            f"{timings.get(res.name, 0):.0f} s."
        )
        lines.append("")
        for n in res.notes:
            lines.append(f"- {n}")
        if res.notes:
            lines.append("")
        for t in res.tables:
            lines += [t.strip(), ""]
        for fig in res.figures:
            rel = os.path.relpath(fig, out)
            lines += [f"![{res.title}: {Path(fig).stem}]({rel})", ""]
    atomic_write_text(out / "report.md", "\n".join(lines) + "\n")
    write_json(
        out / "report.json",
        {
            "timings": timings,
            "total_seconds": total,
            "skipped": skipped,
            "tracked": ctx.cache.tracked,
            "imported": ctx.cache.imported,
            "cpu": cpu_description(),
            "claims": verdict_counts(claims) if claims is not None else None,
        },
    )
    return out / "report.md"
