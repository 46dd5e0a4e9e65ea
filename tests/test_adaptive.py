"""Adaptive fusion (htnn_adaptive): each part of the method against an independent expectation on
constructed cases."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest
import torch
from scipy import ndimage

from htnn.adaptive import AdaptiveParams
from htnn.adaptive.camera import global_shift
from htnn.adaptive.redetection import accept_remote_peak
from htnn.adaptive.steps import AdaptiveSteps
from htnn.adaptive.weight import (
    AdaptiveLambda,
    estimate_weight_from_map_weight,
    map_weight_from_estimate_weight,
    optimal_estimate_weight,
    peak_to_sidelobe_ratio,
    peak_width_sq,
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
        lams.append(est.weight(S_A, S_C, peak_width_sq(S_A)))
    return lams


def _gauss(w: float) -> np.ndarray:
    y, x = np.mgrid[:85, :85]
    return np.exp(-((y - 42) ** 2 + (x - 42) ** 2) / (2 * w * w))


def test_adaptive_lambda_behaviour_on_constructed_motion() -> None:
    """Smooth fast motion (the CANN lags by alpha d_A every frame, the ANN is exact) -> lam_est 1; a static
    target with a jittering ANN -> lam_est near 0 and lambda at its floor; the warm-up prior (the ANN
    alone by default) before the statistics exist."""
    p = AdaptiveParams()
    S_A, S_C = _gauss(4.0), _gauss(7.6)
    rng = np.random.default_rng(0)
    n = 40
    # fast smooth motion: 4 cells/frame, the CANN covers half of it
    v = np.array([4.0, 0.0])
    track = [v * t for t in range(n)]
    est = AdaptiveLambda(p, lam_floor=0.0)
    lams = _feed(est, [v] * n, [0.5 * v] * n, track, S_A, S_C)
    assert lams[0] == 1.0
    assert est.last["lam_est"] == pytest.approx(1.0) and est.last["alpha"] == pytest.approx(0.5)
    assert lams[-1] == pytest.approx(1.0)
    # static target, white ANN jitter of 2 cells; the CANN follows half of each jump
    jitter = rng.normal(0, 2.0, (n, 2))
    est = AdaptiveLambda(p, lam_floor=0.0)
    d_ann = [jitter[t] - (jitter[t - 1] if t else 0) for t in range(n)]
    lams = _feed(est, d_ann, [0.5 * d for d in d_ann], list(jitter), S_A, S_C)
    assert est.last["lam_est"] < 0.35
    assert lams[-1] < 0.2
    # the floor is the paper's lambda
    est = AdaptiveLambda(AdaptiveParams(), lam_floor=0.92)
    assert min(_feed(est, d_ann, [0.5 * d for d in d_ann], list(jitter), S_A, S_C)) == pytest.approx(0.92)


def test_warmup_weight_is_the_prior_until_the_statistics_exist() -> None:
    """``warmup_lam`` is the weight on the first ``warmup`` frames only; from then on the estimate decides
    (here a jittering ANN around a static target pulls lambda to its floor)."""
    S_A, S_C = _gauss(4.0), _gauss(7.6)
    jitter = np.random.default_rng(1).normal(0, 2.0, (12, 2))
    d_ann = [jitter[t] - (jitter[t - 1] if t else 0) for t in range(12)]
    for prior in (0.92, 1.0):
        est = AdaptiveLambda(AdaptiveParams(warmup=5, warmup_lam=prior), lam_floor=0.92)
        lams = _feed(est, d_ann, [0.5 * d for d in d_ann], list(jitter), S_A, S_C)
        assert lams[:4] == [prior] * 4
        assert lams[-1] == pytest.approx(0.92)
    with pytest.raises(ValueError, match="warmup_lam"):
        AdaptiveParams(warmup_lam=1.5)
    with pytest.raises(ValueError, match="velocity_memory"):
        AdaptiveParams(velocity_memory=0.5)


def test_remote_peak_is_taken_only_beyond_the_reach_and_clearly_higher() -> None:
    """A remote peak that clearly out-scores the fused location is taken; a nearby one (inside the CANN's
    reach) or a comparable one is left to the fusion."""
    R = np.zeros((85, 85))
    R[42, 42] = 1.0  # fused location's score
    R[10, 70] = 3.0  # remote, 3x
    R[45, 44] = 3.0  # near
    reach = 60.0
    assert accept_remote_peak(R, (10, 70), (42, 42), reach, 2.0)
    assert not accept_remote_peak(R, (45, 44), (42, 42), reach, 2.0)
    R[10, 70] = 1.5
    assert not accept_remote_peak(R, (10, 70), (42, 42), reach, 2.0)
    R[10, 70] = -1.0  # below the map's median: nothing located there
    assert not accept_remote_peak(R, (10, 70), (42, 42), reach, 0.0)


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
    cfg = make_config("htnn_adaptive", jump_ratio=3.0, **{"lambda": 0.8})
    assert cfg.adaptive == AdaptiveParams(jump_ratio=3.0) and cfg.fusion.lam == 0.8
    with pytest.raises(KeyError, match="jump_ratio"):
        make_config("htnn", jump_ratio=3.0)
    with pytest.raises(KeyError, match="lam_min"):  # the floor is lambda itself
        make_config("htnn_adaptive", lam_min=0.9)


def _steps_rule(
    e: np.ndarray | None = None,
    lag: np.ndarray | None = None,
    steps: int = 8,
    frames: int = 3,
    steps_max: int = 32,
) -> AdaptiveSteps:
    """The steps rule on the paper's grid (reach sqrt(2) a), fed ``frames`` times the lag ``lag`` left
    from ``e``."""
    a_cells = CANNParams().a * 85 / (2 * np.pi)  # the bump width a in cells of the 85-cell grid
    params = AdaptiveParams(adapt_steps=True, steps_max=steps_max)
    rule = AdaptiveSteps(params, 8, 2 * a_cells**2)
    for _ in range(frames if e is not None else 0):
        rule.observe(e, lag, steps)
    return rule


def test_adaptive_steps_follow_the_one_step_lag() -> None:
    """arithmetic: with alpha(L) = e^(-beta L), a lag fraction 1/2 after 8 steps leaves a 4-cell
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


