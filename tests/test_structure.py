"""The package's shape: no import circles or private cross-module imports in the evaluation, experiment,
dataset-registry and command-line modules, and a command line that starts without torch."""

from __future__ import annotations

import ast
import os
import subprocess
import sys
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src"
#: Modules whose imports these tests hold to the rules (prefixes of dotted names).
CHECKED = (
    "htnn.evaluation",
    "htnn.experiments",
    "htnn.commands.eval",
    "htnn.commands.compare",
    "htnn.commands.experiment",
    "htnn.commands.bench",
    "htnn.commands.demo",
    "htnn.commands.generate",
    "htnn.commands.theory",
    "htnn.cli",
    "htnn.demo",
    "htnn.datasets.registry",
    "htnn.datasets.devdata",
    "htnn.datasets.sequence_folder",
)
#: Subcommands whose modules import torch while building their parser (owned elsewhere).
IMPORT_TORCH_AT_PARSER_TIME: dict[str, str] = {}
COMMANDS = (
    "demo",
    "track",
    "bench",
    "theory",
    "eval",
    "compare",
    "experiment",
    "train",
    "generate",
    "params",
)


def _modules() -> dict[str, Path]:
    mods = {}
    for p in (SRC / "htnn").rglob("*.py"):
        parts = list(p.relative_to(SRC).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        mods[".".join(parts)] = p
    return mods


def _checked(module: str) -> bool:
    return any(module == c or module.startswith(c + ".") for c in CHECKED)


def _import_graph(mods: dict[str, Path]) -> tuple[dict[str, set[str]], list[tuple[str, str, str]]]:
    """Every import (module level and inside functions) between htnn modules, and the private names
    imported from another module."""
    graph: dict[str, set[str]] = {m: set() for m in mods}
    private = []
    for m, p in mods.items():
        for node in ast.walk(ast.parse(p.read_text())):
            if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                for alias in node.names:
                    sub = f"{node.module}.{alias.name}"
                    if sub in mods:
                        graph[m].add(sub)
                    elif node.module in mods:
                        graph[m].add(node.module)
                        name = alias.name
                        if name.startswith("_") and not (name.startswith("__") and name.endswith("__")):
                            private.append((m, node.module, name))
            elif isinstance(node, ast.Import):
                graph[m].update(a.name for a in node.names if a.name in mods)
    return graph, private


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                found.append(sorted(comp))

    for v in graph:
        if v not in index:
            visit(v)
    return found


def test_no_import_circles_and_no_private_imports():
    graph, private = _import_graph(_modules())
    circles = [c for c in _cycles(graph) if any(_checked(m) for m in c)]
    assert circles == [], f"import circles: {circles}"
    bad = [p for p in private if _checked(p[0])]
    assert bad == [], f"private names imported from other modules: {bad}"


def _without_torch(code: str) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(SRC)}
    return subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120)


HEAVY = ("torch", "numpy", "cv2", "matplotlib", "scipy")


@pytest.mark.parametrize(
    "command",
    [
        pytest.param(
            c,
            marks=pytest.mark.xfail(reason=IMPORT_TORCH_AT_PARSER_TIME[c], strict=True)
            if c in IMPORT_TORCH_AT_PARSER_TIME
            else (),
        )
        for c in (
            "demo",
            "track",
            "bench",
            "theory",
            "eval",
            "compare",
            "experiment",
            "train",
            "generate",
            "params",
        )
    ],
)
def test_building_a_subcommand_parser_imports_no_heavy_module(command):
    """Each subcommand's parser, built alone as ``htnn COMMAND ...`` builds it, leaves torch, numpy,
    OpenCV, matplotlib and scipy unimported: they load inside the functions that run."""
    r = _without_torch(
        "import sys; from htnn.cli import build_parser; "
        f"build_parser([{command!r}]); "
        f"heavy = [m for m in {HEAVY!r} if m in sys.modules]; assert not heavy, heavy"
    )
    assert r.returncode == 0, r.stderr[-2000:]


def test_top_level_help_imports_no_subcommand():
    """``htnn --help`` lists every subcommand without importing any of their modules."""
    r = _without_torch(
        "import sys; from htnn.cli import build_parser; build_parser([]); "
        "assert 'torch' not in sys.modules and 'numpy' not in sys.modules; "
        "assert not [m for m in sys.modules if m.startswith('htnn.commands.')]"
    )
    assert r.returncode == 0, r.stderr[-2000:]
    env = {**os.environ, "PYTHONPATH": str(SRC)}
    command = [sys.executable, "-m", "htnn.cli", "--help"]
    out = subprocess.run(command, env=env, capture_output=True, text=True)
    assert out.returncode == 0
    for name in (
        "demo",
        "track",
        "bench",
        "theory",
        "eval",
        "compare",
        "experiment",
        "train",
        "generate",
        "params",
    ):
        assert f"    {name}" in out.stdout


def test_listing_help_matches_each_subcommand_module(monkeypatch):
    """The one-line helps of the listing are the ones the subcommand modules register."""
    from htnn.cli import SUBCOMMANDS, build_parser

    monkeypatch.setenv("COLUMNS", "1000")  # no line wrapping inside a help

    for name, (_, one_line) in SUBCOMMANDS.items():
        if name in IMPORT_TORCH_AT_PARSER_TIME:
            continue
        listing = " ".join(build_parser([name]).format_help().split())
        assert f"{name} {one_line}" in listing, name
