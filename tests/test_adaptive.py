"""Adaptive fusion (htnn_adaptive): each rule against an independent expectation on constructed cases."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest
import torch
from scipy import ndimage

from htnn.adaptive import (
    AdaptiveLambda,
    AdaptiveParams,
    AdaptiveSteps,
    accept_remote_peak,
    ann_fluctuation,
    estimate_weight_from_map_weight,
    global_affine,
    global_shift,
    map_weight_from_estimate_weight,
    match_illumination,
    motion_reliability,
    optimal_estimate_weight,
    peak_to_sidelobe_ratio,
    peak_width_sq,
    scale_at,
)
from htnn.cann import CANN, CANNParams
from htnn.fusion import FusionParams, motion_crop, motion_cue
from htnn.trackers import make_config


def _ct_model(v: float, sigma: float, eta: float, tau: float, steps: int, rng: np.random.Generator):
    """The paper's continuous-time model, discretised finely: x* = v t, x_A = x* + AR(1) noise, and the
    CANN centre as the first-order filter tau dx_C/dt + x_C = x_A. Returns x*, x_A, x_C (steps x 2)."""
    dt = 0.05
    phi = np.exp(-eta * dt)
    x_star = np.outer(np.arange(steps) * dt, [v, 0.3 * v])
    eps = np.zeros((steps, 2))
    for t in range(1, steps):
        eps[t] = phi * eps[t - 1] + np.sqrt(1 - phi**2) * sigma * rng.standard_normal(2)
    x_a = x_star + eps
    x_c = np.zeros_like(x_a)
    x_c[0] = x_a[0] - tau * np.array([v, 0.3 * v])  # start in the stationary lag
    for t in range(1, steps):
        x_c[t] = x_c[t - 1] + dt / tau * (x_a[t - 1] - x_c[t - 1])
    return x_star, x_a, x_c


def test_optimal_weight_matches_brute_force_mse_minimum() -> None:
    """lam* = 1 - (s_A - s_AC) / E|D|^2 is the argmin of the sample MSE of lam x_A + (1 - lam) x_C, found
    here by a grid search over lam against the ground truth."""
    rng = np.random.default_rng(0)
    for v, sigma in ((0.5, 1.0), (2.0, 1.0), (0.1, 2.0)):
        x_star, x_a, x_c = _ct_model(v, sigma, eta=1.0, tau=1.5, steps=40000, rng=rng)
        grid = np.linspace(0, 1, 2001)
        mse = [np.mean(np.sum((g * x_a + (1 - g) * x_c - x_star) ** 2, 1)) for g in grid]
        brute = grid[int(np.argmin(mse))]
        e_a, e_c = x_a - x_star, x_c - x_star
        # q = s_A - s_AC with the ANN unbiased (Bias_A = 0): E[e_A . (e_A - e_C)]
        q = np.mean(np.sum(e_a * (e_a - e_c), 1))
        d2 = np.mean(np.sum((x_a - x_c) ** 2, 1))
        assert optimal_estimate_weight(d2, q) == pytest.approx(brute, abs=2e-3)


def test_optimal_weight_reproduces_the_papers_continuous_time_formula() -> None:
    """In the continuous-time model lam* = |E D|^2 / E|D|^2 must equal Eq. ct_lambda_star."""
    from htnn.theory.continuous import lambda_ct

    rng = np.random.default_rng(1)
    v, sigma, eta, tau = 0.8, 1.0, 0.7, 1.5
    _, x_a, x_c = _ct_model(v, sigma, eta, tau, steps=200000, rng=rng)
    D = x_a - x_c
    ratio = float(np.sum(D.mean(0) ** 2) / np.mean(np.sum(D**2, 1)))
    speed = v * np.hypot(1.0, 0.3)
    assert ratio == pytest.approx(lambda_ct(tau, speed, sigma, eta), abs=0.03)


def test_map_weight_conversion_matches_the_argmax_of_blended_gaussians() -> None:
    """The argmax of lam_map S_A + (1 - lam_map) S_C for two nearby Gaussian peaks (fine 1D grid) lies at
    lam_est x_A + (1 - lam_est) x_C with lam_est from the precision weighting."""
    x = np.linspace(-30, 30, 600001)
    for w_a, w_c, sep, lam_map in ((3.0, 7.6, 1.0, 0.92), (6.0, 7.6, 1.5, 0.5), (2.0, 5.0, 0.5, 0.3)):
        s_a = np.exp(-((x - sep) ** 2) / (2 * w_a**2))
        s_c = np.exp(-(x**2) / (2 * w_c**2))
        peak = x[np.argmax(lam_map * s_a + (1 - lam_map) * s_c)]
        lam_est = estimate_weight_from_map_weight(lam_map, w_a**2, w_c**2)
        assert peak == pytest.approx(lam_est * sep, abs=0.02 * sep)
        assert map_weight_from_estimate_weight(lam_est, w_a**2, w_c**2) == pytest.approx(lam_map)


def test_peak_width_of_a_gaussian() -> None:
    y, x = np.mgrid[:85, :85]
    for w in (2.0, 5.0, 9.0):
        S = np.exp(-((y - 40) ** 2 + (x - 50) ** 2) / (2 * w * w))
        assert peak_width_sq(S) == pytest.approx(w * w, rel=1e-6)


def _feed(est: AdaptiveLambda, d_ann, d_cann, track, S_A, S_C) -> list[float]:
    lams = []
    for da, dc, pos in zip(d_ann, d_cann, track, strict=True):
        est.observe(da, dc, pos, cell_px=1.0)
        lams.append(est.weight(S_A, S_C))
    return lams


def _gauss(w: float) -> np.ndarray:
    y, x = np.mgrid[:85, :85]
    return np.exp(-((y - 42) ** 2 + (x - 42) ** 2) / (2 * w * w))


def test_adaptive_lambda_behaviour_on_constructed_motion() -> None:
    """Smooth fast motion (the CANN lags by alpha d_A every frame, the ANN is exact) -> lam_est 1; a static
    target with a jittering ANN -> lam_est near 0 and lambda at its floor; the warm-up prior (the ANN
    alone by default) before the statistics exist."""
    p = AdaptiveParams(lam_min=0.0)
    S_A, S_C = _gauss(4.0), _gauss(7.6)
    rng = np.random.default_rng(0)
    n = 40
    # fast smooth motion: 4 cells/frame, the CANN covers half of it
    v = np.array([4.0, 0.0])
    track = [v * t for t in range(n)]
    est = AdaptiveLambda(p, lam_paper=0.92)
    lams = _feed(est, [v] * n, [0.5 * v] * n, track, S_A, S_C)
    assert lams[0] == 1.0
    assert est.last["lam_est"] == pytest.approx(1.0) and est.last["alpha"] == pytest.approx(0.5)
    assert lams[-1] == pytest.approx(1.0)
    # static target, white ANN jitter of 2 cells; the CANN follows half of each jump
    jitter = rng.normal(0, 2.0, (n, 2))
    est = AdaptiveLambda(p, lam_paper=0.92)
    d_ann = [jitter[t] - (jitter[t - 1] if t else 0) for t in range(n)]
    lams = _feed(est, d_ann, [0.5 * d for d in d_ann], list(jitter), S_A, S_C)
    assert est.last["lam_est"] < 0.35
    assert lams[-1] < 0.2
    # the default floor is the paper's lambda
    est = AdaptiveLambda(AdaptiveParams(), lam_paper=0.92)
    assert min(_feed(est, d_ann, [0.5 * d for d in d_ann], list(jitter), S_A, S_C)) == pytest.approx(0.92)


def test_warmup_weight_is_the_prior_until_the_statistics_exist() -> None:
    """``warmup_lam`` replaces the paper's lambda on the first ``warmup`` frames only; from then on rule 1
    decides (here a jittering ANN around a static target pulls lambda to its floor)."""
    S_A, S_C = _gauss(4.0), _gauss(7.6)
    jitter = np.random.default_rng(1).normal(0, 2.0, (12, 2))
    d_ann = [jitter[t] - (jitter[t - 1] if t else 0) for t in range(12)]
    for prior, expected in ((None, 0.92), (1.0, 1.0)):
        est = AdaptiveLambda(AdaptiveParams(warmup=5, warmup_lam=prior), lam_paper=0.92)
        lams = _feed(est, d_ann, [0.5 * d for d in d_ann], list(jitter), S_A, S_C)
        assert lams[:4] == [expected] * 4
        assert lams[-1] == pytest.approx(0.92)
    with pytest.raises(ValueError, match="warmup_lam"):
        AdaptiveParams(warmup_lam=1.5)
    with pytest.raises(ValueError, match="velocity_memory"):
        AdaptiveParams(velocity_memory=0.5)


def test_remote_peak_rule() -> None:
    """Rule 4: a remote peak that clearly out-scores the fused location is taken; a nearby one (inside
    the CANN's reach) or a comparable one is left to the fusion."""
    R = np.zeros((85, 85))
    R[42, 42] = 1.0  # fused location's score
    R[10, 70] = 3.0  # remote, 3x
    R[45, 44] = 3.0  # near
    reach = 60.0
    assert accept_remote_peak(R, (10, 70), (42, 42), reach, 2.0)
    assert not accept_remote_peak(R, (45, 44), (42, 42), reach, 2.0)
    R[10, 70] = 1.5
    assert not accept_remote_peak(R, (10, 70), (42, 42), reach, 2.0)
    for border in (
        (0, 70),
        (84, 30),
        (20, 0),
        (20, 84),
    ):  # a maximum on the border, 3x: taken unless interior
        R[border] = 3.0
        assert accept_remote_peak(R, border, (42, 42), reach, 2.0)
        assert not accept_remote_peak(R, border, (42, 42), reach, 2.0, interior=True)
    assert accept_remote_peak(R, (1, 83), (42, 42), reach, 2.0, interior=True) is False  # R there is 0
    R[1, 83] = 3.0
    assert accept_remote_peak(R, (1, 83), (42, 42), reach, 2.0, interior=True)  # one cell in: a peak


def _textured(shape, seed):
    rng = np.random.default_rng(seed)
    t = ndimage.gaussian_filter(rng.uniform(0, 1, shape), 2.0)
    return 255 * (t - t.min()) / (t.max() - t.min())  # full-contrast texture


def test_global_shift_recovers_a_camera_pan() -> None:
    world = _textured((400, 520), 0)
    prev = world[50:290, 60:380]
    for dy, dx in ((3, -5), (-7, 2), (0, 0)):
        cur = world[50 - dy : 290 - dy, 60 - dx : 380 - dx]  # cur(p) = prev(p - (dy, dx))
        shift, response = global_shift(prev.astype(np.uint8), cur.astype(np.uint8))
        assert shift == pytest.approx([dy, dx], abs=0.15) and response > 0.5
    with pytest.raises(ValueError, match="differ in size"):
        global_shift(prev.astype(np.uint8), world.astype(np.uint8))


def test_aligned_motion_cue_ignores_the_panning_background() -> None:
    """Panning camera + independently moving target: with the shift removed M peaks on the target and
    the background stays dark; without it M lights up the whole crop."""
    world = _textured((420, 540), 1)
    target = np.full((24, 24), 255.0)
    dy, dx = 4, -6
    frames = []
    for t, (ty, tx) in enumerate(((150, 160), (150, 170))):
        f = world[60 - t * dy : 300 - t * dy, 80 - t * dx : 400 - t * dx].copy()
        f[ty : ty + 24, tx : tx + 24] = target
        frames.append(f.astype(np.uint8))
    shift, _ = global_shift(frames[0], frames[1], exclude=(162.0, 170.0, 48.0, 60.0))
    assert shift == pytest.approx([dy, dx], abs=0.3)
    centre, side, n, fp = (162.0, 175.0), 120.0, 85, FusionParams()
    cur = motion_crop(frames[1], centre, side, n)
    plain = motion_cue(motion_crop(frames[0], centre, side, n), cur, fp, n)
    aligned = motion_cue(
        motion_crop(frames[0], (centre[0] - shift[0], centre[1] - shift[1]), side, n), cur, fp, n
    )
    border = np.ones((n, n), bool)
    border[20:65, 20:65] = False  # the target and its smoothing halo sit inside
    assert aligned[border].mean() < 0.2 * plain[border].mean()
    assert aligned.max() > 5 * aligned[border].mean()


def test_registry_builds_the_adaptive_variant_only_on_request() -> None:
    assert make_config("htnn").adaptive is None
    cfg = make_config("htnn_adaptive", jump_ratio=3.0, lam_min=0.9)
    assert cfg.adaptive == AdaptiveParams(jump_ratio=3.0, lam_min=0.9)
    with pytest.raises(KeyError, match="jump_ratio"):
        make_config("htnn", jump_ratio=3.0)
    with pytest.raises(ValueError, match="lam_min"):
        AdaptiveParams(lam_min=0.95, lam_max=0.9)


def test_scale_at_the_fused_location() -> None:
    """Rule 5: a distractor's strong peak on the small scale no longer sizes the box once fusion put the
    target elsewhere; at the ANN's own peak the conditional argmax is SiamFC's joint argmax."""
    yy, xx = np.mgrid[:85, :85]
    bump = lambda cy, cx, h: h * np.exp(-((yy - cy) ** 2 + (xx - cx) ** 2) / 18.0)  # noqa: E731
    R = np.stack([bump(10, 10, 5.0) + bump(40, 40, 2.0), bump(40, 40, 2.5), bump(40, 40, 3.0)])
    assert int(np.argmax(R.reshape(3, -1).max(axis=1))) == 0  # SiamFC follows the distractor's scale
    assert scale_at(R, (40, 40)) == 2
    rng = np.random.default_rng(0)
    for _ in range(50):
        maps = rng.random((3, 17, 17))
        s, i = divmod(int(np.argmax(maps)), 17 * 17)
        assert scale_at(maps, divmod(i, 17)) == s


def test_two_lag_fluctuation_separates_ann_noise_from_target_acceleration() -> None:
    """x_A = x + e with white e (s_A = E|e|^2 = 2 * 1.5^2) and a nearly-constant-velocity target (velocity
    random walk, sigma_w = 2 cells/frame^2 per axis): the lag-1 estimate m1 / 6 counts the target's
    acceleration (sigma_w^2 = 8 in 2-D, so m1 / 6 = s_A + 8 / 6); the two-lag estimate recovers s_A."""
    rng = np.random.default_rng(3)
    n = 200_000
    v = np.cumsum(rng.normal(0, 2.0, (n, 2)), axis=0)
    x = np.cumsum(v, axis=0)
    x_ann = x + rng.normal(0, 1.5, (n, 2))
    m1 = np.mean(np.sum((x_ann[2:] - 2 * x_ann[1:-1] + x_ann[:-2]) ** 2, axis=1))
    m2 = np.mean(np.sum((x_ann[4:] - 2 * x_ann[2:-2] + x_ann[:-4]) ** 2, axis=1))
    s_true = 2 * 1.5**2
    assert ann_fluctuation(m1, m2, "one_lag") == pytest.approx(s_true + 8 / 6, rel=0.03)
    assert ann_fluctuation(m1, m2, "two_lag") == pytest.approx(s_true, rel=0.05)
    assert ann_fluctuation(m1, None, "two_lag") == pytest.approx(m1 / 6)  # before lag 2 exists
    assert ann_fluctuation(1.0, 100.0, "two_lag") == 0.0  # acceleration only: clipped, not negative
    with pytest.raises(ValueError, match="fluctuation"):
        AdaptiveParams(fluctuation="three_lag")


def test_illumination_matched_motion_cue_ignores_a_lighting_change() -> None:
    """Rule 6: a global gain/offset change (exposure) lights up the paper's M over the whole textured crop;
    matched, M stays dark there and peaks on the moving target; with constant lighting nothing changes."""
    world = 30 + 0.6 * _textured((240, 320), 2)  # 30..183: no clipping after the change
    target = np.full((20, 20), 10.0)
    frames = []
    for tx, gain, offset in ((140, 1.0, 0.0), (148, 1.3, 10.0)):
        f = world.copy()
        f[110:130, tx : tx + 20] = target
        frames.append(np.clip(f * gain + offset, 0, 255).astype(np.uint8))
    centre, side, n, fp = (120.0, 155.0), 150.0, 85, FusionParams()
    prev, cur = (motion_crop(f, centre, side, n) for f in frames)
    k = n / side  # cells per pixel: the target box (20 x 28 px with its motion) in crop cells
    box = (int(42 - 10 * k), int(43 + 10 * k), int(42 - 20 * k), int(43 + 20 * k))
    plain = motion_cue(prev, cur, fp, n)
    matched = motion_cue(match_illumination(prev, cur, exclude=box), cur, fp, n)
    border = np.ones((n, n), bool)
    border[25:60, 20:65] = False
    assert matched[border].mean() < 0.25 * plain[border].mean()
    assert matched.max() > 5 * matched[border].mean()
    same = match_illumination(prev, prev, exclude=box)  # constant lighting: the crop comes back
    assert np.abs(same - prev).max() < 1e-3
    # pixels outside the image (valid False) keep their value; a flat background is left as it is
    valid = np.ones((n, n), bool)
    valid[:, :10] = False
    out = match_illumination(prev, cur, valid=valid, exclude=box)
    assert np.array_equal(out[:, :10], prev[:, :10].astype(np.float32))
    flat = np.full((n, n), 50, np.uint8)
    assert np.allclose(match_illumination(flat, flat + 20), 70.0)


def test_affine_alignment_cancels_a_zooming_camera() -> None:
    """Rule 3, affine model: the camera zooms in by 5 % and pans between two frames while the target
    moves. The translation leaves the zoom's background motion in M; the ECC affine map recovers the zoom
    (scale 1 / 1.05 from the current frame back to the previous one) and M's background goes dark."""
    world = _textured((400, 520), 4)
    size, z, pan = (240, 320), 1.05, (3.0, -4.0)
    frames = []
    for t, (ty, tx) in enumerate(((110, 150), (110, 160))):
        zoom = z if t else 1.0
        cy, cx = 200 + (pan[0] if t else 0.0), 260 + (pan[1] if t else 0.0)
        # frame pixel (x, y) shows world point centre + (p - frame centre) / zoom
        A = np.array([[1 / zoom, 0, cx - 159.5 / zoom], [0, 1 / zoom, cy - 119.5 / zoom]])
        f = cv2.warpAffine(
            world.astype(np.float32), A, size[::-1], flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP
        )
        f[ty : ty + 20, tx : tx + 20] = 255.0
        frames.append(np.clip(f, 0, 255).astype(np.uint8))
    exclude = (120.0, 165.0, 60.0, 70.0)
    warp, refined = global_affine(frames[0], frames[1], exclude=exclude)
    assert refined
    assert np.sqrt(abs(np.linalg.det(warp[:, :2]))) == pytest.approx(1 / z, abs=0.005)
    centre, side, n, fp = (120.0, 165.0), 200.0, 85, FusionParams()
    cur = motion_crop(frames[1], centre, side, n)
    shift, _ = global_shift(frames[0], frames[1], exclude=exclude)
    translated = motion_cue(
        motion_crop(frames[0], (centre[0] - shift[0], centre[1] - shift[1]), side, n), cur, fp, n
    )
    affine = motion_cue(motion_crop(frames[0], centre, side, n, warp), cur, fp, n)
    border = np.ones((n, n), bool)
    border[25:60, 25:60] = False
    assert affine[border].mean() < 0.3 * translated[border].mean()
    assert affine.max() > 5 * affine[border].mean()
    # without camera motion the affine map is the identity
    still, refined = global_affine(frames[0], frames[0], exclude=exclude)
    assert refined and np.allclose(still, [[1, 0, 0], [0, 1, 0]], atol=1e-3)
    with pytest.raises(ValueError, match="align_model"):
        AdaptiveParams(align_model="homography")


def test_motion_reliability_is_the_share_above_chance_on_the_trace() -> None:
    """Rule 11 unsmoothed (rho_T = 1, rho_B = |Omega| / |map|): w = (rho - rho_B) / (1 - rho_B), rho the
    motion mass on the trace box; smoothed, the references are the filtered trace and valid cells."""
    M = np.zeros((20, 30))
    M[8:12, 10:15] = 0.7  # all the motion inside the trace box rows 7..12, cols 9..15
    assert motion_reliability(M, (9.5, 12.0), (2.5, 3.0)) == pytest.approx((1.0, 1.0))
    w, rho = motion_reliability(np.full((20, 30), 0.3), (9.5, 12.0), (2.5, 3.0))
    assert w == pytest.approx(0.0, abs=1e-12) and rho == pytest.approx(6 * 7 / 600)  # chance level
    # a background pedestal b under a target of mass T: rho = (|Omega| b + T) / (N b + T)
    b, T = 0.05, 20 * 0.7
    w, rho = motion_reliability(M + b, (9.5, 12.0), (2.5, 3.0))
    rho_expected = (42 * b + T) / (600 * b + T)
    assert rho == pytest.approx(rho_expected)
    assert w == pytest.approx((rho_expected - 42 / 600) / (1 - 42 / 600))
    # the box is clipped to the map: at the corner only 3 x 3 cells remain
    corner = np.zeros((20, 30))
    corner[0, 0] = 1.0
    corner[19, 29] = 1.0
    w, rho = motion_reliability(corner, (0.0, 0.0), (2.0, 2.0))
    assert rho == 0.5 and w == pytest.approx((0.5 - 9 / 600) / (1 - 9 / 600))
    assert motion_reliability(np.zeros((5, 5)), (2.0, 2.0), (1.0, 1.0)) == (1.0, 1.0)  # no motion at all
    assert motion_reliability(np.ones((5, 5)), (2.0, 2.0), (9.0, 9.0))[0] == 1.0  # the trace is the map
    assert motion_reliability(M, (40.0, 60.0), (2.0, 2.0)) == (0.0, 0.0)  # the trace lies off the map
    # cells outside the image (M = 0 by construction) count in neither share: the left half here
    valid = np.zeros((20, 30), bool)
    valid[:, 15:] = True
    half_map = np.where(valid, 0.3, 0.0)
    w, rho = motion_reliability(half_map, (9.5, 16.0), (2.5, 1.0), valid)
    assert w == pytest.approx(0.0, abs=1e-12) and rho == pytest.approx(6 * 3 / 300)
    with pytest.raises(ValueError, match="valid mask"):
        motion_reliability(M, (9.5, 12.0), (2.5, 3.0), valid[:, :10])
    # through a smoothing filter the references are the filtered trace and the filtered valid cells
    blur = lambda m: cv2.GaussianBlur(m, (0, 0), 2.0, borderType=cv2.BORDER_CONSTANT)  # noqa: E731
    box = np.zeros((20, 30), np.float32)
    box[7:13, 9:16] = 1.0  # the trace of centre (9.5, 12), half (2.5, 3)
    clean = 0.4 * blur(box)  # the target's motion alone, smoothed: spreads beyond the box
    assert motion_reliability(clean, (9.5, 12.0), (2.5, 3.0))[0] < 0.9  # unsmoothed references: too low
    assert motion_reliability(clean, (9.5, 12.0), (2.5, 3.0), smooth=blur)[0] == pytest.approx(1.0)
    flat = blur(np.full((20, 30), 0.2, np.float32))
    assert motion_reliability(flat, (9.5, 12.0), (2.5, 3.0), smooth=blur)[0] == pytest.approx(0.0, abs=1e-6)


def _steps_rule(
    e: np.ndarray | None = None,
    lag: np.ndarray | None = None,
    steps: int = 8,
    frames: int = 3,
    steps_max: int = 32,
    lag_target: str = "tolerance",
) -> AdaptiveSteps:
    """Rule 12 on the paper's grid (reach sqrt(2) a), fed ``frames`` times the lag ``lag`` left from ``e``."""
    a_cells = CANNParams().a * 85 / (2 * np.pi)  # the bump width a in cells of the 85-cell grid
    params = AdaptiveParams(adapt_steps=True, steps_max=steps_max, lag_target=lag_target)
    rule = AdaptiveSteps(params, 8, 2 * a_cells**2)
    for _ in range(frames if e is not None else 0):
        rule.observe(e, lag, steps)
    return rule


def test_adaptive_steps_follow_the_one_step_lag() -> None:
    """Rule 12's arithmetic: with alpha(L) = e^(-beta L), a lag fraction 1/2 after 8 steps leaves a 4-cell
    displacement a lag below half a cell after 8 ln(1/8) / ln(1/2) = 24 steps; the same beta measured at
    L = 16 (lag fraction 1/4) gives the same 24. Outside the model (no statistics, a displacement within
    the tolerance or beyond the bump's reach sqrt(2) a = 7.65 cells, no lag measured) the paper's L."""
    e = np.array([4.0, 0.0])
    assert _steps_rule().steps(e) == 8  # no statistics yet
    rule = _steps_rule(e, 0.5 * e)
    assert rule.lag_fraction() == pytest.approx(0.5)
    assert rule.steps(e) == 24
    assert rule.steps(np.array([0.0, 1.0])) == 8  # lag 0.5 after 8 steps already at the tolerance
    assert rule.steps(np.array([0.3, 0.3])) == 8  # within the tolerance
    assert rule.steps(np.array([6.0, 5.0])) == 8  # beyond the bump's reach (7.81 cells)
    assert rule.steps(np.array([7.0, 0.0])) == math.ceil(8 * math.log(0.5 / 7) / math.log(0.5))  # 31
    far = np.array([7.0, 0.0])
    assert _steps_rule(far, 0.5 * far, steps_max=20).steps(far) == 20
    assert _steps_rule(e, 0.25 * e, steps=16).steps(e) == 24
    assert _steps_rule(e, np.zeros(2)).steps(e) == 8  # the bump reached the drive: no lag to remove
    assert _steps_rule(e, e).steps(e) == 32  # no convergence at all: as many steps as allowed
    outside = np.array([9.0, 0.0])
    assert _steps_rule(outside, outside, frames=5).lag_fraction() is None  # beyond the reach: not counted
    with pytest.raises(ValueError, match="steps_max"):
        AdaptiveParams(steps_max=0)


def test_mse_lag_target_minimises_the_cann_estimates_squared_error() -> None:
    """Rule 12 with ``lag_target="mse"``: against a brute-force search over the integer L of the model's
    squared error alpha_L^2 (|e|^2 - s) + (1 - alpha_L)^2 s (alpha_L = alpha_bar^(L / L_bar)), the rule's
    L is the minimiser or one step past it wherever the tolerance does not bind; where it binds (small s)
    the tolerance's L; where the noise covers the displacement (s >= |e|^2) the paper's L; no noise
    known, the tolerance's L."""
    e = np.array([4.0, 3.0])  # 5 cells, inside the reach
    base = _steps_rule(e, 0.6 * e).steps(e)
    rule = _steps_rule(e, 0.6 * e, lag_target="mse")
    assert rule.steps(e) == base and rule.steps(e, None) == base

    def error(L: int, s: float) -> float:
        alpha = 0.6 ** (L / 8)
        return alpha**2 * (25.0 - s) + (1 - alpha) ** 2 * s

    checked = 0
    for s in (1.0, 2.0, 4.0, 8.0, 15.0):
        L = rule.steps(e, s)
        best = min(range(8, 33), key=lambda k: error(k, s))
        if s / 25.0 > 0.5 / 5.0:  # the noise's target lies above the tolerance's
            assert best <= L <= best + 1, (s, L, best)
            assert L < base
            checked += 1
        else:
            assert L == base
    assert checked >= 3
    assert rule.steps(e, 0.3) == base  # small noise: the tolerance binds
    assert rule.steps(e, 25.0) == 8 and rule.steps(e, 40.0) == 8  # the noise covers the displacement
    with pytest.raises(ValueError, match="lag_target"):
        AdaptiveParams(lag_target="mean")


def test_frame_fluctuation_is_rule_13s_before_the_frame() -> None:
    """The frame fluctuation rule 12's MSE target reads is s_A v_t / v_bar from the frames before: None in
    the warm-up; taking rule 13's ratio before the frame (``observe_confidence``) leaves lambda exactly
    as computing it in ``weight``."""
    rng = np.random.default_rng(5)
    jitter = rng.normal(0, 1.0, (12, 2))
    d_ann = [jitter[t] - (jitter[t - 1] if t else 0) for t in range(12)]
    maps = [_gauss(4.0) + rng.uniform(0.01, 0.2) * rng.standard_normal((85, 85)) for _ in range(12)]
    S_C = _gauss(7.6)
    inline, early = AdaptiveLambda(AdaptiveParams(), 0.92), AdaptiveLambda(AdaptiveParams(), 0.92)
    for t in range(12):
        v = early.observe_confidence(maps[t], peak_width_sq(maps[t]))
        s = early.frame_fluctuation(v)
        if t < 5:
            assert s is None
        else:
            assert s == pytest.approx(early.last["s_A"] * v)  # the running s_A after the frame before
        for est in (inline, early):
            est.observe(d_ann[t], 0.5 * d_ann[t], jitter[t], cell_px=1.0)
        assert early.weight(maps[t], S_C, v_ratio=v) == inline.weight(maps[t], S_C)
        assert early.last == inline.last


def test_adaptive_steps_remove_the_lag_of_the_real_cann() -> None:
    """Rule 12 against the CANN's own dynamics: a bump at the grid centre, a Gaussian drive (sd 3 cells)
    e cells away, the rule fed with the CANN's integer-peak lag after the paper's 8 steps. With the
    steps it asks for, the CANN's peak lags by at most half its 8-step lag (or 1 cell), never more than
    with 8 steps; where 8 steps already reach the drive's cell it keeps 8."""
    cann = CANN(CANNParams(), dtype=torch.float32)
    y, x = np.mgrid[0:85, 0:85]

    def lag_after(drive: np.ndarray, shift: int, steps: int) -> float:  # cells from the drive's peak
        U = cann.run(cann.bump(1).numpy(), drive, steps)[0]
        return float(np.abs(np.array([42, 42 + shift]) - np.unravel_index(np.argmax(U), U.shape)).sum())

    reduced = 0
    for amplitude in (0.5, 1.0, 2.0):
        for shift in (3, 4, 5, 6, 7):
            drive = amplitude * np.exp(-((y - 42) ** 2 + (x - 42 - shift) ** 2) / 18.0)
            drive = drive[None].astype(np.float32)
            e = np.array([0.0, shift])
            lag8 = lag_after(drive, shift, 8)
            steps = _steps_rule(e, np.array([0.0, lag8])).steps(e)
            lag = lag_after(drive, shift, steps)
            assert steps >= 8
            assert lag <= lag8 and lag <= max(1.0, lag8 / 2), (amplitude, shift, steps, lag8, lag)
            if lag8 == 0:
                assert steps == 8
            reduced += lag < lag8
    assert reduced >= 8


def _noisy_response(rng: np.random.Generator, sigma: float) -> tuple[np.ndarray, np.ndarray]:
    """A 17 x 17 SiamFC-like response (Gaussian peak of height 1, width 1.5 cells, at a random sub-cell
    position) in white noise, bicubically upsampled to the 85-cell grid; and the peak's grid position."""
    t = rng.uniform(7.0, 9.0, 2)
    y, x = np.mgrid[:17, :17]
    R = np.exp(-((y - t[0]) ** 2 + (x - t[1]) ** 2) / (2 * 1.5**2)) + sigma * rng.standard_normal((17, 17))
    return cv2.resize(R, (85, 85), interpolation=cv2.INTER_CUBIC), 5.0 * t + 2.0  # cell c -> 5 c + 2


def test_peak_to_sidelobe_ratio_of_a_peak_in_noise() -> None:
    """PSR is the peak's height over the noise's standard deviation; the peak's own slopes are not
    sidelobes; flat sidelobes give inf, a peak that leaves no sidelobes nan."""
    rng = np.random.default_rng(0)
    for sigma in (0.02, 0.05, 0.1):
        S = 5.0 * _gauss(3.0) + 2.0 + sigma * rng.standard_normal((85, 85))
        assert peak_to_sidelobe_ratio(S, 9.0) == pytest.approx(5.0 / sigma, rel=0.1)
    assert peak_to_sidelobe_ratio(_gauss(3.0), 9.0, widths=4.0) > 1e3
    assert peak_to_sidelobe_ratio(np.pad(np.ones((3, 3)), 41), 1.0) == math.inf
    assert math.isnan(peak_to_sidelobe_ratio(_gauss(20.0), 400.0))


def test_confidence_variance_follows_the_brute_force_localisation_error() -> None:
    """Rule 13's premise, against simulation: the mean square error of the argmax of a noisy peak is
    proportional to w^2 / PSR^2 measured on the same maps (the Cramer-Rao scaling) while the peak stands
    clear of the noise: over a 4x range of noise the error grows more than 6-fold, its ratio to the
    factor by less than 1.45."""
    rng = np.random.default_rng(0)
    mse, factor = [], []
    for sigma in (0.05, 0.1, 0.15, 0.2):
        errors, v = [], []
        for _ in range(300):
            S, true = _noisy_response(rng, sigma)
            errors.append(float(np.sum((np.unravel_index(np.argmax(S), S.shape) - true) ** 2)))
            w2 = peak_width_sq(S)
            v.append(w2 / peak_to_sidelobe_ratio(S, w2) ** 2)
        mse.append(np.mean(errors))
        factor.append(np.mean(v))
    ratio = np.divide(mse, factor)
    assert mse[-1] / mse[0] > 6.0
    assert ratio.max() / ratio.min() < 1.45
    assert np.all(np.diff(factor) > 0)


def test_confidence_sets_the_frames_ann_fluctuation() -> None:
    """Rule 13's arithmetic: with the running statistics of rule 1 fixed, a frame's s_A is scaled by its
    v / v_bar in both terms of lam* (q = alpha s_A(t); E|D|^2 + alpha^2 (s_A(t) - s_A)); a frame as
    confident as the recent ones gives rule 1's weight exactly; a flat, noisy frame less ANN weight, a
    clear one more; off, nothing changes."""
    rng = np.random.default_rng(3)
    jitter = rng.normal(0, 1.0, (12, 2))
    d_ann = [jitter[t] - (jitter[t - 1] if t else 0) for t in range(12)]
    p = AdaptiveParams(lam_min=0.0, confidence=True)
    S_C = _gauss(7.6)
    clear = _gauss(4.0) + 0.02 * rng.standard_normal((85, 85))
    flat = _gauss(4.0) + 0.2 * rng.standard_normal((85, 85))

    def run(params: AdaptiveParams, last_map: np.ndarray) -> AdaptiveLambda:
        est = AdaptiveLambda(params, lam_paper=0.92)
        for t in range(12):
            est.observe(d_ann[t], 0.5 * d_ann[t], jitter[t], cell_px=1.0)
            est.weight(clear if t < 11 else last_map, S_C)
        return est

    plain = run(AdaptiveParams(lam_min=0.0, confidence=False), clear)
    same = run(p, clear)
    assert same.last["lam"] == pytest.approx(plain.last["lam"], rel=0.05)
    noisy = run(p, flat)
    w2 = peak_width_sq(flat)
    v = w2 / peak_to_sidelobe_ratio(flat, w2) ** 2
    v_ratio = v / noisy.mean_v
    assert noisy.last["v_ratio"] == pytest.approx(v_ratio)
    assert v_ratio > 5.0  # a tenfold noise level
    a, s_A, E = noisy.last["alpha"], noisy.last["s_A"], noisy.last["mean_D2"]
    assert noisy.last["E_D2"] == pytest.approx(E + a * a * s_A * (v_ratio - 1.0))  # the frame's E|D|^2
    expected = 1.0 - a * s_A * v_ratio / max(E + a * a * s_A * (v_ratio - 1.0), p.d_floor)
    assert noisy.last["lam_est"] == pytest.approx(max(0.0, expected))
    assert noisy.last["lam"] < plain.last["lam"]
    sharp = run(p, _gauss(4.0) + 0.002 * rng.standard_normal((85, 85)))
    assert sharp.last["v_ratio"] < 0.2 and sharp.last["lam"] > plain.last["lam"]
    # with the default floor a flat frame goes no lower than the paper's lambda
    floored = run(AdaptiveParams(confidence=True), flat)
    assert floored.last["lam"] == pytest.approx(0.92)
    with pytest.raises(ValueError, match="sidelobe_widths"):
        AdaptiveParams(sidelobe_widths=0.0)
