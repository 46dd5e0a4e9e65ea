"""Calibrate the score model of the adaptive trackers' sequential test (``SCORE_LLR`` of
``htnn.adaptive.comparison`` for SiamFC, ``SCORE_LLR_NANOTRACK`` of ``htnn.nanotrack.grid``).

Runs the ANN's own track (the branch alone on the CANN's grid, as the adaptive tracker runs it beside the
fused one) over every sequence of a generated split, records each frame's appearance score at its peak
and the IoU of its box with the ground truth, and prints the per-bin log-likelihood ratio
log p(r | IoU >= 0.5) / p(r | IoU = 0) of the score fraction r (the score against the first tracked
frame's). The frames are cached as JSON lines, so a second call only recomputes the table.

    htnn generate --out /tmp/gen_val200 --split val --sequences 200 --frames 50 --seed 3
    python tools/calibrate_scores.py --root /tmp/gen_val200 --subset val --branch siamfc \\
        --weights ../shared/weights/siamfc_original/siamfc_alexnet_original.pth --cache /tmp/calib_val.jsonl
    python tools/calibrate_scores.py --root /tmp/gen_val200 --subset val --branch nanotrack \\
        --cache /tmp/calib_val_nano.jsonl
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
from pathlib import Path

import numpy as np
from tqdm import tqdm

from htnn.adaptive.comparison import SCORE_LLR_EDGES, score_log_likelihood_ratio_table
from htnn.datasets.registry import load_dataset
from htnn.evaluation.metrics import iou as box_iou

_ARGS: argparse.Namespace | None = None
_TRACKER = None


#: A tracker of each branch's family whose ANN branch the calibration runs alone.
_VARIANT = {"siamfc": "siamfc", "nanotrack": "htnn_nano"}


def _track(name: str) -> tuple[str, list[tuple[float, float | None]]]:
    """One sequence's (appearance score at the peak, IoU with the ground truth or None where it is
    absent) per frame, of the ANN branch alone on the grid."""
    import torch

    from htnn.branch import argmax2d
    from htnn.trackers.registry import build_tracker

    global _TRACKER
    if _TRACKER is None:
        torch.set_num_threads(1)
        _TRACKER = build_tracker(_VARIANT[_ARGS.branch], weights=_ARGS.weights)
    branch = _TRACKER.branch
    seq = load_dataset("got10k", _ARGS.root, subset=_ARGS.subset)[name]
    branch.init(seq.frame(0), seq.boxes[0])
    rows = []
    for i in range(1, len(seq)):
        frame = branch.respond(seq.frame(i))
        loc = argmax2d(frame.S_A)
        box = branch.apply(loc, frame)
        truth = seq.boxes[i]
        iou = float(box_iou(box[None], truth[None])[0]) if np.isfinite(truth).all() else None
        rows.append((float(frame.score[loc]), iou))
    return name, rows


def main() -> None:
    global _ARGS
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--root", required=True, help="a generated benchmark (htnn generate)")
    parser.add_argument("--subset", default="val", help="its split: train, val or test")
    parser.add_argument("--branch", choices=sorted(_VARIANT), default="siamfc", help="the ANN branch")
    parser.add_argument("--weights", default=None, help="the branch's weights (default: the bundled ones)")
    parser.add_argument("--cache", required=True, type=Path, help="JSON-lines cache of the tracked frames")
    parser.add_argument("--workers", type=int, default=2, help="processes")
    _ARGS = parser.parse_args()
    if not _ARGS.cache.exists():
        names = load_dataset("got10k", _ARGS.root, subset=_ARGS.subset).names
        with mp.get_context("fork").Pool(_ARGS.workers) as pool, _ARGS.cache.open("w") as f:
            for result in tqdm(pool.imap_unordered(_track, names), total=len(names), desc="siamfc"):
                f.write(json.dumps(result) + "\n")
    on, off = [], []
    for line in _ARGS.cache.read_text().splitlines():
        _, rows = json.loads(line)
        first = rows[0][0]
        for score, iou in rows:
            if iou is None or 0.0 < iou < 0.5:
                continue  # unlabelled, or partly on the target: neither sample
            (on if iou >= 0.5 else off).append(score / first)
    table = score_log_likelihood_ratio_table(np.array(on), np.array(off))
    print(f"{len(on)} frames with IoU >= 0.5, {len(off)} with IoU 0")
    print("SCORE_LLR_EDGES =", SCORE_LLR_EDGES)
    name = "SCORE_LLR" if _ARGS.branch == "siamfc" else "SCORE_LLR_NANOTRACK"
    print(f"{name} =", tuple(round(float(v), 2) for v in table))


if __name__ == "__main__":
    main()
