"""``htnn track`` end to end: result file format, --box, --viz, and clear errors on bad input."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest
import torch

from htnn.cli import main
from htnn.siamfc import SiamNet

from conftest import DATA, needs_data, needs_weights


def _sequence_folder(tmp_path: Path, frames: int = 5) -> Path:
    """A plain image folder (no annotation): the first box must come from --box."""
    rng = np.random.default_rng(0)
    folder = tmp_path / "seq"
    folder.mkdir()
    bg = rng.integers(0, 255, (90, 120, 3), dtype=np.uint8)
    for t in range(frames):
        img = bg.copy()
        img[30 + t : 50 + t, 40 + 2 * t : 60 + 2 * t] = 255
        cv2.imwrite(str(folder / f"{t + 1:05d}.png"), img)
    return folder


def _video_of(folder: Path, video: Path) -> Path:
    """The frames of ``folder`` as an mp4v video file (10 fps)."""
    writer = cv2.VideoWriter(str(video), cv2.VideoWriter_fourcc(*"mp4v"), 10, (120, 90))
    for p in sorted(folder.iterdir()):
        writer.write(cv2.imread(str(p)))
    writer.release()
    return video


@pytest.fixture()
def random_weights(tmp_path: Path) -> Path:
    torch.manual_seed(0)
    p = tmp_path / "w.pth"
    torch.save(SiamNet().state_dict(), p)
    return p


def test_track_plain_folder_with_box_writes_one_line_per_frame(tmp_path: Path, random_weights: Path) -> None:
    folder = _sequence_folder(tmp_path)
    out = tmp_path / "boxes.txt"
    viz = tmp_path / "viz.webm"
    rc = main(
        [
            "track",
            "--tracker",
            "htnn",
            "--weights",
            str(random_weights),
            "--sequence",
            str(folder),
            "--box",
            "41,31,20,20",
            "--out",
            str(out),
            "--viz",
            str(viz),
            "--set",
            "precision=fp32",
        ]
    )
    assert rc == 0
    rows = np.loadtxt(out, delimiter=",")
    assert rows.shape == (5, 4)
    assert np.allclose(rows[0], [41, 31, 20, 20])
    cap = cv2.VideoCapture(str(viz))
    count = 0
    while cap.read()[0]:
        count += 1
    assert count == 5
    info = json.loads((tmp_path / "boxes.run.json").read_text())
    assert info["tracker"] == "htnn" and info["frames"] == 5 and info["precision"] == "fp32"
    assert info["weights"] == str(random_weights) and info["video"] == str(viz)
    assert not list(tmp_path.glob(".*tmp*"))  # no temporary file left


def test_track_video_file(tmp_path: Path, random_weights: Path) -> None:
    video = _video_of(_sequence_folder(tmp_path, 4), tmp_path / "clip.mp4")
    out = tmp_path / "v.txt"
    assert (
        main(
            [
                "track",
                "--tracker",
                "siamfc",
                "--weights",
                str(random_weights),
                "--video",
                str(video),
                "--box",
                "41,31,20,20",
                "--out",
                str(out),
                "--set",
                "precision=fp32",
            ]
        )
        == 0
    )
    assert np.loadtxt(out, delimiter=",").shape == (4, 4)


@pytest.mark.parametrize(
    "extra,message",
    [
        (["--box", "500,500,10,10"], "outside"),
        (["--box", "1,1,0,5"], "positive"),
        ([], "no first box"),
    ],
)
def test_track_bad_input_exits_with_message(
    tmp_path: Path, random_weights: Path, capsys: pytest.CaptureFixture, extra: list[str], message: str
) -> None:
    folder = _sequence_folder(tmp_path, 2)
    argv = [
        "track",
        "--weights",
        str(random_weights),
        "--sequence",
        str(folder),
        "--out",
        str(tmp_path / "o.txt"),
    ]
    try:
        rc = main([*argv, *extra])
    except SystemExit as exc:  # a malformed --box is argparse's usage error
        rc = exc.code
    assert rc == 2
    assert message in capsys.readouterr().err


def test_track_missing_weights_is_named(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    folder = _sequence_folder(tmp_path, 3)
    rc = main(
        [
            "track",
            "--weights",
            str(tmp_path / "nope.pth"),
            "--sequence",
            str(folder),
            "--box",
            "41,31,20,20",
            "--out",
            str(tmp_path / "o.txt"),
        ]
    )
    assert rc == 2 and "nope.pth" in capsys.readouterr().err
    assert not (tmp_path / "o.txt").exists()  # no result file from a failed run


@needs_weights
@needs_data
def test_track_otb_sequence_takes_annotation_box(tmp_path: Path, original_weights: Path) -> None:
    out = tmp_path / "crossing.txt"
    assert (
        main(
            [
                "track",
                "--tracker",
                "htnn",
                "--weights",
                str(original_weights),
                "--sequence",
                str(DATA / "OTB" / "Crossing"),
                "--out",
                str(out),
                "--max-frames",
                "15",
            ]
        )
        == 0
    )
    rows = np.loadtxt(out, delimiter=",")
    assert rows.shape == (15, 4)
    assert np.allclose(rows[0], [205, 151, 17, 50])  # groundtruth_rect.txt's first line


def _track_cli(tmp_path: Path, weights: Path | None, *extra: str) -> int:
    """``htnn track`` on a small folder; a SiamFC tracker unless ``extra`` names one (the default tracker
    runs on NanoTrack, which takes neither SiamFC weights nor ``precision``)."""
    folder = tmp_path / "seq" if (tmp_path / "seq").is_dir() else _sequence_folder(tmp_path, 4)
    args = ["track", "--sequence", str(folder), "--out", str(tmp_path / "o.txt"), "--set", "precision=fp32"]
    if "--tracker" not in extra:
        args += ["--tracker", "siamfc"]
    if weights is not None:
        args += ["--weights", str(weights)]
    return main([*args, *extra])


def test_track_says_what_ran_and_names_bundled_weights(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    """Without --weights the bundled checkpoint runs, and the start line says so with its caution."""
    assert _track_cli(tmp_path, None, "--tracker", "siamfc", "--box", "41,31,20,20") == 0
    err = capsys.readouterr().err
    assert "bundled: siamfc_htnn.pth" in err and "generated data" in err and "precision fp32" in err
    info = json.loads((tmp_path / "o.run.json").read_text())
    assert info["weights"].startswith("bundled: siamfc_htnn.pth") and info["fps"] > 0


def test_a_corrupt_frame_mid_sequence_is_skipped_with_its_name(
    tmp_path: Path, random_weights: Path, capsys: pytest.CaptureFixture
) -> None:
    """The documented policy: the frame is skipped with a warning naming it, its line repeats the last
    box, and the run's JSON lists it; a corrupt first frame stops the run, naming the file."""
    folder = _sequence_folder(tmp_path, 4)
    (folder / "00003.png").write_bytes(b"not an image")
    with pytest.warns(UserWarning, match="00003.png"):
        assert _track_cli(tmp_path, random_weights, "--tracker", "siamfc", "--box", "41,31,20,20") == 0
    rows = np.loadtxt(tmp_path / "o.txt", delimiter=",")
    assert rows.shape == (4, 4) and np.array_equal(rows[2], rows[1])
    assert json.loads((tmp_path / "o.run.json").read_text())["skipped_frames"][0].endswith("00003.png")
    (folder / "00001.png").write_bytes(b"")
    assert _track_cli(tmp_path, random_weights, "--box", "41,31,20,20") == 2
    assert "00001.png" in capsys.readouterr().err


