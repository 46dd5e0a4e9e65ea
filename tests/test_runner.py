"""End-to-end tests of the evaluation runner on a tiny fake OTB-style dataset with fake trackers."""

from __future__ import annotations

import csv
import json
import zipfile
from functools import lru_cache
from pathlib import Path

import numpy as np
import pytest

from htnn.evaluation import testing as T
from htnn.evaluation.export import export_results
from htnn.evaluation.runner import (
    ConfigMismatchError,
    DatasetSpec,
    TrackerSpec,
    parse_assignments,
    parse_value,
    run_evaluation,
)

LOADER = "htnn.evaluation.testing:load_fake_dataset"
SUMMARY_FIELDS = {"sequences", "frames", "precision", "success_rate", "auc", "vne", "fps"}


@pytest.fixture()
def data(tmp_path) -> Path:
    root = tmp_path / "data"
    T.make_fake_otb(root)
    return root


def _dataset(root: Path, name: str = "fake", stride: int = 1) -> DatasetSpec:
    return DatasetSpec(name, str(root), {}, stride, LOADER)


def _trackers(counters: Path | None = None, **extra) -> list[TrackerSpec]:
    def params(name):
        p = dict(extra)
        if counters is not None:
            p["counter_file"] = str(counters / f"{name}.log")
        return p

    return [
        TrackerSpec("oracle", "htnn.evaluation.testing:oracle", params("oracle")),
        TrackerSpec("constant", T.constant, params("constant")),
    ]


def _lines(path: Path) -> list[str]:
    return path.read_text().splitlines() if path.exists() else []


def _read_csv(path: Path) -> list[dict]:
    with open(path) as f:
        return list(csv.DictReader(f))


def _results(out: Path) -> dict[str, str]:
    return {
        str(p.relative_to(out)): p.read_text()
        for p in sorted((out / "results").rglob("*.txt"))
        if "times" not in p.parts
    }


def test_parse_values():
    assert parse_value("3") == 3 and isinstance(parse_value("3"), int)
    assert parse_value("0.5") == 0.5 and parse_value("1e-3") == 1e-3
    assert parse_value("true") is True and parse_value("False") is False and parse_value("none") is None
    assert parse_value("bicubic") == "bicubic"
    with pytest.raises(ValueError, match="finite"):
        parse_value("inf")
    assert parse_assignments(["lam=0.9", "mode=peak", "steps=8"]) == {"lam": 0.9, "mode": "peak", "steps": 8}
    with pytest.raises(ValueError):
        parse_assignments(["novalue"])


