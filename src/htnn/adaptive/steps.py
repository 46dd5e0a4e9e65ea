"""The CANN's steps per frame L from the one-step lag.

The one-step analysis (paper Proposition cann_bv_2d) gives the CANN's estimate after a response time
T = L dt as x_1 - alpha Delta + noise, alpha = e^(-beta T): of the displacement Delta between where the
bump starts and where the drive's peak is, the fraction alpha is left as lag. Once the state has been
transported (:mod:`htnn.adaptive.transport`), that displacement is observable before the frame is
integrated: e = the ANN's peak minus the state's peak, in cells. The lag after L steps is then
alpha(L) |e| with alpha(L) = alpha_bar^(L / L_bar), alpha_bar the lag fraction measured on the recent
frames (the regression of the remaining lag D = x_A - x_C on e through the origin) and L_bar the mean of
the steps they ran. L is the fewest steps, at least the paper's L, for which the predicted lag is below
``lag_tolerance`` cells (half a cell: a smaller lag does not move the argmax on the integer grid):

    L = ceil(L_bar ln(tol / |e|) / ln alpha_bar),  clipped to [L_paper, steps_max].

More steps only cost the variance factor (1 - alpha)^2 of Eq. sigma_C, bounded by 1, while the lag term
alpha^2 |Delta|^2 they remove grows with the displacement, so the rule only ever adds steps. The model
holds inside the bump's reach sqrt(2) a; a peak beyond it is not a displacement of this bump, and frames
with |e| <= tol carry no lag to measure: both keep the paper's L and are left out of alpha_bar.
"""

from __future__ import annotations

import math

import numpy as np

from htnn.adaptive.params import AdaptiveParams
from htnn.adaptive.weight import running_mean

__all__ = ["AdaptiveSteps"]


class AdaptiveSteps:
    """L per frame for one tracked sequence; ``paper_steps`` is the paper's L, ``reach_sq`` the bump's
    reach 2 a^2 in cells^2."""

    def __init__(self, params: AdaptiveParams, paper_steps: int, reach_sq: float) -> None:
        self.params = params
        self.paper_steps = paper_steps
        self.reach_sq = reach_sq
        self.rate = 1.0 / params.memory
        self.samples = 0
        self.mean_De = 0.0  # E[D . e]: the lag left after the frame against the displacement before it
        self.mean_ee = 0.0  # E|e|^2
        self.mean_steps = float(paper_steps)  # L_bar

    def _in_model(self, e2: float) -> bool:
        """``e2`` = |e|^2: a displacement within the bump's reach and above the tolerance."""
        return self.params.lag_tolerance**2 < e2 <= self.reach_sq

    def lag_fraction(self) -> float | None:
        """alpha_bar, the share of the displacement left as lag after L_bar steps (None before 3 frames)."""
        if self.samples < 3 or self.mean_ee <= 0:
            return None
        return min(1.0, max(0.0, self.mean_De / self.mean_ee))

    def steps(self, e: np.ndarray) -> int:
        """L for a frame whose drive peak lies ``e`` cells from the state's peak."""
        e = np.asarray(e, float)
        e2 = float(e @ e)
        alpha = self.lag_fraction()
        if alpha is None or not self._in_model(e2) or alpha <= 0.0:
            return self.paper_steps
        target = self.params.lag_tolerance / math.sqrt(e2)
        if target >= 1.0:
            return self.paper_steps
        cap = max(self.paper_steps, self.params.steps_max)
        if alpha >= 1.0:  # no convergence measured at all: the model's answer is unbounded
            return cap
        need = self.mean_steps * math.log(target) / math.log(alpha)
        return int(min(cap, max(self.paper_steps, math.ceil(need - 1e-9))))

    def observe(self, e: np.ndarray, lag: np.ndarray, steps: int) -> None:
        """After the frame: ``lag`` = ANN peak minus CANN peak (cells) after ``steps`` steps from ``e``."""
        e, lag = np.asarray(e, float), np.asarray(lag, float)
        e2 = float(e @ e)
        if not self._in_model(e2):
            return
        self.samples += 1
        n, rate = self.samples, self.rate
        self.mean_De = running_mean(self.mean_De, float(lag @ e), n, rate)
        self.mean_ee = running_mean(self.mean_ee, e2, n, rate)
        self.mean_steps = running_mean(self.mean_steps, steps, n, rate)
