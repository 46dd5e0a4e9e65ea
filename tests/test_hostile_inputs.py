"""Hostile input: the parsers and the track command answer bad data with the project's typed errors, one
clear line naming the file, frame or value at fault, and never a traceback."""

from __future__ import annotations

import warnings
from pathlib import Path

import cv2
import numpy as np
import pytest
import torch
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from htnn.boxes import BoxError, validate_box
from htnn.cli import main
from htnn.datasets import LayoutError
from htnn.datasets._common import read_boxes, read_flags, read_numbers
from htnn.datasets.registry import open_sequence
from htnn.datasets.vot import polygon_to_box
from htnn.siamfc import SiamNet

FUZZ = settings(max_examples=2000, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])

# text that looks like annotation files: numbers, NaN/inf spellings, delimiters, BOMs, garbage
_TOKENS = st.sampled_from(
    ["1", "0", "-3", "2.5", "1e3", "1e309", "-1e309", "inf", "-inf", "NaN", "nan", "abc", "", " ", ",", "\t",
     ";", "\n", "\r\n", "\ufeff", "0x10", "1_0", "１", "\x00", "1,2,3,4", "5\t6\t7\t8"]
)  # fmt: skip
_TEXT = st.one_of(st.lists(_TOKENS, max_size=30).map("".join), st.text(max_size=200))


@FUZZ
@given(text=_TEXT)
def test_annotation_readers_raise_only_layout_errors(tmp_path_factory, text: str) -> None:
    path = tmp_path_factory.mktemp("fuzz") / "groundtruth.txt"
    path.write_text(text, encoding="utf-8", errors="surrogatepass" if False else "strict")
    for read in (read_boxes, lambda p: read_numbers(p, (4, 8)), read_flags):
        try:
            out = read(path)
        except LayoutError as exc:
            assert str(path) in str(exc)
        else:
            assert isinstance(out, np.ndarray | list)


@FUZZ
@given(
    values=st.lists(
        st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=5)), max_size=6
    )
)
def test_box_validation_raises_only_box_errors(values: list) -> None:
    try:
        box = validate_box(values, (240, 320))
    except BoxError as exc:
        assert "box" in str(exc)
    else:
        assert box.shape == (4,) and np.isfinite(box).all() and (box[2:] >= 1).all()


@FUZZ
@given(corners=st.lists(st.floats(allow_nan=True, allow_infinity=True, width=32), min_size=8, max_size=8))
def test_polygons_become_a_box_or_nan(corners: list[float]) -> None:
    for mode in ("area", "minmax"):
        box = polygon_to_box(np.asarray(corners), mode)[0]
        assert np.isnan(box).all() or (np.isfinite(box).all() and box[2] > 0 and box[3] > 0)


# --- the track command over a corpus of hostile inputs ---------------------------------------------------


def _folder(root: Path, frames: int = 3, shape=(60, 80), name: str = "seq") -> Path:
    folder = root / name
    folder.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(1)
    for t in range(frames):
        cv2.imwrite(str(folder / f"{t + 1:04d}.png"), rng.integers(0, 255, (*shape, 3), dtype=np.uint8))
    return folder


def _otb(root: Path, lines: str, frames: int = 3) -> Path:
    folder = root / "Custom"
    _folder(folder, frames, name="img")
    (folder / "groundtruth_rect.txt").write_bytes(lines.encode("utf-8"))
    return folder


