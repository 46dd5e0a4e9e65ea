"""End-to-end tracker speed: frame decoding, crops, network, CANN and fusion, per tracker and precision.

Every tracker runs over the same frames in one process, one after another, so the ratios between
trackers are measured under the same conditions.
"""

from __future__ import annotations

import time
import warnings
from collections.abc import Sequence as SequenceABC
from pathlib import Path
from typing import Any

import numpy as np
import torch
from tqdm import tqdm

from htnn.datasets.base import Sequence, read_frame
from htnn.evaluation.metrics import evaluate_sequence

__all__ = ["run_speed_benchmark", "format_speed_table", "time_trackers_on_sequence"]


def time_trackers_on_sequence(
    trackers: dict[str, Any], seq: Sequence, max_frames: int | None = None
) -> tuple[dict[str, np.ndarray], dict[str, float]]:
    """Track ``seq`` with every tracker, interleaved frame by frame, each reading its frame from disk.

    Interleaving puts every tracker under the same machine load at the same moment, so the ratios hold
    even on a busy machine. Returns per-tracker (boxes, seconds spent on frames 1..N-1).
    """
    n = len(seq) if max_frames is None else min(len(seq), max_frames)
    boxes = {name: np.zeros((n, 4)) for name in trackers}
    seconds = dict.fromkeys(trackers, 0.0)
    for i in range(n):
        for name, tracker in trackers.items():
            start = time.perf_counter()
            image = read_frame(seq.frame_paths[i])
            if i == 0:
                tracker.init(image, seq.boxes[0])
                boxes[name][0] = seq.boxes[0]
            else:
                boxes[name][i] = tracker.update(image)
                seconds[name] += time.perf_counter() - start
    return boxes, seconds


def run_speed_benchmark(
    trackers: SequenceABC[str] = ("siamfc", "htnn"),
    weights: str | Path | None = None,
    sequences: SequenceABC[str | Path] | None = None,
    max_frames: int | None = None,
    precisions: SequenceABC[str] = ("auto",),
    threads: int | None = None,
    overrides: dict[str, Any] | None = None,
) -> list[dict]:
    """Records ``{"tracker", "precision", "fps", "success_rate", "dtype", "frames", "seconds", ...}``.

    ``precision`` is the mean precision at 20 px over the sequences (the toolkit's metric), ``dtype`` the
    network's arithmetic (bf16, fp32 or int8), ``fps`` tracked frames (after the first) per second, end to end
    (frame decoding, crops, network, CANN, fusion). Sequences default to the real ones of
    ``../shared/data``. All trackers and precisions run interleaved frame by frame.
    """
    from htnn.datasets.devdata import dev_sequences, shared_weights
    from htnn.datasets.registry import open_sequence
    from htnn.siamfc.network import resolve_precision
    from htnn.trackers.registry import build_tracker

    if threads:
        torch.set_num_threads(threads)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        seqs = [open_sequence(p) for p in sequences] if sequences else dev_sequences()
    if not seqs:
        raise FileNotFoundError("no sequences: pass --sequences DIR ... (../shared/data is not present)")
    if weights is None:
        weights = shared_weights()
    precisions = list(dict.fromkeys(resolve_precision(p) for p in precisions))  # "auto" -> what runs
    keys = [(name, dtype) for dtype in precisions for name in trackers]
    built = {
        f"{name}|{dtype}": build_tracker(name, weights=weights, precision=dtype, **(overrides or {}))
        for name, dtype in keys
    }
    frames = 0
    seconds = dict.fromkeys(built, 0.0)
    prec: dict[str, list[float]] = {k: [] for k in built}
    succ: dict[str, list[float]] = {k: [] for k in built}
    for seq in tqdm(seqs, desc="speed benchmark", unit="seq"):
        boxes, secs = time_trackers_on_sequence(built, seq, max_frames)
        n = len(next(iter(boxes.values())))
        frames += n - 1  # the first frame is initialisation, not tracking
        for k in built:
            seconds[k] += secs[k]
            m = evaluate_sequence(boxes[k], seq.boxes[:n])
            prec[k].append(m.precision)
            succ[k].append(m.success_rate)
    records = []
    for name, dtype in keys:
        k = f"{name}|{dtype}"
        records.append(
            {
                "tracker": name,
                "precision": float(np.nanmean(prec[k])),
                "fps": frames / seconds[k] if seconds[k] > 0 else float("nan"),
                "success_rate": float(np.nanmean(succ[k])),
                "dtype": dtype,
                "frames": frames,
                "seconds": seconds[k],
                "sequences": len(seqs),
                "threads": torch.get_num_threads(),
            }
        )
    return records


def format_speed_table(records: list[dict]) -> str:
    lines = [
        f"{'tracker':>16} {'dtype':>5} {'fps':>7} {'Pr@20':>6} {'SR@0.5':>6} {'frames':>7} "
        f"{'cost vs siamfc':>15}"
    ]
    base = {r["dtype"]: r["fps"] for r in records if r["tracker"] == "siamfc"}
    for r in records:
        extra = ""
        if r["dtype"] in base and r["tracker"] != "siamfc":
            extra = f"{base[r['dtype']] / r['fps'] - 1:+.1%}"
        lines.append(
            f"{r['tracker']:>16} {r['dtype']:>5} {r['fps']:>7.1f} {r['precision']:>6.3f} "
            f"{r['success_rate']:>6.3f} {r['frames']:>7d} {extra:>15}"
        )
    return "\n".join(lines)
