"""``htnn params``: every tracker parameter with its default and meaning."""

from __future__ import annotations

import argparse

__all__ = ["register"]


def _run(args: argparse.Namespace) -> int:
    from htnn.parameters import _format_default, markdown, parameter_groups

    if args.markdown:
        print(markdown(), end="")
        return 0
    for title, users, params in parameter_groups():
        print(f"{title} (read by {users.replace('`', '')}):")
        width = max(len(p.name) for p in params)
        for p in params:
            alias = f" ({p.symbol})" if p.symbol else ""
            print(f"  {p.name:<{width}}  = {_format_default(p.default)}{alias}")
        print()
    return 0


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "params",
        help="list every tracker parameter (--set NAME=VALUE) with its default",
        description="Every tracker parameter, its default and (with --markdown) its meaning, read from the "
        "parameter dataclasses; --markdown prints docs/parameters.md.",
    )
    p.add_argument("--markdown", action="store_true", help="print the Markdown page with each meaning")
    p.set_defaults(func=_run)
