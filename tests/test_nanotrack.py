"""NanoTrack: the torch port against the ONNX graphs, the tracker against cv2.TrackerNano, conventions.

Tests needing ../shared, onnxruntime or cv2.TrackerNano skip with the reason where those are absent;
the bundled-weights tests run on a fresh clone.
"""

from __future__ import annotations

import math
from pathlib import Path

import cv2
import numpy as np
import pytest

from htnn.evaluation.metrics import iou
from htnn.nanotrack import NanoTrackBranch, NanoTrackParams, NanoTrackTracker, bundled_weights, load_network
from htnn.nanotrack.boxes import from_opencv_rect, to_opencv_rect
from htnn.nanotrack.crops import subwindow

SHARED = Path(__file__).resolve().parents[1].parent / "shared"
DATA = SHARED / "data"
needs_data = pytest.mark.skipif(
    not DATA.is_dir(), reason="../shared/data not present (a fresh clone has no shared data)"
)


@pytest.fixture(scope="module")
def torch_net():
    return load_network("torch", threads=1)


@pytest.fixture(scope="module")
def onnx_net():
    pytest.importorskip("onnxruntime", reason="onnxruntime not installed (pip install htnn[onnx])")
    pytest.importorskip("onnx", reason="onnx not installed (pip install htnn[onnx])")
    return load_network("onnx", threads=1)


def _crossing(frames: int):
    from htnn.datasets.registry import open_sequence

    seq = open_sequence(DATA / "OTB" / "Crossing")
    return seq, [seq.frame(i) for i in range(frames)]


# --- conventions and parameters (no data) ------------------------------------------------------------
def test_box_convention_round_trip() -> None:
    rect = (9, 19, 30, 40)
    box = from_opencv_rect(rect)
    np.testing.assert_array_equal(box, [10, 20, 30, 40])  # 0-based Rect -> 1-based annotation
    assert to_opencv_rect(box) == rect
    assert to_opencv_rect([10.5, 20.4, 29.5, 40.6]) == (10, 19, 30, 41)  # fractional: rounded half up
    assert to_opencv_rect([1, 1, 0.2, 0.2]) == (0, 0, 1, 1)  # sides never below one pixel


def test_params_defaults_are_opencvs_and_published_differs() -> None:
    p = NanoTrackParams()
    assert (p.window_influence, p.penalty_k, p.lr) == (0.455, 0.055, 0.37)
    assert p.score_size == 16 and p.centre_cell == 8 and p.sqrt_window and p.integer_boxes
    pub = NanoTrackParams.published("v2")
    assert (pub.window_influence, pub.penalty_k, pub.lr) == (0.49, 0.15, 0.385)
    assert NanoTrackParams.published("v3").score_size == 15


@pytest.mark.parametrize(
    "changes",
    [
        {"window_influence": 1.5},
        {"lr": -0.1},
        {"penalty_k": float("nan")},
        {"context_amount": float("inf")},
        {"stride": 0},
        {"score_size": 16.0},
        {"min_size": -1.0},
        {"search_factor": 0.0},
        {"instance_size": 100},
        {"sqrt_window": 1},
    ],
)
def test_params_reject_bad_values(changes: dict) -> None:
    with pytest.raises((ValueError, TypeError)):
        NanoTrackParams(**changes)


def test_subwindow_equals_padding_the_whole_frame() -> None:
    rng = np.random.default_rng(0)
    image = rng.integers(0, 256, (60, 80, 3), dtype=np.uint8)
    fill = tuple(float(v) for v in cv2.mean(image)[:3])
    for cx, cy, side in [(40.2, 30.7, 31), (2.5, 3.9, 50), (79.9, 59.0, 45), (40.0, 30.0, 200)]:
        half = (side + 1) // 2
        x0, y0 = math.trunc(cx) - half, math.trunc(cy) - half
        pad = side + 2
        big = cv2.copyMakeBorder(image, pad, pad, pad, pad, cv2.BORDER_CONSTANT, value=fill)
        expected = cv2.resize(big[y0 + pad : y0 + pad + side, x0 + pad : x0 + pad + side], (127, 127))
        np.testing.assert_array_equal(subwindow(image, (cx, cy), side, 127, fill), expected)


