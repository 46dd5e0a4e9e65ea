"""What a reader sees: figures, printed tables and notes, dataset names in them, and the command-line help.

The experiments run on the fake trackers of :mod:`htnn.experiments.fakes` over the fake frames of
:mod:`htnn.evaluation.testing`, so these tests take seconds; figures are checked through their matplotlib
objects (lines, legends, locators), never through pixels.
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from htnn.evaluation.drift import DRIFT_THRESHOLDS
from htnn.evaluation.specs import DatasetSpec, TrackerSpec
from htnn.evaluation.store import config_hash, tracker_config
from htnn.evaluation.testing import make_fake_otb
from htnn.experiments.cache import ResultCache, Selection
from htnn.experiments.common import ExperimentContext
from htnn.experiments.fakes import FAKE_FACTORIES
from htnn.experiments.tables import TERMINAL_WIDTH, Table

LOADER = "htnn.evaluation.testing:load_fake_dataset"
GENERATED_MANIFEST = {
    "generator": "htnn.datasets.generator"
}  # what htnn generate's manifest.json starts with


# ----------------------------------------------------------------------------------------- figures


def test_drift_figure_keeps_identical_curves_apart_and_ticks_whole_sequences() -> None:
    from matplotlib.ticker import MaxNLocator

    from htnn.experiments.drift import drift_figure

    same = np.r_[np.full(10, 2.0), np.ones(10)]
    inst = {"siamfc": same, "htnn": same.copy(), "cann_dh": np.zeros(20)}
    acc = {"siamfc": np.zeros(20), "htnn": np.ones(20), "cann_dh": np.full(20, 3.0)}
    fig = drift_figure(DRIFT_THRESHOLDS, inst, acc)
    ann, hybrid, direct = fig.axes[0].get_lines()
    assert np.array_equal(ann.get_ydata(), hybrid.get_ydata())
    assert ann.get_linestyle() != hybrid.get_linestyle() and ann.get_marker() != hybrid.get_marker()
    assert hybrid.get_markersize() > ann.get_markersize()  # the later, hollow marker rings the earlier one
    legend = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    assert legend == ["ANN^SiamFC", "HTNN (identical to ANN^SiamFC)", "CANN^DH"]
    assert [t.get_text() for t in fig.axes[1].get_legend().get_texts()] == ["ANN^SiamFC", "HTNN", "CANN^DH"]
    assert len({(line.get_linestyle(), line.get_marker()) for line in (ann, hybrid, direct)}) == 3
    for ax in fig.axes:
        assert isinstance(ax.yaxis.get_major_locator(), MaxNLocator)
        ticks = ax.yaxis.get_major_locator().tick_values(0.0, 2.5)
        assert np.allclose(ticks, np.round(ticks)), ticks
        assert "(count)" in ax.get_ylabel()


def test_precision_and_success_plots_name_their_scores_and_units(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from htnn.evaluation import reports
    from htnn.evaluation.metrics import CE_THRESHOLDS, IOU_THRESHOLDS

    figures = {}
    monkeypatch.setattr(
        reports, "save_figure", lambda fig, path, **_: figures.setdefault(Path(path).name, fig)
    )
    precision = {"HTNN": (np.linspace(0, 1, len(CE_THRESHOLDS)), 0.858)}
    success = {"HTNN": (np.linspace(1, 0, len(IOU_THRESHOLDS)), 0.628)}
    reports.plot_precision_and_success(tmp_path, precision, success, "generated (GOT-10k layout)")
    expected = {
        "precision_plots.png": ("HTNN: Pr@20px 0.858", "(px)"),
        "success_plots.png": ("HTNN: AUC 0.628", "(IoU)"),
    }
    for name, (legend, unit) in expected.items():
        ax = figures[name].axes[0]
        assert [t.get_text() for t in ax.get_legend().get_texts()] == [legend]
        assert ax.get_xlabel().endswith(unit) and "fraction of frames" in ax.get_ylabel()
        assert ax.get_title().endswith("on generated (GOT-10k layout)")


# ----------------------------------------------------------------------------- runs on fake data


@pytest.fixture(scope="module")
def generated_looking_runs(tmp_path_factory: pytest.TempPathFactory) -> Iterator[dict]:
    """The demo's experiments (overall with every baseline, ablation, drift) on a fake benchmark named
    ``got10k`` whose root carries the generator's manifest, as the demo's generated benchmark does."""
    from htnn.experiments.ablation import run_ablation
    from htnn.experiments.drift import run_drift
    from htnn.experiments.overall import run_overall

    tmp = tmp_path_factory.mktemp("generated_looking")
    root = tmp / "data"
    make_fake_otb(root)
    (root / "manifest.json").write_text(json.dumps(GENERATED_MANIFEST))
    factories = {
        **FAKE_FACTORIES,
        "flynet": FAKE_FACTORIES["siamfc"],
        "hstnn": FAKE_FACTORIES["cann_dh"],
    }
    selection = Selection(DatasetSpec("got10k", str(root), {}, 1, LOADER))
    ctx = ExperimentContext([selection], tmp / "out", ResultCache(tmp / "out" / "cache"), factories=factories)
    yield {
        "ctx": ctx,
        "root": root,
        "overall": run_overall(ctx),
        "ablation": run_ablation(ctx),
        "drift": run_drift(ctx),
    }


def test_printed_tables_and_notes_fit_a_terminal(generated_looking_runs: dict) -> None:
    from htnn.demo import closing_summary

    runs = generated_looking_runs
    results = [runs[name] for name in ("overall", "ablation", "drift")]
    printed = closing_summary(results, runs["overall"].notes + runs["drift"].notes)
    for result in results:
        assert result.printed, f"{result.name} prints no table"
        printed += "".join(result.printed)
    too_wide = [line for line in printed.splitlines() if len(line) > TERMINAL_WIDTH]
    assert too_wide == []
    assert "ANN^SiamFC" in printed and "FlyNet" in printed and "HSTNN" in printed
    wide = (runs["ctx"].out / "overall" / "overall.md").read_text().splitlines()
    assert max(len(line) for line in wide) > TERMINAL_WIDTH  # the full table is in the file


def test_demo_notes_are_plain_and_keep_the_numbers(generated_looking_runs: dict) -> None:
    runs = generated_looking_runs
    overall = runs["overall"].data["values"]["got10k"]
    notes = runs["overall"].notes + runs["drift"].notes
    for jargon in ("does NOT hold", "strictly", "weakly", "->", "ordering"):
        assert not any(jargon in note for note in notes), jargon
    assert f"HTNN {overall['htnn']['precision'] * 100:.1f} %" in notes[0]
    assert "within 20 px" in notes[0] and "ANN^SiamFC" in notes[0]
    means = runs["drift"].data["orderings"]["instantaneous"]["means"]
    assert f"ANN^SiamFC {means['siamfc']:.2f}" in notes[1] and "the paper expects" in notes[1]


def test_generated_benchmark_is_named_as_generated_but_keyed_as_before(generated_looking_runs: dict) -> None:
    runs = generated_looking_runs
    ctx, root = runs["ctx"], runs["root"]
    for experiment in ("overall", "ablation", "drift"):
        md = (ctx.out / experiment / f"{experiment}.md").read_text()
        assert "generated (GOT-10k layout)" in md and "got10k" not in md, experiment
        assert "generated (GOT-10k layout)" in runs[experiment].printed[0]
    assert "got10k" in (ctx.out / "overall" / "overall.csv").read_text()  # the CSV keeps the loader name
    assert "got10k" in runs["overall"].data["values"]
    # display only: the configuration (and so its hash and result folder) holds the name, not the label
    spec = TrackerSpec("siamfc", FAKE_FACTORIES["siamfc"])
    dataset = DatasetSpec("got10k", str(root), {}, 1, LOADER)
    config = tracker_config(spec, dataset, 0, None)
    assert config["dataset"]["name"] == "got10k" and "generated" not in json.dumps(config)
    assert (ctx.cache.root / config_hash(config)).is_dir()


def test_wide_tables_print_transposed_or_in_blocks() -> None:
    narrow_rows = Table(["Dataset"] + [f"column {i}" for i in range(30)], [["a"] + ["1.0"] * 30])
    lines = narrow_rows.text(60).splitlines()
    assert max(map(len, lines)) <= 60 and lines[1].split() == ["column", "0", "1.0"]  # transposed
    many_rows = Table(
        ["Dataset"] + [f"column {i}" for i in range(30)], [[f"r{r}"] + ["1.0"] * 30 for r in range(40)]
    )
    lines = many_rows.text(60).splitlines()
    assert max(map(len, lines)) <= 60 and sum(line.startswith("Dataset") for line in lines) > 1  # blocks


# ----------------------------------------------------------------------------------- command line


def _options(parser: argparse.ArgumentParser, path: str) -> Iterator[tuple[str, argparse.Action]]:
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                yield from _options(sub, f"{path} {name}")
        elif not isinstance(action, argparse._HelpAction):
            yield path, action


#: Options hidden on purpose: hooks that let the tests swap in fake datasets and trackers.
HIDDEN = {"--loader", "--factory"}


def test_every_option_of_every_subcommand_has_help() -> None:
    from htnn.cli import build_parser

    missing = []
    for path, action in _options(build_parser(), "htnn"):
        name = "/".join(action.option_strings) or action.dest
        if action.help == argparse.SUPPRESS and set(action.option_strings) <= HIDDEN:
            continue
        if not isinstance(action.help, str) or not action.help.strip() or action.help == argparse.SUPPRESS:
            missing.append(f"{path} {name}")
    assert missing == []


def test_readme_command_table_lists_compare_average() -> None:
    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    row = next(line for line in readme.splitlines() if line.startswith("| `htnn compare "))
    assert "[--average]" in row and "`--average`:" in row
