"""The experiments' tables (Markdown, CSV, LaTeX, terminal) and their JSON / config writers."""

from __future__ import annotations

import textwrap
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from htnn.evaluation.reports import csv_text
from htnn.evaluation.store import json_text
from htnn.files import atomic_write_text

__all__ = ["TERMINAL_WIDTH", "BEST_MARK", "Table", "write_table", "write_config", "write_json", "fmt"]

#: Widest line a table printed to a terminal may have (wider tables go to the Markdown / CSV files).
TERMINAL_WIDTH = 100
#: Marks a best cell in plain text, where Markdown has bold.
BEST_MARK = "*"


@dataclass
class Table:
    """A table with display cells, for Markdown / CSV / LaTeX; ``bold`` marks (row, col) cells."""

    header: list[str]
    rows: list[list[str]]
    bold: set[tuple[int, int]] = field(default_factory=set)
    caption: str = ""
    notes: list[str] = field(default_factory=list)
    latex_header: list[str] | None = None
    raw: list[list[Any]] | None = None  # numeric values for the CSV (defaults to the display cells)
    raw_header: list[str] | None = None

    def is_best(self, i: int, j: int) -> bool:
        """Whether cell (row ``i``, column ``j``) is marked best (an empty or ``-`` cell never is)."""
        return (i, j) in self.bold and self.rows[i][j] not in ("", "-")

    def markdown(self) -> str:
        def cell(i: int, j: int, v: str) -> str:
            return f"**{v}**" if self.is_best(i, j) else v

        lines = ["| " + " | ".join(self.header) + " |", "|" + "|".join("---" for _ in self.header) + "|"]
        for i, row in enumerate(self.rows):
            lines.append("| " + " | ".join(cell(i, j, v) for j, v in enumerate(row)) + " |")
        text = "\n".join(lines) + "\n"
        if self.caption:
            text = f"{self.caption}\n\n{text}"
        if self.notes:
            text += "\n" + "\n".join(f"- {n}" for n in self.notes) + "\n"
        return text

    def text(self, width: int = TERMINAL_WIDTH) -> str:
        """The table for a terminal: aligned columns, caption and notes wrapped, every line at most
        ``width`` characters (unless one cell alone is wider). Best cells end in :data:`BEST_MARK`.

        A table too wide for ``width`` is printed transposed (one line per column) when that fits, else in
        blocks of columns that each repeat the first one; the full table is in the Markdown/CSV files."""
        grid = [list(self.header)] + [
            [f"{v}{BEST_MARK}" if self.is_best(i, j) else v for j, v in enumerate(row)]
            for i, row in enumerate(self.rows)
        ]
        body = _aligned(grid, width)
        if body is None:
            body = _aligned([list(column) for column in zip(*grid, strict=True)], width)
        if body is None:
            body = _column_blocks(grid, width)
        lines = textwrap.wrap(self.caption, width) if self.caption else []
        lines += body
        notes = list(self.notes)
        if any(self.is_best(i, j) for i, j in self.bold if i < len(self.rows) and j < len(self.rows[i])):
            notes.append(f"{BEST_MARK}: best (bold in the Markdown table)")
        for note in notes:
            lines += textwrap.wrap(f"- {note}", width, subsequent_indent="  ")
        return "\n".join(lines) + "\n"

    def csv(self) -> str:
        return csv_text(self.raw_header or self.header, self.raw if self.raw is not None else self.rows)

    def latex(self) -> str:
        def esc(v: str) -> str:
            return v.replace("%", r"\%").replace("_", r"\_").replace("^", r"\^{}")

        head = self.latex_header or [esc(h) for h in self.header]
        out = [
            r"\begin{tabular}{l" + "c" * (len(self.header) - 1) + "}",
            r"\toprule",
            " & ".join(head) + r" \\",
        ]
        out.append(r"\midrule")
        for i, row in enumerate(self.rows):
            cells = [rf"\textbf{{{esc(v)}}}" if self.is_best(i, j) else esc(v) for j, v in enumerate(row)]
            out.append(" & ".join(cells) + r" \\")
        out += [r"\bottomrule", r"\end{tabular}"]
        if self.caption:
            out = [r"% " + self.caption] + out
        return "\n".join(out) + "\n"


def _line_widths(grid: list[list[str]]) -> list[int]:
    """The width of each column of ``grid`` (its longest cell)."""
    return [max(len(row[j]) for row in grid) for j in range(len(grid[0]))]


def _format_rows(grid: list[list[str]], columns: list[int]) -> list[str]:
    """``grid``'s rows restricted to ``columns``: the first left-aligned, the others right-aligned."""
    widths = _line_widths(grid)
    return [
        "  ".join(
            row[j].ljust(widths[j]) if k == 0 else row[j].rjust(widths[j]) for k, j in enumerate(columns)
        ).rstrip()
        for row in grid
    ]


def _aligned(grid: list[list[str]], width: int) -> list[str] | None:
    """Every row of ``grid`` as one aligned line, or None when a line would exceed ``width``."""
    if not grid or not grid[0]:
        return []
    lines = _format_rows(grid, list(range(len(grid[0]))))
    return lines if max(len(line) for line in lines) <= width else None


def _column_blocks(grid: list[list[str]], width: int) -> list[str]:
    """``grid`` in blocks of as many columns as fit ``width``, each block led by the first column and
    the blocks separated by an empty line."""
    widths = _line_widths(grid)
    blocks: list[list[int]] = []
    used = widths[0]
    for j in range(1, len(widths)):
        if blocks and used + 2 + widths[j] <= width:
            blocks[-1].append(j)
            used += 2 + widths[j]
        else:
            blocks.append([0, j])
            used = widths[0] + 2 + widths[j]
    lines: list[str] = []
    for block in blocks:
        lines += ([""] if lines else []) + _format_rows(grid, block)
    return lines


def write_table(out_dir: Path, stem: str, table: Table) -> str:
    """Write ``stem.md``, ``stem.csv`` and ``stem.tex``; returns the Markdown."""
    md = table.markdown()
    atomic_write_text(out_dir / f"{stem}.md", md)
    atomic_write_text(out_dir / f"{stem}.csv", table.csv())
    atomic_write_text(out_dir / f"{stem}.tex", table.latex())
    return md


def write_config(out_dir: Path, cfg: dict[str, Any]) -> None:
    atomic_write_text(out_dir / "config.json", json_text(cfg))


def write_json(path: Path, obj: Any) -> None:
    atomic_write_text(path, json_text(_clean(obj)))


def _clean(obj: Any) -> Any:
    """JSON-safe copy: non-finite floats -> None, numpy -> Python."""
    if isinstance(obj, dict):
        return {str(k): _clean(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_clean(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _clean(obj.tolist())
    if isinstance(obj, np.generic):
        obj = obj.item()
    if isinstance(obj, float) and not np.isfinite(obj):
        return None
    return obj


def fmt(v: float, digits: int = 1, scale: float = 1.0) -> str:
    """Display a number, ``-`` for NaN/None."""
    if v is None or not np.isfinite(v):
        return "-"
    return f"{v * scale:.{digits}f}"
