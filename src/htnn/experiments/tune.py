"""Parameter tuning (grid search or Optuna) on a training split that never overlaps the reported split."""

from __future__ import annotations

import itertools
from pathlib import Path
from typing import Any

import numpy as np

from htnn.experiments.cache import Selection
from htnn.experiments.common import ExperimentContext, ExperimentResult, mean_metric
from htnn.experiments.sensitivity import FULL_GRIDS, QUICK_GRIDS
from htnn.experiments.tables import Table, fmt, write_config, write_json, write_table

__all__ = ["SplitOverlapError", "check_disjoint", "parse_ranges", "run_tune", "OBJECTIVES"]

#: objective name -> (metric key, sign: +1 maximise)
OBJECTIVES = {
    "precision": ("precision", 1.0),
    "success_rate": ("success_rate", 1.0),
    "auc": ("auc", 1.0),
    "vne": ("vne", -1.0),
}


class SplitOverlapError(ValueError):
    """The tuning split shares sequences with the split that is reported."""


def _identity(sel: Selection) -> tuple[str, str, str]:
    from htnn.datasets.registry import canonical_name

    try:
        name = canonical_name(sel.dataset.name)
    except Exception:
        name = sel.dataset.name.lower()
    return name, str(Path(sel.dataset.root).resolve()), repr(sorted(sel.dataset.options.items()))


def check_disjoint(train: list[Selection], report: list[Selection]) -> None:
    """Raise :class:`SplitOverlapError` when a training sequence is also reported (same benchmark data,
    whatever the stride), or when no training split is given."""
    if not train:
        raise SplitOverlapError(
            "tuning needs a training split: give --tune-sequences (sequences not reported) or --tune-dataset"
        )
    for t in train:
        for r in report:
            if _identity(t) != _identity(r):
                continue
            both = sorted(set(t.names()) & set(r.names()))
            if both:
                raise SplitOverlapError(
                    f"the tuning split overlaps the reported split on {t.name}: {', '.join(both)}; "
                    "tune on other sequences (--tune-sequences) or another dataset (--tune-dataset), "
                    "or report on --sequences excluding them"
                )


def parse_ranges(items: list[str] | None) -> dict[str, tuple[float, float, bool]]:
    """``["tau_c=0.4:1.2", "nu_A=0.001:0.1:log"]`` -> ``{name: (lo, hi, log)}``."""
    out = {}
    for item in items or ():
        key, _, spec = item.partition("=")
        parts = spec.split(":")
        if not key or len(parts) not in (2, 3):
            raise ValueError(f"--range expects PARAM=LO:HI[:log], got {item!r}")
        out[key.strip()] = (float(parts[0]), float(parts[1]), len(parts) == 3 and parts[2] == "log")
    return out


