"""Command-line flags built from the training config dataclasses.

Each config field is declared once, with :func:`option`: its default and help text (and, where the flag is
not simply ``--field-name``, the flag) live in the field's metadata. :func:`add_config_arguments` turns
the fields into argparse flags and :func:`config_from_args` turns the parsed flags back into the config,
so a field, its flag and its reading can never disagree.

Types map to flags as follows: ``bool`` gives ``--name`` / ``--no-name``; ``int``, ``float`` and ``str``
(also ``X | None``) give a valued flag; a ``Literal[...]`` gives the choices. Nothing here imports torch:
building the ``htnn train`` parsers stays cheap.
"""

from __future__ import annotations

import argparse
import dataclasses
import logging
import os
import types
import typing
from collections.abc import Callable
from pathlib import Path
from typing import Any, Literal, Protocol, TypeVar

__all__ = ["option", "add_config_arguments", "config_from_args", "run_and_report", "flag_of"]

C = TypeVar("C")


class TrainSummary(Protocol):
    """What :func:`run_and_report` reads of a trainer's result (a ``TrainResult``)."""

    epoch: int | None
    iteration: int
    start_iteration: int
    seconds_per_iteration: float
    checkpoint: Path | None


def option(
    default: Any,
    help: str,
    *,
    flag: str | None = None,
    required: bool = False,
    metavar: str | None = None,
) -> Any:
    """A dataclass field with its command-line flag in the metadata.

    Args:
        default: the field's default (also the flag's, unless ``required``).
        help: what the field means; ``(default: ...)`` is appended on the command line.
        flag: the flag's name where it is not ``--field-name`` (e.g. ``--workers`` for ``num_workers``).
        required: the command line must give it (the dataclass still has ``default`` for library use).
        metavar: the value's name in the usage text.
    """
    meta = {"help": help, "flag": flag, "required": required, "metavar": metavar}
    return dataclasses.field(default=default, metadata=meta)


def flag_of(f: dataclasses.Field) -> str:
    """The command-line flag of config field ``f``."""
    return f.metadata.get("flag") or "--" + f.name.replace("_", "-")


def _value_type(hint: Any) -> tuple[type, tuple[Any, ...] | None]:
    """(the parser of a flag's value, its choices or None) for a field's type hint."""
    if typing.get_origin(hint) in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(hint) if a is not type(None)]
        if len(args) != 1:
            raise TypeError(f"no command-line flag for a union of {args}")
        hint = args[0]
    if typing.get_origin(hint) is Literal:
        choices = typing.get_args(hint)
        return type(choices[0]), choices
    if hint in (int, float, str):
        return hint, None
    raise TypeError(f"no command-line flag for fields of type {hint!r}")


def add_config_arguments(parser: argparse.ArgumentParser, cls: type) -> None:
    """One flag per field of the dataclass ``cls``, from the metadata written by :func:`option`."""
    hints = typing.get_type_hints(cls)
    for f in dataclasses.fields(cls):
        if "help" not in f.metadata:
            raise TypeError(f"{cls.__name__}.{f.name} has no help text: declare it with option()")
        required = bool(f.metadata.get("required"))
        text = f.metadata["help"]
        if not required and f.default is not None:
            text += " (default: %(default)s)"
        kwargs: dict[str, Any] = {"dest": f.name, "help": text}
        if required:
            kwargs["required"] = True
        else:
            kwargs["default"] = f.default
        if hints[f.name] is bool:
            kwargs["action"] = argparse.BooleanOptionalAction
        else:
            value_type, choices = _value_type(hints[f.name])
            kwargs["type"] = value_type
            if choices is not None:
                kwargs["choices"] = choices
            if choices is None:
                kwargs["metavar"] = (
                    f.metadata.get("metavar") or flag_of(f).lstrip("-").replace("-", "_").upper()
                )
        parser.add_argument(flag_of(f), **kwargs)


def config_from_args(cls: Callable[..., C], args: argparse.Namespace) -> C:
    """The config ``cls`` from flags added by :func:`add_config_arguments`."""
    return cls(**{f.name: getattr(args, f.name) for f in dataclasses.fields(cls)})  # type: ignore[arg-type]


def run_and_report(train: Callable[[C], TrainSummary], cfg: C) -> int:
    """Run ``train(cfg)`` with INFO logging and print a one-line summary (on rank 0 only under torchrun).

    Returns the exit code (0).
    """
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    result = train(cfg)
    if int(os.environ.get("RANK", "0")) == 0:
        done = result.iteration - result.start_iteration
        spi = result.seconds_per_iteration
        rate = 1.0 / spi if done and spi > 0 else float("nan")
        epochs = (
            f", {result.epoch}/{getattr(cfg, 'epochs', '?')} epochs done" if result.epoch is not None else ""
        )
        print(
            f"trained {done} iterations (total {result.iteration}{epochs}, {rate:.2f} it/s); "
            f"weights: {result.checkpoint}"
        )
    return 0
