"""The Results experiments on fake trackers with known errors (htnn.experiments.fakes) and fake data."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest

from htnn.evaluation.runner import DatasetSpec, TrackerSpec
from htnn.evaluation.testing import make_fake_otb, write_fake_sequence
from htnn.experiments.ablation import ablation_table, relative_change, run_ablation, weighted_overall
from htnn.experiments.cache import ResultCache, Selection
from htnn.experiments.common import ExperimentContext, canonical_params
from htnn.experiments.continuity import linear_fit, run_continuity
from htnn.experiments.drift import run_drift
from htnn.experiments.fakes import COUNTER_ENV, FAKE_FACTORIES, count_inits
from htnn.experiments.overall import radar_normalise, radar_radius, run_overall, run_radar
from htnn.experiments.report import AllOptions, run_all
from htnn.experiments.sensitivity import parse_grids, run_sensitivity, unimodal_verdict
from htnn.experiments.tune import SplitOverlapError, check_disjoint, run_tune
from htnn.experiments.visual import best_window

LOADER = "htnn.evaluation.testing:load_fake_dataset"


def pr_bad_every(n_frames: int, k: int) -> float:
    """Precision of a fake spoiling every frame i >= 1 with i % k == 0 (hand count)."""
    bad = sum(1 for i in range(1, n_frames) if i % k == 0)
    return 1.0 - bad / n_frames


# the fake OTB set: diag 10 frames, still 8, zigzag 12
LENGTHS = {"diag": 10, "still": 8, "zigzag": 12}


@pytest.fixture()
def fake_root(tmp_path: Path) -> Path:
    root = tmp_path / "data"
    make_fake_otb(root)
    # a third attribute for the radar charts
    write_fake_sequence(root, "extra", np.tile([6.0, 5.0, 4.0, 4.0], (9, 1)), attributes=("IV", "FM"))
    return root


def make_ctx(root: Path, out: Path, sequences: tuple[str, ...] | None = None, **kw) -> ExperimentContext:
    sel = Selection(DatasetSpec("fake", str(root), {}, 1, LOADER), sequences)
    return ExperimentContext(
        [sel],
        out,
        ResultCache(out / "cache"),
        factories=dict(FAKE_FACTORIES),
        quick=True,
        argv=["htnn", "experiment", "test"],
        **kw,
    )


def mean_pr(names: list[str], k: int) -> float:
    return float(np.mean([pr_bad_every(LENGTHS[n], k) if k else 1.0 for n in names]))


def test_overall_values_and_skips(fake_root: Path, tmp_path: Path) -> None:
    names = ["diag", "still", "zigzag"]
    ctx = make_ctx(fake_root, tmp_path / "out", tuple(names))
    res = run_overall(ctx)
    v = res.data["values"]["fake"]
    assert v["htnn"]["precision"] == pytest.approx(1.0)
    assert v["siamfc"]["precision"] == pytest.approx(mean_pr(names, 2))  # (0.6 + 0.625 + 7/12) / 3
    assert v["siamfc"]["precision"] == pytest.approx((0.6 + 0.625 + 7 / 12) / 3)
    assert v["cann_dh"]["precision"] == pytest.approx(mean_pr(names, 3))
    assert "flynet" not in v and "hstnn" not in v
    md = (tmp_path / "out" / "overall" / "overall.md").read_text()
    assert "FlyNet skipped" in md and "HSTNN skipped" in md
    assert "| fake | **100.0** | **100.0** |" in md
    assert (tmp_path / "out" / "overall" / "overall.tex").read_text().count(r"\\") >= 2
    csv = (tmp_path / "out" / "overall" / "overall.csv").read_text()
    assert "siamfc" in csv and "flynet" in csv
    cfg = json.loads((tmp_path / "out" / "overall" / "config.json").read_text())
    assert cfg["experiment"] == "overall" and cfg["datasets"][0]["sequences"] == names
    assert {t["name"] for t in cfg["trackers"]} == {"htnn", "cann_dh", "siamfc", "cann_m"}


def test_ablation_relative_changes(fake_root: Path, tmp_path: Path) -> None:
    names = ["diag", "still", "zigzag"]
    res = run_ablation(make_ctx(fake_root, tmp_path / "out", tuple(names)))
    dh = mean_pr(names, 3)
    rows = res.data["values"]["fake"]
    assert rows["cann_dh"]["precision"] == pytest.approx(dh)
    assert relative_change(rows["htnn"]["precision"], dh) == pytest.approx(1.0 / dh - 1.0)
    md = (tmp_path / "out" / "ablation" / "ablation.md").read_text()
    assert f"+{(1.0 / dh - 1.0) * 100:.1f}%" in md
    assert f"+{(mean_pr(names, 6) / dh - 1.0) * 100:.1f}%" in md  # estimation-fusion only


def test_weighted_overall_row() -> None:
    values = {
        "A": {
            "cann_dh": {"precision": 0.2, "success_rate": 0.1},
            "htnn": {"precision": 0.4, "success_rate": 0.3},
        },
        "B": {
            "cann_dh": {"precision": 0.5, "success_rate": 0.4},
            "htnn": {"precision": 0.6, "success_rate": 0.5},
        },
    }
    counts = {"A": 1, "B": 3}
    w = weighted_overall(values, counts)
    assert w["cann_dh"]["precision"] == pytest.approx((0.2 + 3 * 0.5) / 4)
    assert w["htnn"]["precision"] == pytest.approx((0.4 + 3 * 0.6) / 4)
    assert list(w) == ["cann_dh", "htnn"]  # the datasets' order, whatever the hash seed: stable files
    full = {
        ds: {r: per.get(r, per["htnn"]) for r in ("cann_dh", "htnn_rep_only", "htnn_est_only", "htnn")}
        for ds, per in values.items()
    }
    t = ablation_table(full, counts)
    rel = (0.55 / 0.425 - 1) * 100
    assert t.rows[-1][0] == "Overall" and t.rows[-1][-2] == f"+{rel:.1f}%"
    assert t.rows[0][1] == "20.0" and t.rows[0][-2] == "+100.0%"


def test_radar_normalisation_by_hand() -> None:
    table = {"m1": {"FM": 0.8, "OCC": 0.5}, "m2": {"FM": 0.4, "OCC": 0.5}}
    radii, best = radar_normalise(table, higher=True)
    assert best == {"FM": 0.8, "OCC": 0.5}
    assert radii["m1"]["FM"] == pytest.approx(1.0) and radii["m2"]["OCC"] == pytest.approx(1.0)
    # m2 on FM: gap 1 - 0.4/0.8 = 0.5 -> 1 - log(1 + 50) / log(101)
    assert radii["m2"]["FM"] == pytest.approx(1 - np.log(51) / np.log(101))
    low, bestv = radar_normalise({"m1": {"FM": 2.0}, "m2": {"FM": 8.0}}, higher=False)
    assert bestv["FM"] == 2.0
    assert low["m2"]["FM"] == pytest.approx(1 - np.log(1 + 75) / np.log(101))  # gap 1 - 2/8
    assert radar_radius(1.0) == pytest.approx(0.0) and radar_radius(0.0) == pytest.approx(1.0)
    r = radar_radius(np.linspace(0, 1, 11))
    assert np.all(np.diff(r) < 0)


def test_radar_writes_chart(fake_root: Path, tmp_path: Path) -> None:
    res = run_radar(make_ctx(fake_root, tmp_path / "out"))
    assert res.figures and res.figures[0].is_file()
    pr = res.data["fake"]["precision"]
    assert set(pr["best"]) == {"FM", "OCC", "IV"}
    assert pr["radius"]["htnn"]["FM"] == pytest.approx(1.0)


def test_unimodal_verdicts() -> None:
    lam = [0.0, 0.2, 0.4, 0.6, 0.8, 0.92, 1.0]
    ok = unimodal_verdict(lam, [0.5, 0.55, 0.6, 0.7, 0.78, 0.8, 0.75])
    assert ok["holds"] and ok["peak_x"] == 0.92 and ok["verdict"].startswith("SUPPORTED")
    assert not unimodal_verdict(lam, [0.5, 0.55, 0.6, 0.7, 0.78, 0.79, 0.8])["interior"]  # peak at 1
    left = unimodal_verdict(lam, [0.5, 0.8, 0.7, 0.6, 0.5, 0.45, 0.4])
    assert left["unimodal"] and left["interior"] and not left["ann_side"] and not left["holds"]
    bimodal = unimodal_verdict(lam, [0.5, 0.7, 0.6, 0.65, 0.78, 0.8, 0.75])
    assert not bimodal["unimodal"] and not bimodal["holds"]
    assert unimodal_verdict(lam, [0.5, 0.7, 0.69, 0.72, 0.78, 0.8, 0.75], tol=0.02)["holds"]
    assert unimodal_verdict([0.92, 0.0, 1.0], [0.8, 0.5, 0.7])["holds"]  # unsorted input
    plateau = unimodal_verdict(lam, [0.5, 0.55, 0.6, 0.7, 0.78, 0.8, 0.8])  # max shared with the end
    assert plateau["unimodal"] and not plateau["interior"] and not plateau["holds"]


def test_parse_grids() -> None:
    g = parse_grids(["tau_c=0.5,0.71", "lambda=0:1:5"])
    assert g == {"tau_c": [0.5, 0.71], "lambda": [0.0, 0.25, 0.5, 0.75, 1.0]}
    with pytest.raises(ValueError):
        parse_grids(["tau_c"])


def test_sensitivity_reuses_default_run(fake_root: Path, tmp_path: Path, monkeypatch) -> None:
    counter = tmp_path / "inits.txt"
    monkeypatch.setenv(COUNTER_ENV, str(counter))
    ctx = make_ctx(fake_root, tmp_path / "out", ("diag", "still", "zigzag"))
    run_overall(ctx)
    before = count_inits(counter)
    grids = {"tau_c": [0.5, 0.71, 1.0], "lambda": [0.0, 0.5, 0.92, 1.0]}
    res = run_sensitivity(ctx, grids, ["tau_c", "lambda"])
    # 2 non-default tau_c + 3 non-default lambda points, 3 sequences each; the default is reused
    assert count_inits(counter) - before == (2 + 3) * 3
    c = res.data["curves"]
    assert c["tau_c"]["precision"][1] == pytest.approx(1.0)
    assert c["tau_c"]["precision"][0] == pytest.approx(mean_pr(["diag", "still", "zigzag"], 2))
    assert c["tau_c"]["hash"][1] == c["lambda"]["hash"][2]  # same run at the default
    v = res.data["lambda_verdict"]
    assert v["peak_x"] == 0.92 and v["holds"]  # the fake's lambda curve is unimodal around 0.92
    assert (tmp_path / "out" / "sensitivity" / "sensitivity_lambda.png").is_file()


def test_canonical_params_registry() -> None:
    spec = canonical_params(
        TrackerSpec("htnn", None, {"lambda": 0.92, "tau_c": 0.71, "nu_A": 0.078}, "w.pth")
    )
    assert spec.params == {"nu_A": 0.078}


def test_tune_refuses_overlap_and_runs(fake_root: Path, tmp_path: Path) -> None:
    ctx = make_ctx(fake_root, tmp_path / "out", ("diag", "zigzag"))
    ds = ctx.selections[0].dataset
    with pytest.raises(SplitOverlapError, match="zigzag"):
        check_disjoint([Selection(ds, ("still", "zigzag"))], ctx.selections)
    with pytest.raises(SplitOverlapError, match="zigzag"):  # another stride is the same data
        check_disjoint(
            [Selection(DatasetSpec("fake", str(fake_root), {}, 3, LOADER), ("zigzag",))], ctx.selections
        )
    with pytest.raises(SplitOverlapError):
        run_tune(ctx, [], ["lambda"])
    with pytest.raises(SplitOverlapError):
        run_tune(ctx, [Selection(ds, None)], ["lambda"])  # all sequences include the reported ones
    res = run_tune(ctx, [Selection(ds, ("still", "extra"))], ["lambda"], grids={"lambda": [0.0, 0.92]})
    assert res.data["best"]["params"] == {"lambda": 0.92}
    assert res.data["best"]["precision"] == pytest.approx(1.0)
    assert (tmp_path / "out" / "tune" / "tune.md").is_file()


def test_tune_optuna_or_clear_error(fake_root: Path, tmp_path: Path) -> None:
    ctx = make_ctx(fake_root, tmp_path / "out", ("diag",))
    train = [Selection(ctx.selections[0].dataset, ("still",))]
    try:
        import optuna  # noqa: F401
    except ImportError:
        with pytest.raises(ImportError, match="pip install"):
            run_tune(ctx, train, ["lambda"], method="optuna", trials=2)
        return
    res = run_tune(ctx, train, ["lambda"], method="optuna", trials=3, ranges={"lambda": (0.5, 1.0, False)})
    assert len(res.data["trials"]) == 3


def test_drift_table_on_constructed_failures(tmp_path: Path) -> None:
    root = tmp_path / "data"
    write_fake_sequence(root, "long", np.tile([5.0, 5.0, 5.0, 5.0], (45, 1)), size=16)
    sel = Selection(DatasetSpec("fake", str(root), {}, 1, LOADER))
    factories = {
        "siamfc": TrackerSpec("siamfc", "htnn.experiments.fakes:fake", {"jump_at": 5}).factory,
        "htnn": "htnn.experiments.fakes:fake",
        "cann_dh": "htnn.experiments.fakes:fake",
    }
    ctx = ExperimentContext(
        [sel], tmp_path / "out", ResultCache(tmp_path / "out" / "cache"), factories=factories
    )
    ctx.params = {}
    # jump for ANN (instantaneous), slow 0.5 px/frame drift for CANN^DH (accumulative), perfect HTNN

    def spec(role: str, **p):
        extra = {"siamfc": {"jump_at": 5}, "cann_dh": {"drift_rate": 0.5}, "htnn": {}}[role]
        return TrackerSpec(role, "htnn.experiments.fakes:fake", {**extra, **p})

    ctx.spec = spec  # type: ignore[method-assign]
    res = run_drift(ctx)
    md = (tmp_path / "out" / "drift" / "drift.md").read_text()
    assert "| fake | 1.00 | **0.00** | **0.00** | **0.00** | **0.00** | 1.00 | 1.0 | **0.0** | 1.0 |" in md
    o = res.data["orderings"]
    assert o["instantaneous"]["means"] == {"siamfc": 1.0, "htnn": 0.0, "cann_dh": 0.0}
    assert not o["instantaneous"]["holds_on_means"]  # HTNN = CANN^DH: not strictly ordered
    assert (tmp_path / "out" / "drift" / "drift_curves.png").is_file()


def test_continuity_strides_and_fit(fake_root: Path, tmp_path: Path) -> None:
    ctx = make_ctx(fake_root, tmp_path / "out", ("diag", "still", "zigzag"))
    res = run_continuity(ctx, (1, 2))
    s = res.data["strides"]
    assert s[1]["pr_siamfc"] == pytest.approx(mean_pr(["diag", "still", "zigzag"], 2))
    # stride 2: diag 5 frames, still 4, zigzag 6 -> every 2nd of the subsampled frames spoiled
    assert s[2]["pr_siamfc"] == pytest.approx(np.mean([pr_bad_every(n, 2) for n in (5, 4, 6)]))
    assert s[2]["pr_htnn"] == pytest.approx(1.0)
    f = linear_fit(np.array([0.0, 1.0, 2.0]), np.array([1.0, 3.0, 5.0]))
    assert (
        f["slope"] == pytest.approx(2.0)
        and f["intercept"] == pytest.approx(1.0)
        and f["r"] == pytest.approx(1.0)
    )
    assert res.figures[0].is_file()


def test_best_window() -> None:
    g = np.array([0, 0, 0, 1, 1, 0, 0], float)
    assert best_window(g, 2) == (3, 1.0)


def test_all_report_and_cache(fake_root: Path, tmp_path: Path, monkeypatch) -> None:
    counter = tmp_path / "inits.txt"
    monkeypatch.setenv(COUNTER_ENV, str(counter))
    out = tmp_path / "out"
    ctx = make_ctx(fake_root, out, ("diag", "zigzag", "extra"))
    opt = AllOptions(
        strides=(1, 2),
        tune_train=[Selection(ctx.selections[0].dataset, ("still",))],
        sens_params=["tau_c", "lambda"],
        sens_grids={"tau_c": [0.71, 1.0], "lambda": [0.5, 0.92, 1.0]},
        visual_frames=3,
    )
    run_all(ctx, opt, log=lambda *_: None)
    first = count_inits(counter)
    assert first > 0
    report = (out / "report.md").read_text()
    pngs = re.findall(r"!\[[^\]]*\]\(([^)]+\.png)\)", report)
    assert len(pngs) >= 6
    for p in pngs:
        assert (out / p).is_file(), p
    for section in (
        "Overall performance",
        "Ablation study",
        "Drift analysis",
        "Parameter sensitivity",
        "Parameter tuning",
        "Visual analytics",
        "Temporal-continuity boundary",
    ):
        assert f"## {section}" in report
    for exp in ("overall", "radar", "continuity", "drift", "ablation", "sensitivity", "tune", "visual"):
        assert (out / exp / "config.json").is_file(), exp
    # a second run of everything tracks nothing (the visual panels' recorded runs are cached too)
    ctx2 = make_ctx(fake_root, out, ("diag", "zigzag", "extra"))
    run_all(ctx2, opt, log=lambda *_: None)
    assert ctx2.cache.tracked == 0
    assert count_inits(counter) == first


@pytest.mark.parametrize(
    ("label", "role", "imported"),
    [("siamfc", "siamfc", True), ("siamfc_copy", "siamfc", True), ("siamfc", "htnn", False)],
)
def test_import_results_from_eval_run(
    fake_root: Path, tmp_path: Path, monkeypatch, label: str, role: str, imported: bool
) -> None:
    # the same tracker under another label (an `htnn eval --variant` name) is the same run and is imported;
    # another tracker under the same label is not
    from htnn.evaluation.runner import run_evaluation

    counter = tmp_path / "inits.txt"
    ds = DatasetSpec("fake", str(fake_root), {}, 1, LOADER)
    run_evaluation(
        ds, [TrackerSpec(label, FAKE_FACTORIES[role])], tmp_path / "eval", progress=False, plots=False
    )
    monkeypatch.setenv(COUNTER_ENV, str(counter))
    out = tmp_path / "out"
    sel = Selection(ds)
    cache = ResultCache(out / "cache", imports=[tmp_path / "eval" / "results"])
    ctx = ExperimentContext([sel], out, cache, factories=dict(FAKE_FACTORIES))
    m = cache.metrics(ctx.spec("siamfc"), sel)
    assert (cache.imported, cache.tracked) == ((4, 0) if imported else (0, 4))
    assert count_inits(counter) == (0 if imported else 4)
    assert m["diag"].precision == pytest.approx(0.6)


def test_cli_experiment(fake_root: Path, tmp_path: Path) -> None:
    from htnn.cli import main

    common = [
        "--dataset",
        "fake",
        "--root",
        str(fake_root),
        "--loader",
        LOADER,
        "--out",
        str(tmp_path / "out"),
        "--no-progress",
        "--sequences",
        "diag,still",
    ]
    for role, fac in FAKE_FACTORIES.items():
        common += ["--factory", f"{role}={fac}"]
    assert main(["experiment", "ablation", *common]) == 0
    assert (tmp_path / "out" / "ablation" / "ablation.md").is_file()
    # 'still' is reported too: the tuning split is refused
    assert main(["experiment", "tune", *common, "--tune-sequences", "still"]) == 2
    assert (
        main(["experiment", "tune", *common, "--tune-sequences", "zigzag", "--grid", "lambda=0.5,0.92"]) == 0
    )


def test_tune_dataset_options_reach_the_training_split(fake_root: Path, tmp_path: Path) -> None:
    """``--tune-dataset-opt subset=train`` is a loader option of the training benchmark, not the reported."""
    import argparse

    from htnn.commands.experiment import build_context, build_options, register

    parser = argparse.ArgumentParser()
    register(parser.add_subparsers())
    argv = ["experiment", "tune", "--dataset", "fake", "--root", str(fake_root), "--loader", LOADER]
    argv += ["--out", str(tmp_path / "o"), "--tune-dataset", "got10k", "--tune-root", str(tmp_path)]
    argv += ["--tune-dataset-opt", "subset=train", "--tune-dataset-opt", "nan_absent=false"]
    args = parser.parse_args(argv)
    ctx = build_context(args)
    (train,) = build_options(args, ctx).tune_train
    assert train.dataset.options == {"subset": "train", "nan_absent": False}
    assert ctx.selections[0].dataset.options == {}


class _Tagged:
    """The fake set with ``still`` tagged as coming from another source benchmark."""

    def __init__(self, root: str) -> None:
        from htnn.evaluation.testing import FakeDataset

        self.inner = FakeDataset(root)
        self.names = self.inner.names

    def __getitem__(self, name: str):
        import dataclasses

        seq = self.inner[name]
        return dataclasses.replace(seq, dataset="B" if seq.name == "still" else "A")


def test_by_source_rows(fake_root: Path, tmp_path: Path) -> None:
    sel = Selection(DatasetSpec("fake", str(fake_root), {}, 1, _Tagged), ("diag", "still", "zigzag"))
    out = tmp_path / "out"
    ctx = ExperimentContext(
        [sel], out, ResultCache(out / "cache"), factories=dict(FAKE_FACTORIES), by_source=True
    )
    res = run_ablation(ctx)
    v = res.data["values"]
    assert set(v) == {"A", "B"}
    assert v["B"]["cann_dh"]["precision"] == pytest.approx(pr_bad_every(8, 3))
    assert v["A"]["cann_dh"]["precision"] == pytest.approx((pr_bad_every(10, 3) + pr_bad_every(12, 3)) / 2)
    # the weighted Overall row equals the mean over all three sequences
    assert res.data["overall"]["cann_dh"]["precision"] == pytest.approx(
        mean_pr(["diag", "still", "zigzag"], 3)
    )
    ov = run_overall(ctx).data["values"]
    assert list(ov) == ["A", "B", "fake (all)"]


def test_every_tracker_an_experiment_can_show_has_a_plain_and_a_latex_label() -> None:
    """The tables label each role twice (Markdown, LaTeX): a role without one fails only when it is shown."""
    from htnn.demo import DEMO_NANOTRACK_ROLES
    from htnn.experiments.ablation import ABLATION_ROLES, NANOTRACK_ABLATION_ROLES
    from htnn.experiments.common import HYBRID_ROLES, LABELS, LATEX_LABELS, NANOTRACK_ROLES
    from htnn.experiments.overall import OVERALL_ROLES

    assert set(LABELS) == set(LATEX_LABELS)
    shown = {*HYBRID_ROLES, *NANOTRACK_ROLES, *OVERALL_ROLES, *ABLATION_ROLES, *NANOTRACK_ABLATION_ROLES}
    assert shown | set(DEMO_NANOTRACK_ROLES) <= set(LABELS)