def test_end_to_end_metrics_layout_and_schema(data, tmp_path):
    out = tmp_path / "out"
    summary = run_evaluation(_dataset(data), _trackers(), out, progress=False)
    # got10k ExperimentOTB layout
    for tr in ("oracle", "constant"):
        for seq, n in (("diag", 10), ("still", 8), ("zigzag", 12)):
            boxes = np.loadtxt(out / "results" / tr / f"{seq}.txt", delimiter=",")
            times = np.loadtxt(out / "results" / tr / "times" / f"{seq}_time.txt")
            assert boxes.shape == (n, 4) and times.shape == (n,)
        assert json.loads((out / "results" / tr / "config.json").read_text())["hash"]
    # summary schema, exactly
    on_disk = json.loads((out / "summary.json").read_text())
    assert on_disk == summary
    assert set(on_disk) == {"dataset", "trackers"} and on_disk["dataset"] == "fake"
    assert set(on_disk["trackers"]) == {"oracle", "constant"}
    for s in on_disk["trackers"].values():
        assert set(s) == SUMMARY_FIELDS
        assert isinstance(s["sequences"], int) and isinstance(s["frames"], int)
    # the oracle returns the ground truth exactly
    o = summary["trackers"]["oracle"]
    assert o["precision"] == 1.0 and o["success_rate"] == 1.0 and o["vne"] == 0.0
    assert o["auc"] == pytest.approx(20 / 21)  # IoU 1 passes every threshold but 1
    assert o["sequences"] == 3 and o["frames"] == 30 and o["fps"] > 0
    # per-sequence values of the constant tracker, by hand:
    #   diag: the 5x5 target moves (1, 1) px per frame; the box stays put. Centre errors t*sqrt(2) < 20,
    #   IoU_t = (5-t)^2 / (50 - (5-t)^2) = 1, 16/34, 9/41, 4/46, 1/49, 0, ...: SR = 1/10; success curve
    #   counts 5, 4, 3, 3, 3 (thr 0..0.2), 2 x5 (0.25..0.45), 1 x10 (0.5..0.95), 0 (1): AUC = 38 / 210;
    #   VNE = |sqrt(2) - 0|.   still: perfect (AUC 20/21, VNE 0).
    rows = {(r["tracker"], r["sequence"]): r for r in _read_csv(out / "per_sequence.csv")}
    assert len(rows) == 6
    diag = rows[("constant", "diag")]
    assert float(diag["precision"]) == 1.0 and float(diag["success_rate"]) == pytest.approx(0.1)
    assert float(diag["auc"]) == pytest.approx(38 / 210) and float(diag["vne"]) == pytest.approx(np.sqrt(2))
    assert int(diag["frames"]) == 10 and float(diag["vse"]) >= 0
    still = rows[("constant", "still")]
    assert float(still["success_rate"]) == 1.0 and float(still["auc"]) == pytest.approx(20 / 21)
    # per-attribute: FM = {diag, still}, OCC = {still, zigzag}
    attrs = {(r["tracker"], r["attribute"]): r for r in _read_csv(out / "per_attribute.csv")}
    fm = attrs[("constant", "FM")]
    assert int(fm["sequences"]) == 2 and float(fm["success_rate"]) == pytest.approx(0.55)
    assert float(fm["vne"]) == pytest.approx(np.sqrt(2) / 2)
    assert int(attrs[("oracle", "OCC")]["sequences"]) == 2
    # plots, config, drift
    for f in ("precision_plots.png", "success_plots.png"):
        assert (out / f).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    cfg = json.loads((out / "config.json").read_text())
    assert cfg["dataset"] == "fake" and cfg["stride"] == 1 and cfg["seed"] == 0 and cfg["htnn_version"]
    assert [t["name"] for t in cfg["trackers"]] == ["oracle", "constant"]
    assert cfg["trackers"][1]["factory"] == "htnn.evaluation.testing:constant"
    drift = json.loads((out / "drift.json").read_text())
    assert drift["oracle"]["failures"] == 0 and len(drift["oracle"]["thresholds"]) == 20


def test_constant_tracker_summary_by_hand(data, tmp_path):
    s = run_evaluation(
        _dataset(data), _trackers(), tmp_path / "o", sequences=["diag", "still"], progress=False
    )
    c = s["trackers"]["constant"]
    assert c["sequences"] == 2 and c["frames"] == 18
    assert c["precision"] == 1.0
    assert c["success_rate"] == pytest.approx((0.1 + 1.0) / 2)
    assert c["auc"] == pytest.approx((38 / 210 + 20 / 21) / 2)
    assert c["vne"] == pytest.approx((np.sqrt(2) + 0.0) / 2)


def test_cross_check_got10k_toolkit_report(data, tmp_path):
    pytest.importorskip("got10k")
    from got10k.experiments.otb import ExperimentOTB

    out = tmp_path / "out"
    summary = run_evaluation(_dataset(data), _trackers(), out, progress=False, plots=False)
    ds = T.load_fake_dataset(data)

    class _Data(list):
        seq_names = ds.names

    exp = ExperimentOTB.__new__(ExperimentOTB)
    exp.dataset = _Data([(None, ds[n].boxes) for n in ds.names])
    exp.result_dir, exp.report_dir = str(out / "results"), str(tmp_path / "reports")
    exp.nbins_iou, exp.nbins_ce = 21, 51
    perf = exp.report(["oracle", "constant"])
    for name in ("oracle", "constant"):
        ov, ours = perf[name]["overall"], summary["trackers"][name]
        assert ours["auc"] == pytest.approx(ov["success_score"], abs=1e-9)
        assert ours["success_rate"] == pytest.approx(ov["success_rate"], abs=1e-9)
        assert ours["precision"] == pytest.approx(ov["precision_score"], abs=1e-9)


