"""Metrics (Pr, SR, AUC, VNE, VSE): hand-computed cases, properties, and the got10k toolkit cross-check."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from htnn.evaluation import metrics as M

# A 3-frame trajectory. GT centres (5,5), (8,9), (8,9): speeds 5, 0.
# Prediction centres (5,5), (5,5), (11,13): speeds 0, 10.
GT3 = np.array([[0, 0, 10, 10], [3, 4, 10, 10], [3, 4, 10, 10]], float)
PR3 = np.array([[0, 0, 10, 10], [0, 0, 10, 10], [6, 8, 10, 10]], float)


def test_three_frame_trajectory_by_hand():
    # centre errors: 0, |(5,5)-(8,9)| = 5, |(11,13)-(8,9)| = 5
    np.testing.assert_allclose(M.center_error(PR3, GT3), [0, 5, 5])
    # frames 1 and 2 overlap 7 x 6 = 42 px of two 100 px boxes: IoU = 42 / 158
    np.testing.assert_allclose(M.iou(PR3, GT3), [1, 42 / 158, 42 / 158])
    m = M.evaluate_sequence(PR3, GT3)
    assert m.frames == 3 and m.evaluated == 3
    assert m.precision == 1.0
    assert m.success_rate == pytest.approx(1 / 3)
    # success curve: frame 0 (IoU 1) passes the 20 thresholds 0..0.95; frames 1, 2 (IoU 0.266) pass the 6
    # thresholds 0..0.25; AUC = (20 + 2 * 6) / (21 * 3)
    assert m.auc == pytest.approx(32 / 63)
    # VNE = (|5 - 0| + |0 - 10|) / 2
    assert m.vne == pytest.approx(7.5)
    # strict vs inclusive threshold on the tie at 5 px
    assert M.precision(M.center_error(PR3, GT3), 5.0) == pytest.approx(1 / 3)
    assert M.precision(M.center_error(PR3, GT3), 5.0, inclusive=True) == 1.0
    # precision curve: thresholds 0..5 -> only frame 0 (< strictly; frame 0 error 0 fails "< 0")
    pc = m.precision_curve
    assert pc.shape == (51,) and pc[0] == 0 and pc[1] == pytest.approx(1 / 3) and pc[6] == 1.0
    assert m.success_curve.shape == (21,)


def test_skip_first_frame():
    m = M.evaluate_sequence(PR3, GT3, skip_first=True)
    assert m.evaluated == 2
    assert m.precision == 1.0 and m.success_rate == 0.0
    assert m.auc == pytest.approx(2 / 7)  # 6 of 21 thresholds for both frames
    assert m.vne == pytest.approx(7.5)  # VNE starts at t = 1 anyway


def test_invalid_ground_truth_frames_are_skipped():
    gt = np.array([[0, 0, 10, 10], [np.nan] * 4, [3, 4, 10, 10], [3, 4, 0, 10], [3, 4, 10, 10]], float)
    pr = np.array([[0, 0, 10, 10], [50, 50, 10, 10], [0, 0, 10, 10], [90, 90, 5, 5], [6, 8, 10, 10]], float)
    m = M.evaluate_sequence(pr, gt)
    assert m.evaluated == 3  # frames 0, 2, 4
    assert m.precision == 1.0
    assert m.success_rate == pytest.approx(1 / 3)
    # every pair (t-1, t) touches invalid frame 1 or 3: VNE undefined
    assert np.isnan(m.vne)
    # absent mask works like an invalid box
    gt2 = np.array([[0, 0, 10, 10], [3, 4, 10, 10], [3, 4, 10, 10], [3, 4, 10, 10]], float)
    pr2 = np.array([[0, 0, 10, 10], [0, 0, 10, 10], [100, 100, 10, 10], [3, 4, 10, 10]], float)
    m2 = M.evaluate_sequence(pr2, gt2, absent=np.array([0, 0, 1, 0]))
    assert m2.evaluated == 3
    # only pair (0, 1) is valid: GT speed 5, predicted speed 0
    assert m2.vne == pytest.approx(5.0)


def test_invalid_predictions_are_misses():
    gt = np.array([[0, 0, 10, 10], [0, 0, 10, 10]], float)
    pr = np.array([[0, 0, 10, 10], [np.nan] * 4], float)
    np.testing.assert_array_equal(M.iou(pr, gt), [1, 0])
    assert np.isinf(M.center_error(pr, gt)[1])
    m = M.evaluate_sequence(pr, gt)
    assert m.precision == 0.5 and m.success_rate == 0.5 and np.isnan(m.vne)


def test_no_evaluated_frames_give_nan():
    gt = np.full((3, 4), np.nan)
    m = M.evaluate_sequence(np.ones((3, 4)), gt)
    assert m.evaluated == 0 and np.isnan(m.precision) and np.isnan(m.auc) and np.isnan(m.vne)


def test_fps_from_times():
    m = M.evaluate_sequence(PR3, GT3, times=np.array([0.5, 0.25, 0.25]))
    assert m.fps == pytest.approx(3.0)


def test_vse_by_hand():
    # x positions 0, 1, 4, 5, 8, 9, 12: speeds 1, 3, 1, 3, 1, 3.
    xs = np.array([0, 1, 4, 5, 8, 9, 12], float)
    gt = np.stack([xs, np.zeros_like(xs), np.full_like(xs, 4), np.full_like(xs, 4)], axis=1)
    # window 3, order 1: interior values smooth to the mean of three (deviation 4/3 each, four of them);
    # the edge values are the line fitted to the first/last window (1,3,1 -> 5/3; 3,1,3 -> 7/3), dev 2/3
    assert M.vse(gt, window=3, order=1) == pytest.approx((4 * 4 / 3 + 2 * 2 / 3) / 6)
    # constant acceleration: speeds linear in t, reproduced exactly by an order-2 fit
    xs2 = np.cumsum(np.arange(1, 30, dtype=float))
    gt2 = np.stack([xs2, np.zeros_like(xs2), np.full_like(xs2, 4), np.full_like(xs2, 4)], axis=1)
    assert M.vse(gt2) == pytest.approx(0.0, abs=1e-9)
    # too short to smooth
    assert np.isnan(M.vse(gt[:3]))


# ----------------------------------------------------------------------------- properties

coord = st.floats(-100, 100, allow_nan=False, allow_infinity=False)
size = st.floats(0.5, 80, allow_nan=False, allow_infinity=False)
box = st.tuples(coord, coord, size, size).map(lambda t: np.array(t, float))


@settings(max_examples=200, deadline=None)
@given(box, box)
def test_iou_symmetric_bounded(a, b):
    ab = M.iou(a[None], b[None])[0]
    ba = M.iou(b[None], a[None])[0]
    assert ab == pytest.approx(ba, abs=1e-12)
    assert 0.0 <= ab <= 1.0
    assert M.iou(a[None], a[None])[0] == pytest.approx(1.0)
    assert M.center_error(a[None], b[None])[0] == pytest.approx(M.center_error(b[None], a[None])[0])


@settings(max_examples=100, deadline=None)
@given(st.lists(st.floats(0, 200, allow_nan=False), min_size=1, max_size=50), st.booleans())
def test_precision_curve_monotone(errors, inclusive):
    pc = M.precision_curve(np.array(errors), inclusive=inclusive)
    assert np.all(np.diff(pc) >= 0) and np.all((pc >= 0) & (pc <= 1))
    assert M.precision(np.array(errors), 20.0, inclusive) == pytest.approx(
        M.precision_curve(np.array(errors), np.array([20.0]), inclusive)[0]
    )


@settings(max_examples=100, deadline=None)
@given(st.lists(st.floats(0, 1, allow_nan=False), min_size=1, max_size=50))
def test_success_curve_monotone_and_auc_bounded(ious):
    sc = M.success_curve(np.array(ious))
    assert np.all(np.diff(sc) <= 0)
    assert 0.0 <= M.auc(np.array(ious)) <= 1.0
    assert M.success_rate(np.array(ious)) == pytest.approx(sc[10])


@settings(max_examples=100, deadline=None)
@given(st.lists(box, min_size=2, max_size=20), coord, coord)
def test_vne_zero_for_exact_and_translated_prediction(boxes, dx, dy):
    gt = np.stack(boxes)
    assert M.vne(gt, gt) == pytest.approx(0.0, abs=1e-9)
    shifted = gt + np.array([dx, dy, 0, 0])
    assert M.vne(shifted, gt) == pytest.approx(0.0, abs=1e-6)
    assert M.vne(gt[::-1], gt[::-1]) == pytest.approx(0.0, abs=1e-9)


# ----------------------------------------------------------------------------- got10k toolkit


def _random_boxes(rng, n):
    xy = rng.uniform(0, 300, size=(n, 2))
    wh = rng.uniform(5, 120, size=(n, 2))
    return np.concatenate([xy, wh], axis=1)


def _toolkit_otb():
    from got10k.experiments.otb import ExperimentOTB

    exp = ExperimentOTB.__new__(ExperimentOTB)  # no dataset download
    exp.nbins_iou, exp.nbins_ce = 21, 51
    return exp


@pytest.mark.parametrize("integer", [False, True])
def test_cross_check_got10k_toolkit_on_result_files(tmp_path, integer):
    pytest.importorskip("got10k")
    from got10k.utils.metrics import center_error, rect_iou

    exp = _toolkit_otb()
    rng = np.random.default_rng(3 + integer)
    succ, prec, ours_s, ours_p = [], [], [], []
    for s in range(6):
        n = 40 + 10 * s
        gt = _random_boxes(rng, n)
        # a prediction near the target (so the curves are not trivial), saved as the toolkit would
        pred = gt + rng.normal(0, 15, size=gt.shape) * np.array([1, 1, 0.3, 0.3])
        pred[:, 2:] = np.abs(pred[:, 2:]) + 1
        if integer:
            gt, pred = np.round(gt), np.round(pred)
        pred[0] = gt[0]
        f = tmp_path / f"seq{s}.txt"
        np.savetxt(f, pred, fmt="%.3f", delimiter=",")
        boxes = np.loadtxt(f, delimiter=",")
        boxes[0] = gt[0]
        ious, ces = rect_iou(boxes.copy(), gt.copy()), center_error(boxes, gt)
        sc, pc = exp._calc_curves(ious, ces)
        np.testing.assert_allclose(M.iou(boxes, gt), ious, atol=1e-9, rtol=0)
        np.testing.assert_allclose(M.center_error(boxes, gt), ces, atol=1e-9, rtol=0)
        m = M.evaluate_sequence(boxes, gt, inclusive=True)
        np.testing.assert_allclose(m.success_curve, sc, atol=1e-9, rtol=0)
        np.testing.assert_allclose(m.precision_curve, pc, atol=1e-9, rtol=0)
        assert m.auc == pytest.approx(np.mean(sc), abs=1e-9)
        assert m.success_rate == pytest.approx(sc[21 // 2], abs=1e-9)
        assert m.precision == pytest.approx(pc[20], abs=1e-9)
        if not integer:  # no ties at real-valued errors: the paper's strict "<" agrees too
            assert M.evaluate_sequence(boxes, gt).precision == pytest.approx(pc[20], abs=1e-9)
        # GOT-10k: visible frames after the first (rect_iou(b[1:], anno[1:]))
        ao = np.mean(rect_iou(boxes[1:].copy(), gt[1:].copy()) > 0.5)
        assert M.evaluate_sequence(boxes, gt, skip_first=True).success_rate == pytest.approx(ao, abs=1e-9)
        succ.append(sc)
        prec.append(pc)
        ours_s.append(m.success_curve)
        ours_p.append(m.precision_curve)
    # dataset level: the toolkit averages the per-sequence curves
    assert np.mean(np.mean(ours_s, axis=0)) == pytest.approx(np.mean(np.mean(succ, axis=0)), abs=1e-9)
    assert np.mean(ours_p, axis=0)[20] == pytest.approx(np.mean(prec, axis=0)[20], abs=1e-9)
