"""Intervals, verdicts and the claims table: simulated benchmarks with a known difference, and a fake
experiment run (the fake trackers of htnn.experiments.fakes on tiny generated sequences)."""

from __future__ import annotations

import dataclasses
import json
import time
from pathlib import Path

import numpy as np
import pytest

from htnn.evaluation.compare import PairedDifference, group_difference, paired_difference
from htnn.evaluation.specs import DatasetSpec
from htnn.evaluation.testing import FakeDataset, make_fake_otb, write_fake_sequence
from htnn.experiments.cache import ResultCache, Selection
from htnn.experiments.claims import Bootstrap, build_claims, claims_table, narrow_claims
from htnn.experiments.common import ExperimentContext
from htnn.experiments.fakes import (
    COUNTER_ENV,
    DELAY_ENV,
    FAKE_FACTORIES,
    FAKE_NANOTRACK_FACTORIES,
    count_inits,
)
from htnn.experiments.paired import run_paired
from htnn.experiments.report import AllOptions, run_all
from htnn.experiments.verdicts import AGREES, DISAGREES, NOT_RUN, verdict

REPETITIONS = 200
N_SEQUENCES = 29


def simulated(rng: np.random.Generator, delta: float, n: int = N_SEQUENCES) -> tuple[np.ndarray, np.ndarray]:
    """Tracker A = B + delta + noise per sequence, B spread widely across sequences (as real benchmarks)."""
    b = rng.uniform(0.3, 0.9, n)
    return b + delta + rng.normal(0.0, 0.05, n), b


def test_the_interval_covers_a_known_difference_at_its_stated_rate() -> None:
    rng = np.random.default_rng(11)
    delta = 0.02
    covered = 0
    for rep in range(REPETITIONS):
        a, b = simulated(rng, delta)
        d = paired_difference(a, b, 0.9, resamples=999, seed=rep)
        covered += d.low <= delta <= d.high
    assert 0.85 <= covered / REPETITIONS <= 0.95


@pytest.mark.parametrize(
    ("delta", "direction", "expected", "at_least"),
    [
        (0.05, +1, AGREES, 0.98),  # large in the claimed direction
        (-0.05, +1, DISAGREES, 0.98),  # large against it
        (-0.05, -1, AGREES, 0.98),  # a claimed decrease (VNE, drift)
        (0.0, +1, "unresolved at n = 29", 0.8),  # no difference: the interval holds 0 ~90 % of the time
    ],
)
def test_verdicts_on_simulated_benchmarks(
    delta: float, direction: int, expected: str, at_least: float
) -> None:
    rng = np.random.default_rng(5)
    hits = 0
    for rep in range(REPETITIONS):
        a, b = simulated(rng, delta)
        d = paired_difference(a, b, 0.9, resamples=999, seed=rep)
        hits += verdict(d.low, d.high, direction, d.n) == expected
    assert hits / REPETITIONS >= at_least


def test_the_verdict_rule() -> None:
    assert verdict(0.1, 0.2, +1, 10) == AGREES
    assert verdict(-0.2, -0.1, +1, 10) == DISAGREES
    assert verdict(-0.2, -0.1, -1, 10) == AGREES
    assert verdict(-0.1, 0.1, +1, 10) == "unresolved at n = 10"
    assert verdict(0.0, 0.1, +1, 10) == "unresolved at n = 10"  # touching zero does not exclude it
    assert verdict(0.1, 0.2, +1, 1) == "unresolved at n = 1"  # one sequence bounds nothing
    # never worse by more than a point: margin -1
    assert verdict(-0.8, 0.5, +1, 10, margin=-1.0) == AGREES
    assert verdict(-2.0, -1.2, +1, 10, margin=-1.0) == DISAGREES
    assert verdict(-1.5, 0.5, +1, 10, margin=-1.0) == "unresolved at n = 10"
    with pytest.raises(ValueError):
        verdict(0.2, 0.1, +1, 10)


def test_group_difference_of_independent_groups() -> None:
    rng = np.random.default_rng(2)
    covered = 0
    for rep in range(100):
        x, y = rng.normal(0.10, 0.05, 26), rng.normal(0.0, 0.05, 8)
        d = group_difference(x, y, 0.9, resamples=999, seed=rep)
        assert (d.n_a, d.n_b, d.n) == (26, 8, 34)
        covered += d.low <= 0.10 <= d.high
    assert covered >= 80
    point = group_difference([1.0, 1.0], [0.5])
    assert (point.mean, point.low, point.high) == (0.5, 0.5, 0.5)


# ------------------------------------------------------------------------------------ a fake run

