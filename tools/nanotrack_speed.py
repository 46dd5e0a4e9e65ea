"""Frames per second of our NanoTrack (each engine) and of cv2.TrackerNano, on the same frames.

Frames are decoded once beforehand (decoding is not timed; OpenCV gets its BGR copy ready too). For each
thread count every tracker is initialised on frame 0 and then updated frame by frame, interleaved, so
all see the same machine load; a tracker's time is its ``update`` call: crop + network + decisions.
A second pass times our engines stage by stage (crop, backbone, head, post-processing).

    PYTHONPATH=src python tools/nanotrack_speed.py --threads 1 2
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import cv2
import numpy as np
import torch

from htnn.datasets.devdata import shared_root
from htnn.datasets.registry import open_sequence
from htnn.nanotrack import NanoTrackBranch, NanoTrackTracker, load_network
from htnn.nanotrack.boxes import to_opencv_rect
from htnn.nanotrack.network import ENGINES
from htnn.nanotrack.opencv import create_opencv_nano, has_opencv_nano

STAGES = ("crop", "backbone", "head", "post")


def interleaved_fps(engines: list[str], frames: list[np.ndarray], bgr: list[np.ndarray], box, threads: int):
    """Per tracker: seconds per update over frames 1 .. N-1, all trackers interleaved frame by frame."""
    ours = {f"ours-{e}": NanoTrackTracker(load_network(e, threads=threads)) for e in engines}
    seconds: dict[str, list[float]] = {name: [] for name in [*ours, "opencv"]}
    reference = create_opencv_nano() if has_opencv_nano() else None
    for tracker in ours.values():
        tracker.init(frames[0], box)
    if reference is None:
        seconds.pop("opencv")
    else:
        reference.init(bgr[0], to_opencv_rect(box))
    for i in range(1, len(frames)):
        for name, tracker in ours.items():
            start = time.perf_counter()
            tracker.update(frames[i])
            seconds[name].append(time.perf_counter() - start)
        if reference is not None:
            start = time.perf_counter()
            reference.update(bgr[i])
            seconds["opencv"].append(time.perf_counter() - start)
    return {name: np.asarray(s) for name, s in seconds.items()}


def stage_seconds(engine: str, frames: list[np.ndarray], box, threads: int) -> dict[str, np.ndarray]:
    """Per stage, seconds per frame of our tracker on ``engine`` (the calls ``update`` makes, timed apart)."""
    branch = NanoTrackBranch(load_network(engine, threads=threads))
    branch.init(frames[0], box)
    out: dict[str, list[float]] = {s: [] for s in STAGES}
    net = branch.network
    for image in frames[1:]:
        t0 = time.perf_counter()
        region = branch.search_region(image)
        t1 = time.perf_counter()
        features = net.search(region.crop)
        t2 = time.perf_counter()
        cls, reg = net.respond(branch.template, features)
        t3 = time.perf_counter()
        frame = branch.frame_from_outputs(cls, reg, region)
        branch.apply(frame.best_cell(), frame)
        t4 = time.perf_counter()
        for stage, (a, b) in zip(STAGES, [(t0, t1), (t1, t2), (t2, t3), (t3, t4)], strict=True):
            out[stage].append(b - a)
    return {s: np.asarray(v) for s, v in out.items()}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument(
        "--sequence", type=Path, default=None, help="sequence folder (default ../shared OTB/Crossing)"
    )
    ap.add_argument("--frames", type=int, default=120, help="frames to track (default 120)")
    ap.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--engines", nargs="+", choices=ENGINES, default=["onnx", "torch", "opencv"])
    ap.add_argument("--passes", type=int, default=3, help="interleaved passes; each tracker's best is kept")
    args = ap.parse_args(argv)

    folder = args.sequence
    if folder is None:
        shared = shared_root()
        if shared is None:
            print("no --sequence and no ../shared/data", file=sys.stderr)
            return 2
        folder = shared / "data" / "OTB" / "Crossing"
    seq = open_sequence(folder)
    n = min(len(seq), args.frames)
    frames = [seq.frame(i) for i in range(n)]
    bgr = [cv2.cvtColor(f, cv2.COLOR_RGB2BGR) for f in frames]
    box = seq.boxes[0]
    print(f"{seq.name}: {n} frames of {frames[0].shape[1]}x{frames[0].shape[0]}, {args.passes} passes")
    print(f"OpenCV {cv2.__version__}, torch {torch.__version__}")
    for threads in args.threads:
        cv2.setNumThreads(threads)
        torch.set_num_threads(threads)
        best: dict[str, float] = {}
        medians: dict[str, float] = {}
        for _ in range(args.passes):
            for name, s in interleaved_fps(args.engines, frames, bgr, box, threads).items():
                best[name] = max(best.get(name, 0.0), len(s) / float(s.sum()))
                medians[name] = min(medians.get(name, np.inf), float(np.median(s)))
        print()
        print(f"## {threads} thread(s): end to end (update call; frames decoded beforehand)")
        print()
        print("| tracker | frames/s (mean) | ms/frame (median) | vs opencv |")
        print("|---|---|---|---|")
        for name, fps in best.items():
            ratio = f"{fps / best['opencv']:.2f}x" if "opencv" in best else "-"
            print(f"| {name} | {fps:.1f} | {1e3 * medians[name]:.2f} | {ratio} |")
        print()
        print(f"## {threads} thread(s): our stages, ms/frame (median over frames; best of passes)")
        print()
        print("| engine | " + " | ".join(STAGES) + " | sum |")
        print("|---|" + "---|" * (len(STAGES) + 1))
        for engine in args.engines:
            per_stage = {s: np.inf for s in STAGES}
            for _ in range(args.passes):
                for stage, s in stage_seconds(engine, frames, box, threads).items():
                    per_stage[stage] = min(per_stage[stage], float(np.median(s)))
            cells = [f"{1e3 * per_stage[s]:.2f}" for s in STAGES]
            print(f"| {engine} | " + " | ".join(cells) + f" | {1e3 * sum(per_stage.values()):.2f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
