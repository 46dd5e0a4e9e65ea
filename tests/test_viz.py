"""The annotated video: the frame unobstructed, the maps below it, a legend, a file a browser plays."""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

import cv2
import numpy as np
import pytest

from htnn.viz import TRACK_COLOUR, TRUTH_COLOUR, VideoAnnotator


def _frames(n: int, shape=(90, 120)) -> list[np.ndarray]:
    rng = np.random.default_rng(0)
    return [rng.integers(0, 255, (*shape, 3), dtype=np.uint8) for _ in range(n)]


def _diag() -> SimpleNamespace:
    y, x = np.mgrid[:85, :85]
    peak = np.exp(-((y - 40) ** 2 + (x - 45) ** 2) / 50.0).astype(np.float32)
    return SimpleNamespace(S_A=peak, M=None, S_C=peak * 0.5, S_H=peak)


def test_the_frame_region_is_unobstructed_but_for_the_box_outlines() -> None:
    image = _frames(1)[0]
    video = VideoAnnotator("unused.webm")
    canvas = video.compose(image, None, None, _diag(), frame=1)
    ox, oy = video.frame_origin
    h, w = image.shape[:2]
    assert np.array_equal(canvas[oy : oy + h, ox : ox + w], image)
    assert canvas.shape[0] > oy + h  # the maps sit below the frame
    box, truth = np.array([11.0, 21.0, 30.0, 20.0]), np.array([51.0, 41.0, 20.0, 30.0])
    canvas = video.compose(image, box, truth, _diag(), frame=1)
    region = canvas[oy : oy + h, ox : ox + w]
    changed = (region != image).any(axis=2)
    outline = np.zeros((h, w), bool)
    for x, y, bw, bh in (box, truth):
        x0, y0, x1, y1 = int(x - 1), int(y - 1), int(x + bw - 2), int(y + bh - 2)
        outline[max(0, y0 - 1) : y1 + 2, max(0, x0 - 1) : x1 + 2] = True
        outline[y0 + 2 : y1 - 1, x0 + 2 : x1 - 1] = False  # the inside is left alone
    assert changed.any() and not (changed & ~outline).any()
    assert (region[changed] == TRACK_COLOUR).all(axis=1).any() and (region[changed] == TRUTH_COLOUR).all(
        axis=1
    ).any()


@pytest.mark.parametrize("suffix", [".webm", ".mp4"])
def test_the_video_has_every_frame_and_plays_in_a_browser(tmp_path: Path, suffix: str) -> None:
    """VP9 WebM, or H.264 MP4 where this OpenCV encodes it, else WebM beside the MP4 path."""
    frames = _frames(6)
    with VideoAnnotator(tmp_path / f"v{suffix}", fps=10) as video:
        for i, image in enumerate(frames):
            video.write(
                video.compose(
                    image, np.array([11.0, 21.0, 30.0, 20.0]), None, _diag() if i else None, frame=i + 1
                )
            )
    assert video.path.is_file() and video.path.suffix in (".webm", ".mp4")
    cap = cv2.VideoCapture(str(video.path))
    fourcc = int(cap.get(cv2.CAP_PROP_FOURCC)).to_bytes(4, "little").decode(errors="replace").lower()
    count = 0
    while cap.read()[0]:
        count += 1
    assert count == 6
    assert fourcc in ("vp90", "vp09", "avc1", "h264") or video.path.suffix == ".webm"
    assert sorted(p.name for p in tmp_path.iterdir()) == [video.path.name]


def test_a_failed_run_leaves_no_video(tmp_path: Path) -> None:
    with pytest.raises(RuntimeError), VideoAnnotator(tmp_path / "v.webm") as video:
        video.write(video.compose(_frames(1)[0], None))
        raise RuntimeError("tracking failed")
    assert list(tmp_path.iterdir()) == []