SOURCES = {"o": ("OTB", None), "v": ("VOT2015", None), "u": ("UAV123_10fps", 10.0)}
LENGTHS = {"otb1": 10, "otb2": 13, "otb3": 16, "vot1": 11, "vot2": 14, "uav1": 12, "uav2": 15}


class Tagged:
    """Fake sequences tagged with a source benchmark (and UAV123@10fps's frame rate) by name."""

    def __init__(self, root: str) -> None:
        self.inner = FakeDataset(root)
        self.names = self.inner.names

    def __getitem__(self, name: str):
        source, fps = SOURCES[name[0]]
        return dataclasses.replace(self.inner[name], dataset=source, fps=fps)


@pytest.fixture()
def tagged_root(tmp_path: Path) -> Path:
    root = tmp_path / "data"
    for k, (name, n) in enumerate(LENGTHS.items()):
        t = np.arange(n, dtype=float)
        gt = np.stack([1 + (k + t) % 9, np.full(n, 2.0 + k), np.full(n, 4.0), np.full(n, 4.0)], axis=1)
        write_fake_sequence(root, name, gt)
    return root


def fake_context(root: Path, out: Path) -> ExperimentContext:
    sel = Selection(DatasetSpec("fake", str(root), {}, 1, Tagged))
    factories = {**FAKE_FACTORIES, **FAKE_NANOTRACK_FACTORIES}
    return ExperimentContext(
        [sel], out, ResultCache(out / "cache"), factories=factories, quick=True, argv=["htnn"]
    )


STRIDES = (1, 2, 3)
OPTIONS = AllOptions(
    strides=STRIDES,
    resamples=999,
    nanotrack=True,
    sens_params=["lambda"],
    sens_grids={"lambda": [0.0, 0.5, 0.92, 1.0]},
    skip=("radar", "visual", "tune"),
)
#: ordering 10, baselines 6, VNE 5, ablation 10, drift 6, lambda 3, continuity (strides - 1) + the 10 fps
#: group, never-worse 3 pairs x strides x 2 metrics
EXPECTED_CLAIMS = 10 + 6 + 5 + 10 + 6 + 3 + len(STRIDES) + 3 * len(STRIDES) * 2


@pytest.mark.slow
def test_claims_table_from_a_fake_run_and_a_warm_rerender(
    tagged_root: Path, tmp_path: Path, monkeypatch
) -> None:
    counter = tmp_path / "inits.txt"
    monkeypatch.setenv(COUNTER_ENV, str(counter))
    out = tmp_path / "out"
    printed: list[str] = []
    run_all(fake_context(tagged_root, out), OPTIONS, log=printed.append)
    report = (out / "report.md").read_text()
    assert report.index("## Claims") < report.index("## What the numbers") < report.index("## Overall")
    claims = json.loads((out / "claims.json").read_text())["claims"]
    assert len(claims) == EXPECTED_CLAIMS
    assert (out / "claims.csv").read_text().count("\n") == EXPECTED_CLAIMS + 1
    for c in claims:
        assert c["verdict"] in (AGREES, DISAGREES, NOT_RUN) or c["verdict"].startswith("unresolved at n = ")
        assert (c["verdict"] == NOT_RUN) == (c["estimate"] is None)
        if c["verdict"] != NOT_RUN:
            assert c["low"] <= c["estimate"] <= c["high"] and c["measured"] in report
    by_short = {c["short"]: c for c in claims}
    assert by_short["HTNN > ANN^SiamFC, Pr@20px"]["verdict"] == AGREES  # perfect vs every 2nd frame off
    assert by_short["CANN^DH < ANN^SiamFC, Pr@20px"]["verdict"] == DISAGREES  # the fake CANN^DH is better
    assert by_short["HTNN > FlyNet, Pr@20px"]["verdict"] == NOT_RUN
    assert "--flynet-weights" in by_short["HTNN > FlyNet, Pr@20px"]["note"]
    assert by_short["HTNN < ANN^SiamFC, Inst. drift"]["verdict"] == "unresolved at n = 7"  # no failure at all
    assert by_short["lambda peak interior, lambda > 0.5"]["verdict"] == AGREES  # the fake peaks at 0.92
    assert by_short["HTNN-adapt >= ANN^SiamFC - 1 pt, Pr, stride 3"]["verdict"] == AGREES
    assert by_short["HTNN^Nano >= ANN^Nano - 1 pt, SR, stride 2"]["verdict"] == AGREES
    assert "every reported tracker runs at its defaults" in report and "No parameter was tuned" in report
    assert "not recorded (custom factory)" in report and "CPU this report was rendered on" in report
    tables = [text for text in printed if "\n" in text]  # the paired differences and the claims
    assert len(tables) == 2 and all(len(line) <= 100 for text in tables for line in text.splitlines())
    paired = (out / "paired" / "paired_by_source.md").read_text()
    assert "| VOT2015 |" in paired and "VNE (px, lower is better)" in paired
    assert "| 10 fps |" in (out / "paired" / "paired_by_rate.md").read_text()
    assert (out / "paired" / "never_worse.md").is_file()
    first = count_inits(counter)
    assert first > 0

    # warm cache: a slow tracker (2 s a frame) and the counter show that nothing is tracked again
    monkeypatch.setenv(DELAY_ENV, "2.0")
    ctx = fake_context(tagged_root, out)
    t0 = time.perf_counter()
    run_all(ctx, OPTIONS, log=lambda *_: None)
    assert time.perf_counter() - t0 < 120
    assert ctx.cache.tracked == 0 and count_inits(counter) == first
    again = json.loads((out / "claims.json").read_text())["claims"]
    assert again == claims  # seeded bootstraps: the same verdicts and intervals


