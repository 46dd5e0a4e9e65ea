"""``htnn demo`` end to end on a shrunken generated benchmark (random weights: the pipeline, not accuracy)."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch

from htnn.cli import main
from htnn.siamfc import SiamNet


@pytest.mark.slow
def test_demo_writes_tables_plots_and_video(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    torch.manual_seed(0)
    weights = tmp_path / "w.pth"
    torch.save(SiamNet().state_dict(), weights)
    out = tmp_path / "demo"
    with pytest.warns(UserWarning, match="was trained on SiamFC"):  # random weights, the bundled head
        rc = main(
            [
                "demo",
                "--out",
                str(out),
                "--data",
                str(tmp_path / "data"),
                "--weights",
                str(weights),
                "--sequences",
                "2",
                "--frames",
                "8",
                "--workers",
                "1",
                "--no-progress",
            ]
        )
    assert rc == 0
    printed = capsys.readouterr().out
    assert "HTNN" in printed and "SiamFC" in printed and str(out.resolve()) in printed
    closing = printed.split("[4/4]")[1].split("wrote everything under")[0].splitlines()[1:]
    assert "Overall on generated (GOT-10k layout)" in closing and max(map(len, closing)) <= 100
    for name in ("precision_plots.png", "success_plots.png"):
        assert (out / name).stat().st_size > 1000
    assert list((out / "ablation").glob("*.md")) and list((out / "drift").glob("*.png"))
    videos = list(out.glob("htnn_*.webm")) + list(out.glob("htnn_*.mp4"))
    assert len(videos) == 1 and videos[0].stat().st_size > 0


def test_demo_without_weights_says_what_is_missing(
    tmp_path: Path, capsys: pytest.CaptureFixture, monkeypatch: pytest.MonkeyPatch
) -> None:
    import htnn.demo

    monkeypatch.setattr(htnn.demo, "ASSETS", tmp_path / "no_assets")
    rc = main(["demo", "--out", str(tmp_path / "d"), "--data", str(tmp_path / "data")])
    assert rc == 2
    assert "bundled SiamFC weights" in capsys.readouterr().err


@pytest.mark.slow
def test_bundled_weights_load_and_track_a_generated_sequence(tmp_path) -> None:
    """The shipped checkpoints load strictly, match the model card's hashes, and the bundled SiamFC follows
    the first generated test sequence (plain scene, 240 fps) against its ground truth."""
    import hashlib
    import re

    from htnn.datasets.generator import generate_benchmark, preset, with_overrides
    from htnn.datasets.registry import load_dataset
    from htnn.demo import ASSETS, bundled
    from htnn.evaluation.metrics import evaluate_sequence
    from htnn.siamfc.checkpoints import load_siamfc
    from htnn.trackers.flynet import load_flynet
    from htnn.trackers.registry import build_tracker

    card = (ASSETS / "MODEL_CARD.md").read_text()
    for kind in ("siamfc", "flynet", "hstnn"):
        path = bundled(kind)
        assert path is not None and path.stat().st_size <= 20 * 2**20
        digest = hashlib.sha256(path.read_bytes()).hexdigest()
        assert re.search(rf"{path.name}.*{digest}", card), f"{path.name}: sha256 not in the model card"
    net = load_siamfc(bundled("siamfc"))
    assert net.head.out_scale == 0.001
    load_flynet(bundled("flynet"))

    generate_benchmark(tmp_path, with_overrides(preset("demo"), n_sequences=1), progress=False)
    seq = load_dataset("got10k", tmp_path, subset="test")[0]
    frames = [seq.frame(i) for i in range(len(seq))]
    boxes, _ = build_tracker("siamfc").track(frames, seq.boxes[0])  # the bundled weights are the default
    m = evaluate_sequence(boxes, seq.boxes, skip_first=True)
    assert m.precision >= 0.9 and m.success_rate >= 0.8, m
