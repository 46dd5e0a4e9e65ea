"""Every tracker parameter, read from the dataclasses that own it: the source of ``docs/parameters.md``.

Each field of a parameter dataclass is one ``--set NAME=VALUE`` setting; its default is the field's
default and its meaning the dataclass docstring's ``Attributes:`` entry, so the table below is written
nowhere else. ``htnn params --markdown`` prints the page; a test fails when the committed page is stale.
"""

from __future__ import annotations

import dataclasses
import re
from dataclasses import dataclass
from typing import Any

__all__ = ["Parameter", "parameter_groups", "field_docs", "markdown"]


@dataclass(frozen=True)
class Parameter:
    """One settable parameter."""

    name: str  # the ``--set`` name (a dataclass field)
    symbol: str  # the paper's symbol accepted as an alias, or ""
    default: Any
    doc: str


def field_docs(cls: type) -> dict[str, str]:
    """``{field: description}`` from the ``Attributes:`` section of a dataclass docstring.

    An entry is ``name: text`` (or ``name1, name2: text``) indented under ``Attributes:``, continued by
    more deeply indented lines.
    """
    doc = cls.__doc__ or ""
    lines = doc.splitlines()
    try:
        start = next(i for i, line in enumerate(lines) if line.strip() == "Attributes:")
    except StopIteration:
        return {}
    out: dict[str, str] = {}
    current: list[str] = []
    entry_indent: int | None = None
    names: list[str] = []
    for line in lines[start + 1 :]:
        if not line.strip():
            continue
        indent = len(line) - len(line.lstrip())
        match = re.match(r"\s*([A-Za-z_][\w]*(?:\s*,\s*[A-Za-z_][\w]*)*)\s*:\s(.*)", line)
        if match and (entry_indent is None or indent == entry_indent):
            for name in names:
                out[name] = " ".join(current)
            entry_indent = indent
            names = [n.strip() for n in match.group(1).split(",")]
            current = [match.group(2).strip()]
        elif entry_indent is not None and indent > entry_indent:
            current.append(line.strip())
        else:
            break
    for name in names:
        out[name] = " ".join(current)
    return out


def _symbols() -> dict[str, str]:
    from htnn.trackers.registry import PARAMETER_ALIASES

    out: dict[str, str] = {}
    for symbol, field_name in PARAMETER_ALIASES.items():
        out.setdefault(field_name, symbol)
    return out


def parameter_groups() -> list[tuple[str, str, list[Parameter]]]:
    """(title, which trackers read it, parameters) per parameter dataclass of the tracker family."""
    from htnn.adaptive.params import AdaptiveParams
    from htnn.cann import CANNParams
    from htnn.fusion import FusionParams
    from htnn.nanotrack.params import NanoTrackParams
    from htnn.siamfc.branch import SiamFCParams
    from htnn.trackers.hybrid import HybridConfig

    symbols = _symbols()
    groups = [
        (
            "SiamFC branch",
            "`siamfc` and the trackers over it (`htnn`, `cann_dh`, ..., `htnn_adaptive`)",
            SiamFCParams,
            (),
        ),
        (
            "NanoTrack branch",
            "`nanotrack` and the trackers over it (`htnn_nano`, ..., `htnn_adaptive_nano`)",
            NanoTrackParams,
            (),
        ),
        ("CANN", "every tracker with a CANN (not `siamfc`, `nanotrack`)", CANNParams, ("n",)),
        ("Fusion", "every tracker with a CANN", FusionParams, ()),
        ("Adaptive fusion", "`htnn_adaptive` and `htnn_adaptive_nano`", AdaptiveParams, ()),
    ]
    out: list[tuple[str, str, list[Parameter]]] = []
    for title, users, cls, hidden in groups:
        docs = field_docs(cls)
        params = [
            Parameter(f.name, symbols.get(f.name, ""), _default(f), docs.get(f.name, ""))
            for f in dataclasses.fields(cls)
            if f.name not in hidden
        ]
        out.append((title, users, params))
    top = field_docs(HybridConfig)
    seed = next(f for f in dataclasses.fields(HybridConfig) if f.name == "seed")
    out.append(("Run", "every tracker of the family", [Parameter("seed", "", seed.default, top["seed"])]))
    return out


def _default(f: dataclasses.Field) -> Any:
    if f.default is not dataclasses.MISSING:
        return f.default
    if f.default_factory is not dataclasses.MISSING:  # type: ignore[misc]
        return f.default_factory()  # type: ignore[misc]
    return None


def _cell(text: str) -> str:
    """Docstring text as a Markdown table cell (reST roles and double backticks to plain code)."""
    text = re.sub(r":(?:mod|func|class|meth|data|attr):`~?([^`]+)`", r"`\1`", text)
    return text.replace("``", "`").replace("|", "\\|")


def _format_default(value: Any) -> str:
    if isinstance(value, float):
        return f"{value:.6g}"
    return repr(value) if isinstance(value, str) else str(value)


def markdown() -> str:
    """The parameters page (``docs/parameters.md``)."""
    lines = [
        "# Tracker parameters",
        "",
        "Every parameter of the HTNN tracker family, its default and its meaning, generated from the",
        "parameter dataclasses by `htnn params --markdown` (do not edit by hand: a test compares this page",
        "with the code). Set any of them with `--set NAME=VALUE` on `htnn track`, `htnn eval` and",
        "`htnn bench speed`, or as keyword arguments of `htnn.trackers.build_tracker`; the paper's symbol,",
        "where it has one, is accepted as the name too (`--set lambda=0.9`, `--set tau_c=0.5`). Values are",
        "range-checked when the tracker is built.",
        "",
    ]
    for title, users, params in parameter_groups():
        lines += [
            f"## {title}",
            "",
            f"Read by {users}.",
            "",
            "| name | symbol | default | meaning |",
            "|---|---|---|---|",
        ]
        for p in params:
            symbol = f"`{p.symbol}`" if p.symbol else ""
            lines.append(f"| `{p.name}` | {symbol} | `{_format_default(p.default)}` | {_cell(p.doc)} |")
        lines.append("")
    return "\n".join(lines)[:-1] + "\n"
