"""The HTNN tracker family: switches, parameters, fusion maths, bad input, and tracking real frames."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import cv2
import numpy as np
import pytest
import torch

from htnn.fusion import (
    FusionParams,
    estimation_fusion,
    motion_cue,
    normalise_ann_response,
    representation_fusion,
)
from htnn.siamfc import SiamNet
from htnn.siamfc.branch import SiamFCBranch, SiamFCParams
from htnn.trackers import VARIANTS, BoxError, build_tracker, make_config
from htnn.trackers.names import NANOTRACK_VARIANTS

from conftest import DATA, needs_data, needs_weights


def test_variant_switches_follow_the_ablation_table() -> None:
    expected = {
        "siamfc": ("none", "ann"),
        "cann_m": ("motion", "cann"),
        "cann_dh": ("ann", "cann"),
        "htnn_rep_only": ("fused", "cann"),
        "htnn_est_only": ("ann", "fused"),
        "htnn": ("fused", "fused"),
        "htnn_adaptive": ("fused", "fused"),
    }
    over_nanotrack = {"htnn_nano": "htnn", "cann_dh_nano": "cann_dh", "htnn_nano_rep_only": "htnn_rep_only"}
    over_nanotrack |= {"htnn_nano_est_only": "htnn_est_only", "htnn_adaptive_nano": "htnn_adaptive"}
    expected |= {nano: expected[siamfc] for nano, siamfc in over_nanotrack.items()}
    for name, (drive, decode) in expected.items():
        cfg = make_config(name)
        assert (cfg.drive, cfg.decode) == (drive, decode)
    assert set(VARIANTS) == set(expected)


def test_paper_defaults_and_aliases() -> None:
    cfg = make_config("htnn")
    assert (cfg.cann.n, cfg.cann.steps, cfg.cann.dt) == (85, 8, 1.0)
    assert (cfg.cann.tau, cfg.cann.A, cfg.cann.k, cfg.cann.a) == (0.71, 2.01, 0.08, 0.40)
    assert (cfg.fusion.nu_A, cfg.fusion.nu_M, cfg.fusion.nu_AM, cfg.fusion.lam) == (0.008, 0.47, 1.10, 0.92)
    cfg = make_config(
        "htnn",
        tau_c=0.5,
        L=4,
        **{"lambda": 0.8},
        A=2.5,
        k=0.07,
        a=0.3,
        nu_A=0.07,
        nu_M=0.4,
        nu_AM=1.0,
        response_up=16,
    )
    assert (cfg.cann.tau, cfg.cann.steps, cfg.fusion.lam, cfg.cann.A, cfg.cann.k, cfg.cann.a) == (
        0.5,
        4,
        0.8,
        2.5,
        0.07,
        0.3,
    )
    assert cfg.cann.n == 272 == cfg.ann.grid  # the CANN grid follows the classic 272-cell decoding
    with pytest.raises(KeyError, match="unknown tracker parameter 'tau_x'"):
        make_config("htnn", tau_x=1)
    with pytest.raises(ValueError, match="lambda"):
        make_config("htnn", lam=1.5)


def test_fusion_formulas() -> None:
    rng = np.random.default_rng(0)
    R = rng.normal(-2, 1, (85, 85))
    M = rng.uniform(0, 1, (85, 85))
    p = FusionParams()
    I_ext = representation_fusion(R, M, p)
    # Written out per cell from the paper's Eq. (representation_fusion) and its ReLU.
    i, j = 10, 20
    assert I_ext[i, j] == pytest.approx(max(0.0, 0.008 * R[i, j] + 0.47 * M[i, j] + 1.10 * R[i, j] * M[i, j]))
    assert (I_ext >= 0).all()
    # Background motion where R < 0 is removed: with nu_A = nu_M = 0 only R > 0 and M > 0 survive.
    only_product = representation_fusion(R, M, dataclasses.replace(p, nu_A=0, nu_M=0))
    assert ((only_product > 0) == ((R > 0) & (M > 0))).all()
    S_A = normalise_ann_response(R, np.ones((85, 85)) / 85**2)
    assert S_A.max() == pytest.approx(1.0) and S_A.min() >= 0
    S_H = estimation_fusion(S_A, M, 0.92)
    assert np.allclose(S_H, 0.92 * S_A + 0.08 * M)


def test_motion_cue_is_smoothed_frame_difference() -> None:
    prev = np.zeros((85, 85), np.float32)
    curr = prev.copy()
    curr[40:45, 40:45] = 255.0
    M = motion_cue(prev, curr, FusionParams(motion_sigma=5.5))
    assert M.argmax() // 85 == pytest.approx(42, abs=1) and M.argmax() % 85 == pytest.approx(42, abs=1)
    assert M.sum() == pytest.approx(25.0, rel=0.05)  # Gaussian smoothing keeps the mass (|diff|/255 = 25)
    assert M.max() < 1.0 and M.min() >= 0


def test_grid_cell_maps_to_image_displacement() -> None:
    branch = SiamFCBranch(SiamNet(), SiamFCParams(precision="fp32"))
    frame = type("F", (), {"x_sz": 255.0 * 2, "scale_id": 1})()
    # 5 cells right of centre: 5 * (8 / 5) crop pixels, at 2 image pixels per crop pixel -> 16 px.
    assert branch.cell_to_displacement((42, 47), frame) == pytest.approx([0.0, 16.0])
    assert branch.footprint(frame) == pytest.approx(85 * 1.6 * 2)


def _random_weights(tmp_path: Path) -> Path:
    torch.manual_seed(0)
    p = tmp_path / "random.pth"
    torch.save(SiamNet().state_dict(), p)
    return p


def _moving_square(
    frames: int = 6, size: tuple[int, int] = (120, 160)
) -> tuple[list[np.ndarray], np.ndarray]:
    rng = np.random.default_rng(1)
    background = rng.integers(0, 255, (*size, 3), dtype=np.uint8)
    patch = rng.integers(0, 255, (24, 24, 3), dtype=np.uint8)
    images, boxes = [], []
    for t in range(frames):
        img = background.copy()
        x, y = 40 + 3 * t, 50 + 2 * t
        img[y : y + 24, x : x + 24] = patch
        images.append(img)
        boxes.append([x + 1, y + 1, 24, 24])
    return images, np.asarray(boxes, float)


@pytest.mark.parametrize("name", sorted(set(VARIANTS) - NANOTRACK_VARIANTS))
def test_every_variant_runs_and_records_diagnostics(tmp_path: Path, name: str) -> None:
    images, boxes = _moving_square()
    tracker = build_tracker(name, weights=_random_weights(tmp_path), record=True, precision="fp32")
    out, times = tracker.track(images, boxes[0])
    assert out.shape == (len(images), 4) and np.isfinite(out).all() and len(times) == len(images)
    diags = tracker.diagnostics
    assert len(diags) == len(images) - 1
    d = diags[-1]
    assert d.S_A.shape == (85, 85) and d.S_A.max() == pytest.approx(1.0)
    cfg = tracker.config
    if cfg.uses_cann:
        assert d.U.shape == (85, 85) and d.S_C.max() == pytest.approx(1.0)
    if cfg.decode == "fused":
        lam = d.lam if cfg.adaptive is not None else cfg.fusion.lam
        assert np.allclose(d.S_H, lam * d.S_A + (1 - lam) * d.S_C, atol=1e-6)
    if cfg.uses_motion:
        # the square moved; with random weights a tracker may leave it, so ask it of the first frame
        assert d.M.shape == (85, 85) and diags[0].M.max() > 0


def test_bad_boxes_and_images_get_clear_errors(tmp_path: Path) -> None:
    images, boxes = _moving_square(2)
    tracker = build_tracker("htnn", weights=_random_weights(tmp_path), precision="fp32")
    with pytest.raises(BoxError, match="NaN"):
        tracker.init(images[0], [np.nan, 1, 2, 3])
    with pytest.raises(BoxError, match="positive"):
        tracker.init(images[0], [1, 1, 0, 3])
    with pytest.raises(BoxError, match="outside the 160x120 image"):
        tracker.init(images[0], [500, 10, 20, 20])
    with pytest.raises(BoxError, match="four numbers"):
        tracker.init(images[0], [1, 2, 3])
    gray = [im.mean(axis=2).astype(np.uint8) for im in images]  # grayscale frames are accepted
    out, _ = tracker.track(gray, boxes[0])
    assert np.isfinite(out).all()
    from htnn.weights import WeightsError

    with pytest.raises(WeightsError, match="not found"):
        build_tracker("htnn", weights=tmp_path / "missing.pth")


def test_trackers_of_one_process_share_a_loaded_network_without_changing_boxes(tmp_path: Path) -> None:
    """An evaluation builds a tracker per sequence: the network is loaded (and int8-calibrated) once per
    process, the boxes are those of a tracker on a freshly loaded network, and a changed file reloads."""
    from htnn.siamfc.checkpoints import load_siamfc
    from htnn.trackers.hybrid import HybridTracker

    images, boxes = _moving_square(6)
    weights = _random_weights(tmp_path)
    first = build_tracker("htnn", weights=weights, precision="fp32")
    second = build_tracker("siamfc", weights=weights, precision="fp32")
    assert first.branch.net is second.branch.net
    assert build_tracker("htnn", weights=weights, precision="int8").branch.net is not first.branch.net
    config = make_config("htnn", precision="fp32")
    fresh = HybridTracker(SiamFCBranch(load_siamfc(weights), config.ann), config, name="htnn")
    assert np.array_equal(first.track(images, boxes[0])[0], fresh.track(images, boxes[0])[0])
    torch.save({k: v + 1 for k, v in torch.load(weights).items()}, weights)  # a new file at the same path
    assert build_tracker("htnn", weights=weights, precision="fp32").branch.net is not first.branch.net


@pytest.mark.slow
@needs_weights
@needs_data
def test_htnn_with_lambda_one_and_no_drive_equals_siamfc(original_weights: Path) -> None:
    """Estimation-fusion with lambda = 1 decodes S_A alone, so boxes must equal ANN^SiamFC's exactly."""
    from htnn.datasets.registry import open_sequence

    seq = open_sequence(DATA / "OTB" / "Crossing")
    frames = [seq.frame(i) for i in range(25)]
    siam, _ = build_tracker("siamfc", weights=original_weights).track(frames, seq.boxes[0])
    est, _ = build_tracker("htnn_est_only", weights=original_weights, lam=1.0).track(frames, seq.boxes[0])
    assert np.array_equal(siam, est)


