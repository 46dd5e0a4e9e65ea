"""Range checks for parameter dataclasses: each names the parameter and the value at fault.

Values arrive from the command line (``--set NAME=VALUE``), JSON configs and Python calls, so every check
also rejects the wrong type (a string, a bool where a number is meant, 2.5 where an integer is meant) with
a ValueError rather than letting it fail later inside the arithmetic.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Iterable
from typing import Any

import numpy as np

__all__ = ["check_number", "check_integer", "check_choice", "check_bool"]


def _describe(owner: str, name: str) -> str:
    return f"{owner} parameter {name}" if owner else f"parameter {name}"


def check_number(
    owner: str,
    name: str,
    value: Any,
    low: float | None = None,
    high: float | None = None,
    low_open: bool = False,
    high_open: bool = False,
) -> None:
    """A finite real number in [low, high] (ends open where asked); bools and strings are refused."""
    what = _describe(owner, name)
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ValueError(f"{what} must be a number, got {value!r}")
    if not math.isfinite(value):
        raise ValueError(f"{what} must be finite, got {value!r}")
    if low is not None and (value <= low if low_open else value < low):
        raise ValueError(f"{what} must be {'>' if low_open else '>='} {low:g}, got {value!r}")
    if high is not None and (value >= high if high_open else value > high):
        raise ValueError(f"{what} must be {'<' if high_open else '<='} {high:g}, got {value!r}")


def check_integer(owner: str, name: str, value: Any, low: int | None = None, high: int | None = None) -> None:
    """An integer in [low, high]; floats (even 3.0), bools and strings are refused."""
    what = _describe(owner, name)
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise ValueError(f"{what} must be an integer, got {value!r}")
    if low is not None and value < low:
        raise ValueError(f"{what} must be >= {low}, got {value!r}")
    if high is not None and value > high:
        raise ValueError(f"{what} must be <= {high}, got {value!r}")


def check_choice(owner: str, name: str, value: Any, choices: Iterable[str]) -> None:
    """One of ``choices``."""
    choices = tuple(choices)
    if value not in choices:
        raise ValueError(
            f"{_describe(owner, name)} must be one of {', '.join(map(repr, choices))}, got {value!r}"
        )


def check_bool(owner: str, name: str, value: Any) -> None:
    """True or False (not 0/1 or a string)."""
    if not isinstance(value, (bool, np.bool_)):
        raise ValueError(f"{_describe(owner, name)} must be true or false, got {value!r}")
