"""``htnn demo``: the README's main job (generated benchmark, bundled weights, tables, plots, video)."""

from __future__ import annotations

import argparse
from pathlib import Path

from htnn.commands import add_no_progress


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("demo", help="track the generated demo benchmark with HTNN and every baseline")
    p.add_argument("--out", type=Path, default=Path("htnn_demo"), help="output folder (default: htnn_demo)")
    p.add_argument("--data", type=Path, default=None, help="where the demo benchmark is generated/cached")
    p.add_argument("--weights", type=Path, default=None, help="SiamFC weights (default: the bundled ones)")
    p.add_argument("--workers", type=int, default=2, help="tracking processes (default 2)")
    p.add_argument("--sequences", type=int, default=None, help="fewer generated sequences (quick check)")
    p.add_argument("--frames", type=int, default=None, help="frames per generated sequence (quick check)")
    add_no_progress(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from htnn.demo import run_demo

    run_demo(
        out=args.out,
        data=args.data,
        weights=args.weights,
        workers=args.workers,
        progress=not args.no_progress,
        sequences=args.sequences,
        frames=args.frames,
    )
    return 0