@pytest.mark.slow
@needs_weights
@needs_data
@pytest.mark.parametrize("name", ["siamfc", "htnn"])
def test_tracks_a_real_sequence(original_weights: Path, name: str) -> None:
    from htnn.datasets.registry import open_sequence
    from htnn.evaluation.metrics import evaluate_sequence

    seq = open_sequence(DATA / "OTB" / "Crossing")
    frames = [seq.frame(i) for i in range(60)]
    boxes, _ = build_tracker(name, weights=original_weights).track(frames, seq.boxes[0])
    m = evaluate_sequence(boxes, seq.boxes[:60])
    assert m.precision >= 0.95 and m.success_rate >= 0.9, m


@pytest.mark.slow
def test_camera_transport_moves_the_cann_state_with_a_pan(tmp_path: Path) -> None:
    """The state transport: a camera panning 6 px per frame over a static scene moves the target by the pan
    alone, 10 grid cells, beyond the bump's reach. Without the transport the CANN's bump stays where the
    target was (the one-step lag of a remote drive); moved by the estimated pan first, it sits on the
    target."""
    rng = np.random.default_rng(3)
    world = cv2.GaussianBlur(rng.uniform(0, 255, (200, 400, 3)).astype(np.float32), (0, 0), 1.5)
    images = [
        np.ascontiguousarray(world[40:160, 20 + 6 * t : 180 + 6 * t]).astype(np.uint8) for t in range(8)
    ]
    box = np.array([68.0, 48.0, 24.0, 24.0])
    for transport in (False, True):
        tracker = build_tracker(
            "htnn_adaptive",
            weights=_random_weights(tmp_path),
            record=True,
            precision="fp32",
            camera_transport=transport,
            velocity_transport=False,
        )
        out, _ = tracker.track(images, box)
        assert np.allclose(out[:, 2:], 24.0, atol=0.5)  # no scale change, so one cell size throughout
        b = tracker.branch
        cell = b.params.cell_pixels * b.x_sz / b.params.instance_sz
        for d in tracker.diagnostics:
            assert d.camera_shift == pytest.approx((0.0, -6.0), abs=0.3)
            cann_px = (np.asarray(d.pos_cann) - 42) * cell  # the CANN peak's offset from the last estimate
            if transport:
                assert cann_px == pytest.approx(d.camera_shift, abs=1.5 * cell)
            else:
                assert np.abs(cann_px).max() <= cell


