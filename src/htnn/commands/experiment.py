"""``htnn experiment NAME``: the paper's Results experiments (tables, figures, config.json beside them)."""

from __future__ import annotations

import argparse
import signal
import sys
import time
from pathlib import Path

from htnn.commands import add_no_progress, add_repeated
from htnn.commands.eval import add_backend_arguments, add_dataset_options, cluster_address, finite_float

__all__ = ["register", "run", "build_context", "build_options"]

HELP = {
    "overall": "Pr / SR / VNE of HTNN, CANN^DH, FlyNet, HSTNN, ANN^SiamFC, CANN^M per benchmark",
    "radar": "condition-wise radar charts (Pr, SR, VNE) over the benchmark's attributes",
    "continuity": "precision under frame-rate subsampling and HTNN's gain vs sequence discontinuity (VSE)",
    "drift": "instantaneous / accumulative drift failure curves and table",
    "ablation": "representation- / estimation-fusion ablation, relative to Direct Hybrid",
    "paired": "paired differences (Pr, SR, AUC, VNE) with bootstrap intervals: every tracker vs ANN^SiamFC, "
    "the ablation steps, by source, frame-rate group and stride (every phase)",
    "sensitivity": "one-parameter-at-a-time sweeps (tau_c, A, k, a, nu_A, nu_M, nu_AM, lambda)",
    "tune": "grid / Optuna search on a training split disjoint from the reported one",
    "visual": "response-map panels and trajectory / offset / IoU triptych",
    "all": "every experiment, then OUT/report.md opening with the paper's claims and their verdicts",
}
#: The subcommands, in the order ``all`` runs them.
NAMES = tuple(HELP)


def _csv(text: str) -> list[str]:
    return [t.strip() for t in text.split(",") if t.strip()]


def _ints(text: str) -> tuple[int, ...]:
    return tuple(int(t) for t in _csv(text))