def test_resume_retracks_only_missing_or_incomplete(data, tmp_path):
    out, counters = tmp_path / "out", tmp_path / "counters"
    counters.mkdir()
    run_evaluation(_dataset(data), _trackers(counters), out, progress=False)
    assert len(_lines(counters / "oracle.log")) == 3 and len(_lines(counters / "constant.log")) == 3
    first = _results(out)
    # a rerun does nothing
    run_evaluation(_dataset(data), _trackers(counters), out, progress=False)
    assert len(_lines(counters / "oracle.log")) == 3 and len(_lines(counters / "constant.log")) == 3
    # delete one result file, truncate another
    (out / "results" / "constant" / "diag.txt").unlink()
    still = out / "results" / "oracle" / "still.txt"
    still.write_text("\n".join(still.read_text().splitlines()[:2]) + "\n")
    run_evaluation(_dataset(data), _trackers(counters), out, progress=False)
    assert _lines(counters / "constant.log")[3:] == ["1,1,5,5"]  # diag's initial box
    assert _lines(counters / "oracle.log")[3:] == ["4,6,5,3"]  # still's initial box
    assert _results(out) == first


def test_other_config_is_not_reused(data, tmp_path):
    out = tmp_path / "out"
    run_evaluation(_dataset(data), _trackers(), out, progress=False)
    other = [TrackerSpec("oracle", "htnn.evaluation.testing:oracle", {"dx": 1.0})]
    with pytest.raises(ConfigMismatchError, match="--force"):
        run_evaluation(_dataset(data), other, out, progress=False)
    with pytest.raises(ConfigMismatchError, match=r"changed: dataset\.stride: 1 -> 2\)"):  # named
        run_evaluation(_dataset(data, stride=2), _trackers(), out, progress=False)
    s = run_evaluation(_dataset(data), other, out, progress=False, force=True)
    assert s["trackers"]["oracle"]["auc"] < 20 / 21  # the shift costs overlap: new results were made
    boxes = np.loadtxt(out / "results" / "oracle" / "diag.txt", delimiter=",")
    assert boxes[1, 0] == 3.0  # GT x = 2, shifted by dx = 1


@pytest.mark.slow  # builds real trackers (torch): 25-40 s on a shared 2-core machine
def test_registry_trackers_are_keyed_by_their_resolved_defaults(data, tmp_path, monkeypatch):
    """A default spelled out hits the same results as leaving it out; a default changed in the code (here
    the paper's lambda, patched) is another configuration, not a silent reuse of the old results."""
    from htnn.trackers import registry

    out = tmp_path / "out"
    run_evaluation(_dataset(data), [TrackerSpec("htnn")], out, progress=False)
    first = _results(out)
    cfg = json.loads((out / "results" / "htnn" / "config.json").read_text())
    assert cfg["resolved"]["config"]["fusion"]["lam"] == 0.92  # the exact settings beside the results
    spelled_out = [TrackerSpec("htnn", params={"lambda": 0.92, "tau_c": 0.71, "record": True})]
    s = run_evaluation(_dataset(data), spelled_out, out, progress=False)
    assert s["trackers"]["htnn"]["sequences"] == 3 and _results(out) == first
    original = registry.make_config
    monkeypatch.setattr(registry, "make_config", lambda v, **p: original(v, **{"lam": 0.5, **p}))
    with pytest.raises(ConfigMismatchError, match=r"resolved\.config\.fusion\.lam: 0\.92 -> 0\.5"):
        run_evaluation(_dataset(data), [TrackerSpec("htnn")], out, progress=False)
    # a file parameter is keyed by its content: a retrained HSTNN head is another configuration
    head = tmp_path / "head.pth"
    head.write_bytes(b"one")
    spec = TrackerSpec("hstnn", params={"head": str(head)})
    from htnn.evaluation.store import config_hash, tracker_config

    before = config_hash(tracker_config(spec, _dataset(data), 0, None))
    head.write_bytes(b"two")
    assert config_hash(tracker_config(spec, _dataset(data), 0, None)) != before