def _crossing_patch(speed: int, frames: int) -> tuple[list[np.ndarray], np.ndarray]:
    """A textured 24 x 24 patch crossing a smooth static scene at ``speed`` px per frame; its first box."""
    rng = np.random.default_rng(4)
    scene = cv2.GaussianBlur(rng.uniform(100, 140, (140, 260, 3)).astype(np.float32), (0, 0), 2)
    patch = rng.uniform(0, 255, (24, 24, 3)).astype(np.float32)
    images = []
    for t in range(frames):
        im = scene.copy()
        im[58:82, 40 + speed * t : 64 + speed * t] = patch
        images.append(im.astype(np.uint8))
    return images, np.array([41.0, 59.0, 24.0, 24.0])


@pytest.mark.slow
def test_velocity_transport_lets_the_cann_keep_up_with_a_fast_target(tmp_path: Path) -> None:
    """The state transport, velocity part: a patch crossing a static scene at 7 px (11.6 cells) per frame,
    the CANN driven by the ANN response alone (nu_M = nu_AM = 0). Without the transport the bump never leaves
    the last estimate (the drive lies beyond its reach); moved by the EMA of the decoded velocity it settles
    on the target within a few frames (the EMA's time constant is 2 frames)."""
    images, box = _crossing_patch(speed=7, frames=10)
    for transport in (False, True):
        tracker = build_tracker(
            "htnn_adaptive",
            weights=_random_weights(tmp_path),
            record=True,
            precision="fp32",
            nu_M=0.0,
            nu_AM=0.0,
            velocity_transport=transport,
            camera_transport=False,
        )
        out, _ = tracker.track(images, box)
        assert np.abs(np.diff(out[:, 0])).mean() == pytest.approx(7.0, abs=1.0)  # the tracker follows it
        b = tracker.branch
        cell = b.params.cell_pixels * b.x_sz / b.params.instance_sz
        late = np.array([np.asarray(d.pos_cann) - 42 for d in tracker.diagnostics[4:]]) * cell
        if transport:
            assert late[:, 1] == pytest.approx(7.0, abs=1.5 * cell)
        else:
            assert np.abs(late[:, 1]).max() <= 2 * cell


