"""End-to-end tracker speed: crops, network, CANN and fusion (frame decoding excluded), per tracker and
precision.

Every tracker runs over the same decoded frames in one process, interleaved frame by frame, so the ratios
between trackers are measured under the same conditions.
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

__all__ = ["run_speed_benchmark", "format_speed_table", "stage_table", "time_trackers_on_sequence"]


def time_trackers_on_sequence(
    trackers: dict[str, Any], seq: Sequence, max_frames: int | None = None
) -> tuple[dict[str, np.ndarray], dict[str, float]]:
    """Track ``seq`` with every tracker, interleaved frame by frame on the same decoded frame.

    Interleaving puts every tracker under the same machine load at the same moment, so the ratios hold
    even on a busy machine. Returns per-tracker (boxes, seconds spent on frames 1..N-1; decoding the
    frame is not counted).
    """
    n = len(seq) if max_frames is None else min(len(seq), max_frames)
    boxes = {name: np.zeros((n, 4)) for name in trackers}
    seconds = dict.fromkeys(trackers, 0.0)
    for i in range(n):
        image = read_frame(seq.frame_paths[i])
        for name, tracker in trackers.items():
            start = time.perf_counter()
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
    variants: SequenceABC[tuple[str, str, dict[str, Any]]] = (),
    stages: bool = False,
) -> list[dict]:
    """Records ``{"tracker", "precision", "fps", "success_rate", "dtype", "frames", "seconds", ...}``.

    ``variants`` are ``(label, registry name, params)`` (``htnn.evaluation.runner.parse_variant``):
    registry trackers under their own labels with their own parameters over ``overrides``, timed in the
    same interleaved run as ``trackers`` (two settings of one tracker side by side); their records carry
    ``"base"`` and ``"params"``.

    ``precision`` is the mean precision at 20 px over the sequences (the toolkit's metric), ``dtype`` the
    network's arithmetic (bf16, fp32 or int8 for SiamFC; NanoTrack's networks run fp32, once whatever
    ``precisions`` asks), ``fps`` tracked frames (after the first) per second, end to end (crops, network,
    CANN, fusion; not frame decoding). Sequences default to the real ones of ``../shared/data``. All
    trackers and precisions run interleaved frame by frame. ``stages``: each record also gets
    ``"stages"``, milliseconds per tracked frame of each stage of :data:`htnn.stages.STAGES`.
    """
    from htnn.datasets.devdata import dev_sequences, shared_weights
    from htnn.datasets.registry import open_sequence
    from htnn.evaluation.runner import require_unique_labels
    from htnn.siamfc.network import resolve_precision
    from htnn.stages import StageClock
    from htnn.trackers.names import ANN_TRACKERS, NANOTRACK_VARIANTS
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
    require_unique_labels([*trackers, *(label for label, _, _ in variants)])
    setups = {name: (name, {}) for name in trackers}
    setups.update((label, (name, dict(params))) for label, name, params in variants)
    if not setups:
        raise ValueError("no trackers to time")
    nano = set(NANOTRACK_VARIANTS) | set(ANN_TRACKERS)
    keys = [(label, dtype) for dtype in precisions for label in setups if setups[label][0] not in nano]
    keys += [(label, "fp32") for label in setups if setups[label][0] in nano]

    def build(label: str, dtype: str) -> Any:
        name, params = setups[label]
        params = {**(overrides or {}), **params}
        params.pop("precision", None)  # the benchmark's own --precision decides
        if name in nano:  # NanoTrack's own (bundled) network; SiamFC's weights and precision do not apply
            return build_tracker(name, **params)
        return build_tracker(name, weights=weights, precision=dtype, **params)

    built = {f"{label}|{dtype}": build(label, dtype) for label, dtype in keys}
    clocks = {k: StageClock() for k in built}
    if stages:
        for k, tracker in built.items():
            tracker.attach_clock(clocks[k])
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
    for label, dtype in keys:
        k = f"{label}|{dtype}"
        records.append(
            {
                "tracker": label,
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
        if label not in trackers:  # a variant
            records[-1].update(base=setups[label][0], params=setups[label][1])
        if stages:
            records[-1]["stages"] = {s: 1e3 * v / max(frames, 1) for s, v in clocks[k].seconds.items()}
    return records


def format_speed_table(records: list[dict], baseline: str = "siamfc") -> str:
    """One row per tracker and dtype; the last column is its time per frame against ``baseline``'s
    (same dtype) less one, e.g. +10.0% for a tracker a tenth slower. Variants list their parameters."""
    head = f"cost vs {baseline}"
    width = max(16, *(len(r["tracker"]) for r in records)) if records else 16
    lines = [
        f"{'tracker':>{width}} {'dtype':>5} {'fps':>7} {'Pr@20':>6} {'SR@0.5':>6} {'frames':>7} {head:>15}"
    ]
    base = {r["dtype"]: r["fps"] for r in records if r["tracker"] == baseline}
    for r in records:
        extra = ""
        if r["dtype"] in base and r["tracker"] != baseline:
            extra = f"{base[r['dtype']] / r['fps'] - 1:+.1%}"
        setting = ""
        if "base" in r:
            params = ",".join(f"{k}={v}" for k, v in r["params"].items())
            setting = f"  ({r['base']}{': ' + params if params else ''})"
        lines.append(
            f"{r['tracker']:>{width}} {r['dtype']:>5} {r['fps']:>7.1f} {r['precision']:>6.3f} "
            f"{r['success_rate']:>6.3f} {r['frames']:>7d} {extra:>15}{setting}"
        )
    if any("stages" in r for r in records):
        lines += ["", stage_table(records)]
    return "\n".join(lines)


def stage_table(records: list[dict]) -> str:
    """Milliseconds per frame of each stage per tracker, and the share of the frame outside the network."""
    from htnn.stages import STAGES

    width = max(16, *(len(r["tracker"]) for r in records))
    head = " ".join(f"{s:>7}" for s in STAGES)
    lines = [f"{'ms per frame':>{width}} {'dtype':>5} {head} {'total':>7} {'not net':>8}"]
    for r in records:
        st = r.get("stages")
        if not st:
            continue
        total = sum(st.values())
        outside = (total - st.get("network", 0.0)) / total if total > 0 else float("nan")
        cells = " ".join(f"{st.get(s, 0.0):>7.2f}" for s in STAGES)
        lines.append(f"{r['tracker']:>{width}} {r['dtype']:>5} {cells} {total:>7.2f} {outside:>8.1%}")
    return "\n".join(lines)
