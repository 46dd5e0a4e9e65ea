"""The NanoTrack family against ANN^NanoTrack at several strides: paired differences with intervals.

Reads ``htnn eval`` output folders (one per stride phase) and writes one Markdown table: for every stride
and every tracker, the mean over sequences of tracker - baseline on Pr@20px, SR@IoU0.5, AUC (points) and
VNE (px, lower is better), its 90 % percentile bootstrap interval over sequences (seeded), and on how many
sequences the tracker is higher / lower. The phases of one stride are pooled per sequence (their mean), so
each sequence stays one paired sample.

    python tools/nanotrack_family.py --stride 1 RUN_S1 --stride 2 RUN_S2_O0 RUN_S2_O1 ... \
        --baseline nanotrack --out table.md [--csv pooled.csv]
"""

from __future__ import annotations

import argparse
import csv
import sys
from pathlib import Path

from htnn.evaluation.compare import load_per_sequence, paired_difference

METRICS = ("precision", "success_rate", "auc", "vne")
HEADER = ("Pr@20px (pts)", "SR@IoU0.5 (pts)", "AUC (pts)", "VNE (px, lower is better)")


def _cell(tracker: list[float], baseline: list[float], metric: str) -> str:
    d = paired_difference(tracker, baseline, seed=0)
    scale, digits = (1.0, 2) if metric == "vne" else (100.0, 1)
    mean, low, high = (f"{scale * v:+.{digits}f}" for v in (d.mean, d.low, d.high))
    return f"{mean} [{low}, {high}] ({d.higher}/{d.lower})"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument(
        "--stride",
        nargs="+",
        action="append",
        required=True,
        metavar=("K", "RUN"),
        help="a stride and the eval folders of its phases (repeatable)",
    )
    parser.add_argument("--baseline", default="nanotrack", help="the tracker every other is compared with")
    parser.add_argument(
        "--pair",
        action="append",
        default=[],
        metavar="TRACKER:BASELINE",
        help="an extra comparison (repeatable), e.g. htnn_adaptive_nano:htnn_nano",
    )
    parser.add_argument("--out", type=Path, required=True, help="the Markdown table to write")
    parser.add_argument("--csv", type=Path, default=None, help="also write the pooled per-sequence values")
    args = parser.parse_args(argv)

    lines = [
        "| stride | tracker - baseline | n | " + " | ".join(HEADER) + " |",
        "|---|---|---|" + "---|" * len(HEADER),
    ]
    pooled_rows: list[list[object]] = []
    for entry in args.stride:
        if len(entry) < 2 or not entry[0].isdigit():
            parser.error(f"--stride wants K RUN [RUN ...], got {' '.join(entry)}")
        stride, runs = int(entry[0]), [Path(r) for r in entry[1:]]
        values = load_per_sequence(runs, average=True, metrics=METRICS)
        if args.baseline not in values:
            parser.error(f"stride {stride}: no {args.baseline} results in {', '.join(map(str, runs))}")
        pairs = [(t, args.baseline) for t in sorted(values) if t != args.baseline]
        pairs += [tuple(p.split(":", 1)) for p in args.pair]
        for tracker, baseline in pairs:
            if tracker not in values or baseline not in values:
                continue
            names = sorted(set(values[tracker]) & set(values[baseline]))
            cells = [
                _cell([values[tracker][q][m] for q in names], [values[baseline][q][m] for q in names], m)
                for m in METRICS
            ]
            lines.append(f"| {stride} | {tracker} - {baseline} | {len(names)} | " + " | ".join(cells) + " |")
        for tracker in sorted(values):
            for q, row in sorted(values[tracker].items()):
                pooled_rows.append([stride, tracker, q, *(row[m] for m in METRICS)])

    args.out.write_text("\n".join(lines) + "\n")
    if args.csv is not None:
        with open(args.csv, "w", newline="") as fh:
            writer = csv.writer(fh)
            writer.writerow(["stride", "tracker", "sequence", *METRICS])
            writer.writerows(pooled_rows)
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
