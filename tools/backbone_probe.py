"""Backbone time per frame (three 255 x 255 search crops) in each precision, with the CPU's capability.

    python tools/backbone_probe.py [--weights W] [--calls 20] [--threads 2]

Prints what PyTorch reports of the CPU (ATen's vector capability, oneDNN's native bf16) and, per
precision, the mean milliseconds of ``SiamNet.features`` over ``--calls`` calls after 3 warm-ups, and the
cosine of its features to fp32's on the same random crops.
"""

from __future__ import annotations

import argparse
import time

import torch

from htnn.siamfc import SiamNet, load_siamfc
from htnn.siamfc.network import PRECISIONS, cpu_has_fast_bf16, resolve_precision


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--weights", default=None, help="SiamFC checkpoint (default: random weights)")
    ap.add_argument("--calls", type=int, default=20)
    ap.add_argument("--threads", type=int, default=2)
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    torch.manual_seed(0)
    crops = torch.rand(3, 3, 255, 255) * 255
    print(f"cpu capability {torch.backends.cpu.get_cpu_capability()}, native bf16 {cpu_has_fast_bf16()}, "
          f"precision=auto -> {resolve_precision('auto')}, {args.threads} threads")  # fmt: skip
    reference = None
    # one network for every precision, so the cosines compare the arithmetic alone
    net = load_siamfc(args.weights) if args.weights else SiamNet()
    for precision in ("fp32", *[p for p in PRECISIONS if p != "fp32"]):
        net.prepare_inference(precision)
        for _ in range(3):
            feats = net.features(crops)
        start = time.perf_counter()
        for _ in range(args.calls):
            net.features(crops)
        ms = (time.perf_counter() - start) / args.calls * 1000
        reference = feats if reference is None else reference
        cosine = float((feats * reference).sum() / feats.norm() / reference.norm())
        print(f"{precision:>5}: {ms:7.1f} ms / frame (3 crops), cosine to fp32 {cosine:.5f}")


if __name__ == "__main__":
    main()
