"""``htnn compare``: one tracker against a baseline over the same sequences, by group, with intervals."""

from __future__ import annotations

import argparse
import csv
import dataclasses
import io
import json
from pathlib import Path

from htnn.commands.eval import add_dataset_options, finite_float


def _run(args: argparse.Namespace) -> int:
    from htnn.evaluation.compare import (
        METRICS,
        compare,
        format_resolution,
        format_table,
        load_groups,
        load_per_sequence,
    )
    from htnn.evaluation.specs import parse_assignments
    from htnn.files import atomic_write_text

    if args.resamples < 1:
        raise ValueError(f"--resamples must be >= 1, got {args.resamples}")
    if not 0 <= args.decimals <= 12:
        raise ValueError(f"--decimals must be in 0..12, got {args.decimals}")
    results = load_per_sequence(args.runs, average=args.average)
    tags = None
    if args.dataset:
        if not args.root:
            raise ValueError("--dataset needs --root (the benchmark folder) for the sequences' tags")
        from htnn.datasets.registry import load_dataset

        ds = load_dataset(args.dataset, args.root, **parse_assignments(args.dataset_opts))
        sequences = {name: ds[name] for name in ds.names}
        tags = {name: seq.attributes for name, seq in sequences.items()}
    if args.divergence is not None:
        if not args.divergence > 0:
            raise ValueError(f"--divergence must be > 0 pixels, got {args.divergence}")
        if tags is None:
            raise ValueError("--divergence needs --dataset and --root (the ground truth)")
        _print_divergence(args, sequences)
    columns = [c for c in args.by.split(",") if c] if args.by else None
    groups = load_groups(args.attributes, columns, tags)
    rows = compare(results, args.tracker, args.baseline, groups, args.confidence, args.resamples, args.seed)
    print(format_table(rows, args.tracker, args.baseline, args.decimals, args.tolerance))
    if args.resolution is not None:
        if not args.resolution > 0:
            raise ValueError(f"--resolution must be > 0 points, got {args.resolution}")
        print()
        print(format_resolution(rows, args.resolution, args.decimals))
    if args.csv:
        buf = io.StringIO(newline="")
        w = csv.writer(buf)
        head = ["group", "metric", "n", args.baseline, args.tracker, "difference", "low", "high"]
        w.writerow([*head, "lower", "higher", "sd"])
        for r in rows:
            for m in METRICS:
                d = r.get(m)
                if d is not None:
                    values = [d.n, d.baseline, d.tracker, d.mean, d.low, d.high, d.lower, d.higher, d.sd]
                    w.writerow([r["group"], m, *values])
        atomic_write_text(args.csv, buf.getvalue())
    if args.json:
        data = {
            "tracker": args.tracker,
            "baseline": args.baseline,
            "confidence": args.confidence,
            "runs": [str(Path(p)) for p in args.runs],
            "groups": [
                {"group": r["group"], **{m: dataclasses.asdict(r[m]) for m in METRICS if m in r}}
                for r in rows
            ],
        }
        atomic_write_text(args.json, json.dumps(data, indent=2) + "\n")
    return 0


def _print_divergence(args: argparse.Namespace, sequences: dict) -> None:
    from htnn.evaluation.divergence import divergences, load_boxes, summarise
    from htnn.evaluation.metrics import absent_mask

    tracks = {
        name: (
            load_boxes(args.runs, args.tracker, name),
            load_boxes(args.runs, args.baseline, name),
            seq.boxes,
            absent_mask(seq),
        )
        for name, seq in sequences.items()
    }
    items = divergences(tracks, args.divergence)
    s = summarise(items, len(tracks))
    print(
        f"divergence (centres > {args.divergence:g} px apart): {s.diverging} of {s.sequences} sequences; "
        f"at the onset {args.tracker} closer to the ground truth in {s.tracker_closer}, {args.baseline} in "
        f"{s.baseline_closer}, ties {s.ties} (sign test p = {s.p_value:.3g}); median centre error there "
        f"{s.median_error_tracker:.1f} vs {s.median_error_baseline:.1f} px"
    )
    big = sorted(
        (d for d in items if abs(d.precision_difference) > 0.1), key=lambda d: d.precision_difference
    )
    if big:
        print(f"| sequence | onset frame | {args.tracker} error | {args.baseline} error | Pr difference |")
        print("|---|---|---|---|---|")
        for d in big:
            print(
                f"| {d.sequence} | {d.frame} | {d.error_tracker:.1f} | {d.error_baseline:.1f} | "
                f"{100 * d.precision_difference:+.1f} |"
            )
    print()


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "compare",
        help="paired comparison of two trackers (mean difference and bootstrap interval, by group)",
        description="Per-sequence differences tracker - baseline (precision, success rate) from `htnn eval` "
        "output folders, averaged over all sequences and over each group, with a percentile bootstrap "
        "interval over sequences. Groups: the columns of an attributes CSV (the generated benchmark's "
        "<root>/<split>/attributes.csv) and/or the benchmark's own tags (--dataset/--root).",
    )
    p.add_argument("runs", nargs="+", help="`htnn eval --out` folders (or per_sequence.csv files)")
    p.add_argument(
        "--average",
        action="store_true",
        help="average a sequence's values over the runs that hold it (e.g. the phases of one stride)",
    )
    p.add_argument("--tracker", required=True, help="the tracker compared")
    p.add_argument("--baseline", required=True, help="the reference tracker")
    p.add_argument("--attributes", default=None, help="CSV with a 'name' column and attribute columns")
    p.add_argument("--by", default=None, help="attribute columns to group by (comma-separated; default all)")
    p.add_argument("--dataset", default=None, help="also group by this benchmark's sequence tags")
    p.add_argument("--root", default=None, help="the benchmark folder for --dataset")
    add_dataset_options(p, "--dataset")
    p.add_argument(
        "--divergence",
        type=finite_float,
        default=None,
        metavar="PX",
        help="also report where the two trackers' centres first part by more than PX pixels and which was "
        "closer to the ground truth there (needs --dataset/--root)",
    )
    p.add_argument("--confidence", type=finite_float, default=0.9, help="interval level (default 0.9)")
    p.add_argument("--resamples", type=int, default=9999, help="bootstrap resamples (default 9999)")
    p.add_argument("--seed", type=int, default=0, help="bootstrap seed")
    p.add_argument("--decimals", type=int, default=1, help="decimals of the points in the table (default 1)")
    p.add_argument(
        "--tolerance",
        type=finite_float,
        default=None,
        metavar="POINTS",
        help="mark the groups whose mean Pr or SR difference is below -POINTS and list them (e.g. 0.5)",
    )
    p.add_argument(
        "--resolution",
        type=finite_float,
        default=None,
        metavar="POINTS",
        help="also print, per group, the per-sequence differences' spread, the mean's standard error and "
        "how many sequences of that spread an interval of --confidence needs to be +-POINTS wide",
    )
    p.add_argument("--csv", default=None, help="write the rows as CSV")
    p.add_argument("--json", default=None, help="write the rows as JSON")
    p.set_defaults(func=_run)