def _add_common(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("benchmarks and trackers")
    g.add_argument("--dataset", required=True, type=_csv, help="benchmark name(s), comma-separated")
    g.add_argument("--root", required=True, type=_csv, help="benchmark root(s): one, or one per dataset")
    g.add_argument("--weights", default=None, help="SiamFC checkpoint for the HTNN family (and HSTNN)")
    g.add_argument("--flynet-weights", default=None, help="FlyNet checkpoint (FlyNet is skipped without it)")
    g.add_argument("--hstnn-head", default=None, help="HSTNN head checkpoint (HSTNN is skipped without it)")
    g.add_argument("--out", required=True, help="output folder")
    g.add_argument(
        "--sequences",
        type=_csv,
        default=None,
        help="reported sequences (comma-separated; DATASET:SEQ to address one of several benchmarks)",
    )
    g.add_argument("--stride", type=int, default=1, help="frame subsampling of the reported runs")
    add_dataset_options(g, "every benchmark")
    add_repeated(
        g, "--set", "PARAM=VALUE", dest="params", help="parameter of every HTNN-family tracker (repeatable)"
    )
    add_backend_arguments(g)
    g.add_argument(
        "--seed", type=int, default=0, help="random seed of each tracked sequence (part of the cache key)"
    )
    g.add_argument("--cache", default=None, help="result cache folder (default OUT/cache)")
    add_repeated(
        g,
        "--import-results",
        "DIR",
        help="'htnn eval' results folder (OUT/results) to import matching runs from (copied): the same "
        "tracker, settings, weights, data and seed, under any label (an eval --variant counts)",
    )
    g.add_argument(
        "--by-source",
        action="store_true",
        help="table rows per source benchmark of the sequences (e.g. the mixed dev set)",
    )
    g.add_argument("--quick", action="store_true", help="small grids (3 values per parameter), strides 1,3")
    add_no_progress(g)
    g.add_argument("--loader", default=None, help=argparse.SUPPRESS)  # 'mod:func' dataset loader (tests)
    g.add_argument("--factory", action="append", default=[], metavar="ROLE=mod:func", help=argparse.SUPPRESS)
    e = p.add_argument_group("experiment options")
    e.add_argument(
        "--strides", type=_ints, default=None, help="continuity strides (default 1,2,3,6; quick 1,3)"
    )
    e.add_argument(
        "--continuity-source", default=None, help="benchmark subsampled by the strides (default: first)"
    )
    e.add_argument(
        "--confidence",
        type=finite_float,
        default=0.9,
        help="level of the bootstrap intervals of the paired differences and claims (default 0.9)",
    )
    e.add_argument("--resamples", type=int, default=9999, help="bootstrap resamples (default 9999)")
    e.add_argument(
        "--nanotrack",
        action="store_true",
        help="also track the NanoTrack family (nanotrack, htnn_nano, ...) for the paired tables; without "
        "it they join the tables only where their results are already in the cache",
    )
    e.add_argument(
        "--first-phase-only",
        action="store_true",
        help="paired tables: subsample each stride K from frame 0 only (default: every phase 0..K-1, pooled "
        "per sequence; K times fewer frames, a noisier value per sequence)",
    )
    e.add_argument(
        "--params", dest="sens_params", type=_csv, default=None, help="sensitivity parameters (default all 8)"
    )
    add_repeated(e, "--grid", "PARAM=V1,V2,..|LO:HI:N", help="grid of a swept / tuned parameter (repeatable)")
    e.add_argument("--sens-sequences", type=_csv, default=None, help="sequences of the sensitivity sweeps")
    e.add_argument(
        "--sens-stride", type=int, default=None, help="frame subsampling of the sensitivity sweeps"
    )
    e.add_argument(
        "--unimodal-tol",
        type=finite_float,
        default=0.0,
        help="allowed wrong-way step of the lambda curve (precision fraction) in the verdict",
    )
    e.add_argument("--tune-params", type=_csv, default=None, help="parameters to tune (default lambda)")
    e.add_argument(
        "--tune-method",
        choices=("grid", "optuna"),
        default="grid",
        help="grid: every combination of the --grid values; optuna: --trials draws in the --range bounds",
    )
    e.add_argument("--trials", dest="tune_trials", type=int, default=20, help="Optuna trials")
    add_repeated(
        e,
        "--range",
        "PARAM=LO:HI[:log]",
        dest="ranges",
        help="Optuna search bounds of a tuned parameter (':log' for a log scale), repeatable",
    )
    e.add_argument(
        "--tune-sequences",
        type=_csv,
        default=None,
        help="training sequences (of --tune-dataset, else of the first benchmark); never reported ones",
    )
    e.add_argument("--tune-dataset", default=None, help="training benchmark name")
    e.add_argument("--tune-root", default=None, help="training benchmark root")
    add_dataset_options(e, "the training benchmark", "--tune-dataset-opt", "tune_dataset_opts")
    e.add_argument(
        "--objective",
        dest="tune_objective",
        choices=("precision", "success_rate", "auc", "vne"),
        default="precision",
        help="what tuning optimises on the training split (vne is minimised; default precision)",
    )
    e.add_argument(
        "--evaluate-best",
        dest="tune_evaluate_best",
        action="store_true",
        help="also score the best tuned config on the report split",
    )
    e.add_argument(
        "--visual-sequence", default=None, help="sequence of the response-map panels (default: chosen)"
    )
    e.add_argument("--visual-start", type=int, default=None, help="first frame of the panels")
    e.add_argument(
        "--visual-frames",
        type=int,
        default=6,
        help="consecutive frames in the response-map panels (default 6)",
    )
    e.add_argument(
        "--visual-max-end", type=int, default=None, help="panels end before this frame (re-tracking cost)"
    )
    e.add_argument("--skip", type=_csv, default=[], help="experiments 'all' leaves out")


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "experiment",
        help="the paper's Results experiments (overall, radar, continuity, drift, ablation, ...)",
        description="Run an experiment of the paper's Results section on any supported benchmark(s) and "
        "write its table (Markdown, CSV, LaTeX) and figures with the exact config.json beside them. Runs are "
        "cached per configuration hash (OUT/cache or --cache) and shared between experiments.",
    )
    sub = p.add_subparsers(dest="experiment", metavar="NAME", required=True)
    for name in NAMES:
        sp = sub.add_parser(name, help=HELP[name], description=HELP[name])
        _add_common(sp)
        sp.set_defaults(func=run)


def _selections(args: argparse.Namespace) -> list:
    from htnn.evaluation.specs import DatasetSpec, parse_assignments
    from htnn.experiments.cache import Selection

    roots = args.root
    if len(roots) not in (1, len(args.dataset)):
        raise ValueError(f"give one --root or one per dataset ({len(args.dataset)}), got {len(roots)}")
    if len(roots) == 1:
        roots = roots * len(args.dataset)
    options = parse_assignments(args.dataset_opts)
    sels = []
    for name, root in zip(args.dataset, roots, strict=True):
        ds = DatasetSpec(name, root, options, args.stride, args.loader)
        seqs = None
        if args.sequences:
            if len(args.dataset) == 1:
                seqs = tuple(s.split(":", 1)[1] if s.startswith(f"{name}:") else s for s in args.sequences)
            else:
                seqs = tuple(s.split(":", 1)[1] for s in args.sequences if s.startswith(f"{name}:"))
                plain = [s for s in args.sequences if ":" not in s]
                seqs = seqs + tuple(s for s in plain if s in ds.names()) or None
        sels.append(Selection(ds, seqs))
        sels[-1].names()  # validate now
    return sels