def test_frames_that_change_size_stop_the_run_naming_the_frame(
    tmp_path: Path, random_weights: Path, capsys: pytest.CaptureFixture
) -> None:
    folder = _sequence_folder(tmp_path, 4)
    cv2.imwrite(str(folder / "00003.png"), np.zeros((60, 80, 3), np.uint8))
    assert _track_cli(tmp_path, random_weights, "--box", "41,31,20,20") == 2
    err = capsys.readouterr().err
    assert "00003.png is 80x60" in err and "120x90" in err
    assert not (tmp_path / "o.txt").exists()


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--box", "1,1,1e9,1e9"], "more than four times"),
        (["--box", "10,10,0.001,5"], "at least one pixel"),
        (["--box", "inf,1,5,5"], "NaN or infinite"),
        (["--box=-50,-50,20,20"], "entirely outside"),
        (["--box", "121,10,5,5"], "entirely outside"),
        (["--max-frames", "-1"], "at least 1 frame"),
        (["--set", "lambda=abc"], "lambda must be a number"),
        (["--set", "window_influence=nan"], "not a finite number"),
        (["--tracker", "nope"], "invalid choice"),
    ],
)
def test_track_refuses_bad_values_with_one_line(
    tmp_path: Path, random_weights: Path, capsys: pytest.CaptureFixture, extra: list[str], message: str
) -> None:
    """Each bad value is refused with exit code 2 and a line naming it (argparse's own usage errors
    included), never a traceback."""
    box = [] if any(a.startswith("--box") for a in extra) else ["--box", "41,31,20,20"]
    try:
        rc = _track_cli(tmp_path, random_weights, *box, *extra)
    except SystemExit as exc:  # argparse's usage error
        rc = exc.code
    assert rc == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err


def test_a_text_file_as_weights_is_named_in_one_line(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    bad = tmp_path / "weights.txt"
    bad.write_text("not a checkpoint\n")
    assert _track_cli(tmp_path, bad, "--box", "41,31,20,20") == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].startswith("htnn track: error:") and "weights.txt" in err[-1]
    assert "Traceback" not in "\n".join(err)


def test_the_baselines_run_with_their_bundled_checkpoints(tmp_path: Path) -> None:
    for name in ("flynet", "hstnn"):
        assert _track_cli(tmp_path, None, "--tracker", name, "--box", "41,31,20,20") == 0


def test_track_with_no_tracker_or_weights_runs_the_default_on_the_bundled_nanotrack(
    tmp_path: Path, capsys: pytest.CaptureFixture, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A fresh clone's first command: a video, a box, nothing else (no ../shared): the default tracker
    runs on the bundled NanoTrack network and follows the moving square."""
    from htnn.evaluation.metrics import evaluate_sequence
    from htnn.trackers.names import DEFAULT_TRACKER

    monkeypatch.setenv("HTNN_SHARED", str(tmp_path / "absent"))
    video = _video_of(_sequence_folder(tmp_path, 12), tmp_path / "clip.mp4")
    out = tmp_path / "boxes.txt"
    assert main(["track", "--video", str(video), "--box", "41,31,20,20", "--out", str(out)]) == 0
    info = json.loads((tmp_path / "boxes.run.json").read_text())
    assert info["tracker"] == DEFAULT_TRACKER and info["weights"].startswith("bundled: NanoTrack v2")
    assert DEFAULT_TRACKER in capsys.readouterr().err
    truth = np.array([[41 + 2 * t, 31 + t, 20, 20] for t in range(12)], float)
    assert evaluate_sequence(np.loadtxt(out, delimiter=","), truth).precision == 1.0
