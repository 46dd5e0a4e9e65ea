"""``htnn bench speed``: trackers and labelled variants timed in one interleaved run."""

from __future__ import annotations

from pathlib import Path

import pytest

from htnn.bench.speed import format_speed_table, run_speed_benchmark
from htnn.evaluation import testing as T


@pytest.mark.slow
def test_a_variant_is_timed_beside_its_tracker(tmp_path: Path, capsys) -> None:
    """A variant of a registry tracker runs in the same interleaved pass as the plain trackers: HTNN
    decoded with lambda = 1 tracks exactly as ANN^SiamFC, so its Pr and SR equal ``siamfc``'s; the
    records and the table name its registry tracker and parameters, and the cost column is against the
    chosen baseline."""
    from htnn.cli import main

    T.make_fake_otb(tmp_path)
    seqs = [tmp_path / "diag", tmp_path / "zigzag"]
    records = run_speed_benchmark(
        trackers=("siamfc",),
        sequences=seqs,
        precisions=("fp32",),
        variants=[("est1", "htnn_est_only", {"lam": 1.0})],
    )
    by = {r["tracker"]: r for r in records}
    assert set(by) == {"siamfc", "est1"}
    assert by["est1"]["precision"] == by["siamfc"]["precision"]
    assert by["est1"]["success_rate"] == by["siamfc"]["success_rate"]
    assert by["est1"]["frames"] == by["siamfc"]["frames"] == 9 + 11
    assert (by["est1"]["base"], by["est1"]["params"]) == ("htnn_est_only", {"lam": 1.0})
    assert "base" not in by["siamfc"]
    table = format_speed_table(records, baseline="est1").splitlines()
    assert "cost vs est1" in table[0]
    assert table[1].split()[0] == "siamfc" and table[1].split()[6].endswith("%")
    assert table[2].endswith("(htnn_est_only: lam=1.0)")
    with pytest.raises(ValueError, match="'siamfc' given twice"):
        run_speed_benchmark(trackers=("siamfc",), sequences=seqs, variants=[("siamfc", "htnn", {})])
    argv = ["bench", "speed", "--trackers", "siamfc", "--sequences", *map(str, seqs), "--precision",
            "fp32", "--max-frames", "4", "--variant", "est1=htnn_est_only:lambda=1.0", "--baseline",
            "siamfc"]  # fmt: skip
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert "cost vs siamfc" in out and "(htnn_est_only: lambda=1.0)" in out
    with pytest.raises(SystemExit, match="unknown tracker 'nosuch'"):
        main(argv[:-4] + ["--variant", "x=nosuch"])
