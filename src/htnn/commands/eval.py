"""``htnn eval``: run trackers over a benchmark, resumably and in parallel, and report the metrics."""

from __future__ import annotations

import argparse
import sys

__all__ = ["register", "run", "parse_trackers"]


def _csv_list(text: str) -> list[str]:
    return [t.strip() for t in text.split(",") if t.strip()]


def parse_trackers(
    tokens: list[str], params: dict, weights: str | None, variants: list[str] | None = None
) -> list:
    """Tracker tokens: a registry name (``htnn``), an import path (``pkg.mod:factory``) or
    ``LABEL=TARGET`` to name the result directory; every tracker gets the same ``params`` and ``weights``.
    ``variants`` (``LABEL=NAME:P=V,...``, see ``parse_variant``) add registry trackers under their own
    labels, their parameters over ``params`` (``run_evaluation`` refuses a label given twice)."""
    from htnn.evaluation.runner import TrackerSpec, parse_variant

    specs = []
    for text in variants or ():
        label, name, own = parse_variant(text)
        specs.append(TrackerSpec(label, None, {**params, **own}, weights, base=name))
    for tok in tokens:
        label, sep, target = tok.partition("=")
        if not sep:
            label, target = "", tok
        if ":" in target:
            specs.append(TrackerSpec(label or target.rsplit(":", 1)[1], target, dict(params), weights))
        elif label:
            raise ValueError(f"a tracker label needs an import path target 'mod:factory', got {tok!r}")
        else:
            specs.append(TrackerSpec(target, None, dict(params), weights))
    return specs


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "eval",
        help="evaluate trackers on a benchmark (Pr, SR, AUC, VNE; resumable, parallel)",
        description=(
            "Track every sequence of a benchmark with each tracker, writing got10k-toolkit result files "
            "under OUT/results, then OUT/summary.json, per_sequence.csv, per_attribute.csv, drift.json and "
            "precision/success plots. Rerunning the same command resumes; finished sequences are kept."
        ),
    )
    p.add_argument("--dataset", required=True, help="benchmark name (htnn.datasets.registry)")
    p.add_argument("--root", required=True, help="benchmark root folder")
    p.add_argument(
        "--trackers",
        default=[],
        type=_csv_list,
        help="comma-separated tracker names, import paths 'mod:factory', or LABEL=mod:factory",
    )
    p.add_argument(
        "--variant",
        dest="variants",
        action="append",
        default=[],
        metavar="LABEL=NAME:P=V,...",
        help="a registry tracker under its own label with its own parameters (over --set), repeatable: "
        "e.g. --variant steps=htnn_adaptive:adapt_steps=true runs beside --trackers htnn_adaptive",
    )
    p.add_argument("--weights", default=None, help="SiamFC checkpoint (.pth) passed to every tracker")
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--sequences", type=_csv_list, default=None, help="comma-separated subset of sequences")
    p.add_argument("--workers", type=int, default=1, help="parallel workers (1 = in-process)")
    p.add_argument("--backend", choices=("local", "dask", "ray"), default="local")
    p.add_argument(
        "--set",
        dest="params",
        action="append",
        default=[],
        metavar="PARAM=VALUE",
        help="tracker parameter (int/float/bool/str), repeatable",
    )
    p.add_argument(
        "--dataset-opt",
        dest="dataset_opts",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="dataset loader option (e.g. subset=val), repeatable",
    )
    p.add_argument("--stride", type=int, default=1, help="use every K-th frame (frame-rate subsampling)")
    p.add_argument(
        "--stride-offset",
        type=int,
        default=0,
        help="first frame of the subsampling, 0..K-1 (its phase; `htnn compare --average` pools phases)",
    )
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--force", action="store_true", help="discard results of another configuration in OUT")
    p.add_argument(
        "--export",
        choices=("got10k", "trackingnet"),
        default=None,
        help="also write server submission zips under OUT/export/",
    )
    first = p.add_mutually_exclusive_group()
    first.add_argument(
        "--skip-first",
        dest="skip_first",
        action="store_true",
        default=None,
        help="exclude frame 0 from Pr/SR/AUC (default: only for GOT-10k)",
    )
    first.add_argument("--keep-first", dest="skip_first", action="store_false")
    p.add_argument("--loader", default=None, help=argparse.SUPPRESS)  # 'mod:func' dataset loader (tests)
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from htnn.evaluation.runner import (
        BackendUnavailableError,
        ConfigMismatchError,
        DatasetSpec,
        parse_assignments,
        run_evaluation,
    )

    try:
        params = parse_assignments(args.params)
        options = parse_assignments(args.dataset_opts)
    except ValueError as exc:
        print(f"htnn eval: {exc}", file=sys.stderr)
        return 2
    if args.stride < 1 or args.workers < 1:
        print("htnn eval: --stride and --workers must be >= 1", file=sys.stderr)
        return 2
    try:
        trackers = parse_trackers(args.trackers, params, args.weights, args.variants)
    except ValueError as exc:
        print(f"htnn eval: {exc}", file=sys.stderr)
        return 2
    if not 0 <= args.stride_offset < args.stride:
        print(f"htnn eval: --stride-offset must be in [0, {args.stride})", file=sys.stderr)
        return 2
    dataset = DatasetSpec(args.dataset, args.root, options, args.stride, args.loader, args.stride_offset)
    try:
        summary = run_evaluation(
            dataset,
            trackers,
            args.out,
            sequences=args.sequences,
            workers=args.workers,
            backend=args.backend,
            seed=args.seed,
            force=args.force,
            skip_first=args.skip_first,
            progress=not args.no_progress,
            export=args.export,
        )
    except KeyboardInterrupt:
        print(
            f"\nhtnn eval: interrupted; finished sequences are saved under {args.out}/results; "
            "rerun the same command to resume",
            file=sys.stderr,
        )
        return 130
    except (ConfigMismatchError, BackendUnavailableError, KeyError, ValueError, TypeError, OSError) as exc:
        print(f"htnn eval: {exc}", file=sys.stderr)
        return 2
    for name, s in summary["trackers"].items():
        vals = " ".join(
            f"{k}={s[k]:.3f}" if s[k] is not None else f"{k}=n/a"
            for k in ("precision", "success_rate", "auc", "vne", "fps")
        )
        print(f"{name}: {s['sequences']} sequences, {s['frames']} frames, {vals}")
    print(f"results in {args.out}")
    return 0