@pytest.mark.slow
def test_adaptive_steps_shorten_the_cann_lag_in_the_tracker(tmp_path: Path) -> None:
    """The CANN's steps per frame inside the tracker: a patch crossing a static scene at 3 px (about 5 cells,
    within the bump's reach) per frame, the CANN driven by the ANN response alone and not transported, so the
    bump has the whole displacement to absorb. With the rule the frames run more steps than the paper's 8 once
    the lag is measured, and the CANN's peak lags the ANN's by less; a patch at rest keeps 8 steps on every
    frame and the boxes of the rule off exactly."""
    weights = _random_weights(tmp_path)
    for speed in (3, 0):
        images, box = _crossing_patch(speed, frames=14)
        runs = {}
        for on in (False, True):
            tracker = build_tracker(
                "htnn_adaptive",
                weights=weights,
                record=True,
                precision="fp32",
                nu_M=0.0,
                nu_AM=0.0,
                velocity_transport=False,
                camera_transport=False,
                adapt_steps=on,
            )
            out, _ = tracker.track(images, box)
            lag = [np.abs(np.subtract(d.pos_ann, d.pos_cann)).sum() for d in tracker.diagnostics[4:]]
            runs[on] = (out, float(np.mean(lag)), [d.steps for d in tracker.diagnostics])
        assert runs[False][2] == [None] * 13  # off: the paper's L, not recorded
        if speed:
            assert max(runs[True][2]) > 8 and min(runs[True][2]) == 8
            assert runs[True][1] < runs[False][1] - 0.5
        else:
            assert runs[True][2] == [8] * 13
            np.testing.assert_array_equal(runs[True][0], runs[False][0])


