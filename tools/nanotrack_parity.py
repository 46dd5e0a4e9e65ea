"""Parity of our NanoTrack with OpenCV's ``cv2.TrackerNano`` on every development sequence.

Both trackers start from each sequence's first ground-truth box and track every frame. Printed per
sequence (a Markdown table): frames, mean and minimum IoU between the two tracks (frames 1 .. N-1),
Pr / SR / AUC of each against the ground truth, and update speed; then the means and the acceptance
check (every sequence's mean IoU >= --min-iou, mean Pr and SR within --max-gap points of OpenCV's).

    PYTHONPATH=src python tools/nanotrack_parity.py --engine torch --csv /tmp/parity.csv
"""

from __future__ import annotations

import argparse
import csv
import io
import sys
import warnings
from pathlib import Path

import cv2
import numpy as np
import torch

from htnn.datasets.devdata import dev_sequence_dirs, shared_root
from htnn.datasets.registry import open_sequence
from htnn.files import atomic_write_text
from htnn.nanotrack import NanoTrackTracker, bundled_weights, load_network, weights_in
from htnn.nanotrack.network import ENGINES
from htnn.nanotrack.opencv import OpenCVNanoTracker, has_opencv_nano
from htnn.nanotrack.parity import ParityResult, compare_trackers

COLUMNS = [
    "sequence",
    "frames",
    "mean_iou",
    "min_iou",
    "ours_pr",
    "ours_sr",
    "ours_auc",
    "opencv_pr",
    "opencv_sr",
    "opencv_auc",
    "ours_fps",
    "opencv_fps",
]


def targets_of(folder: Path) -> list[int | None]:
    """The annotated targets of a folder: [1, 2, ...] where it has groundtruth_rect.<k>.txt, else [None]."""
    numbered = sorted(int(p.suffixes[0][1:]) for p in folder.glob("groundtruth_rect.*.txt"))
    return list(numbered) or [None]


def row_of(r: ParityResult) -> dict[str, object]:
    tracked = max(r.frames - 1, 1)
    return {
        "sequence": r.name,
        "frames": r.frames,
        "mean_iou": r.mean_iou,
        "min_iou": r.min_iou,
        "ours_pr": r.ours.precision,
        "ours_sr": r.ours.success_rate,
        "ours_auc": r.ours.auc,
        "opencv_pr": r.reference.precision,
        "opencv_sr": r.reference.success_rate,
        "opencv_auc": r.reference.auc,
        "ours_fps": tracked / r.ours_seconds if r.ours_seconds > 0 else float("nan"),
        "opencv_fps": tracked / r.reference_seconds if r.reference_seconds > 0 else float("nan"),
    }


def markdown_row(values: dict[str, object]) -> str:
    cells = []
    for key in COLUMNS:
        v = values[key]
        if isinstance(v, float):
            cells.append(f"{v:.1f}" if key.endswith("fps") else f"{v:.3f}")
        else:
            cells.append(str(v))
    return "| " + " | ".join(cells) + " |"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--data", type=Path, default=None, help="data folder laid out like ../shared/data")
    ap.add_argument("--engine", choices=ENGINES, default="torch")
    ap.add_argument("--weights", type=Path, default=None, help="folder with the v2 files (default: bundled)")
    ap.add_argument("--threads", type=int, default=1, help="threads for both trackers (default 1)")
    ap.add_argument("--frames", type=int, default=None, help="track only the first N frames of each")
    ap.add_argument("--sequences", nargs="*", default=None, help="only these names (e.g. Crossing Jogging-2)")
    ap.add_argument("--min-iou", type=float, default=0.95, help="per-sequence mean IoU to pass")
    ap.add_argument("--max-gap", type=float, default=0.5, help="allowed |mean Pr/SR difference| in points")
    ap.add_argument("--csv", type=Path, default=None, help="write the per-sequence rows here")
    args = ap.parse_args(argv)

    if not has_opencv_nano():
        print("this OpenCV build has no cv2.TrackerNano", file=sys.stderr)
        return 2
    root = args.data
    if root is None:
        shared = shared_root()
        if shared is None:
            print("no --data and no ../shared/data", file=sys.stderr)
            return 2
        root = shared / "data"
    cv2.setNumThreads(args.threads)
    torch.set_num_threads(args.threads)
    weights = weights_in(args.weights, "v2") if args.weights else bundled_weights()
    network = load_network(args.engine, weights, threads=args.threads)

    print(
        f"engine {args.engine}, {args.threads} thread(s), OpenCV {cv2.__version__}, torch {torch.__version__}"
    )
    print()
    print("| " + " | ".join(COLUMNS) + " |")
    print("|" + "---|" * len(COLUMNS))
    rows: list[dict[str, object]] = []
    for folder in dev_sequence_dirs(root):
        for target in targets_of(folder):
            name = folder.name if target is None else f"{folder.name}-{target}"
            if args.sequences and name not in args.sequences:
                continue
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", UserWarning)  # Dudek's clipped frame range is expected
                seq = open_sequence(folder, target=target)
            result = compare_trackers(
                seq, NanoTrackTracker(network), OpenCVNanoTracker(weights), args.frames, name
            )
            rows.append(row_of(result))
            print(markdown_row(rows[-1]), flush=True)
    if not rows:
        print("no sequences matched", file=sys.stderr)
        return 2

    means = {k: float(np.mean([float(r[k]) for r in rows])) for k in COLUMNS[2:]}
    print(
        markdown_row(
            {"sequence": f"**mean ({len(rows)})**", "frames": sum(int(r["frames"]) for r in rows)} | means
        )
    )
    worst = min(rows, key=lambda r: float(r["mean_iou"]))
    gap_pr = 100 * (means["ours_pr"] - means["opencv_pr"])
    gap_sr = 100 * (means["ours_sr"] - means["opencv_sr"])
    ok = (
        float(worst["mean_iou"]) >= args.min_iou
        and abs(gap_pr) <= args.max_gap
        and abs(gap_sr) <= args.max_gap
    )
    print()
    print(f"lowest per-sequence mean IoU: {float(worst['mean_iou']):.4f} ({worst['sequence']})")
    print(f"mean Pr ours {means['ours_pr']:.4f} vs OpenCV {means['opencv_pr']:.4f} ({gap_pr:+.2f} points)")
    print(f"mean SR ours {means['ours_sr']:.4f} vs OpenCV {means['opencv_sr']:.4f} ({gap_sr:+.2f} points)")
    print(
        f"parity {'PASSED' if ok else 'FAILED'} (mean IoU >= {args.min_iou}, gaps <= {args.max_gap} points)"
    )

    if args.csv:
        buffer = io.StringIO()
        writer = csv.DictWriter(buffer, fieldnames=COLUMNS, lineterminator="\n")
        writer.writeheader()
        writer.writerows(rows)
        atomic_write_text(args.csv, buffer.getvalue())
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
