"""The estimation-fusion weight lambda per frame, from the MSE-optimal convex weight.

The MSE-optimal weight. For x_H = lam x_A + (1 - lam) x_C (paper Eq. hybrid_mse) the mean squared error
is least at

    lam* = 1 - (s_A - s_AC) / E|D|^2,     D := x_A - x_C,

because E|D|^2 = |Bias_C|^2 + s_A + s_C - 2 s_AC and the numerator of Eq. lambda_star is
E|D|^2 - (s_A - s_AC). In the paper's continuous-time model this is Eq. ct_lambda_star: there E D = tau v
and Var D = 2 sigma_A^2 eta tau / (1 + eta tau), so lam* = |E D|^2 / E|D|^2.

Estimating it online. E|D|^2 is observed each frame: the ANN's argmax against the CANN's peak on the
shared grid. The unshared ANN fluctuation q = s_A - s_AC follows from the one-step model with the grid
recentred on each estimate: x_C = x_A - alpha (x_A - c) + ..., so q = alpha s_A, alpha the CANN's
residual (lag) fraction, estimated by regressing D on the ANN displacement d_A = x_A - c. s_A comes from
second differences of the ANN's own image-space track: for x_A,t = x_t + e_t with white e, the lag-1
second difference e_t - 2 e_(t-1) + e_(t-2) has mean square 6 s_A, so s_A = m_1 / 6. The target's own
acceleration adds to m_1 and is counted as ANN noise: the estimate overstates s_A, a deliberate lean
toward the CANN's smoothing.

Map weight from estimate weight. HTNN fuses maps, not coordinates. Near two peaks of curvature widths
w_A, w_C, the argmax of lam_map S_A + (1 - lam_map) S_C is the precision-weighted mean of the peak
positions (second-order Taylor expansion), i.e. the estimate blend with
lam_est = lam_map w_A^-2 / (lam_map w_A^-2 + (1 - lam_map) w_C^-2). Inverted,
lam_map = lam_est w_A^2 / (lam_est w_A^2 + (1 - lam_est) w_C^2), both widths measured on this frame's maps.

The frame's own confidence. The variance of the position of a peak of height h and curvature width w in
noise of standard deviation sigma scales as w^2 sigma^2 / h^2 (the Cramer-Rao bound of a peak's location),
and h / sigma is the map's peak-to-sidelobe ratio PSR. So v_t = w_t^2 / PSR_t^2 is the frame's
localisation variance up to a constant, and with v_bar its running mean the frame's ANN fluctuation is
s_A(t) = s_A v_t / v_bar. Both terms of lam* move with it: q = alpha s_A(t), and E|D|^2 holds the ANN's
fluctuation as alpha^2 s_A, so E|D|^2_t = E|D|^2 + alpha^2 (s_A(t) - s_A), floored at ``d_floor``.

Before the statistics exist (``warmup`` frames) the weight is ``warmup_lam``: the CANN starts as a bump
on the first box with no motion history, so on those frames it is pure lag (alpha = 1, D = d_A) and
lam* = 1 - s_A / (|v|^2 + s_A), close to 1 for any target moving by more than the ANN's scatter. The
weight is kept in [lambda, 1], lambda the paper's fixed weight.
"""

from __future__ import annotations

import math

import numpy as np

from htnn.adaptive.params import AdaptiveParams

__all__ = [
    "AdaptiveLambda",
    "optimal_estimate_weight",
    "map_weight_from_estimate_weight",
    "estimate_weight_from_map_weight",
    "peak_width_sq",
    "peak_to_sidelobe_ratio",
    "running_mean",
]


def optimal_estimate_weight(mean_sq_disagreement: float, unshared_ann_variance: float) -> float:
    """lam* = 1 - q / E|D|^2 clipped to [0, 1]."""
    if mean_sq_disagreement <= 0:
        return 1.0
    return float(min(1.0, max(0.0, 1.0 - unshared_ann_variance / mean_sq_disagreement)))


def map_weight_from_estimate_weight(lam_est: float, w_ann_sq: float, w_cann_sq: float) -> float:
    """lam_map whose map blend's argmax is the position lam_est x_A + (1 - lam_est) x_C."""
    num = lam_est * w_ann_sq
    den = num + (1.0 - lam_est) * w_cann_sq
    return float(num / den) if den > 0 else 1.0


def estimate_weight_from_map_weight(lam_map: float, w_ann_sq: float, w_cann_sq: float) -> float:
    """Inverse of :func:`map_weight_from_estimate_weight`."""
    num = lam_map / w_ann_sq
    den = num + (1.0 - lam_map) / w_cann_sq
    return float(num / den) if den > 0 else 1.0


def peak_width_sq(S: np.ndarray, step: int = 2, lo: float = 1.0, hi: float = 400.0) -> float:
    """Squared curvature width w^2 at the argmax, averaged over the two axes (circular indexing).

    From the log-ratio of the peak to its neighbours ``step`` cells away, exact for a Gaussian
    exp(-d^2 / 2 w^2); a flat or inverted axis counts as ``hi``.
    """
    n0, n1 = S.shape
    i = int(np.argmax(S))
    r, c = divmod(i, n1)
    peak = float(S[r, c])
    widths = []
    for a, b in (
        (S[(r + step) % n0, c], S[(r - step) % n0, c]),
        (S[r, (c + step) % n1], S[r, (c - step) % n1]),
    ):
        curv = float(a) + float(b) - 2.0 * peak
        if curv < 0 and peak > 0:
            ratio = peak / max(1e-12, 0.5 * (float(a) + float(b)))
            w2 = step * step / (2.0 * math.log(ratio)) if ratio > 1.0 + 1e-12 else hi
            widths.append(w2)
        else:
            widths.append(hi)
    return float(min(hi, max(lo, 0.5 * (widths[0] + widths[1]))))