@pytest.mark.slow
@needs_weights
def test_confidence_lowers_the_ann_weight_on_frames_it_cannot_see_clearly(original_weights: Path) -> None:
    """The frame's confidence in the tracker (original SiamFC weights): a patch crossing a static scene at 2
    px per frame, three frames buried in pixel noise (sigma 60). Clean frames are as confident as their
    running mean (v / v_bar near 1), the noisy ones several times less; on the first of them lambda (floor
    lifted) drops below every clean frame's, and the patch is followed throughout (within 3 px). Off, no
    diagnostics. (lambda = 0: the adaptive weight's floor is the paper's lambda, lifted here.)"""
    images, box = _crossing_patch(speed=2, frames=16)
    rng = np.random.default_rng(0)
    for i in (9, 10, 11):
        images[i] = np.clip(images[i] + rng.normal(0, 60.0, images[i].shape), 0, 255).astype(np.uint8)
    tracker = build_tracker(
        "htnn_adaptive", weights=original_weights, record=True, precision="fp32", confidence=True, lam=0.0
    )
    out, _ = tracker.track(images, box)
    diag = tracker.diagnostics  # frames 1..15
    assert all(d.confidence is None for d in diag[:4])  # the weight's warm-up
    clean, noisy = diag[4:8], diag[8:11]
    assert all(0.8 < d.confidence < 1.25 for d in clean)
    assert all(d.confidence > 2.5 for d in noisy)
    assert noisy[0].lam < min(d.lam for d in clean) - 0.1
    truth = box[0] + 2.0 * np.arange(len(images))
    assert np.abs(out[:, 0] - truth).max() < 3.0
    off = build_tracker(
        "htnn_adaptive",
        weights=original_weights,
        record=True,
        precision="fp32",
        confidence=False,
        lam=0.0,
    )
    off.track(images, box)
    assert all(d.confidence is None for d in off.diagnostics)


@pytest.mark.slow
@needs_weights
@needs_data
def test_lambda_sets_the_adaptive_weights_floor(original_weights: Path) -> None:
    """``lambda`` is the floor of htnn_adaptive's per-frame weight: lowered, the weight goes below the
    paper's 0.92 on some frames and the boxes change; it never goes below the floor."""
    from htnn.datasets.registry import open_sequence

    seq = open_sequence(DATA / "OTB" / "MotorRolling")
    frames = [seq.frame(i) for i in range(30)]
    runs = {}
    for lam in (0.92, 0.3):
        tracker = build_tracker("htnn_adaptive", weights=original_weights, record=True, lam=lam)
        boxes, _ = tracker.track(frames, seq.boxes[0])
        weights = [d.lam for d in tracker.diagnostics if d.lam is not None]
        runs[lam] = boxes, weights
        assert min(weights) >= lam
    assert min(runs[0.3][1]) < 0.92
    assert not np.array_equal(runs[0.92][0], runs[0.3][0])


@pytest.mark.parametrize(
    ("params", "message"),
    [
        ({"lam": "abc"}, "lambda must be a number"),
        ({"lambda": 1.5}, "lambda must be <= 1"),
        ({"steps": 2.5}, "steps .L. must be an integer"),
        ({"steps": "abc"}, "steps .L. must be an integer"),
        ({"steps": 100_000_000}, "steps .L. must be <= 10000"),
        ({"window_influence": float("nan")}, "window_influence must be finite"),
        ({"scale_lr": float("inf")}, "scale_lr must be finite"),
        ({"total_stride": 0}, "total_stride must be >= 1"),
        ({"context": -5}, "context must be >= 0"),
        ({"response_up": True}, "response_up must be an integer"),
        ({"exemplar_sz": 0}, "exemplar_sz must be >= 15"),
        ({"scale_num": 4}, "scale_num must be odd"),
        ({"tau_c": 0.0}, "tau must be > 0"),
        ({"nu_M": -1.0}, "nu_M must be >= 0"),
        ({"motion_filter": "median"}, "motion_filter must be one of"),
        ({"seed": -1}, "seed must be >= 0"),
        ({"precision": 16}, "precision must be a name"),
    ],
)
def test_bad_parameter_values_are_refused_naming_the_parameter(params: dict, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        make_config("htnn", **params)


@pytest.mark.parametrize(
    ("params", "message"),
    [
        ({"jump_ratio": 0.0}, "jump_ratio must be > 0"),
        ({"redetect": 1}, "redetect must be true or false"),
        ({"arbitration_horizon": 0}, "arbitration_horizon must be >= 1"),
        ({"warmup_lam": 2.0}, "warmup_lam must be <= 1"),
        ({"memory": float("nan")}, "memory must be finite"),
    ],
)
def test_bad_adaptive_values_are_refused_naming_the_parameter(params: dict, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        make_config("htnn_adaptive", **params)
