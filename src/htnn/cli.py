"""The ``htnn`` command line: each subcommand lives beside the code it drives.

A module listed in :data:`SUBCOMMANDS` exposes ``register(subparsers)``, which adds its parser(s) and sets
``func`` (called with the parsed namespace, returning an exit code). :func:`main` imports only the module
of the subcommand being run; the others are listed by their one-line help, so ``htnn --help`` and each
subcommand start without importing what the other subcommands need (torch, OpenCV, ...).

Every user-facing error is one line on stderr with exit code 2: argparse's usage errors, and the typed
errors a subcommand raises for bad input (missing files, malformed values, unknown names, unusable
folders). ``HTNN_DEBUG=1`` shows the traceback instead. Ctrl-C exits with 130.
"""

from __future__ import annotations

import argparse
import importlib
import os
import re
import signal
import sys
from collections.abc import Iterable

__all__ = ["SUBCOMMANDS", "build_parser", "main"]

#: Subcommand -> (module providing it, one-line help for the listing), in help order.
SUBCOMMANDS: dict[str, tuple[str, str]] = {
    "demo": ("htnn.commands.demo", "track the generated demo benchmark with HTNN and every baseline"),
    "track": ("htnn.commands.track", "track an object in an image folder, a video or a camera"),
    "bench": ("htnn.commands.bench", "benchmarks (CANN convolution, tracker speed)"),
    "theory": (
        "htnn.commands.theory",
        "Monte-Carlo checks of the paper's propositions and theorems with our CANN",
    ),
    "eval": (
        "htnn.commands.eval",
        "evaluate trackers on a benchmark (Pr, SR, AUC, VNE; resumable, parallel)",
    ),
    "compare": (
        "htnn.commands.compare",
        "paired comparison of two trackers (mean difference and bootstrap interval, by group)",
    ),
    "experiment": (
        "htnn.commands.experiment",
        "the paper's Results experiments (overall, radar, continuity, drift, ablation, ...)",
    ),
    "train": ("htnn.commands.train", "train a model (siamfc, flynet, nanotrack, hstnn)"),
    "generate": (
        "htnn.commands.generate",
        "generate the synthetic benchmark (GOT-10k layout) from scikit-image's photographs",
    ),
    "params": ("htnn.commands.params", "list every tracker parameter (--set NAME=VALUE) with its default"),
}

#: Errors of bad input, reported as one line (exit code 2).
USER_ERRORS = (FileNotFoundError, ValueError, KeyError, RuntimeError, OSError, ImportError)


class _Parser(argparse.ArgumentParser):
    """An ArgumentParser whose usage errors are one line: ``PROG: error: MESSAGE (see PROG --help)``."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def build_parser(commands: Iterable[str] | None = None) -> argparse.ArgumentParser:
    """The ``htnn`` parser with the subcommands in ``commands`` fully registered (their modules
    imported); every other subcommand is listed by its one-line help only. ``None``: all of them."""
    full = set(SUBCOMMANDS) if commands is None else set(commands)
    unknown = full - set(SUBCOMMANDS)
    if unknown:
        raise ValueError(f"unknown subcommand(s) {', '.join(sorted(unknown))}")
    parser = _Parser(
        prog="htnn",
        description="HTNN: hybrid ANN-CANN visual object tracking (tracking, benchmarks, training, theory).",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, (module, one_line) in SUBCOMMANDS.items():
        if name in full:
            importlib.import_module(module).register(sub)
        else:
            sub.add_parser(name, help=one_line, add_help=False)
    return parser


def _command(argv: list[str]) -> str | None:
    """The subcommand named in ``argv`` (its first word that is not an option), if any."""
    for token in argv:
        if not token.startswith("-"):
            return token if token in SUBCOMMANDS else None
    return None


#: Options whose value may start with a minus sign (a box partly left of or above the image).
_SIGNED_VALUE_OPTIONS = ("--box",)


def _attach_signed_values(argv: list[str]) -> list[str]:
    """``--box -5,10,40,40`` as ``--box=-5,10,40,40``: argparse would take the value for an option."""
    out: list[str] = []
    i = 0
    while i < len(argv):
        token = argv[i]
        if token in _SIGNED_VALUE_OPTIONS and i + 1 < len(argv) and re.match(r"^-[\d.]", argv[i + 1]):
            out.append(f"{token}={argv[i + 1]}")
            i += 2
            continue
        out.append(token)
        i += 1
    return out


def main(argv: list[str] | None = None) -> int:
    argv = _attach_signed_values(sys.argv[1:] if argv is None else list(argv))
    command = _command(argv)
    parser = build_parser([] if command is None else [command])
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        code = int(args.func(args) or 0)
    except KeyboardInterrupt:
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        print(f"htnn {args.command}: interrupted", file=sys.stderr)
        return 130
    except USER_ERRORS as exc:
        if os.environ.get("HTNN_DEBUG"):
            raise
        message = exc.args[0] if isinstance(exc, KeyError) and exc.args else exc
        one_line = " ".join(str(message).split())
        print(f"htnn {args.command}: error: {one_line}", file=sys.stderr)
        return 2
    if code == 130:
        signal.signal(signal.SIGINT, signal.SIG_IGN)  # an interrupted run has said so; exit quietly
    return code


if __name__ == "__main__":
    sys.exit(main())
