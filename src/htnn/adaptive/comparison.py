"""ANN^SiamFC's own track, run beside the fused one, and the sequential test of which holds the target.

Why. Fusion and re-detection decide between two remote peaks on one frame's evidence, and the CANN then
holds whichever was chosen: a wrong rejection of the ANN's choice persists, because once the two tracks
are a search region apart the fused tracker no longer sees the other peak, while SiamFC, where it took a
wrong peak, can jump back. Two trackers that share the ANN branch also part without any rejection: a
sub-cell difference in where their regions are cropped is enough, on a weak response with two peaks, to
send them to different peaks. So the decision is made sequential, against ANN^SiamFC itself: a SiamFC
branch on the same template runs beside the fused tracker from the first frame, updated by the ANN alone
(box for box the ``siamfc`` tracker; where its state equals the fused tracker's, the frame's response is
shared), and a test starts whenever the two centres are farther apart than the bump's reach sqrt(2) a,
once per parting.

The test. Each frame gives a raw score per track, r_S at the shadow's peak and r_F, the best within the
bump's reach of the fused choice, both as fractions of the first frame's peak. Three hypotheses: H_S (the
target is on the shadow track, the fused track is elsewhere), H_F (the reverse) and H_0 (neither: the
target is occluded or out of view). With g(r) = log p(r | on the target) / p(r | elsewhere) and frames
taken as independent, the log-likelihood ratios after t frames are sum (g(r_S) - g(r_F)) for H_S against
H_F and sum g(r_S) for H_S against H_0; the latter runs as Page's CUSUM (reset at 0), since the shadow may
find the target only after a few frames. Wald's test hands the tracker to the shadow once both pass
A = log((1 - beta) / alpha) (log 19 for alpha = beta = 0.05): its centre and size, with the CANN
restarted as a bump there and no velocity. The first ratio falling to -A (H_S rejected), a horizon
without a decision (a truncated test: nothing rejected), or the two tracks meeting again within the
bump's reach end the test, and the fused track goes on. g is not assumed: it rises from -3.4 at r < 0.1
to +2.2 at 0.9-1.0 and falls again above 1.1, where distractors that out-score the template live; it is
calibrated per bin of 0.1 on ANN^SiamFC's frames of a generated tuning split (:data:`SCORE_LLR`,
``tools/calibrate_scores.py``). H_0 keeps a shadow on clutter from taking over a fused track whose own
score collapses while the target deforms or leaves the view.

The box reported. The test commits (a hand-over restarts the CANN), so it needs Wald's boundaries; the
box reported on a frame commits to nothing. On a frame where the tracks are apart, reporting the fused
box risks the frame's credit against ANN^SiamFC where H_S holds; reporting ANN^SiamFC's box has regret 0
against it under every hypothesis: the minimax report against that baseline. After the test has rejected
H_S, though, reporting ANN^SiamFC's box would report a track just rejected, so from there on, while the
tracks stay apart, the fused track's own box is reported. Where the tracks agree, the box is the fused
centre with ANN^SiamFC's size: the size is not in the two branches' shared state space (it is the ANN's
scale search on each tracker's own crops, and two tracks a pixel apart random-walk to different sizes),
so against ANN^SiamFC the report differs by the fusion's position correction only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from htnn.adaptive.params import AdaptiveParams
from htnn.branch import AnnBranch, BranchFrame, argmax2d

__all__ = [
    "SCORE_LLR_EDGES",
    "SCORE_LLR",
    "score_log_likelihood_ratio",
    "score_log_likelihood_ratio_table",
    "TrackArbiter",
    "TrackComparison",
    "ComparisonStep",
]

#: g's bins: [0, 0.1), [0.1, 0.2), ..., [1.1, 1.2), [1.2, inf) (scores below 0 count in the first).
SCORE_LLR_EDGES = (0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0, 1.1, 1.2)
#: g per bin, for the raw peak score as a fraction of the first frame's: calibrated with ANN^SiamFC on the
#: 200 sequences of the generated validation split (6,450 frames with IoU >= 0.5 against 1,867 with IoU 0,
#: add-one smoothing; :func:`score_log_likelihood_ratio_table`).
SCORE_LLR = (-3.36, -2.99, -2.59, -1.38, -1.28, -0.71, -0.19, 0.83, 1.46, 2.19, 0.66, -0.93, -0.05)


def score_log_likelihood_ratio_table(
    on_target: np.ndarray, elsewhere: np.ndarray, edges: tuple[float, ...] = SCORE_LLR_EDGES
) -> np.ndarray:
    """Per-bin log p(r | on) / p(r | elsewhere) from two samples of score fractions (add-one smoothing);
    bins [e_k, e_k+1) and a last one [e_last, inf); values below e_0 count in the first bin."""
    bins = np.r_[np.asarray(edges, float), np.inf]
    counts = []
    for sample in (on_target, elsewhere):
        h, _ = np.histogram(np.clip(np.asarray(sample, float), edges[0], None), bins)
        counts.append((h + 1.0) / (h.sum() + len(h)))
    return np.log(counts[0] / counts[1])


def score_log_likelihood_ratio(fraction: float, table: tuple[float, ...] = SCORE_LLR) -> float:
    """g(r): the per-frame log-likelihood ratio of "on the target" for a score fraction r."""
    k = int(np.searchsorted(SCORE_LLR_EDGES, fraction, side="right")) - 1
    return table[min(max(k, 0), len(table) - 1)]


class TrackArbiter:
    """The sequential test on the per-frame raw scores of two tracks (module docstring).

    ``step(r_shadow, r_fused)`` adds g(r_S) - g(r_F) to the evidence of H_S against H_F and g(r_S) to the
    CUSUM of H_S against H_0; it returns ``"shadow"`` once both reach ``threshold``, ``"fused"`` once the
    evidence falls to -threshold (H_S rejected), ``"undecided"`` after ``horizon`` frames without either,
    else None. Scores are taken as fractions of ``reference``, the first frame's peak.
    """

    def __init__(
        self, reference: float, threshold: float, horizon: int, table: tuple[float, ...] = SCORE_LLR
    ) -> None:
        if not (math.isfinite(reference) and reference > 0):
            raise ValueError(f"the reference score must be finite and > 0, got {reference}")
        if len(table) != len(SCORE_LLR_EDGES):
            raise ValueError(f"the score model needs {len(SCORE_LLR_EDGES)} bins, got {len(table)}")
        self.reference = reference
        self.table = tuple(table)
        self.threshold = threshold
        self.horizon = horizon
        self.evidence = 0.0  # log-likelihood ratio of H_S against H_F
        self.presence = 0.0  # CUSUM of H_S against H_0
        self.frames = 0

    def step(self, r_shadow: float, r_fused: float) -> str | None:
        g_shadow = score_log_likelihood_ratio(r_shadow / self.reference, self.table)
        self.evidence += g_shadow - score_log_likelihood_ratio(r_fused / self.reference, self.table)
        self.presence = max(0.0, self.presence + g_shadow)
        self.frames += 1
        if self.evidence >= self.threshold and self.presence >= self.threshold:
            return "shadow"
        if self.evidence <= -self.threshold:
            return "fused"
        if self.frames >= self.horizon:
            return "undecided"
        return None


def peak_near(R: np.ndarray, loc: tuple[int, int], radius_sq: float) -> float:
    """The highest value of R within sqrt(radius_sq) cells of ``loc``."""
    rows, cols = np.ogrid[: R.shape[0], : R.shape[1]]
    disc = (rows - loc[0]) ** 2 + (cols - loc[1]) ** 2 <= radius_sq
    return float(R[disc].max())


@dataclass
class ComparisonStep:
    """What the comparison found on one frame (for the diagnostics)."""

    parted: bool = False  # the two tracks are farther apart than the bump's reach
    switched: bool = False  # the test handed the tracker to ANN^SiamFC's track on this frame
    evidence: float | None = None  # the live test's evidence of H_S against H_F
    score_shadow: float | None = None  # r_S (raw)
    score_fused: float | None = None  # r_F (raw)


class TrackComparison:
    """ANN^SiamFC's own track beside the fused one, the test where they part, and the box reported.

    ``branch`` is the fused tracker's ANN branch at initialisation, ``reach_sq`` the bump's reach in
    squared grid cells. Scores are the frames' ``score`` maps, the score model g the branch's own
    ``score_table`` (SiamFC's :data:`SCORE_LLR` where it has none).
    """

    def __init__(self, branch: AnnBranch, params: AdaptiveParams, reach_sq: float) -> None:
        self.shadow = branch.fork()
        self.table = getattr(branch, "score_table", SCORE_LLR)
        self.params = params
        self.reach_sq = reach_sq
        self.reference: float | None = None  # the first frame's ANN peak score
        self.arbiter: TrackArbiter | None = None
        self.tested = False  # this parting has had its test
        self.rejected = False  # ... and it ended at the lower boundary: H_S rejected

    def follow(self, image: np.ndarray, ann: BranchFrame, branch: AnnBranch) -> float:
        """Move ANN^SiamFC's track on by one frame (sharing ``ann`` where it crops the fused tracker's
        regions); returns its peak score r_S."""
        frame = ann if self.shadow.same_state(branch) else self.shadow.respond(image)
        loc = argmax2d(frame.S_A)
        self.shadow.apply(loc, frame)
        return float(frame.score[loc])

    def apart(self, branch: AnnBranch, loc: tuple[float, float], ann: BranchFrame) -> bool:
        """The shadow's centre lies beyond the bump's reach of where ``loc`` puts the fused tracker."""
        gap = self.shadow.center - (branch.center + branch.cell_to_displacement(loc, ann))
        return float(gap @ gap) > self.reach_sq * branch.cell_size(ann) ** 2

    def test(
        self,
        branch: AnnBranch,
        loc: tuple[int, int],
        ann: BranchFrame,
        pos_ann: tuple[int, int],
        r_shadow: float,
    ) -> ComparisonStep:
        """This frame's step of the test, with the fused tracker about to move to ``loc``."""
        if self.reference is None:
            self.reference = float(ann.score[pos_ann])
        step = ComparisonStep(score_shadow=r_shadow)
        if self.reference <= 0:
            return step
        step.parted = self.apart(branch, loc, ann)
        if not step.parted:
            self.arbiter, self.tested, self.rejected = None, False, False
        elif self.arbiter is None and not self.tested:
            self.arbiter = TrackArbiter(
                self.reference, self.params.arbitration_threshold, self.params.arbitration_horizon, self.table
            )
        if self.arbiter is not None:
            step.score_fused = peak_near(ann.score, loc, self.reach_sq)
            verdict = self.arbiter.step(r_shadow, step.score_fused)
            step.evidence = self.arbiter.evidence
            if verdict == "shadow":
                step.switched = True
            elif verdict is not None:
                self.rejected = verdict == "fused"
                self.arbiter, self.tested = None, True
        return step

    def hand_over(self) -> AnnBranch:
        """The tracker becomes ANN^SiamFC's track (a copy: that track goes on beside it)."""
        self.arbiter, self.tested, self.rejected = None, False, False
        return self.shadow.fork()

    def report(self, box: np.ndarray, branch: AnnBranch, step: ComparisonStep) -> tuple[np.ndarray, bool]:
        """The box to report and whether it is ANN^SiamFC's (module docstring)."""
        if step.switched:
            return box, False
        if step.parted:
            if self.rejected:
                return box, False
            return self.shadow.box.copy(), True
        return branch.box_of(branch.center, self.shadow.target_sz), False