def fake_otb_context(tmp_path: Path) -> tuple[ExperimentContext, Path]:
    """The fake OTB set with the fake trackers, and the output folder."""
    root = tmp_path / "data"
    make_fake_otb(root)
    out = tmp_path / "out"
    sel = Selection(DatasetSpec("fake", str(root), {}, 1, "htnn.evaluation.testing:load_fake_dataset"))
    return ExperimentContext([sel], out, ResultCache(out / "cache"), factories=dict(FAKE_FACTORIES)), out


def test_strides_pool_every_phase_per_sequence(tmp_path: Path) -> None:
    """Stride 3 of the fake OTB set: three phases per sequence, one pooled value (the mean) per sequence."""
    ctx, out = fake_otb_context(tmp_path)
    res = run_paired(ctx, (1, 3), resamples=99)

    def pr_every_second_bad(frames: int) -> float:
        return 1.0 - ((frames - 1) // 2) / frames

    # diag has 10 frames: phases of 4, 3 and 3 frames
    expected = np.mean([pr_every_second_bad(n) for n in (4, 3, 3)])
    assert res.data["values"][3]["siamfc"]["diag"]["precision"] == pytest.approx(expected)
    assert res.data["values"][3]["htnn"]["diag"]["precision"] == pytest.approx(1.0)
    offsets = set()
    for cfg in (out / "cache").glob("*/config.json"):
        ds = json.loads(cfg.read_text())["dataset"]
        if ds["stride"] == 3:
            offsets.add(ds.get("stride_offset", 0))
    assert offsets == {0, 1, 2}
    rows = [r for r in res.data["rows"] if r.stride == 3 and r.metric == "precision"]
    assert {(r.tracker, r.baseline) for r in rows} >= {("htnn", "siamfc"), ("htnn_adaptive", "siamfc")}
    assert all(r.difference.n == 3 for r in rows if r.group == "25-30 fps")  # one sample per sequence


def test_first_phase_only_is_what_the_tables_and_claims_say(tmp_path: Path) -> None:
    ctx, out = fake_otb_context(tmp_path)
    res = run_paired(ctx, (1, 3), resamples=99, all_phases=False)
    offsets = {
        json.loads(c.read_text())["dataset"].get("stride_offset", 0)
        for c in (out / "cache").glob("*/config.json")
    }
    assert offsets == {0}
    claims = build_claims({"paired": res}, strides=(1, 3), boot=Bootstrap(resamples=99))
    at_stride_3 = [c for c in claims if "stride 3" in c.statement and c.verdict != NOT_RUN]
    assert at_stride_3 and all("the first phase only" in c.statement + c.note for c in at_stride_3)
    assert not any("every phase" in c.statement + c.note for c in claims)
    assert "the first phase only" in (out / "paired" / "never_worse.md").read_text()
    rows = json.loads((out / "paired" / "paired.json").read_text())["rows"]
    row = next(r for r in rows if (r["tracker"], r["baseline"], r["stride"]) == ("htnn", "siamfc", 1))
    assert row["mean"] == pytest.approx(row["tracker_mean"] - row["baseline_mean"])


def test_eval_prints_the_paired_differences(tmp_path: Path, capsys) -> None:
    from htnn.cli import main

    root = tmp_path / "data"
    make_fake_otb(root)
    trackers = "siamfc=htnn.experiments.fakes:fake_siamfc,htnn=htnn.experiments.fakes:fake_htnn"
    args = [
        "eval",
        "--dataset",
        "fake",
        "--root",
        str(root),
        "--trackers",
        trackers,
        "--out",
        str(tmp_path / "e"),
    ]
    assert main([*args, "--loader", "htnn.evaluation.testing:load_fake_dataset", "--no-progress"]) == 0
    text = capsys.readouterr().out
    assert "htnn - siamfc (all, n = 3)" in text and "VNE px (lower better)" in text
    table = text[text.index("Paired differences") :].splitlines()
    assert len(table) >= 8 and all(len(line) <= 100 for line in table)
    csv = (tmp_path / "e" / "paired_differences.csv").read_text()
    assert csv.count(",htnn,siamfc,") == 4  # one row per metric


def test_every_claim_is_listed_with_a_verdict_when_experiments_are_missing(tmp_path: Path) -> None:
    """From the paired tables alone: the drift and lambda claims, and the NanoTrack family's, are 'not run'
    with the reason, never dropped; the table and the printed list hold every claim."""
    root = tmp_path / "data"
    make_fake_otb(root)
    out = tmp_path / "out"
    sel = Selection(DatasetSpec("fake", str(root), {}, 1, "htnn.evaluation.testing:load_fake_dataset"))
    ctx = ExperimentContext([sel], out, ResultCache(out / "cache"), factories=dict(FAKE_FACTORIES))
    boot = Bootstrap(resamples=99)
    claims = build_claims({"paired": run_paired(ctx, (1, 2), resamples=99)}, (1, 2), boot)
    assert len(claims) == 10 + 6 + 5 + 10 + 6 + 3 + 2 + 3 * 2 * 2
    why = {c.section: c.note for c in claims if c.verdict == NOT_RUN}
    assert "--skip drift" in why["Drift"] and "--skip sensitivity" in why["Sensitivity"]
    nano = [c for c in claims if "Nano" in c.short]
    assert nano and all(c.verdict == NOT_RUN and "not run" in c.note for c in nano)
    ordering = [c for c in claims if c.section == "Method ordering" and "ANN^SiamFC" in c.short]
    assert len(ordering) == 2 and all(c.verdict == AGREES for c in ordering)
    markdown = claims_table(claims, boot.confidence).markdown()
    assert all(f"| {i} | {c.statement} | {c.measure} |" in markdown for i, c in enumerate(claims, start=1))
    printed = narrow_claims(claims, boot.confidence).splitlines()
    assert all(len(line) <= 100 for line in printed)
    assert sum(line[:3].strip().isdigit() for line in printed[1:-1]) == len(claims)


@pytest.mark.parametrize("all_phases", [True, False])
def test_never_worse_table_verdicts_and_what_its_strides_ran(all_phases: bool) -> None:
    from htnn.experiments.paired import DifferenceRow, margin_table

    def row(stride: int, metric: str, low: float, high: float) -> DifferenceRow:
        diff = PairedDifference(29, 0.8, 0.8 + (low + high) / 2, (low + high) / 2, low, high, 0.9)
        return DifferenceRow(stride, "all", "htnn_adaptive", "siamfc", metric, diff)

    rows = [
        row(1, "precision", -0.005, 0.02),  # both lower ends above -1 point: never worse
        row(1, "success_rate", 0.001, 0.02),  # and better in SR
        row(2, "precision", -0.03, 0.01),  # a lower end below -1 point, the interval reaching above it
        row(2, "success_rate", 0.0, 0.01),
        row(3, "precision", -0.05, -0.02),  # wholly below -1 point: worse
        row(3, "success_rate", 0.0, 0.01),
    ]
    table = margin_table(rows, 1.0, all_phases)
    assert table is not None
    assert [(r[1], r[-2], r[-1]) for r in table.rows] == [
        ("1", "yes", "SR@IoU0.5"),
        ("2", "unresolved", "-"),
        ("3", "no", "-"),
    ]
    assert any(("every phase" in note) == all_phases for note in table.notes if note.startswith("Strides"))


@pytest.mark.parametrize(
    ("top", "expected"),
    [(0.90, AGREES), (0.95, DISAGREES)],  # a peak at 0.92 above the end; a plateau 0.92 .. 1
)
def test_a_lambda_plateau_reaching_the_end_is_no_interior_peak(top: float, expected: str) -> None:
    from htnn.experiments.common import ExperimentResult

    grid = [0.0, 0.5, 0.92, 1.0]
    per_sequence = [
        {f"seq{i}": pr + 0.01 * i for i in range(6)} for pr in (0.3, 0.6, 0.95, top)
    ]  # the same offset per sequence at every lambda: resampling moves the curve, not its shape
    sens = ExperimentResult(
        "sensitivity",
        "Parameter sensitivity",
        Path("."),
        data={"curves": {"lambda": {"values": grid, "per_sequence": per_sequence}}, "stride": 1},
    )
    claims = build_claims({"sensitivity": sens}, boot=Bootstrap(resamples=199))
    peak = next(c for c in claims if c.short == "lambda peak interior, lambda > 0.5")
    assert peak.verdict == expected
    assert peak.estimate == (0.92 if expected == AGREES else 1.0)
