"""Paired tracker comparison: the bootstrap interval against the normal-theory interval, groups, CLI."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

from htnn.cli import main
from htnn.evaluation.compare import (
    compare,
    load_groups,
    load_per_sequence,
    paired_difference,
    sequences_to_resolve,
)

from conftest import DATA, needs_data


def test_paired_interval_matches_normal_theory_for_a_large_sample() -> None:
    rng = np.random.default_rng(1)
    base = rng.uniform(0.3, 0.9, 400)  # large between-sequence spread, shared by both trackers
    d = rng.normal(0.02, 0.05, 400)
    r = paired_difference(base + d, base, confidence=0.9, resamples=4000, seed=0)
    half = 1.6449 * d.std(ddof=1) / np.sqrt(d.size)
    assert r.mean == pytest.approx(d.mean())
    assert r.low == pytest.approx(d.mean() - half, abs=0.2 * half)
    assert r.high == pytest.approx(d.mean() + half, abs=0.2 * half)
    # pairing: the shared spread (std 0.17) does not widen the interval
    assert r.high - r.low < 3 * half


def test_sequences_to_resolve_against_a_brute_force_search_and_the_bootstrap() -> None:
    """The fewest n with z sd / sqrt(n) <= delta (z from the standard library's normal, not scipy's), and at
    that n a simulated benchmark's bootstrap interval is +-delta wide."""
    from statistics import NormalDist

    for sd, delta, conf in [(2.21, 0.08, 0.9), (2.21, 0.5, 0.9), (0.05, 0.01, 0.95), (1.0, 3.0, 0.9)]:
        z = NormalDist().inv_cdf(0.5 + conf / 2)
        brute = next(n for n in range(1, 10**6) if z * sd / np.sqrt(n) <= delta * (1 + 1e-12))
        assert sequences_to_resolve(sd, delta, conf) == brute
    assert sequences_to_resolve(0.0, 0.1) == 1
    # sd 0.03 and a 0.005 half-width: n = ceil((1.645 * 6)^2) = 98 sequences
    n = sequences_to_resolve(0.03, 0.005, 0.9)
    assert n == 98
    rng = np.random.default_rng(3)
    d = rng.normal(0.0, 0.03, n)
    d = (d - d.mean()) / d.std(ddof=1) * 0.03  # exactly the spread asked about
    r = paired_difference(0.5 + d, np.full(n, 0.5), confidence=0.9, resamples=4000)
    assert (r.high - r.low) / 2 == pytest.approx(0.005, rel=0.1)
    assert r.sd == pytest.approx(0.03) and r.standard_error == pytest.approx(0.03 / np.sqrt(n))
    assert r.sequences_to_resolve(0.005) == n
    for bad in [(-1.0, 0.1, 0.9), (1.0, 0.0, 0.9), (1.0, 0.1, 1.0), (np.nan, 0.1, 0.9), (1.0, 1e-300, 0.9)]:
        with pytest.raises(ValueError):
            sequences_to_resolve(*bad)


def test_degenerate_and_bad_inputs() -> None:
    r = paired_difference([0.5, 0.7], [0.4, 0.6])
    assert (r.mean, r.low, r.high) == pytest.approx((0.1, 0.1, 0.1))
    assert paired_difference([1.0], [0.0]).low == 1.0
    with pytest.raises(ValueError, match="equal-length"):
        paired_difference([1.0, 2.0], [1.0])
    with pytest.raises(ValueError, match="finite"):
        paired_difference([np.nan], [1.0])
    with pytest.raises(ValueError, match="no sequences"):
        paired_difference([], [])


