"""Record, or check against a recording, the boxes of trackers on the real development sequences.

A refactoring that must not change what any tracker computes is checked with this script: record the
boxes once at a trusted commit, then check the working tree against them. Boxes are compared exactly
(float64, bit for bit) with one torch thread per process, so the arithmetic order is fixed.

    python tools/reference_boxes.py record --out boxes.npz [--trackers ...] [--sequences ...] [--max-frames N]
    python tools/reference_boxes.py check --reference boxes.npz [--workers 2]   (record takes --workers too)
    python tools/reference_boxes.py compare --before RESULTS --after RESULTS [RESULTS ...] [--trackers ...]

The sequences are every folder of ``../shared/data`` (``$HTNN_SHARED`` elsewhere), each second target
of a two-target OTB sequence as its own entry; weights are the original SiamFC network there, arithmetic
``precision=fp32``. ``--max-frames N`` records the first N frames of every track (a check then tracks
the same prefixes), ``--sequences`` records only those (a check tracks what its recording holds).
``tools/reference_boxes_fp32_first40.npz`` is such a recording: the five default
trackers, the first 40 frames of all 30 tracks.

``compare`` reads full-length runs that are already on disk instead: folders of result-store tracker
directories (``htnn eval``'s ``OUT/results`` or an experiment cache), each holding, for every tracker, the
stride-1 fp32 run with no parameter but ``precision`` given; every box file (``%.3f``) of ``--before`` is
compared byte for byte with the same sequence's file in the first ``--after`` folder that has it (several
folders: for example an experiment cache and an ``htnn eval`` run of sequences outside its dataset).
Exit status 0 when every box is identical, 1 otherwise, 2 on a usage error.
"""

from __future__ import annotations

import argparse
import json
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

DEFAULT_TRACKERS = ("siamfc", "htnn", "cann_dh", "htnn_est_only", "htnn_adaptive")


def _sequence_specs() -> list[tuple[str, str, int | None]]:
    """(name, folder, target) of every development sequence, second targets included."""
    from htnn.datasets.devdata import dev_sequence_dirs
    from htnn.datasets.registry import open_sequence

    specs: list[tuple[str, str, int | None]] = []
    for folder in dev_sequence_dirs():
        targets = sorted(folder.glob("groundtruth_rect.*.txt"))
        if targets and not (folder / "groundtruth_rect.txt").is_file():
            for anno in targets:
                k = int(anno.name.split(".")[1])
                specs.append((open_sequence(folder, target=k).name, str(folder), k))
        else:
            specs.append((open_sequence(folder).name, str(folder), None))
    return specs


def _track(job: tuple[str, str, str, int | None, str, int | None]) -> tuple[str, str, np.ndarray]:
    tracker_name, seq_name, folder, target, weights, max_frames = job
    import warnings

    import torch

    from htnn.datasets.registry import open_sequence
    from htnn.trackers import build_tracker

    torch.set_num_threads(1)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        seq = open_sequence(Path(folder), target=target)
    tracker = build_tracker(tracker_name, weights=weights, precision="fp32")
    frames = len(seq) if max_frames is None else min(len(seq), max_frames)
    boxes, _ = tracker.track((seq.frame(i) for i in range(frames)), seq.boxes[0])
    return tracker_name, seq_name, np.asarray(boxes, dtype=np.float64)


def _run(
    trackers: list[str],
    workers: int,
    lengths: dict[str, int] | None = None,
    names: set[str] | None = None,
) -> dict[str, np.ndarray]:
    """Boxes of every tracker on every sequence (or the sequences in ``names``); ``lengths``
    ({"tracker/sequence": frames}) caps tracks."""
    from htnn.datasets.devdata import shared_weights

    weights = shared_weights()
    if weights is None:
        sys.exit("reference_boxes: ../shared/weights/siamfc_original is absent")
    lengths = lengths or {}
    specs = [(n, f, k) for n, f, k in _sequence_specs() if names is None or n in names]
    if names is not None and len(specs) < len(names):
        found = {n for n, _, _ in specs}
        sys.exit(f"reference_boxes: no such sequence: {', '.join(sorted(names - found))}")
    jobs = [(t, n, f, k, str(weights), lengths.get(f"{t}/{n}")) for t in trackers for n, f, k in specs]
    out: dict[str, np.ndarray] = {}
    with ProcessPoolExecutor(max_workers=workers) as pool:
        for i, (t, n, boxes) in enumerate(pool.map(_track, jobs), 1):
            out[f"{t}/{n}"] = boxes
            print(f"[{i}/{len(jobs)}] {t} {n}: {len(boxes)} frames", flush=True)
    return out


def _default_runs(folder: Path) -> dict[str, Path]:
    """Tracker name -> its stride-1 fp32 run with default parameters, among the tracker directories of
    ``folder`` (their ``config.json``)."""
    runs: dict[str, Path] = {}
    for cfg_file in sorted(folder.glob("*/config.json")):
        cfg = json.loads(cfg_file.read_text())
        dataset = cfg.get("dataset", {})
        config = (cfg.get("resolved") or {}).get("config") or {}
        ann = config.get("ann") or config.get("siamfc") or {}  # "siamfc" in configs of older commits
        given = set(cfg.get("params_given") or {})
        if dataset.get("stride") == 1 and not dataset.get("stride_offset") and ann.get("precision") == "fp32":
            if given <= {"precision"}:
                runs.setdefault(cfg["tracker"]["name"], cfg_file.parent)
    return runs