def _cases(root: Path) -> list[tuple[str, list[str], str]]:
    """(what, track arguments after the tracker's, the text the one-line error must contain)."""
    empty = root / "empty"
    empty.mkdir(parents=True)
    text_dir = root / "text"
    text_dir.mkdir()
    (text_dir / "0001.jpg").write_text("not an image")
    zero = _folder(root, 2, name="zero")
    (zero / "0001.png").write_bytes(b"")
    trunc = _folder(root, 2, name="trunc")
    data = (trunc / "0001.png").read_bytes()
    (trunc / "0001.png").write_bytes(data[: len(data) // 3])
    grow = _folder(root, 3, name="grow")
    cv2.imwrite(str(grow / "0002.png"), np.zeros((90, 120, 3), np.uint8))
    plain = _folder(root, 3, name="plain")
    notvideo = root / "clip.mp4"
    notvideo.write_text("text, not a video")
    foreign = root / "foreign.pth"
    torch.save({"fc.weight": torch.zeros(3, 3)}, foreign)
    truncated_ckpt = root / "trunc.pth"
    torch.manual_seed(0)
    torch.save(SiamNet().state_dict(), truncated_ckpt)
    truncated_ckpt.write_bytes(truncated_ckpt.read_bytes()[:1000])
    textfile = root / "weights.txt"
    textfile.write_text("hello\n")
    nan_first = _otb(root / "nanfirst", "NaN,NaN,NaN,NaN\n10,10,5,5\n10,10,5,5\n")
    few = _otb(root / "few", "10,10,5,5\n")
    bad_line = _otb(root / "badline", "10,10,5,5\n10,x,5,5\n10,10,5,5\n")
    bom = _otb(root / "bom", "\ufeff10\t10\t5\t5\r\n10\t10\t5\t5\r\n10,10,5,5\r\n")
    box = ["--box", "10,10,20,20"]
    return [
        ("missing folder", ["--sequence", str(root / "absent"), *box], "absent"),
        ("empty folder", ["--sequence", str(empty), *box], "empty"),
        ("non-images", ["--sequence", str(text_dir), *box], "0001.jpg"),
        ("zero-byte first frame", ["--sequence", str(zero), *box], "0001.png"),
        ("truncated first frame", ["--sequence", str(trunc), *box], "0001.png"),
        ("frames changing size", ["--sequence", str(grow), *box], "0002.png is 120x90"),
        ("no box, no annotation, no display", ["--sequence", str(plain)], "no first box"),
        ("box outside", ["--sequence", str(plain), "--box", "81,10,5,5"], "entirely outside"),
        ("negative box outside", ["--sequence", str(plain), "--box=-50,-50,20,20"], "entirely outside"),
        ("zero box", ["--sequence", str(plain), "--box", "10,10,0,5"], "positive"),
        ("tiny box", ["--sequence", str(plain), "--box", "10,10,0.001,5"], "at least one pixel"),
        ("huge box", ["--sequence", str(plain), "--box", "1,1,1e9,1e9"], "four times"),
        ("nan box", ["--sequence", str(plain), "--box", "nan,1,5,5"], "NaN"),
        ("inf box", ["--sequence", str(plain), "--box", "1,1,inf,5"], "NaN or infinite"),
        ("three numbers", ["--sequence", str(plain), "--box", "1,2,3"], "four numbers"),
        ("words", ["--sequence", str(plain), "--box", "a,b,c,d"], "x,y,w,h numbers"),
        ("annotation first box NaN", ["--sequence", str(nan_first)], "no valid first box"),
        ("annotation count mismatch", ["--sequence", str(few)], "frames"),
        ("malformed annotation line", ["--sequence", str(bad_line)], "line 2"),
        ("non-video --video", ["--video", str(notvideo), *box], "clip.mp4"),
        ("absent --video", ["--video", str(root / "none.mp4"), *box], "none.mp4"),
        ("absent camera", ["--camera", "57", *box], "camera 57"),
        ("text file as weights", ["--sequence", str(plain), *box, "--weights", str(textfile)], "weights.txt"),
        ("foreign checkpoint", ["--sequence", str(plain), *box, "--weights", str(foreign)], "foreign.pth"),
        (
            "truncated checkpoint",
            ["--sequence", str(plain), *box, "--weights", str(truncated_ckpt)],
            "trunc.pth",
        ),
        ("absent weights", ["--sequence", str(plain), *box, "--weights", str(root / "no.pth")], "no.pth"),
        ("unknown parameter", ["--sequence", str(plain), *box, "--set", "lamda=0.9"], "lamda"),
        ("parameter not numeric", ["--sequence", str(plain), *box, "--set", "lambda=abc"], "lambda"),
        ("parameter NaN", ["--sequence", str(plain), *box, "--set", "scale_lr=nan"], "scale_lr"),
        ("parameter inf", ["--sequence", str(plain), *box, "--set", "steps=1e309"], "steps"),
        ("parameter out of range", ["--sequence", str(plain), *box, "--set", "steps=100000000"], "steps"),
        ("parameter wrong type", ["--sequence", str(plain), *box, "--set", "steps=2.5"], "steps"),
        ("assignment without =", ["--sequence", str(plain), *box, "--set", "lambda"], "PARAM=VALUE"),
        ("unknown tracker", ["--sequence", str(plain), *box, "--tracker", "nope"], "nope"),
        ("negative max frames", ["--sequence", str(plain), *box, "--max-frames", "-1"], "at least 1"),
        ("unwritable output", ["--sequence", str(plain), *box, "--out", "/proc/htnn/o.txt"], "/proc/htnn"),
        ("BOM and CRLF annotation", ["--sequence", str(bom)], ""),
    ]


def test_the_track_command_answers_every_hostile_case_in_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    """Each case runs the command line's entry point: exit code 2 (0 for the well-formed BOM/CRLF
    annotation), one error line on stderr naming the culprit, no traceback, no result file left."""
    weights = tmp_path / "w.pth"
    torch.manual_seed(0)
    torch.save(SiamNet().state_dict(), weights)
    failures = []
    for what, extra, expected in _cases(tmp_path / "cases"):
        out = tmp_path / "o.txt"
        args = ["track", "--tracker", "siamfc", "--weights", str(weights), "--out", str(out)]
        args += ["--set", "precision=fp32", *extra]
        if "--out" in extra:  # the case's own --out wins (argparse keeps the last)
            out = Path(extra[extra.index("--out") + 1])
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                rc = main(args)
        except SystemExit as exc:  # argparse's usage errors
            rc = exc.code
        err = capsys.readouterr().err
        lines = [line for line in err.splitlines() if "error" in line]
        ok = expected == "" and rc == 0
        ok = ok or (rc == 2 and len(lines) == 1 and expected in lines[0] and "Traceback" not in err)
        if not ok:
            failures.append(f"{what}: rc {rc}, stderr {err[-400:]!r}")
        if rc != 0 and out.exists():
            failures.append(f"{what}: left a result file")
        out.unlink(missing_ok=True)
    assert failures == [], "\n".join(failures)


def test_sixteen_bit_and_alpha_frames_read_as_eight_bit_rgb(tmp_path: Path) -> None:
    folder = tmp_path / "seq"
    folder.mkdir()
    ramp = np.linspace(0, 65535, 60 * 80, dtype=np.uint16).reshape(60, 80)
    cv2.imwrite(str(folder / "0001.png"), np.dstack([ramp] * 3))
    rgba = np.dstack([np.full((60, 80), v, np.uint8) for v in (10, 20, 30, 128)])
    cv2.imwrite(str(folder / "0002.png"), rgba)
    seq = open_sequence(folder)
    a, b = seq.frame(0), seq.frame(1)
    assert a.dtype == np.uint8 and a.shape == (60, 80, 3)
    assert a[0, 0, 0] == 0 and a[-1, -1, 0] == 255 and abs(int(a[30, 40, 0]) - int(ramp[30, 40] / 257)) <= 1
    assert b.shape == (60, 80, 3) and tuple(b[0, 0]) == (30, 20, 10)  # BGRA on disk -> RGB, alpha dropped