# --- bundled weights, no ../shared ----------------------------------------------------------------------
def test_bundled_weights_are_complete() -> None:
    w = bundled_weights()
    assert w.missing() == []
    folder = w.checkpoint.parent
    assert (folder / "LICENSE").is_file() and (folder / "NOTICE.md").is_file()


def _moving_square(frames: int, seed: int = 0) -> tuple[list[np.ndarray], np.ndarray]:
    """A textured 36 x 36 square drifting over smooth noise (RGB frames, 1-based true boxes)."""
    rng = np.random.default_rng(seed)
    background = cv2.GaussianBlur(rng.integers(0, 256, (240, 320, 3), dtype=np.uint8), (0, 0), 3)
    patch = rng.integers(0, 256, (36, 36, 3), dtype=np.uint8)
    patch[::6] = (255, 40, 40)
    images, boxes = [], []
    for t in range(frames):
        x, y = 60 + 4 * t, 80 + 2 * t + int(8 * math.sin(t / 4))
        image = background.copy()
        image[y : y + 36, x : x + 36] = patch
        images.append(image)
        boxes.append([x + 1, y + 1, 36, 36])
    return images, np.asarray(boxes, dtype=np.float64)


@pytest.mark.parametrize("engine", ["torch", "onnx"])
def test_tracks_a_synthetic_square_with_bundled_weights(engine: str, request) -> None:
    net = request.getfixturevalue(f"{engine}_net")
    images, truth = _moving_square(25)
    boxes, _ = NanoTrackTracker(net).track(images, truth[0])
    overlap = iou(boxes, truth)
    assert overlap.min() > 0.6, overlap


def test_published_settings_and_fractional_cells(torch_net) -> None:
    images, truth = _moving_square(12)
    tracker = NanoTrackTracker(torch_net, NanoTrackParams.published("v2"))  # BGR input, plain window
    boxes, _ = tracker.track(images, truth[0])
    assert iou(boxes, truth).min() > 0.6
    branch = tracker.branch.fork()
    frame = branch.respond(images[-1])
    i, j = frame.best_cell()
    box = branch.apply((i + 0.25, j - 0.5), frame)  # a sub-cell choice, e.g. from a CANN's peak
    assert np.isfinite(box).all() and box[2] >= 10 and box[3] >= 10


def test_branch_geometry_and_fork(torch_net) -> None:
    images, truth = _moving_square(3)
    branch = NanoTrackBranch(torch_net)
    branch.init(images[0], truth[0])
    frame = branch.respond(images[1])
    assert frame.score.shape == frame.decision.shape == (16, 16) and frame.regression.shape == (4, 16, 16)
    np.testing.assert_allclose(branch.cell_to_displacement((8, 8), frame), 0.0)
    np.testing.assert_allclose(frame.cell_to_image((8, 8)), branch.center)
    step = branch.cell_to_displacement((9, 10), frame)
    np.testing.assert_allclose(step, [frame.cell_pixels, 2 * frame.cell_pixels])
    loc = frame.best_cell()
    np.testing.assert_allclose(
        branch.box_at(loc, frame), branch.box_at((float(loc[0]), loc[1] + 1e-9), frame)
    )
    twin = branch.fork()
    moved = twin.apply(loc, frame)
    assert not np.array_equal(twin.center, branch.center)  # the fork moved, the original did not
    np.testing.assert_array_equal(moved, twin.box)
    x, y, w, h = branch.box_at(loc, frame)  # the centre jumps to the regressed box's centre
    np.testing.assert_allclose(twin.center, [y - 1.5 + h / 2, x - 1.5 + w / 2], atol=1e-3)


def test_branch_rejects_mismatched_map_size(torch_net) -> None:
    with pytest.raises(ValueError, match="score_size"):
        NanoTrackBranch(torch_net, NanoTrackParams(score_size=15))


