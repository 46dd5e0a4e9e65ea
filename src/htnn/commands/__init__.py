"""Command-line subcommands (see htnn.cli)."""

from __future__ import annotations

import argparse

__all__ = ["add_repeated", "add_no_progress"]


def add_repeated(
    p: argparse.ArgumentParser | argparse._ArgumentGroup,
    flag: str,
    metavar: str,
    help: str,
    dest: str | None = None,
) -> None:
    """A flag that may be given several times, its values collected in a list (``--set P=V`` and kin)."""
    extra = {} if dest is None else {"dest": dest}
    p.add_argument(flag, action="append", default=[], metavar=metavar, help=help, **extra)


def add_no_progress(p: argparse.ArgumentParser | argparse._ArgumentGroup, *aliases: str) -> None:
    """``--no-progress`` (and ``aliases``): log lines instead of progress bars, for logs and CI."""
    p.add_argument(
        "--no-progress",
        *aliases,
        dest="no_progress",
        action="store_true",
        help="log lines instead of progress bars (logs, CI): one a minute at most",
    )