def test_interrupt_keeps_finished_sequences(data, tmp_path, monkeypatch):
    out, counters = tmp_path / "out", tmp_path / "counters"
    counters.mkdir()
    trackers = _trackers(counters)[:1]
    monkeypatch.setenv(T.INTERRUPT_ENV, "2,3")  # zigzag's initial box; order: diag, still, zigzag
    with pytest.raises(KeyboardInterrupt):
        run_evaluation(_dataset(data), trackers, out, progress=False)
    res = out / "results" / "oracle"
    assert (res / "diag.txt").is_file() and (res / "still.txt").is_file()
    assert not (res / "zigzag.txt").exists() and not list(res.rglob("*.tmp"))
    monkeypatch.delenv(T.INTERRUPT_ENV)
    s = run_evaluation(_dataset(data), trackers, out, progress=False)
    assert _lines(counters / "oracle.log") == ["1,1,5,5", "4,6,5,3", "2,3,4,4"]
    assert s["trackers"]["oracle"]["precision"] == 1.0


def test_stride_and_skip_first(data, tmp_path):
    s = run_evaluation(_dataset(data, stride=2), _trackers(), tmp_path / "a", progress=False)
    assert s["trackers"]["oracle"]["frames"] == 5 + 4 + 6
    assert len(_lines(tmp_path / "a" / "results" / "constant" / "diag.txt")) == 5
    # GOT-10k style: frame 0 excluded automatically by dataset name; the constant tracker on 'still'
    # then has IoU 1 everywhere, on 'diag' SR 0 (only frame 0 had IoU > 0.5)
    s = run_evaluation(
        _dataset(data, name="got10k"), _trackers(), tmp_path / "b", sequences=["diag"], progress=False
    )
    assert s["trackers"]["constant"]["success_rate"] == 0.0


def test_stride_offset_tracks_another_phase(data, tmp_path):
    """Stride 3 from frame 1: frames 1, 4, 7, ... of each sequence, initialised at frame 1's box; another
    phase is another configuration; an offset outside [0, stride) is refused."""
    ds = _dataset(data, stride=3)
    shifted = DatasetSpec(ds.name, ds.root, {}, 3, LOADER, stride_offset=1)
    s = run_evaluation(shifted, _trackers(), tmp_path / "a", progress=False)
    assert s["trackers"]["oracle"]["frames"] == 3 + 3 + 4  # diag 10, still 8, zigzag 12 frames
    gt = T.load_fake_dataset(str(data))["zigzag"].boxes
    got = np.loadtxt(tmp_path / "a" / "results" / "oracle" / "zigzag.txt", delimiter=",")
    assert np.allclose(got, gt[1::3], atol=1e-3)
    const = np.loadtxt(tmp_path / "a" / "results" / "constant" / "zigzag.txt", delimiter=",")
    assert np.allclose(const, gt[1], atol=1e-3)  # the constant tracker keeps its initial box
    with pytest.raises(ConfigMismatchError):
        run_evaluation(
            DatasetSpec(ds.name, ds.root, {}, 3, LOADER, stride_offset=2), _trackers(), tmp_path / "a"
        )
    seq = T.load_fake_dataset(str(data))["diag"]
    with pytest.raises(ValueError, match="offset must be in"):
        seq.subsample(3, 3)
    assert [p.name for p in seq.subsample(4, 2).frame_paths] == [p.name for p in seq.frame_paths[2::4]]


class _CountingDataset:
    """The fake dataset, recording every sequence it parses."""

    parsed: list[str] = []

    def __init__(self, root: str) -> None:
        self.inner = T.load_fake_dataset(root)
        self.names = self.inner.names

    def __getitem__(self, name: str):
        self.parsed.append(name)
        return self.inner[name]


