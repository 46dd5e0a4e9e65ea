"""What a report's numbers were computed with: the CPU, the checkpoints, every tracker's arithmetic and
the parameters that differ from the defaults.

The arithmetic is read from the cached configurations (``CACHE/<hash>/config.json``, the settings a run
was tracked with, precision resolved on the machine that tracked it), not from the current defaults: a
report re-rendered elsewhere still states what its numbers came from. SiamFC's ``precision`` defaults to
``auto``, bf16 only where the CPU has native bf16 arithmetic (avx512_bf16 or AMX), so the CPU flags are
part of the record.
"""

from __future__ import annotations

import json
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

from htnn.experiments.common import LABELS, ExperimentContext, ExperimentResult

__all__ = [
    "CPU_FLAGS",
    "cpu_description",
    "checkpoint_lines",
    "arithmetic",
    "experiment_arithmetic",
    "parameter_differences",
    "parameters_statement",
    "provenance_lines",
]

#: The instruction-set flags that decide the speed of fp32 / bf16 / int8 arithmetic on a CPU.
CPU_FLAGS = ("avx2", "avx512f", "avx512_vnni", "avx512_bf16", "amx_tile", "amx_bf16", "amx_int8")
#: Experiments that vary parameters on purpose (sweeps, the tuning search): left out of the statement
#: that the reported trackers run at their defaults.
SWEEPING = ("sensitivity", "tune")
#: Parameters naming a file (a checkpoint), not a setting.
FILE_PARAMETERS = ("head",)


def cpu_description(cpuinfo: str | Path = "/proc/cpuinfo") -> dict[str, Any]:
    """``{"model", "flags"}``: the CPU model and which of :data:`CPU_FLAGS` it has (``model`` is
    ``"unknown"`` where ``cpuinfo`` cannot be read)."""
    try:
        text = Path(cpuinfo).read_text(errors="replace")
    except OSError:
        return {"model": "unknown", "flags": []}
    model, flags = "unknown", set()
    for line in text.splitlines():
        key, _, value = line.partition(":")
        key = key.strip()
        if key == "model name" and model == "unknown":
            model = value.strip()
        elif key == "flags" and not flags:
            flags = set(value.split())
    return {"model": model, "flags": [f for f in CPU_FLAGS if f in flags]}


def arithmetic(config: Mapping[str, Any] | None) -> str:
    """The arithmetic of one cached configuration: SiamFC's resolved ``precision`` (fp32, bf16, int8),
    ``fp32 (ENGINE)`` for the NanoTrack network, ``not recorded`` for a custom factory."""
    if not config:
        return "unknown (no config.json)"
    resolved = config.get("resolved")
    if not isinstance(resolved, Mapping):
        return "not recorded (custom factory)"
    branch = resolved.get("config", {}).get("ann") if isinstance(resolved.get("config"), Mapping) else None
    branch = branch or resolved.get("siamfc")
    if isinstance(branch, Mapping) and "precision" in branch:
        return str(branch["precision"])
    if "engine" in resolved:
        return f"fp32 ({resolved['engine']})"
    return "unknown"


def _read(path: Path) -> dict[str, Any] | None:
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) else None


def experiment_arithmetic(ctx: ExperimentContext, result: ExperimentResult) -> dict[str, set[str]]:
    """Tracker name -> the arithmetic of every configuration ``result`` used (from its config.json's
    tracker hashes and the cache's stored configurations)."""
    config = _read(result.out_dir / "config.json") or {}
    out: dict[str, set[str]] = {}
    for t in config.get("trackers", []):
        stored = _read(ctx.cache.root / str(t.get("hash")) / "config.json")
        out.setdefault(str(t.get("name")), set()).add(arithmetic(stored))
    return out


def parameter_differences(results: Iterable[ExperimentResult]) -> dict[str, dict[str, Any]]:
    """Tracker name -> the parameters (other than checkpoint files) that differ from its defaults, over
    the experiments' recorded trackers (the sweeps and the tuning search left out): empty when every
    reported tracker runs at its defaults."""
    out: dict[str, dict[str, Any]] = {}
    for res in results:
        if res.name in SWEEPING:
            continue
        for t in (_read(res.out_dir / "config.json") or {}).get("trackers", []):
            params = {k: v for k, v in (t.get("params") or {}).items() if k not in FILE_PARAMETERS}
            if params:
                out.setdefault(str(t.get("name")), {}).update(params)
    return out


