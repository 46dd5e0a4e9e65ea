"""Calibrate rule 8's score model (htnn.adaptive.SCORE_LLR, SCORE_LLR_AGREED) on a generated split.

Runs ANN^SiamFC over every sequence, records each frame's raw peak score and the IoU of its box with the
ground truth, and prints the per-bin log-likelihood ratio log p(r | IoU >= 0.5) / p(r | IoU = 0) of the
score fraction r. ``--reference first``: r against the first tracked frame's score (SCORE_LLR).
``--reference agreed``: r against the median score of the K frames before a test start p, for every p
within the horizon before the frame (p >= 1) whose K frames held the target (median IoU >= 0.5: the
test asks which of two tracks holds the target they shared), each frame weighted 1 / (number of such p)
(SCORE_LLR_AGREED; ``htnn.adaptive``, rule 8). The frames are cached as JSON lines, so a second call
only recomputes the table.

    python docs/results/adaptive/tuning/calibrate_scores.py --root /tmp/gen_val200 --subset val \\
        --weights ../shared/weights/siamfc_original/siamfc_alexnet_original.pth \\
        --cache /tmp/calib_val.jsonl [--reference agreed --reference-frames 15 --horizon 15]
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from htnn.adaptive import SCORE_LLR_EDGES, score_log_likelihood_ratio_table
from htnn.datasets.registry import load_dataset
from htnn.trackers.registry import build_tracker

_ARGS: argparse.Namespace | None = None
_TRACKER = None


def _iou(a: np.ndarray, b: np.ndarray) -> float:
    x1, y1 = max(a[0], b[0]), max(a[1], b[1])
    x2, y2 = min(a[0] + a[2], b[0] + b[2]), min(a[1] + a[3], b[1] + b[3])
    inter = max(0.0, x2 - x1) * max(0.0, y2 - y1)
    return float(inter / (a[2] * a[3] + b[2] * b[3] - inter))


def _track(name: str) -> tuple[str, list[tuple[float, float | None]]]:
    global _TRACKER
    if _TRACKER is None:
        torch.set_num_threads(1)
        _TRACKER = build_tracker("siamfc", weights=_ARGS.weights, record=True)
    seq = load_dataset("got10k", _ARGS.root, subset=_ARGS.subset)[name]
    _TRACKER.init(seq.frame(0), seq.boxes[0])
    rows = []
    for i in range(1, len(seq)):
        box = _TRACKER.update(seq.frame(i))
        truth = seq.boxes[i]
        rows.append(
            (_TRACKER.diagnostics[-1].score_ann, _iou(box, truth) if np.isfinite(truth).all() else None)
        )
    return name, rows


def main() -> None:
    global _ARGS
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--root", required=True)
    parser.add_argument("--subset", default="val")
    parser.add_argument("--weights", required=True)
    parser.add_argument("--cache", required=True, type=Path)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--reference", choices=("first", "agreed"), default="first")
    parser.add_argument("--reference-frames", type=int, default=15, help="K of the agreed reference")
    parser.add_argument("--horizon", type=int, default=15, help="test starts considered before a frame")
    _ARGS = parser.parse_args()
    if not _ARGS.cache.exists():
        names = load_dataset("got10k", _ARGS.root, subset=_ARGS.subset).names
        with mp.get_context("fork").Pool(_ARGS.workers) as pool, _ARGS.cache.open("w") as f:
            for result in tqdm(pool.imap_unordered(_track, names), total=len(names), desc="siamfc"):
                f.write(json.dumps(result) + "\n")
    on, off, on_w, off_w = [], [], [], []
    for line in _ARGS.cache.read_text().splitlines():
        _, rows = json.loads(line)
        scores = np.array([score for score, _ in rows], float)
        ious = np.array([-1.0 if iou is None else iou for _, iou in rows])  # unlabelled: not on the target
        start_reference = [None]  # per test start p >= 1: the median of the K frames before p, if usable
        for p in range(1, len(rows)):
            window = slice(max(0, p - _ARGS.reference_frames), p)
            median = np.median(scores[window])
            held = np.median(ious[window]) >= 0.5  # the shared frames held the target
            start_reference.append(median if held and median > 0 else None)
        for t, (score, iou) in enumerate(rows):
            if iou is None or 0.0 < iou < 0.5:
                continue
            if _ARGS.reference == "first":
                references = [scores[0]]
            else:  # a test started at p in (t - horizon, t], against the median of the K frames before p
                starts = range(max(1, t - _ARGS.horizon + 1), t + 1)
                references = [start_reference[p] for p in starts if start_reference[p] is not None]
                if not references:
                    continue
            fractions = [score / r for r in references]
            weights = [1.0 / len(fractions)] * len(fractions)
            (on if iou >= 0.5 else off).extend(fractions)
            (on_w if iou >= 0.5 else off_w).extend(weights)
    table = score_log_likelihood_ratio_table(
        np.array(on), np.array(off), on_weights=np.array(on_w), elsewhere_weights=np.array(off_w)
    )
    print(
        f"{sum(on_w):.0f} frames with IoU >= 0.5, {sum(off_w):.0f} with IoU 0 ({_ARGS.reference} reference)"
    )
    print("SCORE_LLR_EDGES =", SCORE_LLR_EDGES)
    print(
        "SCORE_LLR_AGREED =" if _ARGS.reference == "agreed" else "SCORE_LLR =",
        tuple(round(float(v), 2) for v in table),
    )


if __name__ == "__main__":
    main()
