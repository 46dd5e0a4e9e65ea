"""The HTNN family over the NanoTrack branch: the grid alignment, the maps, and tracking end to end.

Everything here runs on the bundled NanoTrack weights (no ../shared needed)."""

from __future__ import annotations

import numpy as np
import pytest

from htnn.nanotrack import NanoTrackParams, load_network
from htnn.nanotrack.grid import NanoGridBranch
from htnn.trackers import build_tracker, make_config
from htnn.trackers.names import NANOTRACK_VARIANTS


@pytest.fixture(scope="module")
def network():
    return load_network("opencv", threads=1)


def _moving_square(frames: int = 12, step: tuple[int, int] = (1, 3)) -> tuple[list[np.ndarray], np.ndarray]:
    rng = np.random.default_rng(3)
    background = rng.integers(60, 120, (200, 260, 3), dtype=np.uint8)
    patch = rng.integers(0, 255, (30, 30, 3), dtype=np.uint8)
    images, boxes = [], []
    for t in range(frames):
        img = background.copy()
        y, x = 70 + step[0] * t, 60 + step[1] * t
        img[y : y + 30, x : x + 30] = patch
        images.append(img)
        boxes.append([x + 1, y + 1, 30, 30])
    return images, np.asarray(boxes, float)


def test_the_grid_is_symmetric_about_the_search_centre() -> None:
    """S = 16 native cells with the centre at 8 (cells -8 .. +7): upsampled by u the centre lands on
    8 u + (u - 1) / 2 and the grid is cut to the symmetric part, N = 2 (7 u + (u - 1) / 2) + 1."""
    for up, n in ((1, 15), (3, 45), (5, 75), (7, 105)):
        assert NanoTrackParams(response_up=up).grid == n == 2 * (7 * up + (up - 1) // 2) + 1
    with pytest.raises(ValueError, match="odd"):
        NanoTrackParams(response_up=4)
    assert make_config("htnn_nano").cann.n == 75


def test_grid_cells_map_to_the_native_cells_and_image_positions(network) -> None:
    images, boxes = _moving_square(2)
    branch = NanoGridBranch(network)
    branch.init(images[0], boxes[0])
    frame = branch.respond(images[1])
    c = (branch.n - 1) / 2
    assert np.allclose(branch.native_cell((c, c)), (8, 8))
    assert np.allclose(branch.native_cell((c + 5, c - 10)), (9, 6))  # 5 grid cells per native cell
    native = frame.native
    for loc in ((c, c), (c + 5, c - 10), (3.0, 70.0)):
        expected = native.cell_to_image(branch.native_cell(loc)) - np.asarray(native.crop_centre)
        assert np.allclose(branch.cell_to_displacement(loc, frame), expected)
    # at a native cell the grid's maps take the native values (bicubic upsampling interpolates)
    k = int(c) + 5 * 2
    assert frame.S_A.max() == pytest.approx(1.0)
    assert frame.score[k, k] == pytest.approx(float(native.score[10, 10]), abs=1e-5)
    assert frame.R[k, k] == pytest.approx(0.72 * float(native.logit[10, 10]), abs=1e-4)


def test_r_is_signed_like_siamfcs_and_the_box_comes_from_the_regression(network) -> None:
    """R is negative on background and positive on the target; moving to the grid cell of NanoTrack's own
    choice gives NanoTrack's own box."""
    images, boxes = _moving_square(2)
    branch = NanoGridBranch(network)
    branch.init(images[0], boxes[0])
    frame = branch.respond(images[1])
    best = frame.native.best_cell()
    assert np.median(frame.R) < 0 < frame.R.max()
    twin = branch.fork()
    grid_loc = tuple((np.asarray(best) - 8) * 5 + (branch.n - 1) / 2)
    assert np.allclose(branch.apply(grid_loc, frame), twin.nano.apply(best, frame.native))


@pytest.mark.parametrize("name", sorted(NANOTRACK_VARIANTS) + ["nanotrack"])
def test_every_nanotrack_variant_follows_a_moving_square(name: str) -> None:
    images, boxes = _moving_square()
    tracker = build_tracker(name, record=name != "nanotrack")
    out, _ = tracker.track(images, boxes[0])
    centres = out[:, :2] + out[:, 2:] / 2
    truth = boxes[:, :2] + boxes[:, 2:] / 2
    assert np.abs(centres - truth).max() < 6.0, name


def test_lambda_one_decodes_nanotracks_own_choice_box_for_box() -> None:
    """Estimation-fusion with lambda = 1 decodes S_A alone, NanoTrack's decision map upsampled bilinearly:
    its argmax is NanoTrack's own cell, so the boxes are ``nanotrack``'s, whatever drives the CANN."""
    images, boxes = _moving_square(step=(2, 5))
    reference, _ = build_tracker("nanotrack").track(images, boxes[0])
    a, _ = build_tracker("htnn_nano_est_only", lam=1.0).track(images, boxes[0])
    b, _ = build_tracker("htnn_nano", lam=1.0, nu_A=0.5).track(images, boxes[0])
    assert np.array_equal(a, reference) and np.array_equal(b, reference)


def test_nanotrack_parameters_are_routed_and_checked() -> None:
    cfg = make_config("htnn_adaptive_nano", window_influence=0.3, tau_c=0.5, jump_ratio=2.0)
    assert cfg.ann.window_influence == 0.3 and cfg.cann.tau == 0.5 and cfg.adaptive.jump_ratio == 2.0
    with pytest.raises(KeyError, match="precision"):
        make_config("htnn_nano", precision="int8")  # SiamFC's, not NanoTrack's
    with pytest.raises(ValueError, match="window_influence"):
        make_config("htnn_nano", window_influence=2.0)
    with pytest.raises(KeyError, match="unknown nanotrack parameter"):
        build_tracker("nanotrack", lam=0.5)