def build_context(args: argparse.Namespace, argv: list[str] | None = None):
    """The :class:`ExperimentContext` of parsed arguments."""
    from htnn.evaluation.specs import parse_assignments
    from htnn.experiments.cache import ResultCache
    from htnn.experiments.common import ExperimentContext

    if args.workers < 1 or args.stride < 1 or args.batch < 1:
        raise ValueError("--workers, --stride and --batch must be >= 1")
    for w in (args.weights, args.flynet_weights, args.hstnn_head):
        if w is not None and not Path(w).is_file():
            raise FileNotFoundError(f"checkpoint not found: {w}")
    out = Path(args.out)
    cache = ResultCache(
        args.cache or out / "cache",
        args.import_results,
        args.seed,
        args.workers,
        args.backend,
        progress=not args.no_progress,
        address=cluster_address(args),
        batch=args.batch,
    )
    factories = {}
    for item in args.factory:
        role, sep, target = item.partition("=")
        if not sep:
            raise ValueError(f"--factory expects ROLE=mod:func, got {item!r}")
        factories[role.strip()] = target.strip()
    return ExperimentContext(
        selections=_selections(args),
        out=out,
        cache=cache,
        weights=args.weights,
        flynet_weights=args.flynet_weights,
        hstnn_head=args.hstnn_head,
        params=parse_assignments(args.params),
        factories=factories,
        quick=args.quick,
        by_source=args.by_source,
        argv=argv if argv is not None else ["htnn"] + sys.argv[1:],
    )


def build_options(args: argparse.Namespace, ctx) -> object:
    """The :class:`AllOptions` of parsed arguments."""
    import dataclasses

    from htnn.evaluation.specs import DatasetSpec, parse_assignments
    from htnn.experiments.cache import Selection
    from htnn.experiments.report import AllOptions
    from htnn.experiments.sensitivity import parse_grids
    from htnn.experiments.tune import parse_ranges

    train = []
    if args.tune_dataset or args.tune_sequences:
        if args.tune_dataset:
            ds = DatasetSpec(
                args.tune_dataset,
                args.tune_root or ctx.selections[0].dataset.root,
                parse_assignments(args.tune_dataset_opts),
                args.stride,
                args.loader,
            )
        else:
            ds = ctx.selections[0].dataset
        train = [Selection(ds, tuple(args.tune_sequences) if args.tune_sequences else None)]
    strides = args.strides or ((1, 3) if args.quick else (1, 2, 3, 6))
    if args.resamples < 1 or not 0 < args.confidence < 1:
        raise ValueError("--resamples must be >= 1 and --confidence in (0, 1)")
    if min(strides) < 1:
        raise ValueError(f"--strides must be >= 1, got {','.join(map(str, strides))}")
    grids = parse_grids(args.grid)
    derived = {
        "strides": strides,
        "all_phases": not args.first_phase_only,
        "sens_grids": grids,
        "tune_grids": grids,
        "tune_ranges": parse_ranges(args.ranges),
        "tune_train": train,
        "tune_params": args.tune_params or [],
        "skip": tuple(args.skip),
    }
    # every other option is its flag's value: the flag's dest is the field's name
    given = {f.name: getattr(args, f.name) for f in dataclasses.fields(AllOptions) if f.name not in derived}
    return AllOptions(**given, **derived)


def run(args: argparse.Namespace) -> int:
    """Run ``htnn experiment NAME`` while holding OUT's lock. Bad input raises typed errors, which
    :func:`htnn.cli.main` reports as one line with exit code 2; Ctrl-C returns 130."""
    from htnn.evaluation.store import OutputLock
    from htnn.experiments.report import run_all, run_experiment

    try:
        ctx = build_context(args)
        opt = build_options(args, ctx)
        t0 = time.perf_counter()
        with OutputLock(ctx.out):
            if args.experiment == "all":
                run_all(ctx, opt)
                print(f"report: {Path(args.out) / 'report.md'} ({time.perf_counter() - t0:.0f} s)")
            else:
                res = run_experiment(args.experiment, ctx, opt)
                for t in res.printed:
                    print(t)
                if res.summary:
                    print(res.summary)
                for n in res.notes:
                    print(f"- {n}")
                for f in res.figures:
                    print(f"figure: {f}")
                print(
                    f"{args.experiment}: {res.out_dir} ({time.perf_counter() - t0:.0f} s, "
                    f"{ctx.cache.tracked} sequence runs tracked)"
                )
    except KeyboardInterrupt:
        signal.signal(signal.SIGINT, signal.SIG_IGN)  # one message, even if Ctrl-C is pressed again
        print(
            "\nhtnn experiment: interrupted; finished sequences are cached, rerun to resume", file=sys.stderr
        )
        return 130
    return 0
