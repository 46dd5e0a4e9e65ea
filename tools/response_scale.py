"""The scale of the raw response R at the tracked peak, for SiamFC and for NanoTrack's logits.

The hybrid's fusion weights (nu_A, nu_M, nu_AM) were set by the paper for SiamFC's raw response R. Over
NanoTrack, R is ``logit_scale`` times the target-minus-background logit; this measures both on the same
generated sequences (each network tracking alone: SiamFC on its grid, NanoTrack as ``nanotrack``) so
that ``logit_scale`` can put the logit's typical peak where SiamFC's R peak is:

    htnn generate --out /tmp/gen_val200 --split val --sequences 200 --frames 50 --seed 3
    python tools/response_scale.py --root /tmp/gen_val200 --every 5 \\
        --siamfc-weights ../shared/weights/siamfc_original/siamfc_alexnet_original.pth

prints, per branch, the median, 10th and 90th percentile of the peak value and the median of the map's
median (the background level).
"""

from __future__ import annotations

import argparse
import warnings

import numpy as np


def _sequences(root: str, subset: str, every: int) -> list:
    from htnn.datasets.registry import load_dataset

    dataset = load_dataset("got10k", root, subset=subset)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return [dataset[name] for name in dataset.names[::every]]


def siamfc_peaks(sequences: list, weights: str) -> tuple[list[float], list[float]]:
    """SiamFC alone: R at its decoded cell and the median of R, per tracked frame."""
    import torch

    from htnn.branch import argmax2d
    from htnn.trackers.registry import build_tracker

    torch.set_num_threads(1)
    branch = build_tracker("siamfc", weights=weights, precision="fp32").branch
    peaks, backgrounds = [], []
    for seq in sequences:
        branch.init(seq.frame(0), seq.boxes[0])
        for i in range(1, len(seq)):
            frame = branch.respond(seq.frame(i))
            loc = argmax2d(frame.S_A)
            peaks.append(float(frame.R[loc]))
            backgrounds.append(float(np.median(frame.R)))
            branch.apply(loc, frame)
    return peaks, backgrounds


def nanotrack_peaks(sequences: list) -> tuple[list[float], list[float]]:
    """NanoTrack alone: the target-minus-background logit at its chosen cell and the map's median."""
    from htnn.trackers.registry import build_tracker

    tracker = build_tracker("nanotrack")
    peaks, backgrounds = [], []
    for seq in sequences:
        tracker.init(seq.frame(0), seq.boxes[0])
        for i in range(1, len(seq)):
            tracker.update(seq.frame(i))
            frame = tracker.last_frame
            peaks.append(float(frame.logit[frame.best_cell()]))
            backgrounds.append(float(np.median(frame.logit)))
    return peaks, backgrounds


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--root", required=True, help="a generated benchmark (htnn generate)")
    parser.add_argument("--subset", default="val", help="its split")
    parser.add_argument("--every", type=int, default=5, help="take every k-th sequence")
    parser.add_argument("--siamfc-weights", required=True, help="the SiamFC checkpoint to compare with")
    args = parser.parse_args()
    sequences = _sequences(args.root, args.subset, args.every)
    for what, (peaks, backgrounds) in (
        ("SiamFC R", siamfc_peaks(sequences, args.siamfc_weights)),
        ("NanoTrack logit", nanotrack_peaks(sequences)),
    ):
        p = np.asarray(peaks)
        print(
            f"{what}: {len(p)} frames, peak median {np.median(p):.3f} (10th {np.percentile(p, 10):.3f}, "
            f"90th {np.percentile(p, 90):.3f}), background median {np.median(backgrounds):.3f}"
        )


if __name__ == "__main__":
    main()