def parameters_statement(results: Iterable[ExperimentResult]) -> str:
    """One sentence: every reported tracker at its defaults, or which parameters differ."""
    changed = parameter_differences(results)
    if not changed:
        return "Parameters: every reported tracker runs at its defaults (the paper's values); none differs."
    listed = "; ".join(
        f"{LABELS.get(name, name)}: " + ", ".join(f"{k}={v}" for k, v in sorted(p.items()))
        for name, p in sorted(changed.items())
    )
    return f"Parameters that differ from the defaults (the paper's values): {listed}."


def checkpoint_lines(ctx: ExperimentContext) -> list[str]:
    """Markdown bullets: each checkpoint the report ran with, and for the HSTNN head the SiamFC network it
    was trained on, flagged when that is not the network given (HSTNN then measures a mismatched head)."""
    sha = {path: ctx.cache.weights_sha(path) for path in (ctx.weights, ctx.flynet_weights, ctx.hstnn_head)}
    lines = [
        f"- {role}: `{path}` (sha256 {str(sha[path])[:12]}...)." if path else f"- {role}: none given."
        for role, path in (
            ("SiamFC network", ctx.weights),
            ("FlyNet", ctx.flynet_weights),
            ("HSTNN temporal head", ctx.hstnn_head),
        )
    ]
    if ctx.hstnn_head and ctx.weights:
        from htnn.trackers.hstnn import load_hstnn_head

        trained_on = load_hstnn_head(ctx.hstnn_head)[1].get("siamfc") or {}
        head_sha = str(trained_on.get("sha256") or "")
        name = Path(str(trained_on.get("path") or "unknown")).name
        if not head_sha:
            lines.append("  It does not record the SiamFC network it was trained on.")
        elif head_sha == sha[ctx.weights]:
            lines.append(f"  Trained on the SiamFC network above ({name}).")
        else:
            lines.append(
                f"  **Trained on another SiamFC network** ({name}, sha256 {head_sha[:12]}...): HSTNN's "
                "numbers measure a head on features it was not trained on."
            )
    return lines


def provenance_lines(ctx: ExperimentContext, results: list[ExperimentResult]) -> list[str]:
    """Markdown lines: the parameters statement, the checkpoints, the arithmetic of every experiment's
    trackers and the CPU this report was rendered on."""
    tuned_here = "tune" in {r.name for r in results}
    lines = ["## What the numbers were computed with", "", f"- {parameters_statement(results)}"]
    lines.append(
        "- No parameter was tuned on the reported sequences"
        + (
            ": the tuning experiment searched a training split disjoint from them (checked before it runs)."
            if tuned_here
            else "; no tuning ran in this report."
        )
    )
    if ctx.params:
        lines.append(f"- `--set` for every HTNN-family tracker: {ctx.params}.")
    cpu = cpu_description()
    flags = ", ".join(cpu["flags"]) or "none of " + ", ".join(CPU_FLAGS)
    lines.append(f"- CPU this report was rendered on: {cpu['model']}; flags: {flags}.")
    lines += ["", "Checkpoints:", "", *checkpoint_lines(ctx)]
    lines += ["", "Arithmetic of each experiment's trackers, read from the cached configurations:", ""]
    lines += ["| Experiment | Arithmetic: trackers |", "|---|---|"]
    for res in results:
        by_arithmetic: dict[str, list[str]] = {}
        for name, kinds in experiment_arithmetic(ctx, res).items():
            for kind in sorted(kinds):
                by_arithmetic.setdefault(kind, []).append(LABELS.get(name, name))
        if by_arithmetic:
            cells = "; ".join(f"{kind}: {', '.join(names)}" for kind, names in by_arithmetic.items())
            lines.append(f"| {res.name} | {cells} |")
    return lines + [""]
