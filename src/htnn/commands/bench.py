"""``htnn bench cann`` (recurrent-convolution implementations) and ``htnn bench speed`` (trackers)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from htnn.commands import add_repeated


def _ints(text: str) -> list[int]:
    try:
        return [int(v) for v in text.split(",") if v.strip()]
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"expected comma-separated integers, got {text!r}") from exc


def register(sub: argparse._SubParsersAction) -> None:
    bench = sub.add_parser("bench", help="benchmarks (CANN convolution, tracker speed)")
    bsub = bench.add_subparsers(dest="bench", metavar="BENCH", required=True)

    c = bsub.add_parser("cann", help="time FFT vs direct vs truncated recurrent convolution (paper figure)")
    c.add_argument(
        "--sizes", type=_ints, default=None, help="prime grid sizes (default 31,61,89,127,181,251)"
    )
    c.add_argument(
        "--batch", type=int, default=32, help="CANN states convolved at once per timing (default 32)"
    )
    c.add_argument("--min-seconds", type=float, default=0.2, help="minimum timing window per method")
    c.add_argument("--json", type=Path, default=None, help="write the records as JSON")
    c.add_argument("--plot", type=Path, default=None, help="write a log-log PNG plot")
    c.add_argument("--no-direct", action="store_true", help="skip the O(N^4) dense convolution")
    c.set_defaults(func=run_cann)

    s = bsub.add_parser("speed", help="end-to-end frames per second and precision per tracker")
    s.add_argument("--trackers", default="siamfc,htnn", help="comma-separated tracker names")
    s.add_argument("--weights", default=None, help="SiamFC checkpoint (siamfc-pytorch layout)")
    s.add_argument(
        "--sequences",
        nargs="*",
        default=None,
        help="sequence folders (default: the real sequences of ../shared/data)",
    )
    s.add_argument("--max-frames", type=int, default=None, help="frames per sequence (default all)")
    s.add_argument(
        "--precision",
        default="auto",
        help="auto (bf16 where the CPU runs it natively, else fp32), bf16, fp32, int8, comma-separated "
        "ones, 'both' (bf16,fp32) or 'all' (bf16,fp32,int8)",
    )
    s.add_argument("--threads", type=int, default=None, help="torch threads (default: torch's choice)")
    s.add_argument("--json", type=Path, default=None, help="write records {tracker, precision, fps, ...}")
    s.add_argument(
        "--stages",
        action="store_true",
        help="also time each stage of a frame (crops, network, maps, motion, CANN, fusion, move) and print "
        "the share of the frame spent outside the network",
    )
    add_repeated(
        s,
        "--set",
        "PARAM=VALUE",
        dest="overrides",
        help="tracker parameter for every timed tracker (`htnn params` lists them), repeatable",
    )
    add_repeated(
        s,
        "--variant",
        "LABEL=NAME:P=V,...",
        dest="variants",
        help="a registry tracker under its own label with its own parameters (over --set), timed in the "
        "same interleaved run, repeatable: e.g. --variant steps=htnn_adaptive:adapt_steps=true",
    )
    s.add_argument(
        "--baseline",
        default="siamfc",
        help="the tracker or variant label the cost column is measured against (default siamfc)",
    )
    s.set_defaults(func=run_speed)


def run_cann(args: argparse.Namespace) -> int:
    from htnn.bench.cann_conv import DEFAULT_SIZES, format_table, plot_cann_benchmark, run_cann_benchmark
    from htnn.files import atomic_write_text

    records = run_cann_benchmark(
        sizes=args.sizes or DEFAULT_SIZES,
        batch=args.batch,
        min_seconds=args.min_seconds,
        include_direct=not args.no_direct,
    )
    print(format_table(records))
    fft = {r["n"]: r["seconds"] for r in records if r["method"] == "fft"}
    others = [r["seconds"] / fft[r["n"]] for r in records if r["method"] != "fft"]
    if others:
        print(
            f"alternatives take {min(others):.1f}x to {max(others):.1f}x the FFT time "
            "(paper: FFT 10x-1000x faster)"
        )
    if args.json:
        atomic_write_text(args.json, json.dumps(records, indent=2))
        print(f"wrote {args.json}")
    if args.plot:
        args.plot.parent.mkdir(parents=True, exist_ok=True)
        plot_cann_benchmark(records, args.plot)
        print(f"wrote {args.plot}")
    return 0


def run_speed(args: argparse.Namespace) -> int:
    from htnn.bench.speed import format_speed_table, run_speed_benchmark
    from htnn.evaluation.specs import parse_assignments, parse_variant
    from htnn.files import atomic_write_text
    from htnn.siamfc.network import PRECISIONS, resolve_precision

    named = {"both": "bf16,fp32", "all": ",".join(PRECISIONS), "auto": resolve_precision("auto")}
    precisions = tuple(p for p in named.get(args.precision, args.precision).split(",") if p)
    bad = [p for p in precisions if p not in PRECISIONS]
    if bad:
        known = ", ".join(PRECISIONS)
        raise SystemExit(f"htnn bench speed: unknown precision {bad[0]!r}; use {known}, both or all")
    try:
        variants = [parse_variant(v) for v in args.variants]
        overrides = parse_assignments(args.overrides)
        records = run_speed_benchmark(
            trackers=[t for t in args.trackers.split(",") if t],
            weights=args.weights,
            sequences=args.sequences,
            max_frames=args.max_frames,
            precisions=precisions,
            threads=args.threads,
            overrides=overrides,
            variants=variants,
            stages=args.stages,
        )
    except ValueError as exc:
        raise SystemExit(f"htnn bench speed: {exc}") from None
    print(format_speed_table(records, baseline=args.baseline))
    if args.json:
        atomic_write_text(args.json, json.dumps(records, indent=2))
        print(f"wrote {args.json}")
    return 0
