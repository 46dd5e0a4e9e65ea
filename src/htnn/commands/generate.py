"""``htnn generate``: write the embedded synthetic benchmark (GOT-10k layout) from scikit-image photos."""

from __future__ import annotations

import argparse
import time

from htnn.commands import add_no_progress


def _run(args: argparse.Namespace) -> int:
    from htnn.datasets.generator import generate_benchmark, preset, with_overrides

    if args.sequences is not None and args.sequences < 0:
        raise ValueError("--sequences must be >= 0")
    if args.frames is not None and args.frames < 2:
        raise ValueError("--frames must be >= 2")
    config = with_overrides(
        preset(args.preset),
        seed=args.seed,
        n_sequences=args.sequences,
        n_frames=args.frames,
        split=args.split,
    )
    start = time.perf_counter()
    names = generate_benchmark(args.out, config, progress=not args.no_progress)
    elapsed = time.perf_counter() - start
    print(
        f"{len(names)} {config.split} sequences in {args.out}/{config.split} ({elapsed:.1f} s); "
        f"load with load_dataset('got10k', {str(args.out)!r}, subset={config.split!r})"
    )
    return 0


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "generate",
        help="generate the synthetic benchmark (GOT-10k layout) from scikit-image's photographs",
        description="Annotated tracking sequences with known attributes (fast motion, scale variation, "
        "occlusion, distractors, motion blur, illumination, low resolution, deformation, camera motion, "
        "out-of-view) and frame rates 240-10 fps, deterministic from the seed. Sequences already on disk "
        "with the same settings are reused.",
    )
    p.add_argument("--out", required=True, help="root folder (gets <split>/<seq>/... and manifest.json)")
    p.add_argument("--preset", choices=("demo", "test", "train"), default="demo", help="test: 12 test "
                   "sequences (1,050 frames); demo: the same with 20%% of the frames (htnn demo); train: 200 "
                   "training sequences of 50 frames")  # fmt: skip
    p.add_argument("--seed", type=int, default=None, help="base seed (default: the preset's)")
    p.add_argument("--sequences", type=int, default=None, help="number of sequences (default: the preset's)")
    p.add_argument("--frames", type=int, default=None, help="frames per sequence (default: the preset's)")
    p.add_argument("--split", choices=("train", "val", "test"), default=None, help="override the split")
    add_no_progress(p, "--quiet")
    p.set_defaults(func=_run)
