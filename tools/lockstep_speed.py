"""Throughput of `htnn eval` one sequence at a time against lock-step batches, measured in one run.

Each mode (workers x batch) tracks the same sequences from an empty output folder; the modes alternate
for ``--rounds`` rounds and the best round of each is kept (robust to a busy machine). Prints frames/s
per mode, its ratio to the first mode, and whether every mode wrote the first mode's boxes byte for byte.

    python tools/lockstep_speed.py --root ../shared/data --weights W.pth --stride 6 \
        --modes 2x1,2x4,1x8 --precision fp32 [--json out.json]
"""

from __future__ import annotations

import argparse
import json
import shutil
import tempfile
import time
from pathlib import Path

from htnn.evaluation.runner import DatasetSpec, TrackerSpec, run_evaluation


def _mode(text: str) -> tuple[int, int]:
    workers, batch = text.split("x")
    return int(workers), int(batch)


def _boxes(out: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted((out / "results").glob("*/*.txt"))}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--root", required=True, help="the dev benchmark root (../shared/data)")
    parser.add_argument("--dataset", default="dev")
    parser.add_argument("--weights", required=True, help="SiamFC checkpoint")
    parser.add_argument("--tracker", default="siamfc")
    parser.add_argument("--precision", default="fp32")
    parser.add_argument("--stride", type=int, default=6, help="every K-th frame (phase 0), fewer frames")
    parser.add_argument("--sequences", default=None, help="comma-separated subset (default all)")
    parser.add_argument("--modes", default="2x1,2x4,1x8", help="WORKERSxBATCH, comma-separated")
    parser.add_argument("--rounds", type=int, default=1)
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args(argv)

    dataset = DatasetSpec(args.dataset, args.root, {}, args.stride)
    tracker = TrackerSpec(args.tracker, params={"precision": args.precision}, weights=args.weights)
    sequences = args.sequences.split(",") if args.sequences else None
    modes = [_mode(m) for m in args.modes.split(",")]
    best: dict[tuple[int, int], float] = {}
    frames = 0
    reference: dict[str, bytes] | None = None
    identical: dict[tuple[int, int], bool] = {}
    with tempfile.TemporaryDirectory() as tmp:
        for _ in range(args.rounds):
            for workers, batch in modes:
                out = Path(tmp) / f"w{workers}_b{batch}"
                shutil.rmtree(out, ignore_errors=True)
                start = time.perf_counter()
                summary = run_evaluation(
                    dataset, [tracker], out, sequences=sequences, workers=workers, batch=batch,
                    progress=False, plots=False,
                )  # fmt: skip
                seconds = time.perf_counter() - start
                frames = summary["trackers"][args.tracker]["frames"]
                best[(workers, batch)] = min(best.get((workers, batch), float("inf")), seconds)
                boxes = _boxes(out)
                reference = boxes if reference is None else reference
                identical[(workers, batch)] = identical.get((workers, batch), True) and boxes == reference
                print(f"workers {workers} batch {batch}: {frames / seconds:.2f} frames/s", flush=True)
    first = best[modes[0]]
    records = []
    print(f"{args.tracker} {args.precision}, {frames} frames, best of {args.rounds} round(s):")
    for (workers, batch), seconds in best.items():
        fps = frames / seconds
        ratio = first / seconds
        same = identical[(workers, batch)]
        print(f"  workers {workers} x batch {batch}: {fps:6.2f} frames/s  x{ratio:.2f}  same boxes: {same}")
        records.append(
            {"workers": workers, "batch": batch, "frames": frames, "seconds": seconds, "fps": fps,
             "ratio": ratio, "identical": same}
        )  # fmt: skip
    if args.json:
        record = {"tracker": args.tracker, "precision": args.precision, "modes": records}
        args.json.write_text(json.dumps(record, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