def _write_run(path, rows) -> None:
    path.mkdir(parents=True, exist_ok=True)
    with open(path / "per_sequence.csv", "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["tracker", "sequence", "frames", "precision", "success_rate", "auc", "vne", "vse", "fps"])
        for tracker, seq, pr, sr in rows:
            w.writerow([tracker, seq, 10, pr, sr, 0.5, 1.0, 0.0, 30.0])


def test_groups_and_cli(tmp_path, capsys) -> None:
    # baseline and tracker in different run folders (as when a variant is rerun alone)
    base = [("siamfc", "s1", 0.5, 0.4), ("siamfc", "s2", 0.8, 0.7), ("siamfc", "s3", 0.2, 0.1)]
    _write_run(tmp_path / "a", base)
    _write_run(tmp_path / "b", [("new", "s1", 0.6, 0.4), ("new", "s2", 0.8, 0.5), ("new", "s3", 0.2, 0.1)])
    attrs = tmp_path / "attributes.csv"
    attrs.write_text("name,fps,camera_motion\ns1,30,1\ns2,120,0\ns3,30,0\n")
    results = load_per_sequence([tmp_path / "a", tmp_path / "b"])
    groups = load_groups(attrs, ["fps"])
    assert groups == {"fps=30": {"s1", "s3"}, "fps=120": {"s2"}}
    rows = compare(results, "new", "siamfc", groups, resamples=999)
    assert [r["group"] for r in rows] == ["all", "fps=30", "fps=120"]  # numeric order of values
    by = {r["group"]: r for r in rows}
    assert by["all"]["precision"].mean == pytest.approx(0.1 / 3)
    assert by["fps=30"]["precision"].mean == pytest.approx(0.05)
    assert by["fps=120"]["success_rate"].mean == pytest.approx(-0.2)
    with pytest.raises(KeyError, match="no results of tracker 'other'"):
        compare(results, "other", "siamfc")
    with pytest.raises(ValueError, match="no column"):
        load_groups(attrs, ["nope"])
    out_json = tmp_path / "cmp.json"
    code = main(
        ["compare", str(tmp_path / "a"), str(tmp_path / "b"), "--tracker", "new", "--baseline", "siamfc",
         "--attributes", str(attrs), "--json", str(out_json), "--csv", str(tmp_path / "cmp.csv")]
    )  # fmt: skip
    assert code == 0
    text = capsys.readouterr().out
    assert "| camera_motion=1 | 1 |" in text and "+10.0 [+10.0, +10.0]" in text
    data = json.loads(out_json.read_text())
    assert data["groups"][0]["group"] == "all" and data["groups"][0]["precision"]["n"] == 3
    # Pr differences (0.1, 0, 0): sd 0.0577 = sqrt(3) x the mean 0.0333; a +-1-point interval at 90 % needs
    # ceil((1.645 * 5.77)^2) = 91 sequences, one +-mean wide ceil((1.645 * sqrt(3))^2) = 9
    assert data["groups"][0]["precision"]["sd"] == pytest.approx(np.std([0.1, 0, 0], ddof=1))
    pair = ["compare", str(tmp_path / "a"), str(tmp_path / "b"), "--tracker", "new", "--baseline", "siamfc"]
    assert main([*pair, "--resolution", "1"]) == 0
    assert "| all | Pr | 3 | 5.8 | 3.3 | 91 | 9 |" in capsys.readouterr().out
    assert main([*pair, "--resolution", "0"]) == 2
    assert main(["compare", str(tmp_path / "missing"), "--tracker", "new", "--baseline", "siamfc"]) == 2


def test_average_pools_runs_of_the_same_sequences(tmp_path) -> None:
    """--average: one value per sequence, the mean over runs (phases of one stride); default: the first."""
    _write_run(tmp_path / "p0", [("a", "s1", 0.2, 0.1), ("b", "s1", 0.5, 0.5)])
    _write_run(tmp_path / "p1", [("a", "s1", 0.6, 0.3), ("b", "s1", 0.5, 0.5)])
    first = load_per_sequence([tmp_path / "p0", tmp_path / "p1"])
    mean = load_per_sequence([tmp_path / "p0", tmp_path / "p1"], average=True)
    assert first["a"]["s1"]["precision"] == pytest.approx(0.2)
    assert mean["a"]["s1"] == pytest.approx({"precision": 0.4, "success_rate": 0.2})
    assert compare(mean, "a", "b")[0]["precision"].mean == pytest.approx(-0.1)


@needs_data
def test_groups_from_the_benchmarks_own_tags(tmp_path, capsys) -> None:
    """--dataset/--root: the OTB attribute tags of the real development sequences become groups."""
    from htnn.datasets.registry import load_dataset

    ds = load_dataset("dev", DATA)
    names = ds.names[:4]
    rows = [(t, n, 0.5 + 0.1 * (t == "new"), 0.5) for n in names for t in ("siamfc", "new")]
    _write_run(tmp_path / "r", rows)
    assert main(["compare", str(tmp_path / "r"), "--tracker", "new", "--baseline", "siamfc",
                 "--dataset", "dev", "--root", str(DATA)]) == 0  # fmt: skip
    text = capsys.readouterr().out
    tags = sorted({t for n in names for t in ds[n].attributes})
    assert tags and all(f"| {t} |" in text for t in tags)
    assert f"| all | {len(names)} |" in text and "+10.0 [+10.0, +10.0]" in text


def _track(n: int, offset) -> np.ndarray:
    """Boxes 10 x 10 whose centres follow x = 50 + 3 t, y = 40, shifted by ``offset`` (n x 2 or 2)."""
    c = np.stack([50 + 3.0 * np.arange(n), np.full(n, 40.0)], axis=1) + np.asarray(offset, float)
    return np.hstack([c - 5.0, np.full((n, 2), 10.0)])


def test_divergence_onset_and_who_was_closer() -> None:
    from htnn.evaluation.divergence import divergence_onset, divergences, summarise

    n = 12
    gt = _track(n, [0, 0])
    base = _track(n, [1.0, 0.0])  # 1 px right of the target throughout
    off = np.zeros((n, 2))
    off[:, 0] = 1.0
    off[5:, 1] = 4.0  # from frame 5 on, 4 px below the baseline as well
    d = divergence_onset(_track(n, off), base, gt, threshold=2.0, sequence="s")
    assert d.frame == 5
    assert d.error_tracker == pytest.approx(np.hypot(1.0, 4.0)) and d.error_baseline == pytest.approx(1.0)
    assert d.precision_difference == 0.0  # 4.1 px stays within 20 px
    absent = np.zeros(n, bool)
    absent[5] = True  # not annotated there: the onset is the next frame that counts
    assert divergence_onset(_track(n, off), base, gt, 2.0, absent).frame == 6
    assert divergence_onset(base, base, gt) is None
    with pytest.raises(ValueError, match="s: 12 tracker, 11 baseline"):
        divergence_onset(base, base[:-1], gt, sequence="s")
    # 7 onsets where the tracker is closer, 3 where the baseline is, 2 sequences that never part
    tracks = {}
    for i in range(12):
        t_off = np.zeros((n, 2))
        t_off[3:, 1] = 0.0 if i >= 10 else (-3.0 if i < 7 else 9.0)
        b_off = np.zeros((n, 2))
        b_off[3:, 1] = 0.0 if i >= 10 else 4.0
        tracks[f"q{i}"] = (_track(n, t_off), _track(n, b_off), gt, None)
    items = divergences(tracks, 2.0)
    s = summarise(items, len(tracks))
    assert (s.sequences, s.diverging, s.tracker_closer, s.baseline_closer, s.ties) == (12, 10, 7, 3, 0)
    from math import comb

    assert s.p_value == pytest.approx(2 * sum(comb(10, k) for k in range(7, 11)) / 2**10)
    assert s.median_error_baseline == pytest.approx(4.0)


def test_divergence_from_the_cli(tmp_path, capsys) -> None:
    """--divergence on `htnn eval`-style result folders over a generated benchmark."""
    from htnn.datasets.generator import generate_benchmark, preset, with_overrides
    from htnn.datasets.registry import load_dataset

    root = tmp_path / "gen"
    generate_benchmark(root, with_overrides(preset("test"), n_sequences=2, n_frames=6), progress=False)
    ds = load_dataset("got10k", root, subset="test")
    rows = []
    for name in ds.names:
        gt = ds[name].boxes
        moved = gt.copy()
        moved[3:, 0] += 30.0  # 30 px off from frame 3 on: 3 of the 5 scored frames fail
        for tracker, boxes in (("siamfc", gt), ("new", moved)):
            d = tmp_path / "run" / "results" / tracker
            d.mkdir(parents=True, exist_ok=True)
            np.savetxt(d / f"{name}.txt", boxes, fmt="%.4f", delimiter=",")
            rows.append((tracker, name, 1.0 if tracker == "siamfc" else 0.4, 1.0))
    _write_run(tmp_path / "run", rows)
    assert main(["compare", str(tmp_path / "run"), "--tracker", "new", "--baseline", "siamfc",
                 "--dataset", "got10k", "--root", str(root), "--dataset-opt", "subset=test",
                 "--divergence", "2"]) == 0  # fmt: skip
    text = capsys.readouterr().out
    assert "2 of 2 sequences" in text and "siamfc in 2" in text
    assert text.count("| 3 | 30.0 | 0.0 | -60.0 |") == 2
    bare = ["compare", str(tmp_path / "run"), "--tracker", "new", "--baseline", "siamfc", "--divergence", "2"]
    assert main(bare) != 0
    assert "--divergence needs --dataset" in capsys.readouterr().err


def test_counts_and_the_tolerance_of_a_criterion(tmp_path, capsys) -> None:
    """Sequence counts below / above the baseline, and --tolerance: a group mean exactly half a point below
    is within a half-point tolerance, 0.51 below is not (20 sequences: one 10-point loss is -0.50, one
    10.2-point loss -0.51), and the last line names the groups that fail."""
    base = [("siamfc", f"s{i}", 0.8, 0.7) for i in range(40)]
    new = [("new", f"s{i}", 0.8, 0.7) for i in range(40)]
    new[0] = ("new", "s0", 0.7, 0.7)  # fps=60: Pr -10 points on one of 20 sequences -> -0.50
    new[20] = ("new", "s20", 0.8, 0.598)  # fps=120: SR -10.2 points on one of 20 -> -0.51
    new[21] = ("new", "s21", 0.9, 0.7)  # fps=120: Pr +10 points
    _write_run(tmp_path / "r", base + new)
    attrs = tmp_path / "attributes.csv"
    attrs.write_text("name,fps\n" + "".join(f"s{i},{60 if i < 20 else 120}\n" for i in range(40)))
    rows = compare(load_per_sequence([tmp_path / "r"]), "new", "siamfc", load_groups(attrs), resamples=99)
    by = {r["group"]: r for r in rows}
    assert (by["all"]["precision"].lower, by["all"]["precision"].higher) == (1, 1)
    assert (by["fps=120"]["success_rate"].lower, by["fps=120"]["success_rate"].higher) == (1, 0)
    assert not by["fps=60"]["precision"].below(0.5) and by["fps=60"]["precision"].below(0.49)
    assert by["fps=120"]["success_rate"].below(0.5)
    args = ["compare", str(tmp_path / "r"), "--tracker", "new", "--baseline", "siamfc"]
    assert main([*args, "--attributes", str(attrs), "--tolerance", "0.5", "--decimals", "2"]) == 0
    text = capsys.readouterr().out
    assert "| fps=60 | 20 | 80.00 / 70.00 | 79.50 / 70.00 | -0.50 [" in text
    assert "**-0.51 [" in text and "| 1 / 1 |" in text
    assert text.strip().endswith("below siamfc by more than 0.5 points: fps=120 (SR -0.51)")
    assert main([*args, "--tolerance", "0.3"]) == 0  # the "all" group alone: Pr +0.00, SR -0.255
    assert capsys.readouterr().out.strip().endswith("below siamfc by more than 0.3 points: none")