def test_sequences_are_parsed_once_per_process(data, monkeypatch):
    """Every stride, phase and tracker of an experiment asks for the same sequences: each is parsed once
    and subsampled from the kept copy (the most recent ``SEQUENCE_CACHE_SIZE``), whose shared arrays are
    read-only."""
    from htnn.evaluation import specs

    monkeypatch.setattr(_CountingDataset, "parsed", [])
    full = DatasetSpec("counting", str(data), {}, 1, _CountingDataset)
    reference = T.load_fake_dataset(str(data))
    for stride, offset in [(1, 0), (2, 0), (2, 1), (3, 2), (1, 0)]:
        spec = DatasetSpec("counting", str(data), {}, stride, _CountingDataset, stride_offset=offset)
        for name in ["diag", "zigzag"]:
            got = spec.sequence(name)
            want = reference[name].subsample(stride, offset)
            assert [p.name for p in got.frame_paths] == [p.name for p in want.frame_paths]
            assert np.array_equal(got.boxes, want.boxes)
    assert _CountingDataset.parsed == ["diag", "zigzag"]
    with pytest.raises(ValueError, match="read-only"):
        full.sequence("diag").boxes[0, 0] = 1.0
    # with room for one sequence, diag is dropped when still is kept
    one_kept = lru_cache(maxsize=1)(specs._full_rate_sequence.__wrapped__)
    monkeypatch.setattr(specs, "_full_rate_sequence", one_kept)
    full.sequence("still"), full.sequence("diag")
    assert _CountingDataset.parsed == ["diag", "zigzag", "still", "diag"]


def test_local_workers_match_in_process(data, tmp_path):
    a = run_evaluation(_dataset(data), _trackers(), tmp_path / "a", progress=False, plots=False)
    b = run_evaluation(_dataset(data), _trackers(), tmp_path / "b", workers=2, progress=False, plots=False)
    assert _results(tmp_path / "a") == _results(tmp_path / "b")
    for name in a["trackers"]:
        a["trackers"][name].pop("fps"), b["trackers"][name].pop("fps")
    assert a == b


@pytest.mark.slow
def test_dask_backend_matches_local(data, tmp_path):
    """A local Dask cluster of three workers, and an existing cluster reached by its scheduler address
    (both on 127.0.0.1), write the same bytes as the local backend."""
    distributed = pytest.importorskip("distributed")
    run_evaluation(_dataset(data), _trackers(), tmp_path / "a", progress=False, plots=False)
    run_evaluation(
        _dataset(data), _trackers(), tmp_path / "d", workers=3, backend="dask", progress=False, plots=False
    )
    assert _results(tmp_path / "a") == _results(tmp_path / "d")
    with distributed.LocalCluster(
        host="127.0.0.1", n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
    ) as cluster:
        run_evaluation(
            _dataset(data),
            _trackers(),
            tmp_path / "s",
            backend="dask",
            address=cluster.scheduler_address,
            progress=False,
            plots=False,
        )
    assert _results(tmp_path / "a") == _results(tmp_path / "s")


@pytest.mark.slow
def test_ray_backend_matches_local(data, tmp_path, monkeypatch):
    pytest.importorskip("ray", reason="ray is not installed (pip install 'htnn[ray]')")
    monkeypatch.setenv("RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER", "0")
    monkeypatch.setenv("RAY_USAGE_STATS_ENABLED", "0")
    run_evaluation(_dataset(data), _trackers(), tmp_path / "a", progress=False, plots=False)
    run_evaluation(
        _dataset(data), _trackers(), tmp_path / "r", workers=2, backend="ray", progress=False, plots=False
    )
    assert _results(tmp_path / "a") == _results(tmp_path / "r")


