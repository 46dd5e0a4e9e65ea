"""Tracking metrics of the paper ("Evaluation metrics": Pr, SR, AUC, VNE, VSE).

Conventions
-----------
* Boxes are ``[x, y, w, h]`` as annotated; the centre is ``(x + w/2, y + h/2)``. The got10k toolkit uses
  ``x + (w - 1)/2``, which shifts both boxes alike and gives the same centre errors.
* **Pr** is the fraction of evaluated frames whose centre error is *smaller than* 20 px (the paper's
  wording). The toolkits (OTB, got10k) count ``error <= threshold``; pass ``inclusive=True`` to
  reproduce them exactly. The two differ only on exact ties.
* **SR** is the fraction of frames with IoU > 0.5; **AUC** is the mean of the success curve
  ``mean(IoU > t)`` at the 21 thresholds ``t = 0, 0.05, ..., 1`` (got10k ``ExperimentOTB``).
* Frames with an absent or invalid ground truth (any NaN/inf, ``w <= 0`` or ``h <= 0``, or flagged in an
  ``absent`` mask) are skipped. ``skip_first=True`` also drops frame 0 (GOT-10k counts only visible frames
  after the first). A non-finite or zero-area *prediction* counts as a miss (IoU 0, infinite error).
* **VNE** = mean over frames ``t >= 1`` of ``| ||x*_t - x*_{t-1}|| - ||x^_t - x^_{t-1}|| |``. A pair
  ``(t-1, t)`` is used only when both ground-truth frames are valid and both predictions are finite;
  ``skip_first`` does not change VNE (it starts at ``t = 1`` anyway).
* **VSE** (sequence discontinuity) = mean ``|v_t - SG(v)_t|`` of the ground-truth speed sequence
  ``v_t = ||x*_t - x*_{t-1}||`` against its Savitzky-Golay smoothing
  (``scipy.signal.savgol_filter``). The paper gives no window or order; we use a window of 11 speeds and
  polynomial order 2 (about a third of a second at 30 fps: long enough to average frame-to-frame
  annotation jitter, short enough to follow real acceleration). Speeds are computed from consecutive
  valid ground-truth pairs; an invalid frame splits the speed sequence into runs, each run is smoothed
  on its own, and a run shorter than the window uses the longest odd window that fits (> order);
  runs of at most ``order + 1`` speeds are skipped (a polynomial of that order fits them exactly).

Undefined values (no evaluated frame or pair) are NaN.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
from scipy.signal import savgol_filter

__all__ = [
    "CE_THRESHOLDS",
    "IOU_THRESHOLDS",
    "PRECISION_THRESHOLD",
    "SUCCESS_THRESHOLD",
    "VSE_WINDOW",
    "VSE_ORDER",
    "SequenceMetrics",
    "as_boxes",
    "centers",
    "center_error",
    "iou",
    "valid_boxes",
    "evaluation_mask",
    "precision_curve",
    "success_curve",
    "precision",
    "success_rate",
    "auc",
    "speeds",
    "vne",
    "vse",
    "evaluate_sequence",
    "absent_mask",
]

#: Centre-error thresholds of the precision curve: 0, 1, ..., 50 px (51 values).
CE_THRESHOLDS: np.ndarray = np.arange(0, 51, dtype=np.float64)
#: IoU thresholds of the success curve: 0, 0.05, ..., 1 (21 values).
IOU_THRESHOLDS: np.ndarray = np.linspace(0.0, 1.0, 21)
#: Pr threshold in pixels.
PRECISION_THRESHOLD: float = 20.0
#: SR threshold on IoU.
SUCCESS_THRESHOLD: float = 0.5
#: Savitzky-Golay window (in speed samples) and polynomial order for VSE.
VSE_WINDOW: int = 11
VSE_ORDER: int = 2


def as_boxes(boxes: np.ndarray) -> np.ndarray:
    """``boxes`` as an N x 4 float64 array."""
    b = np.asarray(boxes, dtype=np.float64)
    if b.ndim == 1:
        b = b.reshape(1, -1)
    if b.ndim != 2 or b.shape[1] != 4:
        raise ValueError(f"expected N x 4 boxes [x, y, w, h], got shape {b.shape}")
    return b


def centers(boxes: np.ndarray) -> np.ndarray:
    """Box centres ``(x + w/2, y + h/2)`` as N x 2."""
    b = as_boxes(boxes)
    return b[:, :2] + b[:, 2:] / 2.0


def valid_boxes(boxes: np.ndarray) -> np.ndarray:
    """Boolean mask of boxes that are finite and of positive width and height."""
    b = as_boxes(boxes)
    with np.errstate(invalid="ignore"):
        return np.isfinite(b).all(axis=1) & (b[:, 2] > 0) & (b[:, 3] > 0)


def center_error(pred: np.ndarray, gt: np.ndarray) -> np.ndarray:
    """Euclidean centre distance per frame; ``inf`` where the prediction is not finite."""
    p, g = as_boxes(pred), as_boxes(gt)
    if p.shape != g.shape:
        raise ValueError(f"prediction shape {p.shape} != ground-truth shape {g.shape}")
    with np.errstate(invalid="ignore"):
        err = np.sqrt(np.sum((centers(p) - centers(g)) ** 2, axis=1))
    err[~np.isfinite(p).all(axis=1)] = np.inf
    return err


def iou(pred: np.ndarray, gt: np.ndarray) -> np.ndarray:
    """Intersection over union per frame, in [0, 1]; 0 where either box is invalid."""
    p, g = as_boxes(pred), as_boxes(gt)
    if p.shape != g.shape:
        raise ValueError(f"prediction shape {p.shape} != ground-truth shape {g.shape}")
    ok = valid_boxes(p) & valid_boxes(g)
    out = np.zeros(len(p))
    if not ok.any():
        return out
    p, g = p[ok], g[ok]
    x1 = np.maximum(p[:, 0], g[:, 0])
    y1 = np.maximum(p[:, 1], g[:, 1])
    x2 = np.minimum(p[:, 0] + p[:, 2], g[:, 0] + g[:, 2])
    y2 = np.minimum(p[:, 1] + p[:, 3], g[:, 1] + g[:, 3])
    inter = np.maximum(x2 - x1, 0.0) * np.maximum(y2 - y1, 0.0)
    union = p[:, 2] * p[:, 3] + g[:, 2] * g[:, 3] - inter
    out[ok] = np.clip(inter / union, 0.0, 1.0)
    return out


def evaluation_mask(gt: np.ndarray, absent: np.ndarray | None = None, skip_first: bool = False) -> np.ndarray:
    """Frames that count for Pr/SR/AUC: valid ground truth, not ``absent``, optionally not frame 0."""
    mask = valid_boxes(gt)
    if absent is not None:
        a = np.asarray(absent).reshape(-1)
        if len(a) != len(mask):
            raise ValueError(f"absent mask has {len(a)} entries for {len(mask)} frames")
        mask &= ~a.astype(bool)
    if skip_first and len(mask):
        mask[0] = False
    return mask


def precision_curve(
    errors: np.ndarray, thresholds: np.ndarray = CE_THRESHOLDS, inclusive: bool = False
) -> np.ndarray:
    """Fraction of frames with centre error below each threshold (``<=`` when ``inclusive``)."""
    e = np.asarray(errors, dtype=np.float64).reshape(-1, 1)
    t = np.asarray(thresholds, dtype=np.float64).reshape(1, -1)
    if e.size == 0:
        return np.full(t.shape[1], np.nan)
    hits = (e <= t) if inclusive else (e < t)
    return hits.mean(axis=0)


def success_curve(ious: np.ndarray, thresholds: np.ndarray = IOU_THRESHOLDS) -> np.ndarray:
    """Fraction of frames with IoU strictly greater than each threshold."""
    o = np.asarray(ious, dtype=np.float64).reshape(-1, 1)
    t = np.asarray(thresholds, dtype=np.float64).reshape(1, -1)
    if o.size == 0:
        return np.full(t.shape[1], np.nan)
    return (o > t).mean(axis=0)


def precision(errors: np.ndarray, threshold: float = PRECISION_THRESHOLD, inclusive: bool = False) -> float:
    """Pr: fraction of frames with centre error < ``threshold`` px (paper; ``<=`` if ``inclusive``)."""
    return float(precision_curve(errors, np.array([threshold]), inclusive)[0])


def success_rate(ious: np.ndarray, threshold: float = SUCCESS_THRESHOLD) -> float:
    """SR: fraction of frames with IoU > ``threshold``."""
    return float(success_curve(ious, np.array([threshold]))[0])


def auc(ious: np.ndarray, thresholds: np.ndarray = IOU_THRESHOLDS) -> float:
    """AUC: mean of the success curve at ``thresholds`` (21 values 0..1 by default)."""
    return float(np.mean(success_curve(ious, thresholds)))


def speeds(boxes: np.ndarray) -> np.ndarray:
    """Per-frame centre speeds ``||c_t - c_{t-1}||`` for t = 1..N-1 (NaN where a box is non-finite)."""
    c = centers(boxes)
    return np.sqrt(np.sum(np.diff(c, axis=0) ** 2, axis=1))


def _pair_mask(gt: np.ndarray, absent: np.ndarray | None) -> np.ndarray:
    ok = evaluation_mask(gt, absent, skip_first=False)
    return ok[1:] & ok[:-1]


def vne(pred: np.ndarray, gt: np.ndarray, absent: np.ndarray | None = None) -> float:
    """Velocity Norm Error (paper Eq. of VNE): mean ``|v*_t - v^_t|`` over valid pairs (t-1, t)."""
    p, g = as_boxes(pred), as_boxes(gt)
    if p.shape != g.shape:
        raise ValueError(f"prediction shape {p.shape} != ground-truth shape {g.shape}")
    if len(g) < 2:
        return float("nan")
    pok = np.isfinite(p).all(axis=1)
    mask = _pair_mask(g, absent) & pok[1:] & pok[:-1]
    if not mask.any():
        return float("nan")
    return float(np.mean(np.abs(speeds(g)[mask] - speeds(p)[mask])))


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """Half-open index ranges of the True runs of ``mask``."""
    m = np.concatenate([[False], np.asarray(mask, bool), [False]])
    d = np.diff(m.astype(np.int8))
    return list(zip(np.flatnonzero(d == 1).tolist(), np.flatnonzero(d == -1).tolist(), strict=True))


def vse(
    gt: np.ndarray, absent: np.ndarray | None = None, window: int = VSE_WINDOW, order: int = VSE_ORDER
) -> float:
    """Velocity Smoothness Error of the ground truth: mean ``|v_t - SG(v)_t|`` (see module docstring)."""
    if window < 1 or order < 0:
        raise ValueError(f"need window >= 1 and order >= 0, got window={window}, order={order}")
    g = as_boxes(gt)
    if len(g) < 2:
        return float("nan")
    v = speeds(g)
    devs: list[np.ndarray] = []
    for a, b in _runs(_pair_mask(g, absent)):
        run = v[a:b]
        w = min(window, len(run))
        if w % 2 == 0:
            w -= 1
        if w <= order:
            continue
        devs.append(np.abs(run - savgol_filter(run, w, order)))
    if not devs:
        return float("nan")
    return float(np.mean(np.concatenate(devs)))


@dataclass
class SequenceMetrics:
    """All metrics of one sequence; fractions in [0, 1], VNE/VSE in pixels."""

    frames: int
    evaluated: int
    precision: float
    success_rate: float
    auc: float
    vne: float
    vse: float
    fps: float = float("nan")
    precision_curve: np.ndarray = field(default_factory=lambda: np.full(len(CE_THRESHOLDS), np.nan))
    success_curve: np.ndarray = field(default_factory=lambda: np.full(len(IOU_THRESHOLDS), np.nan))

    def as_dict(self, curves: bool = False) -> dict:
        """Plain-Python dict (curves as lists when ``curves``)."""
        d = asdict(self)
        pc, sc = d.pop("precision_curve"), d.pop("success_curve")
        if curves:
            d["precision_curve"] = np.asarray(pc).tolist()
            d["success_curve"] = np.asarray(sc).tolist()
        return d


def absent_mask(seq: Any) -> np.ndarray | None:
    """Frames a sequence's benchmark flags as absent: ``extra["absence"]`` true or ``extra["cover"] == 0``
    (GOT-10k's labels); None when it has neither."""
    extra = getattr(seq, "extra", None) or {}
    mask = None
    if "absence" in extra:
        mask = np.asarray(extra["absence"]).astype(bool).reshape(-1)
    if "cover" in extra:
        cov = np.asarray(extra["cover"], dtype=np.float64).reshape(-1) == 0
        mask = cov if mask is None else mask | cov
    return mask


def evaluate_sequence(
    pred: np.ndarray,
    gt: np.ndarray,
    *,
    absent: np.ndarray | None = None,
    skip_first: bool = False,
    times: np.ndarray | None = None,
    precision_threshold: float = PRECISION_THRESHOLD,
    success_threshold: float = SUCCESS_THRESHOLD,
    inclusive: bool = False,
    vse_window: int = VSE_WINDOW,
    vse_order: int = VSE_ORDER,
) -> SequenceMetrics:
    """Every metric of one sequence from predicted and ground-truth N x 4 boxes.

    ``times`` (per-frame seconds) gives ``fps = frames / sum(times)``.
    """
    p, g = as_boxes(pred), as_boxes(gt)
    if p.shape != g.shape:
        raise ValueError(f"{len(p)} predicted boxes for {len(g)} ground-truth boxes")
    mask = evaluation_mask(g, absent, skip_first)
    ious = iou(p[mask], g[mask])
    errs = center_error(p[mask], g[mask])
    fps = float("nan")
    if times is not None:
        t = np.asarray(times, dtype=np.float64).reshape(-1)
        total = float(np.sum(t[np.isfinite(t)]))
        if total > 0:
            fps = len(t) / total
    return SequenceMetrics(
        frames=len(g),
        evaluated=int(mask.sum()),
        precision=precision(errs, precision_threshold, inclusive),
        success_rate=success_rate(ious, success_threshold),
        auc=auc(ious),
        vne=vne(p, g, absent),
        vse=vse(g, absent, vse_window, vse_order),
        fps=fps,
        precision_curve=precision_curve(errs, CE_THRESHOLDS, inclusive),
        success_curve=success_curve(ious),
    )