def _compare(before: Path, after: list[Path], trackers: list[str]) -> int:
    runs_before = _default_runs(before)
    runs_after: dict[str, list[Path]] = {}
    for folder in after:
        for name, run in _default_runs(folder).items():
            runs_after.setdefault(name, []).append(run)
    differ = total = 0
    for tracker in trackers:
        if tracker not in runs_before or tracker not in runs_after:
            where = before if tracker not in runs_before else " ".join(map(str, after))
            print(f"MISSING  {tracker}: no stride-1 fp32 default run in {where}")
            differ += 1
            total += 1
            continue
        box_files = sorted(runs_before[tracker].glob("*.txt"))
        if not box_files:
            print(f"MISSING  {tracker}: no box files in {runs_before[tracker]}")
            differ += 1
            total += 1
        for box_file in box_files:
            total += 1
            holding = (run / box_file.name for run in runs_after[tracker])
            other = next((f for f in holding if f.is_file()), None)
            if other is None:
                print(f"MISSING  {tracker}/{box_file.stem} in {' '.join(map(str, runs_after[tracker]))}")
                differ += 1
            elif other.read_bytes() != box_file.read_bytes():
                a, b = box_file.read_text().splitlines(), other.read_text().splitlines()
                pairs = enumerate(zip(a, b, strict=False))
                first = next((i for i, (x, y) in pairs if x != y), min(len(a), len(b)))
                print(f"DIFFERS  {tracker}/{box_file.stem}: first at frame {first}")
                differ += 1
    print(f"{total - differ} of {total} box tracks identical" if total else "no box tracks to compare")
    return 0 if differ == 0 and total > 0 else 1


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    sub = parser.add_subparsers(dest="command", required=True)
    rec = sub.add_parser("record", help="track and write the boxes to an .npz file")
    rec.add_argument("--out", type=Path, required=True, help="the .npz file to write")
    rec.add_argument("--trackers", nargs="+", default=list(DEFAULT_TRACKERS), help="registry tracker names")
    rec.add_argument("--max-frames", type=int, default=None, help="track only the first N frames of each")
    rec.add_argument("--sequences", nargs="+", default=None, help="only these sequences (default: all)")
    chk = sub.add_parser("check", help="track and compare with a recording")
    chk.add_argument("--reference", type=Path, required=True, help="an .npz file written by record")
    for p in (rec, chk):
        p.add_argument("--workers", type=int, default=2, help="processes, one torch thread each")
    cmp = sub.add_parser("compare", help="compare two full-length runs already on disk")
    cmp.add_argument("--before", type=Path, required=True, help="results of the trusted commit")
    cmp.add_argument("--after", type=Path, nargs="+", required=True, help="results of the code under check")
    cmp.add_argument("--trackers", nargs="+", default=list(DEFAULT_TRACKERS), help="registry tracker names")
    args = parser.parse_args(argv)

    if args.command == "compare":
        for folder in (args.before, *args.after):
            if not folder.is_dir():
                print(f"reference_boxes: no such folder: {folder}", file=sys.stderr)
                return 2
        return _compare(args.before, args.after, args.trackers)

    if args.command == "record":
        if args.max_frames is not None and args.max_frames < 2:
            parser.error("--max-frames must be at least 2")
        names = [n for n, _, _ in _sequence_specs()]
        caps = {}
        if args.max_frames is not None:
            caps = {f"{t}/{n}": args.max_frames for t in args.trackers for n in names}
        boxes = _run(
            args.trackers, args.workers, caps, None if args.sequences is None else set(args.sequences)
        )
        np.savez_compressed(args.out, **boxes)
        print(f"wrote {len(boxes)} box tracks to {args.out}")
        return 0

    if not args.reference.is_file():
        print(f"reference_boxes: no such file: {args.reference}", file=sys.stderr)
        return 2
    reference = dict(np.load(args.reference))
    trackers = sorted({key.split("/")[0] for key in reference})
    recorded = {key.split("/", 1)[1] for key in reference}
    current = _run(trackers, args.workers, {key: len(value) for key, value in reference.items()}, recorded)
    differ = 0
    for key in sorted(reference):
        if key not in current:
            print(f"MISSING  {key}")
            differ += 1
        elif reference[key].shape != current[key].shape or not np.array_equal(reference[key], current[key]):
            n = min(len(reference[key]), len(current[key]))
            frames = np.flatnonzero((reference[key][:n] != current[key][:n]).any(axis=1))
            first = int(frames[0]) if frames.size else n
            print(f"DIFFERS  {key}: {frames.size} frames differ, first at frame {first}")
            differ += 1
    same = len(reference) - differ
    print(f"{same} of {len(reference)} box tracks identical")
    return 0 if differ == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