def test_export_layouts(data, tmp_path):
    out = tmp_path / "out"
    run_evaluation(_dataset(data), _trackers(), out, progress=False, plots=False, export="got10k")
    z = out / "export" / "got10k" / "oracle.zip"
    with zipfile.ZipFile(z) as f:
        names = set(f.namelist()) - {n for n in f.namelist() if n.endswith("/")}
        assert names == {f"{s}/{s}_{k}.txt" for s in ("diag", "still", "zigzag") for k in ("001", "time")}
        rows = f.read("diag/diag_001.txt").decode().splitlines()
        assert len(rows) == 10 and rows[0] == "1.000,1.000,5.000,5.000"
        assert len(f.read("diag/diag_time.txt").decode().splitlines()) == 10
    zt = export_results("trackingnet", out / "results" / "constant", tmp_path / "tn")
    with zipfile.ZipFile(zt) as f:
        assert sorted(f.namelist()) == ["diag.txt", "still.txt", "zigzag.txt"]
        assert f.read("still.txt").decode().splitlines()[-1] == "4.000,6.000,5.000,3.000"
    with pytest.raises(ValueError):
        export_results("vot", out / "results" / "constant", tmp_path / "x")


def test_cli_eval(data, tmp_path, capsys):
    from htnn.cli import main

    out = tmp_path / "cli"
    base = ["eval", "--dataset", "fake", "--root", str(data), "--loader", LOADER, "--out", str(out),
            "--trackers", "gt=htnn.evaluation.testing:oracle,htnn.evaluation.testing:constant",
            "--no-progress"]  # fmt: skip
    argv = base + ["--sequences", "diag,still", "--set", f"counter_file={tmp_path / 'c1'}"]
    assert main(argv) == 0
    s = json.loads((out / "summary.json").read_text())
    assert set(s["trackers"]) == {"gt", "constant"} and s["trackers"]["gt"]["precision"] == 1.0
    assert "gt: 2 sequences" in capsys.readouterr().out
    cfg = json.loads((out / "results" / "gt" / "config.json").read_text())
    assert cfg["tracker"]["params"] == {"counter_file": str(tmp_path / "c1")}
    # another --set on the same --out is refused with a hint
    other = f"counter_file={tmp_path / 'c2'}"
    assert main(argv[:-1] + [other]) == 2
    assert "--force" in capsys.readouterr().err
    assert main(argv[:-1] + [other, "--force"]) == 0
    assert len(_lines(tmp_path / "c2")) == 4  # both trackers re-tracked both sequences
    # a parameter a tracker does not take is reported, not a traceback
    assert main(argv[:-1] + ["bogus=1", "--force"]) == 2
    assert "bogus" in capsys.readouterr().err
    # unknown sequence / bad assignment
    assert main(base + ["--force", "--sequences", "nope"]) == 2
    assert main(base + ["--force", "--set", "oops"]) == 2
    assert main(base + ["--force", "--trackers", "lbl=notapath"]) == 2


SHARED_OTB = Path(__file__).resolve().parents[2] / "shared" / "data" / "OTB"


@pytest.mark.shared
def test_real_otb_loader_with_a_fake_tracker(tmp_path):
    """The development copy of Dudek holds 20 of the official 1145 frames: the loader clips it and says
    so (the warning is expected here and checked, so the test prints no path of this machine)."""
    if not (SHARED_OTB / "Dudek").is_dir():
        pytest.skip("../shared/data/OTB not present (a fresh clone has no shared data)")
    from htnn.datasets import LayoutWarning

    spec = DatasetSpec("otb", str(SHARED_OTB))
    with pytest.warns(LayoutWarning, match=r"Dudek.*only 20 have both an image and a box"):
        s = run_evaluation(spec, [TrackerSpec("constant", T.constant)], tmp_path, sequences=["Dudek"],
                           progress=False, plots=False)  # fmt: skip
    c = s["trackers"]["constant"]
    assert c["sequences"] == 1 and c["frames"] == 20 and 0 <= c["success_rate"] <= 1
    assert len(_lines(tmp_path / "results" / "constant" / "Dudek.txt")) == 20