def test_adaptive_steps_remove_the_lag_of_the_real_cann() -> None:
    """The steps rule against the CANN's own dynamics: a bump at the grid centre, a Gaussian drive
    (sd 3 cells) e cells away, the rule fed with the CANN's integer-peak lag after the paper's 8 steps.
    With the steps it asks for, the CANN's peak lags by at most half its 8-step lag (or 1 cell), never
    more than with 8 steps; where 8 steps already reach the drive's cell it keeps 8."""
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
    """premise, against simulation: the mean square error of the argmax of a noisy peak is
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
    """The arithmetic: with the running statistics fixed, a frame's s_A is scaled by its
    v / v_bar in both terms of lam* (q = alpha s_A(t); E|D|^2 + alpha^2 (s_A(t) - s_A)); a frame as
    confident as the recent ones gives weight exactly; a flat, noisy frame less ANN weight, a
    clear one more; off, nothing changes."""
    rng = np.random.default_rng(3)
    jitter = rng.normal(0, 1.0, (12, 2))
    d_ann = [jitter[t] - (jitter[t - 1] if t else 0) for t in range(12)]
    p = AdaptiveParams(confidence=True)
    S_C = _gauss(7.6)
    clear = _gauss(4.0) + 0.02 * rng.standard_normal((85, 85))
    flat = _gauss(4.0) + 0.2 * rng.standard_normal((85, 85))

    def run(params: AdaptiveParams, last_map: np.ndarray, floor: float = 0.0) -> AdaptiveLambda:
        est = AdaptiveLambda(params, lam_floor=floor)
        for t in range(12):
            est.observe(d_ann[t], 0.5 * d_ann[t], jitter[t], cell_px=1.0)
            S_A = clear if t < 11 else last_map
            est.weight(S_A, S_C, peak_width_sq(S_A))
        return est

    plain = run(AdaptiveParams(confidence=False), clear)
    same = run(p, clear)
    assert same.last["lam"] == pytest.approx(plain.last["lam"], rel=0.05)
    noisy = run(p, flat)
    w2 = peak_width_sq(flat)
    v = w2 / peak_to_sidelobe_ratio(flat, w2) ** 2
    v_ratio = v / noisy.mean_v
    assert noisy.last["v_ratio"] == pytest.approx(v_ratio)
    assert v_ratio > 5.0  # a tenfold noise level
    a, s_A, E = noisy.last["alpha"], noisy.last["s_A"], noisy.mean_D2
    assert noisy.last["E_D2"] == pytest.approx(E + a * a * s_A * (v_ratio - 1.0))  # the frame's E|D|^2
    expected = 1.0 - a * s_A * v_ratio / max(E + a * a * s_A * (v_ratio - 1.0), p.d_floor)
    assert noisy.last["lam_est"] == pytest.approx(max(0.0, expected))
    assert noisy.last["lam"] < plain.last["lam"]
    sharp = run(p, _gauss(4.0) + 0.002 * rng.standard_normal((85, 85)))
    assert sharp.last["v_ratio"] < 0.2 and sharp.last["lam"] > plain.last["lam"]
    # with the default floor a flat frame goes no lower than the paper's lambda
    floored = run(AdaptiveParams(confidence=True), flat, floor=0.92)
    assert floored.last["lam"] == pytest.approx(0.92)
    with pytest.raises(ValueError, match="sidelobe_widths"):
        AdaptiveParams(sidelobe_widths=0.0)
