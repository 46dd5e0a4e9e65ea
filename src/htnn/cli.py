"""The ``htnn`` command line: each subcommand lives beside the code it drives.

A module listed in ``SUBCOMMANDS`` exposes ``register(subparsers)``, which adds its parser(s) and sets
``func`` (called with the parsed namespace, returning an exit code).
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys

# Modules providing subcommands, in help order.
SUBCOMMANDS = [
    "htnn.commands.demo",
    "htnn.commands.track",
    "htnn.commands.bench",
    "htnn.commands.theory",
    "htnn.commands.eval",
    "htnn.commands.compare",
    "htnn.commands.experiment",
    "htnn.commands.train",
    "htnn.commands.generate",
    "htnn.commands.params",
]


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="htnn",
        description="HTNN: hybrid ANN-CANN visual object tracking (tracking, benchmarks, training, theory).",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in SUBCOMMANDS:
        importlib.import_module(name).register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        return int(args.func(args) or 0)
    except KeyboardInterrupt:
        print("htnn: interrupted", file=sys.stderr)
        return 130
    except (FileNotFoundError, ValueError, KeyError, RuntimeError, OSError) as exc:
        # Bad input (frames, boxes, weights, layouts, parameters): one clear line, no traceback.
        if os.environ.get("HTNN_DEBUG"):
            raise
        message = exc.args[0] if isinstance(exc, KeyError) and exc.args else exc
        print(f"htnn {args.command}: error: {message}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