def test_resolved_parameters_of_each_registry_family():
    """Aliases and defaults resolve to one configuration; baselines resolve their SiamFC settings; names or
    parameters a factory would reject give None (the build then raises with the factory's message)."""
    from htnn.trackers.registry import resolved_parameters

    assert resolved_parameters("htnn", {"L": 8}) == resolved_parameters("htnn", {"steps": 8, "record": True})
    assert resolved_parameters("htnn", {"L": 9}) != resolved_parameters("htnn", {})
    adaptive = resolved_parameters("htnn_adaptive", {})["config"]["adaptive"]
    assert adaptive["jump_ratio"] == 1.5 and adaptive["redetect"] is True
    assert resolved_parameters("htnn", {})["config"]["adaptive"] is None
    assert resolved_parameters("siamfc", {"out_bias": -2.0})["out_bias"] == -2.0
    flynet = resolved_parameters("flynet", {"scale_step": 1.05})
    assert flynet["response"] == "sigmoid" and flynet["siamfc"]["scale_step"] == 1.05
    assert resolved_parameters("htnn", {"no_such": 1}) is None
    assert resolved_parameters("my_tracker", {}) is None


@pytest.mark.slow  # builds real trackers (torch): 25-40 s on a shared 2-core machine
def test_variants_run_a_registry_tracker_under_their_own_label(data, tmp_path, capsys):
    """``--variant LABEL=NAME:P=V,...``: a registry tracker under its own label with its own parameters,
    beside the plain one in one run. HTNN decoded with lambda = 1 is ANN^SiamFC (the ANN map alone), so
    the variant's boxes equal the ``siamfc`` tracker's exactly, and the config beside them names the
    registry tracker and the parameters; bad variants are refused with the part at fault."""
    from htnn.cli import main
    from htnn.evaluation.runner import parse_variant

    assert parse_variant("a=htnn:lambda=1.0, steps=8") == ("a", "htnn", {"lambda": 1.0, "steps": 8})
    assert parse_variant("b=siamfc") == ("b", "siamfc", {})
    out = tmp_path / "variants"
    base = ["eval", "--dataset", "fake", "--root", str(data), "--loader", LOADER, "--out", str(out),
            "--no-progress"]  # fmt: skip
    assert main(base + ["--trackers", "siamfc", "--variant", "est1=htnn_est_only:lambda=1.0"]) == 0
    results = _results(out)
    est1 = {Path(k).name: v for k, v in results.items() if Path(k).parent.name == "est1"}
    siamfc = {Path(k).name: v for k, v in results.items() if Path(k).parent.name == "siamfc"}
    assert len(est1) == 3 and est1 == siamfc
    cfg = json.loads((out / "results" / "est1" / "config.json").read_text())
    assert cfg["tracker"]["factory"] == "registry:htnn_est_only"
    assert cfg["params_given"] == {"lambda": 1.0}
    assert cfg["resolved"]["config"]["fusion"]["lam"] == 1.0
    s = json.loads((out / "summary.json").read_text())
    assert set(s["trackers"]) == {"siamfc", "est1"}
    capsys.readouterr()
    for bad, message in (
        (["--variant", "x=nosuch"], "unknown tracker 'nosuch'"),
        (["--variant", "x=htnn:lambda"], "variant 'x': expected PARAM=VALUE"),
        (["--variant", "=htnn"], "expected a variant LABEL=NAME"),
        (
            ["--trackers", "htnn", "--variant", "htnn=htnn:lambda=1"],
            "tracker names must be unique: 'htnn' given twice",
        ),
        ([], "no trackers given"),
    ):
        assert main(base + ["--force", *bad]) == 2
        assert message in capsys.readouterr().err


def test_no_progress_logs_plain_lines_with_an_estimate_and_stays_quiet_on_short_runs(capsys):
    from htnn.progress import LogProgress, progress_bar

    with LogProgress(10, 2, "eval dev", interval=0.0) as bar:
        bar.update(3)
        bar.set_postfix_str("htnn/Bird1")
        bar.update(5)
    lines = capsys.readouterr().err.splitlines()
    assert lines[0].startswith("eval dev: 5/10 sequences, 0 s, about ") and lines[0].endswith(" left")
    assert lines[1] == "eval dev: 10/10 sequences, 0 s" and lines[-1] == lines[1]
    with progress_bar(4, 0, "eval dev", enabled=False) as quiet:  # a minute between lines by default
        for _ in range(4):
            quiet.update(1)
    assert capsys.readouterr().err == ""
