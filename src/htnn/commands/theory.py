"""``htnn theory``: Monte-Carlo checks of the paper's theoretical results with our CANN."""

from __future__ import annotations

import argparse


def _run(args: argparse.Namespace) -> int:
    from htnn.theory.report import main

    return main(out=args.out, setting=args.setting, seed=args.seed, constants=args.constants)


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "theory",
        help="Monte-Carlo checks of the paper's propositions and theorems with our CANN",
        description="Theory vs simulation (with confidence intervals) for Props 1-2, Thm 1, the "
        "continuous-time results and remote-peak suppression, each against the paper's closed-form "
        "constants and the ones re-derived for our CANN; exits 1 if a gating check fails with the "
        "constants chosen by --constants.",
    )
    p.add_argument("--out", default="theory_out", help="folder for theory.json, theory.csv and the plots")
    p.add_argument("--setting", choices=("fast", "full"), default="fast", help="Monte-Carlo size")
    p.add_argument("--seed", type=int, default=0, help="random seed")
    p.add_argument(
        "--constants",
        choices=("derived", "paper"),
        default="derived",
        help="closed-form constants that gate the exit code: 'derived' (left-null-vector projection, "
        "re-derived for our CANN) or 'paper' (the paper's formulas); both are always reported",
    )
    p.set_defaults(func=_run)
