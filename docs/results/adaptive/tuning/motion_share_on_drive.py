"""Rule 11's weight from M against the same share on the drive's motion part, on the default's own frames.

Each frame of ``htnn_adaptive`` (defaults) computes rule 11's share above chance of the motion cue M on the
target's trace and the same share of the drive's motion part, relu(I_ext) - relu(nu_A R), but drives the
CANN with the paper's weights (factor 1), so the trajectory is the default's. Prints, per sequence, the
medians and 10th percentiles over the frames tracked within 5 px of the ground truth.

    python docs/results/adaptive/tuning/motion_share_on_drive.py --root /tmp/gen_val200 \\
        --weights ../shared/weights/siamfc_original/siamfc_alexnet_original.pth \\
        Synth_Val_000065 Synth_Val_000004 Synth_Val_000002
"""

from __future__ import annotations

import argparse

import numpy as np
import torch

from htnn.evaluation.runner import DatasetSpec
from htnn.fusion import representation_fusion
from htnn.trackers import pipeline
from htnn.trackers.registry import build_tracker

SHARES: list[tuple[float, float]] = []
_RULE_11 = pipeline.HybridTracker._motion_weight  # the tracker's own rule 11 weight of a map


def _record_shares(self, M, frame, camera, in_image) -> float:  # noqa: ANN001 (a HybridTracker method)
    fp = self.config.fusion
    motion_part = representation_fusion(frame.R, M, fp) - np.maximum(fp.nu_A * frame.R, 0.0)
    SHARES.append(
        (_RULE_11(self, M, frame, camera, in_image), _RULE_11(self, motion_part, frame, camera, in_image))
    )
    return 1.0  # the paper's drive: the default's own trajectory


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--root", required=True)
    parser.add_argument("--subset", default="val")
    parser.add_argument("--weights", required=True)
    parser.add_argument("names", nargs="+")
    args = parser.parse_args()
    torch.set_num_threads(1)
    pipeline.HybridTracker._motion_weight = _record_shares
    dataset = DatasetSpec("got10k", args.root, {"subset": args.subset}, 1)
    for name in args.names:
        SHARES.clear()
        seq = dataset.sequence(name)
        tracker = build_tracker("htnn_adaptive", weights=args.weights, motion_weight=True)
        out, _ = tracker.track(iter(seq), seq.init_box)
        gt = np.asarray(seq.boxes, float)
        err = np.hypot(*(out[:, :2] + out[:, 2:] / 2 - gt[:, :2] - gt[:, 2:] / 2).T)[1:]
        shares, near = np.array(SHARES), err < 5
        if not near.any():
            print(f"{name}: no frame within 5 px")
            continue
        m, d = shares[near, 0], shares[near, 1]
        print(
            f"{name}: {near.sum()} of {len(err)} frames within 5 px; weight from M: median "
            f"{np.median(m):.2f}, 10th percentile {np.percentile(m, 10):.2f}; "
            f"from the drive's motion part: median {np.median(d):.2f}, "
            f"10th percentile {np.percentile(d, 10):.2f}"
        )


if __name__ == "__main__":
    main()