# --- real data: engines and OpenCV ----------------------------------------------------------------------
@needs_data
def test_torch_port_reproduces_onnx_on_real_crops(torch_net, onnx_net) -> None:
    seq, frames = _crossing(2)
    x, y, w, h = seq.boxes[0]
    centre = (x - 1 + w / 2, y - 1 + h / 2)
    context = int(math.sqrt((1.5 * w + 0.5 * h) * (0.5 * w + 1.5 * h)))
    exemplar = subwindow(frames[0], centre, context, 127)
    search = subwindow(frames[1], centre, 2 * context, 255)
    zt, zo = torch_net.backbone(exemplar), onnx_net.backbone(exemplar)
    assert zt.shape == zo.shape == (1, 48, 8, 8)
    np.testing.assert_allclose(zt, zo, atol=1e-3)
    xt, xo = torch_net.backbone(search), onnx_net.backbone(search)
    assert xt.shape == (1, 48, 16, 16)
    np.testing.assert_allclose(xt, xo, atol=1e-3)
    cls_t, reg_t = torch_net.respond(torch_net.template(exemplar), torch_net.search(search))
    cls_o, reg_o = onnx_net.respond(onnx_net.template(exemplar), onnx_net.search(search))
    assert cls_t.shape == (2, 16, 16) and reg_t.shape == (4, 16, 16)
    np.testing.assert_allclose(cls_t, cls_o, atol=1e-3)
    np.testing.assert_allclose(reg_t, reg_o, atol=1e-2)  # distances of tens of pixels
    assert np.argmax(cls_t[1] - cls_t[0]) == np.argmax(cls_o[1] - cls_o[0])


@needs_data
@pytest.mark.parametrize("engine", ["torch", "onnx"])
def test_tracker_matches_opencv_on_crossing(engine: str, request) -> None:
    from htnn.nanotrack.opencv import OpenCVNanoTracker, has_opencv_nano
    from htnn.nanotrack.parity import compare_trackers

    if not has_opencv_nano():
        pytest.skip("this OpenCV build has no cv2.TrackerNano")
    net = request.getfixturevalue("torch_net" if engine == "torch" else "onnx_net")
    cv2.setNumThreads(1)
    seq, _ = _crossing(1)
    result = compare_trackers(seq, NanoTrackTracker(net), OpenCVNanoTracker(), max_frames=40)
    assert result.mean_iou >= 0.95, result.ious


@needs_data
def test_opencv_dnn_engine_reproduces_cv2_tracker_exactly() -> None:
    """With the same network numbers (cv2.dnn) our steps give OpenCV's boxes and scores to the bit."""
    from htnn.nanotrack.opencv import OpenCVNanoTracker, has_opencv_nano

    if not has_opencv_nano():
        pytest.skip("this OpenCV build has no cv2.TrackerNano")
    cv2.setNumThreads(1)
    seq, frames = _crossing(40)
    ours, reference = NanoTrackTracker(load_network("opencv")), OpenCVNanoTracker()
    ours.init(frames[0], seq.boxes[0])
    reference.init(frames[0], seq.boxes[0])
    for image in frames[1:]:
        np.testing.assert_array_equal(ours.update(image), reference.update(image))
        assert ours.tracking_score == reference.tracking_score  # the decision maps' maxima, to the bit


V3 = SHARED / "weights" / "nanotrack" / "v3"


@pytest.mark.skipif(not V3.is_dir(), reason="../shared/weights/nanotrack/v3 not present")
@needs_data
def test_v3_runs_on_its_15_cell_grid(onnx_net) -> None:
    from htnn.nanotrack import weights_in

    net = load_network("onnx", weights_in(V3, "v3"))
    assert net.score_size == 15
    seq, frames = _crossing(30)
    tracker = NanoTrackTracker(net, NanoTrackParams.published("v3"))
    boxes, _ = tracker.track(frames, seq.boxes[0])
    assert tracker.last_frame is not None and tracker.last_frame.decision.shape == (15, 15)
    assert iou(boxes, seq.boxes[:30]).mean() > 0.5