def peak_to_sidelobe_ratio(S: np.ndarray, w_sq: float, widths: float = 3.0) -> float:
    """PSR = (peak - mean of the sidelobes) / their standard deviation.

    Sidelobes are the cells farther than ``widths`` x sqrt(``w_sq``) from the argmax; inf where they are
    flat, nan where they are less than a tenth of the map (too few to judge by).
    """
    n0, n1 = S.shape
    r, c = divmod(int(np.argmax(S)), n1)
    rows, cols = np.ogrid[:n0, :n1]
    side = S[(rows - r) ** 2 + (cols - c) ** 2 > widths * widths * w_sq]
    if side.size < max(2, S.size // 10):
        return math.nan
    spread = float(side.std())
    lift = float(S[r, c]) - float(side.mean())
    return lift / spread if spread > 0 else math.inf


def running_mean(old: float, new: float, samples: int, rate: float) -> float:
    """The plain mean while fewer than 1 / ``rate`` samples exist, an EMA of rate ``rate`` afterwards."""
    return old + max(rate, 1.0 / samples) * (new - old)


class AdaptiveLambda:
    """The online estimate of lambda for one tracked sequence (module docstring).

    ``lam_floor`` is the paper's lambda, the lowest weight the ANN gets.
    """

    def __init__(self, params: AdaptiveParams, lam_floor: float) -> None:
        self.params = params
        self.lam_floor = lam_floor
        self.rate = 1.0 / params.memory
        self.frames = 0
        self.mean_D2 = 0.0  # E|D|^2 (cells^2)
        self.mean_DdA = 0.0  # E[D . d_A]
        self.mean_dA2 = 0.0  # E|d_A|^2
        self.mean_acc2 = 0.0  # m_1, E|lag-1 second difference of the ANN track|^2 (cells^2)
        self.track: list[np.ndarray] = []  # the last three ANN positions (image pixels)
        self.mean_v = 0.0  # v_bar, the running mean of w^2 / PSR^2
        self.confident_frames = 0  # frames behind v_bar
        self.last: dict[str, float] = {}

    def observe(
        self, d_ann: np.ndarray, d_cann: np.ndarray, ann_image_pos: np.ndarray, cell_px: float
    ) -> None:
        """One frame: ANN and CANN peak offsets from the grid centre (cells), the ANN's image position."""
        self.frames += 1
        D = np.asarray(d_ann, float) - np.asarray(d_cann, float)
        dA = np.asarray(d_ann, float)
        self.mean_D2 = running_mean(self.mean_D2, float(D @ D), self.frames, self.rate)
        self.mean_DdA = running_mean(self.mean_DdA, float(D @ dA), self.frames, self.rate)
        self.mean_dA2 = running_mean(self.mean_dA2, float(dA @ dA), self.frames, self.rate)
        self.track = [*self.track[-2:], np.asarray(ann_image_pos, float)]
        x, cell = self.track, max(cell_px, 1e-9)
        if len(x) >= 3:
            acc = (x[-1] - 2 * x[-2] + x[-3]) / cell
            self.mean_acc2 = running_mean(self.mean_acc2, float(acc @ acc), self.frames - 2, self.rate)

    def observe_confidence(self, S_A: np.ndarray, w_ann_sq: float) -> float:
        """v_t / v_bar for this frame's ANN map (1 without ``confidence`` or where the PSR says nothing)."""
        if not self.params.confidence:
            return 1.0
        psr = peak_to_sidelobe_ratio(S_A, w_ann_sq, self.params.sidelobe_widths)
        if not (math.isfinite(psr) and psr > 0):
            return 1.0
        self.confident_frames += 1
        v = w_ann_sq / psr**2
        self.mean_v = running_mean(self.mean_v, v, self.confident_frames, self.rate)
        return v / self.mean_v if self.mean_v > 0 else 1.0

    def weight(self, S_A: np.ndarray, S_C: np.ndarray, w_ann_sq: float) -> float:
        """lambda for this frame's map fusion (after :meth:`observe`); ``w_ann_sq`` = peak_width_sq(S_A)."""
        p = self.params
        v_ratio = self.observe_confidence(S_A, w_ann_sq)
        if self.frames < max(p.warmup, 3):
            self.last = {"lam": p.warmup_lam}
            return p.warmup_lam
        alpha = min(1.0, max(0.0, self.mean_DdA / self.mean_dA2)) if self.mean_dA2 > 0 else 1.0
        s_A = self.mean_acc2 / 6.0
        s_frame = s_A * v_ratio
        E_D2 = self.mean_D2 + alpha * alpha * (s_frame - s_A)
        lam_est = optimal_estimate_weight(max(E_D2, p.d_floor), alpha * s_frame)
        lam = map_weight_from_estimate_weight(lam_est, w_ann_sq, peak_width_sq(S_C))
        lam = float(min(1.0, max(self.lam_floor, lam)))
        self.last = {
            "lam": lam,
            "lam_est": lam_est,
            "alpha": alpha,
            "s_A": s_A,
            "E_D2": E_D2,
            "v_ratio": v_ratio,
        }
        return lam
