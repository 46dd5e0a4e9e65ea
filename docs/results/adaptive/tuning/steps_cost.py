"""Rule 12's CPU cost: htnn_adaptive with and without ``adapt_steps``, interleaved frame by frame in one
process (``htnn.bench.speed.time_trackers_on_sequence``), so both run under the same load.

    python docs/results/adaptive/tuning/steps_cost.py --root /tmp/gen_long --weights $W \
        Synth_Val_000019 Synth_Val_000060
"""

from __future__ import annotations

import argparse

import torch

from htnn.bench.speed import time_trackers_on_sequence
from htnn.datasets.registry import load_dataset
from htnn.trackers import build_tracker


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("sequences", nargs="+")
    p.add_argument("--root", required=True, help="a generated benchmark (GOT-10k layout)")
    p.add_argument("--subset", default="val")
    p.add_argument("--weights", required=True)
    p.add_argument("--threads", type=int, default=2)
    args = p.parse_args()
    torch.set_num_threads(args.threads)
    ds = load_dataset("got10k", args.root, subset=args.subset)
    total = {"default": 0.0, "adapt_steps": 0.0}
    frames = 0
    for name in args.sequences:
        trackers = {
            label: build_tracker("htnn_adaptive", weights=args.weights, precision="fp32", adapt_steps=on)
            for label, on in (("default", False), ("adapt_steps", True))
        }
        _, seconds = time_trackers_on_sequence(trackers, ds[name])
        frames += len(ds[name]) - 1
        for k in total:
            total[k] += seconds[k]
        print(name, {k: round(v, 1) for k, v in seconds.items()})
    fps = {k: round(frames / v, 2) for k, v in total.items()}
    print("fps", fps, f"cost ratio {total['adapt_steps'] / total['default']:.3f}")


if __name__ == "__main__":
    main()
