"""``htnn train``: every flag built from its config field, with help and the field's default."""

from __future__ import annotations

import argparse
import dataclasses
import os
import subprocess
import sys
from pathlib import Path

import pytest

from htnn.commands import train as cmd
from htnn.training.cli import config_from_args, flag_of

# The flags ``htnn train MODEL`` had before they were built from the configs (NanoTrack's: those it was
# introduced with): every one must stay.
EARLIER_FLAGS = {
    "siamfc": "--data --out --dataset --subset --epochs --batch-size --lr-start --lr-end --momentum "
    "--weight-decay --max-iterations --pairs-per-epoch --pairs-per-seq --max-frame-gap --search-size "
    "--exemplar-size --noise-filter --no-noise-filter --bf16 --no-bf16 --seed --resume --init --init-scheme "
    "--workers --state-every --device --no-progress --param-digest-dir",
    "flynet": "--data --out --dataset --subset --batch-size --max-iterations --noise-filter "
    "--no-noise-filter --seed --resume --workers --state-every --device --no-progress --epochs --lr-start "
    "--lr-end --momentum --weight-decay --pairs-per-epoch --pairs-per-seq --max-frame-gap --max-translation "
    "--projection-seed --init",
    "nanotrack": "--data --out --dataset --subset --epochs --batch-size --lr-start --lr-end --momentum "
    "--weight-decay --max-iterations --pairs-per-epoch --pairs-per-seq --max-frame-gap --max-stretch "
    "--max-shift --exemplar-shift --exemplar-stretch --warmup-epochs --warmup-lr --negative-pairs "
    "--max-positives --max-negatives --negative-pair-cells --cls-weight --loc-weight --clip --train-layers "
    "--train-layers-epoch --backbone-lr-factor --bgr-input --no-bgr-input --noise-filter --no-noise-filter "
    "--seed --resume --init --workers --state-every --device --no-progress",
    "hstnn": "--data --siamfc --out --dataset --subset --iterations --batch-size --segment-len --lr "
    "--weight-decay --clip --sigma --center-weight --hidden --save-every --bf16 --no-bf16 --seed --resume "
    "--workers --device --no-progress",
}
REQUIRED = {
    "siamfc": "--data D --out O",
    "flynet": "--data D --out O",
    "nanotrack": "--data D --out O",
    "hstnn": "--data D --out O --siamfc S",
}


def _parsers() -> tuple[argparse.ArgumentParser, dict[str, argparse.ArgumentParser]]:
    root = argparse.ArgumentParser(prog="htnn")
    cmd.register(root.add_subparsers(dest="command"))
    train = next(a for a in root._actions if isinstance(a, argparse._SubParsersAction)).choices["train"]
    models = next(a for a in train._actions if isinstance(a, argparse._SubParsersAction)).choices
    return root, dict(models)


def _squeezed(text: str) -> str:
    """``text`` without white space (argparse wraps help lines, also at hyphens)."""
    return "".join(text.split())


@pytest.mark.parametrize("model", sorted(cmd.TRAINERS))
def test_every_field_has_a_flag_with_help_and_its_default(model: str) -> None:
    _, parsers = _parsers()
    parser = parsers[model]
    config = cmd.TRAINERS[model].config
    by_dest = {a.dest: a for a in parser._actions}
    shown = _squeezed(parser.format_help())
    for f in dataclasses.fields(config):
        action = by_dest[f.name]
        assert flag_of(f) in action.option_strings, (f.name, action.option_strings)
        assert action.help and action.help != argparse.SUPPRESS and f.metadata["help"] in action.help
        expanded = action.help % dict(vars(action), prog=parser.prog)
        assert _squeezed(expanded) in shown, f.name
        if f.metadata["required"]:
            assert action.required, f.name
            continue
        assert action.default == f.default, f.name
        if f.default is not None:
            assert f"(default: {f.default})" in expanded, expanded


@pytest.mark.parametrize("model", sorted(cmd.TRAINERS))
def test_flags_kept_and_defaults_are_the_configs(model: str) -> None:
    root, parsers = _parsers()
    options = {s for a in parsers[model]._actions for s in a.option_strings}
    assert set(EARLIER_FLAGS[model].split()) <= options
    config = cmd.TRAINERS[model].config
    args = root.parse_args(f"train {model} {REQUIRED[model]}".split())
    given = {"data": "D", "out": "O", **({"siamfc": "S"} if model == "hstnn" else {})}
    assert config_from_args(config, args) == config(**given)


def test_help_is_current() -> None:
    root, parsers = _parsers()
    texts = [root.format_help(), *(p.format_help() for p in parsers.values())]
    assert not any("so far" in t for t in texts)
    assert "-mhtnn.training.siamfc" in _squeezed(parsers["siamfc"].format_help())


def test_building_the_parser_imports_no_torch() -> None:
    src = Path(__file__).resolve().parents[1] / "src"
    code = (
        "import argparse, sys\n"
        "from htnn.commands import train\n"
        "p = argparse.ArgumentParser()\n"
        "train.register(p.add_subparsers())\n"
        "p.parse_args(['train', 'hstnn', '--data', 'D', '--out', 'O', '--siamfc', 'S'])\n"
        "assert 'torch' not in sys.modules, sorted(m for m in sys.modules if m.startswith('torch'))\n"
    )
    proc = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        env=dict(os.environ, PYTHONPATH=str(src)),
        timeout=60,
    )
    assert proc.returncode == 0, proc.stderr