def run_tune(
    ctx: ExperimentContext,
    train: list[Selection],
    params: list[str],
    method: str = "grid",
    grids: dict[str, list[float]] | None = None,
    ranges: dict[str, tuple[float, float, bool]] | None = None,
    trials: int = 20,
    objective: str = "precision",
    seed: int = 0,
    evaluate_best: bool = False,
) -> ExperimentResult:
    """Search ``params`` of HTNN on ``train``; the reported split (``ctx.selections``) is never scored,
    except, with ``evaluate_best``, the final best-vs-default comparison."""
    check_disjoint(train, ctx.selections)
    if objective not in OBJECTIVES:
        raise ValueError(f"unknown objective {objective!r}; choose one of {', '.join(OBJECTIVES)}")
    if not params:
        raise ValueError("give the parameters to tune (--tune-params tau_c,lambda,...)")
    key, sign = OBJECTIVES[objective]
    out = ctx.dir("tune")
    base = QUICK_GRIDS if ctx.quick else FULL_GRIDS
    grids = {**base, **(grids or {})}

    def score(assign: dict[str, Any]) -> tuple[float, dict[str, float]]:
        spec = ctx.spec("htnn", **assign)
        vals = [m for sel in train for m in ctx.cache.metrics(spec, sel).values()]
        ms = {k: mean_metric(vals, k) for k in ("precision", "success_rate", "auc", "vne")}
        return ms[key], ms

    trials_log: list[dict[str, Any]] = []
    if method == "grid":
        missing = [p for p in params if p not in grids]
        if missing:
            raise KeyError(f"no grid for {', '.join(missing)}; give --grid NAME=V1,V2,...")
        combos = [
            dict(zip(params, vals, strict=True)) for vals in itertools.product(*(grids[p] for p in params))
        ]
        ctx.cache.ensure((ctx.spec("htnn", **c), sel) for c in combos for sel in train)
        for c in combos:
            v, ms = score(c)
            trials_log.append({"params": c, "value": v, **ms})
    elif method == "optuna":
        try:
            import optuna
        except ImportError as exc:
            raise ImportError("the optuna tuner needs optuna: pip install 'htnn[tune]'") from exc
        rng = dict(ranges or {})
        for p in params:
            if p not in rng:
                if p not in grids:
                    raise KeyError(f"no range for {p!r}; give --range {p}=LO:HI")
                rng[p] = (min(grids[p]), max(grids[p]), False)
        optuna.logging.set_verbosity(optuna.logging.WARNING)
        study = optuna.create_study(
            direction="maximize" if sign > 0 else "minimize", sampler=optuna.samplers.TPESampler(seed=seed)
        )

        def obj(trial: Any) -> float:
            c = {
                p: trial.suggest_float(p, lo, hi, log=log) for p, (lo, hi, log) in rng.items() if p in params
            }
            v, ms = score(c)
            trials_log.append({"params": c, "value": v, **ms})
            return v if np.isfinite(v) else (-1e9 if sign > 0 else 1e9)

        study.optimize(obj, n_trials=trials)
    else:
        raise ValueError(f"unknown tuning method {method!r}; choose grid or optuna")

    ranked = sorted(trials_log, key=lambda t: -sign * np.nan_to_num(t["value"], nan=-np.inf * sign))
    best = ranked[0]
    default_score = score({})[1]
    rows = [
        [str(i + 1)]
        + [f"{t['params'][p]:.4g}" for p in params]
        + [fmt(t["precision"], 1, 100), fmt(t["success_rate"], 1, 100), fmt(t["vne"], 2)]
        for i, t in enumerate(ranked)
    ]
    table = Table(
        ["Rank"] + params + ["Pr", "SR", "VNE"],
        rows,
        bold={(0, j) for j in range(1, len(params) + 4)},
        caption=f"Tuning ({method}, objective {objective}) on the training split "
        f"({', '.join(f'{s.label}: {len(s.names())} seq' for s in train)}); Pr / SR in %.",
        notes=[
            f"Default parameters on the training split: Pr {default_score['precision'] * 100:.1f}, "
            f"SR {default_score['success_rate'] * 100:.1f}, VNE {default_score['vne']:.2f}."
        ],
        raw=[
            [t["params"][p] for p in params]
            + [t["value"], t["precision"], t["success_rate"], t["auc"], t["vne"]]
            for t in ranked
        ],
        raw_header=params + ["objective", "precision", "success_rate", "auc", "vne"],
    )
    md = write_table(out, "tune", table)
    result: dict[str, Any] = {"best": best, "default_on_train": default_score, "trials": trials_log}
    notes = [
        "best on the training split: "
        + ", ".join(f"{p}={v:.4g}" for p, v in best["params"].items())
        + f" ({objective} {best['value']:.4f} vs default {default_score[key]:.4f})"
    ]
    if evaluate_best:
        rep = {}
        for label, assign in (("default", {}), ("best", best["params"])):
            spec = ctx.spec("htnn", **assign)
            vals = [m for sel in ctx.selections for m in ctx.cache.metrics(spec, sel).values()]
            rep[label] = {k: mean_metric(vals, k) for k in ("precision", "success_rate", "auc", "vne")}
        result["report_split"] = rep
        notes.append(
            f"on the reported split: best Pr {rep['best']['precision'] * 100:.1f} vs default "
            f"{rep['default']['precision'] * 100:.1f}"
        )
    write_json(out / "tune.json", result)
    write_config(
        out,
        {
            **ctx.base_config("tune"),
            "method": method,
            "objective": objective,
            "tune_params": params,
            "grids": {p: grids.get(p) for p in params},
            "ranges": ranges,
            "trials": trials,
            "train": [s.describe() for s in train],
            "tune_seed": seed,
        },
    )
    return ExperimentResult("tune", "Parameter tuning", out, [md], [], notes, result, printed=[table.text()])
