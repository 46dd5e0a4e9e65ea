"""The NanoTrack family against ANN^NanoTrack at several strides: paired differences with intervals.

Reads ``htnn eval`` output folders (one per stride phase) and writes the paired-differences table of
``htnn experiment paired`` (:mod:`htnn.experiments.paired`) for them: for every stride, every tracker
against its ANN baseline, the ablation steps against each other and adaptive fusion against its hybrid,
on Pr@20px, SR@IoU0.5, AUC (points) and VNE (px, lower is better), each with its 90 % percentile bootstrap
interval over sequences (seeded). The phases of one stride are pooled per sequence (their mean), so each
sequence stays one paired sample.

    python tools/nanotrack_family.py --stride 1 RUN_S1 --stride 2 RUN_S2_O0 RUN_S2_O1 ... \
        --out table.md [--csv pooled.csv]
"""

from __future__ import annotations

import argparse
import csv
import sys
from pathlib import Path

from htnn.evaluation.compare import load_per_sequence
from htnn.experiments.paired import ALL, METRIC_KEYS, difference_rows, difference_table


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
    parser.add_argument("--out", type=Path, required=True, help="the Markdown table to write")
    parser.add_argument("--csv", type=Path, default=None, help="also write the pooled per-sequence values")
    args = parser.parse_args(argv)

    values: dict[int, dict[str, dict[str, dict[str, float]]]] = {}
    for entry in args.stride:
        if len(entry) < 2 or not entry[0].isdigit():
            parser.error(f"--stride wants K RUN [RUN ...], got {' '.join(entry)}")
        values[int(entry[0])] = load_per_sequence(entry[1:], average=True, metrics=METRIC_KEYS)
    groups = {k: {ALL: sorted({q for seqs in v.values() for q in seqs})} for k, v in values.items()}
    table = difference_table(
        difference_rows(values, groups, seed=0), "Paired differences, tracker - baseline", stride_column=True
    )
    args.out.write_text(table.markdown() + "\n")
    if args.csv is not None:
        with open(args.csv, "w", newline="") as fh:
            writer = csv.writer(fh)
            writer.writerow(["stride", "tracker", "sequence", *METRIC_KEYS])
            for stride, per_tracker in values.items():
                for tracker in sorted(per_tracker):
                    for q, row in sorted(per_tracker[tracker].items()):
                        writer.writerow([stride, tracker, q, *(row[m] for m in METRIC_KEYS)])
    print(table.markdown())
    return 0


if __name__ == "__main__":
    sys.exit(main())
