"""Rule 8 of htnn_adaptive: the sequential test between the fused track and the ANN's own track."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch
from scipy import stats

from htnn.adaptive import (
    SCORE_LLR,
    SCORE_LLR_AGREED,
    SCORE_LLR_EDGES,
    AdaptiveParams,
    TrackArbiter,
    agreed_reference,
    score_log_likelihood_ratio,
    score_log_likelihood_ratio_table,
)
from htnn.fusion import normalise_ann_response
from htnn.siamfc import SiamNet
from htnn.siamfc.tracker import AnnFrame, SiamFCBranch
from htnn.trackers import build_tracker


def test_score_model_lookup_follows_its_bins() -> None:
    assert score_log_likelihood_ratio(0.95) == SCORE_LLR[9]
    assert score_log_likelihood_ratio(0.0) == score_log_likelihood_ratio(-3.0) == SCORE_LLR[0]
    assert score_log_likelihood_ratio(1.2) == score_log_likelihood_ratio(40.0) == SCORE_LLR[-1]
    assert len(SCORE_LLR) == len(SCORE_LLR_EDGES)


def test_score_model_calibration_recovers_a_known_density_ratio() -> None:
    """Samples from N(0.8, 0.25) (on the target) and N(0.5, 0.3) (elsewhere): each bin's estimate matches
    the log ratio of the two normal distributions' probabilities of that bin."""
    rng = np.random.default_rng(0)
    on, off = rng.normal(0.8, 0.25, 400_000), rng.normal(0.5, 0.3, 400_000)
    table = score_log_likelihood_ratio_table(on, off)
    edges = np.r_[-np.inf, np.asarray(SCORE_LLR_EDGES[1:]), np.inf]
    p_on = np.diff(stats.norm.cdf(edges, 0.8, 0.25))
    p_off = np.diff(stats.norm.cdf(edges, 0.5, 0.3))
    well_sampled = (p_on > 5e-3) & (p_off > 5e-3)
    assert well_sampled.sum() >= 10
    assert table[well_sampled] == pytest.approx(np.log(p_on / p_off)[well_sampled], abs=0.05)


def test_arbiter_decides_as_wald_and_the_cusum_predict() -> None:
    """Scores 0.95 vs 0.55 of the reference: g = 2.19 and -0.71, so the evidence grows by 2.90 a frame
    and passes A = log 19 = 2.944 on the second frame; the other way round it falls as fast. A shadow
    that is merely less unlikely than a collapsing fused track (0.35 vs 0.05) gains evidence against
    H_F but none against H_0 (neither on the target), so it is never handed the tracker."""
    A = np.log(19.0)
    for shadow, fused, verdict in ((9.5, 5.5, "shadow"), (5.5, 9.5, "fused")):
        arbiter = TrackArbiter(reference=10.0, threshold=A, horizon=50)
        assert [arbiter.step(shadow, fused) for _ in range(2)] == [None, verdict]
        g_s, g_f = score_log_likelihood_ratio(shadow / 10), score_log_likelihood_ratio(fused / 10)
        assert arbiter.evidence == pytest.approx(2 * (g_s - g_f))
    neither = TrackArbiter(reference=10.0, threshold=A, horizon=6)
    assert [neither.step(3.5, 0.5) for _ in range(6)] == [None] * 5 + ["fused"]
    assert neither.evidence > A and neither.presence == 0.0


def test_asymmetric_boundaries_follow_walds_error_rates() -> None:
    """alpha = 0.05 (a wrong hand-over) and beta = 0.01 (a wrongly kept fused track): Wald's lower boundary
    is -log((1 - alpha) / beta) = -log 95. A fused track scoring 0.95 against the shadow's 0.88 takes
    g(0.95) - g(0.88) a frame from the evidence: the decision for it needs ceil(log 95 / step) frames
    against ceil(log 19 / step) with the symmetric boundary; the decision for the shadow is unchanged."""
    step = SCORE_LLR[9] - SCORE_LLR[8]
    for fused_threshold, frames in ((None, np.log(19.0)), (np.log(95.0), np.log(95.0))):
        arbiter = TrackArbiter(
            reference=10.0, threshold=np.log(19.0), horizon=50, fused_threshold=fused_threshold
        )
        verdicts = [arbiter.step(8.8, 9.5) for _ in range(20)]
        assert verdicts.index("fused") + 1 == int(np.ceil(frames / step))
        other = TrackArbiter(
            reference=10.0, threshold=np.log(19.0), horizon=50, fused_threshold=fused_threshold
        )
        assert [other.step(9.5, 8.8) for _ in range(5)][-1] == "shadow"  # 5 x 0.73 >= log 19, as before
    with pytest.raises(ValueError, match="arbitration_fused_threshold"):
        AdaptiveParams(arbitration_fused_threshold=0.0)


def test_without_the_presence_test_the_evidence_alone_hands_over() -> None:
    """The shadow merely less unlikely than a collapsing fused track (0.35 vs 0.05 of the reference): the
    evidence gains g(0.35) - g(0.05) = 1.98 a frame, the presence nothing. With H_0 required the shadow is
    never handed the tracker (the first test); without it, on the frame the evidence passes log 19."""
    A = np.log(19.0)
    step = score_log_likelihood_ratio(0.35) - score_log_likelihood_ratio(0.05)
    arbiter = TrackArbiter(reference=10.0, threshold=A, horizon=15, require_presence=False)
    verdicts = [arbiter.step(3.5, 0.5) for _ in range(5)]
    assert verdicts.index("shadow") + 1 == int(np.ceil(A / step)) == 2
    assert arbiter.presence == 0.0


def test_cusum_arbiter_detects_a_late_change_and_never_decides_for_the_fused_track() -> None:
    """Page's form: 20 frames where neither track is favoured (both 0.65 of the reference), then the shadow
    finds the target (0.95) while the fused track holds a look-alike (0.88). Wald's test ends at its
    horizon before the change; the CUSUM hands over on the frame its arithmetic predicts, and under H_F
    (the fused track on the target, the shadow on the look-alike) it never does, however long it runs."""
    A = np.log(19.0)
    scores = [(6.5, 6.5)] * 20 + [(9.5, 8.8)] * 10
    wald = TrackArbiter(reference=10.0, threshold=A, horizon=15)
    assert [wald.step(*s) for s in scores[:15]] == [None] * 14 + ["fused"]
    step = SCORE_LLR[9] - SCORE_LLR[8]  # 0.73 a frame after the change
    expected = 20 + int(np.ceil(A / step))  # presence passes A after 2 frames (g(0.95) = 2.19)
    cusum = TrackArbiter(reference=10.0, threshold=A, horizon=15, cusum=True)
    verdicts = [cusum.step(*s) for s in scores[:expected]]
    assert verdicts == [None] * (expected - 1) + ["shadow"]
    assert cusum.evidence == pytest.approx(step * (expected - 20))
    under_h_f = TrackArbiter(reference=10.0, threshold=A, horizon=15, cusum=True)
    assert all(under_h_f.step(8.8, 9.5) is None for _ in range(1000))
    assert under_h_f.evidence == 0.0 and under_h_f.presence > A


def test_fork_copies_the_state_and_shares_the_template() -> None:
    torch.manual_seed(0)
    branch = SiamFCBranch(SiamNet(), None)
    image = np.random.default_rng(0).integers(0, 255, (120, 160, 3), dtype=np.uint8)
    branch.init(image, np.array([60.0, 40.0, 24.0, 24.0]))
    twin = branch.fork()
    assert twin.kernel is branch.kernel
    twin.center += 10.0
    twin.target_sz *= 2.0
    assert branch.center == pytest.approx([50.5, 70.5]) and branch.target_sz == pytest.approx([24.0, 24.0])


# --- a constructed world: response maps made analytically from where each branch looks ---------------

SIGMA_CELLS = 6.0
FIRST_BOX = np.array([69.0, 49.0, 24.0, 24.0])  # centre (row 60.5 - 1, col 80.5 - 1) in 0-based pixels
START, JUMPED = (59.5, 79.5), (59.5, 94.5)  # (y, x): the first box's centre, and 15 px (25 cells) right of it


def _parted_world(at_jumped: float, at_start: float, until: int = 12) -> dict:
    """Frames 0-1: the target alone at START, score 10 (the reference); frames 2 to ``until`` - 1: an
    object at JUMPED, beyond the bump's reach, and one at START, with these scores."""
    world = {0: [(START, 10.0)], 1: [(START, 10.0)]}
    world.update({t: [(JUMPED, at_jumped), (START, at_start)] for t in range(2, until)})
    return world


def _centres(boxes: np.ndarray) -> np.ndarray:
    """0-based (x, y) centres of 1-based x, y, w, h boxes."""
    return boxes[:, :2] + (boxes[:, 2:] - 1) / 2 - 1


def _world_respond(objects_by_frame: dict[int, list[tuple[tuple[float, float], float]]]):
    """A stand-in for SiamFCBranch.respond: the raw response is a sum of Gaussian blobs, one per object
    (image position, peak score), placed by the branch's own centre and cell size; the frame number is
    read from pixel (0, 0), so a shadow branch sees the same world from its own position."""

    def respond(self: SiamFCBranch, image: np.ndarray) -> AnnFrame:
        frame = int(image[0, 0, 0])
        cell = self.params.cell_pixels * self.x_sz / self.params.instance_sz
        c = (self.n - 1) / 2.0
        rows, cols = np.mgrid[: self.n, : self.n].astype(float)
        R = np.zeros((self.n, self.n))
        for (y, x), score in objects_by_frame[frame]:
            r0, c0 = c + (y - self.center[0]) / cell, c + (x - self.center[1]) / cell
            R += score * np.exp(-((rows - r0) ** 2 + (cols - c0) ** 2) / (2 * SIGMA_CELLS**2))
        S_A = normalise_ann_response(R, self.window, self.params.window_influence)
        peaks = np.array([R.max() * 0.9, R.max(), R.max() * 0.9])
        return AnnFrame(R=R, S_A=S_A, scale_id=1, x_sz=self.x_sz, peak_scores=peaks, R_scales=None)

    return respond


def _static_frames(count: int) -> list[np.ndarray]:
    background = np.random.default_rng(5).integers(0, 255, (120, 200, 3), dtype=np.uint8)
    frames = []
    for t in range(count):
        im = background.copy()
        im[0, 0] = t  # the frame number, for the stand-in response
        frames.append(im)
    return frames


def _world_tracker(monkeypatch, tmp_path: Path, world, arbitrate: bool, shadow: str = "always", **params):
    """htnn_adaptive (random weights) seeing ``world`` through the stand-in response; the box reported is
    the fused track's own (``report="fused"``) unless a test names another, so rule 8's tests see the
    track itself."""
    params.setdefault("report", "fused")
    monkeypatch.setattr(SiamFCBranch, "respond", _world_respond(world))
    torch.manual_seed(0)
    weights = tmp_path / "random.pth"
    torch.save(SiamNet().state_dict(), weights)
    return build_tracker(
        "htnn_adaptive", weights=weights, record=True, precision="fp32",
        nu_A=0.0, nu_M=0.0, nu_AM=0.0,  # a CANN with memory only: the fused track cannot follow a jump
        redetect=False, adapt_lambda=False, velocity_transport=False, arbitrate=arbitrate, shadow=shadow,
        **params,
    )  # fmt: skip


def _track(
    monkeypatch, tmp_path: Path, world, arbitrate: bool, shadow: str = "always", frames: int = 12, **params
):
    tracker = _world_tracker(monkeypatch, tmp_path, world, arbitrate, shadow, **params)
    out, _ = tracker.track(_static_frames(frames), FIRST_BOX)
    return out, tracker


def _track_both(monkeypatch, tmp_path: Path, world, frames: int = 12, **params):
    """As ``_track`` with rule 8, frame by frame: the boxes reported, the fused track's and ANN^SiamFC's."""
    tracker = _world_tracker(monkeypatch, tmp_path, world, arbitrate=True, **params)
    images = _static_frames(frames)
    tracker.init(images[0], FIRST_BOX)
    reported, own, shadow = [FIRST_BOX], [FIRST_BOX], [FIRST_BOX]
    for image in images[1:]:
        reported.append(tracker.update(image))
        own.append(tracker.branch.box)
        shadow.append(tracker._shadow.box)
    return np.array(reported), np.array(own), np.array(shadow), tracker


@pytest.mark.parametrize(("shadow", "first_step"), [("always", 2), ("on_demand", 3)])
def test_the_shadow_track_takes_over_when_the_target_jumped_beyond_the_cann(
    monkeypatch, tmp_path, shadow: str, first_step: int
) -> None:
    """The target (score 10 on frame 1, the reference) jumps 15 px (25 cells, beyond the bump's 7.7) at
    frame 2 and scores 9.5 there; a look-alike (8.8) stays where it was. The ANN chooses the target (its
    S_A is 4 % higher); the CANN's bump (lambda 0.92) keeps the fused estimate on the look-alike, and
    without rule 8 it stays there. With rule 8 the ANN's choice is tested as a shadow track: each frame
    adds g(0.95) - g(0.88) = 2.19 - 1.46 = 0.73 to the evidence, which passes log 19 on the fifth. With
    ``shadow="always"`` the shadow is ANN^SiamFC itself, which followed the jump at frame 2, so the test
    starts there; ``"on_demand"`` starts the shadow at frame 2 and tests it from frame 3."""
    start, jumped = START, JUMPED
    world = _parted_world(9.5, 8.8)
    out, tracker = _track(monkeypatch, tmp_path, world, arbitrate=False)
    centres = _centres(out)
    assert np.abs(centres[1:, 0] - start[1]).max() < 1.0  # held on the look-alike throughout
    assert tracker.diagnostics[1].pos_ann[1] > 42 + 20  # while the ANN itself chose the jumped target

    out, tracker = _track(monkeypatch, tmp_path, world, arbitrate=True, shadow=shadow)
    centres = _centres(out)
    last = first_step + 4
    assert [d.frame for d in tracker.diagnostics if d.switched] == [last]  # five steps
    evidence = [d.evidence for d in tracker.diagnostics if d.evidence is not None]
    step = SCORE_LLR[9] - SCORE_LLR[8]
    assert evidence == pytest.approx([step * k for k in range(1, 6)])
    assert np.abs(centres[1:last, 0] - start[1]).max() < 1.0
    assert np.abs(centres[last:, 0] - jumped[1]).max() < 1.0
    assert np.abs(centres[last:, 1] - jumped[0]).max() < 1.0


@pytest.mark.parametrize(
    ("shadow", "tested"), [("always", [True, False, False]), ("on_demand", [False, True, False])]
)
def test_a_transient_distractor_is_tested_and_rejected(
    monkeypatch, tmp_path, shadow: str, tested: list[bool]
) -> None:
    """A distractor (score 10.6) flashes 15 px away on frame 1 only; the target (10) stays put. The ANN
    takes the flash, fusion does not, and the flash becomes a shadow track. On frame 2 the shadow, a
    SiamFC track, finds only the target in its region and jumps back onto it; the two tracks meet, which
    ends the test, and the fused track, which never moved, goes on: boxes identical to the tracker
    without rule 8. (With ``shadow="always"`` the shadow is ANN^SiamFC, which took the flash itself on
    frame 1: tested there, back with the fused track on frame 2.)"""
    start, flash = (59.5, 79.5), (59.5, 94.5)
    world = {0: [(start, 10.0)], 1: [(start, 10.0), (flash, 10.6)]}
    world.update({t: [(start, 10.0)] for t in range(2, 12)})
    plain, _ = _track(monkeypatch, tmp_path, world, arbitrate=False)
    out, tracker = _track(monkeypatch, tmp_path, world, arbitrate=True, shadow=shadow)
    assert not any(d.switched for d in tracker.diagnostics)
    assert tracker.diagnostics[0].pos_ann[1] > 42 + 20  # the ANN took the flash on frame 1
    assert np.allclose(out, plain)
    assert tracker._arbiter is None  # the test ended
    assert [d.evidence is not None for d in tracker.diagnostics[:3]] == tested


def test_the_cusum_catches_a_track_that_refinds_the_target_after_the_horizon(monkeypatch, tmp_path) -> None:
    """The target jumps 15 px at frame 2 (9.5; the look-alike that stays scores 8.8), so ANN^SiamFC
    follows it and the fused track does not, as above; then for frames 3-16 both dim to 6.5 (neither
    track favoured: the evidence holds at g(0.95) - g(0.88) = 0.73) and from frame 17 they are back.
    Wald's test runs out at its horizon on frame 16 and the parting is never tested again: the fused
    track stays on the look-alike to the end. The CUSUM keeps testing: its evidence, 0.73 after frame 2,
    gains 0.73 a frame from frame 17 and passes log 19 on frame 19 + 1 = 20 (presence: 2.19 a frame)."""
    start, jumped = START, JUMPED
    world = {0: [(start, 10.0)], 1: [(start, 10.0)], 2: [(jumped, 9.5), (start, 8.8)]}
    world.update({t: [(jumped, 6.5), (start, 6.5)] for t in range(3, 17)})
    world.update({t: [(jumped, 9.5), (start, 8.8)] for t in range(17, 26)})
    A, step = np.log(19.0), SCORE_LLR[9] - SCORE_LLR[8]
    expected = 16 + int(np.ceil(A / step - 1))  # 1 step before the dim frames, the rest after them
    for test, switched in (("sprt", []), ("cusum", [expected])):
        out, tracker = _track(monkeypatch, tmp_path, world, arbitrate=True, frames=26, arbitration_test=test)
        centres = _centres(out)
        assert [d.frame for d in tracker.diagnostics if d.switched] == switched, test
        end = switched[0] if switched else 26
        assert np.abs(centres[1:end, 0] - start[1]).max() < 1.0
        if switched:
            assert np.abs(centres[end:, 0] - jumped[1]).max() < 1.0


def test_the_agreed_reference_is_the_median_of_the_agreed_scores() -> None:
    assert agreed_reference([3.0, 100.0, 4.0, 5.0, 6.0], first=10.0) == 5.0  # one outlier does not set it
    assert agreed_reference([], first=10.0) == 10.0
    assert agreed_reference([-1.0, -2.0, 0.5], first=10.0) == 10.0  # a median <= 0 cannot scale scores
    arbiter = TrackArbiter(reference=5.0, threshold=np.log(19.0), horizon=15, table=SCORE_LLR_AGREED)
    arbiter.step(4.75, 4.4)
    assert arbiter.evidence == pytest.approx(SCORE_LLR_AGREED[9] - SCORE_LLR_AGREED[8])
    with pytest.raises(ValueError, match="13 bins"):
        TrackArbiter(reference=5.0, threshold=1.0, horizon=15, table=(0.0, 1.0))
    with pytest.raises(ValueError, match="score_reference"):
        AdaptiveParams(score_reference="last")
    with pytest.raises(ValueError, match="reference_frames"):
        AdaptiveParams(reference_frames=0)


@pytest.mark.parametrize(("shadow", "first_step"), [("always", 12), ("on_demand", 13)])
def test_an_agreed_reference_hands_over_a_target_whose_score_has_decayed(
    monkeypatch, tmp_path, shadow: str, first_step: int
) -> None:
    """The target scores 10 on frame 1 and then 5 (its appearance has drifted from the template) while
    both tracks follow it; at frame 12 it jumps 15 px (4.75) and a look-alike stays behind (4.4). Against
    the first frame's score both are at 0.44-0.475 of it, one bin of g: no evidence either way and none
    against H_0, so the fused track stays on the look-alike. Against the median of the agreed frames
    (frames 1-11: 10 and ten 5s, median 5) they are at 0.95 and 0.88, as in the jump test above: the
    evidence grows by g(0.95) - g(0.88) a frame and the presence by g(0.95), and the tracker is handed
    over on the frame both pass log 19 (``"on_demand"`` starts the shadow at frame 12, tests it from 13)."""
    start, jumped = START, JUMPED
    world = {0: [(start, 10.0)], 1: [(start, 10.0)]}
    world.update({t: [(start, 5.0)] for t in range(2, 12)})
    world.update({t: [(jumped, 4.75), (start, 4.4)] for t in range(12, 24)})
    A = np.log(19.0)
    step, presence = SCORE_LLR_AGREED[9] - SCORE_LLR_AGREED[8], SCORE_LLR_AGREED[9]
    assert step > 0 and presence > 0  # the calibrated g orders these fractions as the test needs
    expected = first_step + int(np.ceil(max(A / step, A / presence))) - 1
    for reference, switched in (("first", []), ("agreed", [expected])):
        out, tracker = _track(
            monkeypatch, tmp_path, world, arbitrate=True, shadow=shadow, frames=24, score_reference=reference
        )
        centres = _centres(out)
        assert [d.frame for d in tracker.diagnostics if d.switched] == switched, reference
        assert tracker.diagnostics[11].pos_ann[1] > 42 + 20  # ANN^SiamFC took the jump at frame 12
        end = switched[0] if switched else 24
        assert np.abs(centres[1:end, 0] - start[1]).max() < 1.0
        if switched:
            assert np.abs(centres[end:, 0] - jumped[1]).max() < 1.0


def _textured_scene_with_random_weights(
    tmp_path: Path,
    n_frames: int,
    seed: int = 6,
    shape: tuple[int, int] = (140, 220),
    start: tuple[int, int] = (50, 60),
    velocity: tuple[int, int] = (2, 5),
) -> tuple[list[np.ndarray], np.ndarray, Path]:
    """A random texture with a 24 px patch starting at ``start`` (row, col) and moving ``velocity`` px per
    frame, its first box, and a random SiamNet."""
    rng = np.random.default_rng(seed)
    scene = rng.integers(0, 255, (*shape, 3), dtype=np.uint8)
    patch = rng.integers(0, 255, (24, 24, 3), dtype=np.uint8)
    frames = []
    for t in range(n_frames):
        im = scene.copy()
        r, c = start[0] + velocity[0] * t, start[1] + velocity[1] * t
        im[r : r + 24, c : c + 24] = patch
        frames.append(im)
    torch.manual_seed(0)
    weights = tmp_path / "random.pth"
    torch.save(SiamNet().state_dict(), weights)
    return frames, np.array([start[1] + 1.0, start[0] + 1.0, 24.0, 24.0]), weights


def test_the_always_on_shadow_is_ann_siamfc_itself(tmp_path: Path) -> None:
    """With ``shadow="always"`` the shadow track reproduces the ``siamfc`` tracker box for box (random
    weights on a textured scene, so the two trackers do part)."""
    frames, box, weights = _textured_scene_with_random_weights(tmp_path, 10)
    siamfc = build_tracker("siamfc", weights=weights, precision="fp32")
    expected, _ = siamfc.track(frames, box)
    tracker = build_tracker("htnn_adaptive", weights=weights, precision="fp32", shadow="always")
    tracker.init(frames[0], box)
    shadow_boxes = [box]
    for frame in frames[1:]:
        tracker.update(frame)
        shadow_boxes.append(tracker._shadow.box)
    assert np.allclose(np.array(shadow_boxes), expected, atol=1e-9)


def test_rule_9_takes_ann_siamfc_size_only_while_the_tracks_agree(tmp_path: Path) -> None:
    """``share_size``: a shadow whose size was set 10 % larger crops larger regions; after the next frame
    the fused tracker has the shadow's size where the two centres agree, and where the shadow sits beyond
    the bump's reach it keeps the size it gets without the rule."""
    frames, box, weights = _textured_scene_with_random_weights(tmp_path, 2)

    def after_one_frame(share: bool, shadow_offset: float) -> tuple[np.ndarray, np.ndarray]:
        tracker = build_tracker("htnn_adaptive", weights=weights, precision="fp32", share_size=share)
        tracker.init(frames[0], box)
        shadow = tracker._shadow
        shadow.target_sz = shadow.target_sz * 1.1
        shadow.z_sz, shadow.x_sz = shadow.z_sz * 1.1, shadow.x_sz * 1.1
        shadow.center = shadow.center + np.array([0.0, shadow_offset])
        tracker.update(frames[1])
        return tracker.branch.target_sz.copy(), shadow.target_sz.copy()

    own, shadow_size = after_one_frame(share=False, shadow_offset=0.0)
    assert not np.allclose(own, shadow_size)  # the rule has something to change
    shared, shadow_size = after_one_frame(share=True, shadow_offset=0.0)
    assert np.array_equal(shared, shadow_size)
    far, _ = after_one_frame(share=True, shadow_offset=60.0)  # 60 px: far beyond the bump's reach
    assert np.array_equal(far, own)


def test_an_undecided_test_hands_over_on_its_evidence_only_when_told_to() -> None:
    """``undecided``: the shadow merely less unlikely than a collapsing fused track (0.35 vs 0.05), so the
    evidence passes log 19 while H_0 is never rejected. "fused" ends the test at the horizon for the fused
    track; "evidence" hands over there, as a truncated test decides by its statistic. A test whose
    evidence stays below A (0.95 vs 0.88 for two frames: 1.46) is "fused" either way."""
    A = np.log(19.0)
    for undecided, last in (("fused", "fused"), ("evidence", "shadow")):
        arbiter = TrackArbiter(reference=10.0, threshold=A, horizon=6, undecided=undecided)
        assert [arbiter.step(3.5, 0.5) for _ in range(6)] == [None] * 5 + [last]
        assert arbiter.undecided_verdict() == last
        weak = TrackArbiter(reference=10.0, threshold=A, horizon=2, undecided=undecided)
        assert [weak.step(9.5, 8.8) for _ in range(2)] == [None, "fused"]
    with pytest.raises(ValueError, match="undecided"):
        TrackArbiter(reference=10.0, threshold=A, horizon=6, undecided="shadow")
    with pytest.raises(ValueError, match="arbitration_undecided"):
        AdaptiveParams(arbitration_undecided="always")


@pytest.mark.parametrize(("undecided", "switched"), [("fused", []), ("evidence", [16])])
def test_the_horizon_hands_a_dim_but_likelier_shadow_over_only_when_told_to(
    monkeypatch, tmp_path, undecided: str, switched: list[int]
) -> None:
    """The target jumps 15 px at frame 2 and is dim there (3.05, 0.305 of the first frame's score); the
    look-alike the fused track holds scores 2.8 (0.28). ANN^SiamFC follows the jump, the fused track
    (memory only) does not: the evidence gains g(0.305) - g(0.28) = 1.21 a frame, the presence nothing
    (g(0.305) < 0). The test lives frames 2-16 (horizon 15): by default the fused track goes on; with
    ``arbitration_undecided="evidence"`` the tracker is handed over on frame 16 and follows the target."""
    start, jumped = START, JUMPED
    world = _parted_world(3.05, 2.8, until=20)
    out, tracker = _track(monkeypatch, tmp_path, world, True, frames=20, arbitration_undecided=undecided)
    centres = _centres(out)
    assert [d.frame for d in tracker.diagnostics if d.switched] == switched
    evidence = [d.evidence for d in tracker.diagnostics if d.evidence is not None]
    step = score_log_likelihood_ratio(0.305) - score_log_likelihood_ratio(0.28)
    assert step == pytest.approx(SCORE_LLR[3] - SCORE_LLR[2]) and SCORE_LLR[3] < 0
    assert evidence == pytest.approx([step * k for k in range(1, 16)])
    end = switched[0] if switched else 20
    assert np.abs(centres[1:end, 0] - start[1]).max() < 1.0
    if switched:
        assert np.abs(centres[end:, 0] - jumped[1]).max() < 1.0


@pytest.mark.parametrize("shadow", ["always", "on_demand"])
def test_tracks_that_meet_again_after_h_f_was_rejected_hand_over_only_when_told_to(
    monkeypatch, tmp_path, shadow: str
) -> None:
    """The dim jump above (1.21 of evidence a frame, no presence) for frames 2-5, then the target is back
    where the fused track is and nothing is left where ANN^SiamFC went: ANN^SiamFC jumps back on frame 6
    and the two tracks meet. The evidence is past log 19 by then (4 or 3 frames: 4.84 or 3.63), so with
    ``arbitration_undecided="evidence"`` the meeting ends the test with a hand-over on frame 6; by default
    it ends it for the fused track."""
    start = START
    world = _parted_world(3.05, 2.8, until=6)
    world.update({t: [(start, 3.05)] for t in range(6, 12)})
    for undecided, switched in (("fused", []), ("evidence", [6])):
        out, tracker = _track(
            monkeypatch, tmp_path, world, True, shadow=shadow, arbitration_undecided=undecided
        )
        assert [d.frame for d in tracker.diagnostics if d.switched] == switched, undecided
        assert max(d.evidence for d in tracker.diagnostics if d.evidence is not None) > np.log(19.0)
        centres = _centres(out)
        assert np.abs(centres[6:, 0] - start[1]).max() < 1.0  # both tracks are back on the target


def test_rule_10_reports_the_likelier_track_while_the_two_are_apart(monkeypatch, tmp_path) -> None:
    """``report="likelier"``. (a) The jump of the hand-over test above: the test's evidence for the shadow
    is positive from frame 2 (0.73), so from frame 2 the box reported is ANN^SiamFC's, on the target,
    four frames before the hand-over (frame 6); the fused track itself is the same as without the rule.
    (b) The look-alike out-scores the target (10.6 against 9.5) 15 px away: ANN^SiamFC takes it, the
    fused track stays; g(1.06) - g(0.95) = -1.53 a frame favours the fused track, so its box is reported,
    box for box the default's, and the test decides for it on frame 3."""
    start, jumped = START, JUMPED
    world = _parted_world(9.5, 8.8)
    plain, _ = _track(monkeypatch, tmp_path, world, arbitrate=True)
    out, own, shadow, tracker = _track_both(monkeypatch, tmp_path, world, report="likelier")
    assert np.array_equal(own, plain)  # the tracks are untouched: only the report changes
    assert np.array_equal(out[2:6], shadow[2:6])
    centres = _centres(out)
    assert [d.frame for d in tracker.diagnostics if d.switched] == [6]
    assert [d.frame for d in tracker.diagnostics if d.reported_shadow] == [2, 3, 4, 5]
    assert np.abs(centres[:2, 0] - start[1]).max() < 1.0
    assert np.abs(centres[2:, 0] - jumped[1]).max() < 1.0  # the shadow's box from frame 2 on
    assert np.array_equal(out[6:], plain[6:]) and np.array_equal(out[:2], plain[:2])
    assert np.abs(plain[2:6, 0] + (plain[2:6, 2] - 1) / 2 - 1 - start[1]).max() < 1.0  # default: behind

    world = _parted_world(10.6, 9.5)
    plain, _ = _track(monkeypatch, tmp_path, world, arbitrate=True)
    out, own, _, tracker = _track_both(monkeypatch, tmp_path, world, report="likelier")
    assert tracker.diagnostics[1].pos_ann[1] > 42 + 20  # ANN^SiamFC took the look-alike
    assert [round(d.evidence, 2) for d in tracker.diagnostics if d.evidence is not None] == [-1.53, -3.06]
    assert not any(d.reported_shadow or d.switched for d in tracker.diagnostics)
    assert np.array_equal(out, plain) and np.array_equal(own, plain)
    with pytest.raises(ValueError, match="report"):
        AdaptiveParams(report="both")
    with pytest.raises(ValueError, match="shadow='always'"):
        AdaptiveParams(report="shadow", shadow="on_demand")


def test_rule_10_minimax_reports_ann_siamfc_on_every_frame_the_tracks_are_apart(monkeypatch, tmp_path):
    """``report="shadow"``. (a) The jump of the hand-over test: apart from frame 2, so ANN^SiamFC's box is
    reported from frame 2 (on the target) until the hand-over on frame 6, as with "likelier". (b) The
    look-alike that out-scores the target: ANN^SiamFC takes it, the fused track stays on the target and
    the test decides for it on frame 3; the minimax report is still ANN^SiamFC's box on every frame they
    are apart (frames 2-11), on the look-alike: the fused track's win is what this form gives up. In both
    the fused track itself is the default's box for box."""
    start, jumped = START, JUMPED
    world = _parted_world(9.5, 8.8)
    plain, _ = _track(monkeypatch, tmp_path, world, arbitrate=True)
    out, own, shadow, tracker = _track_both(monkeypatch, tmp_path, world, report="shadow")
    assert np.array_equal(own, plain)
    assert [d.frame for d in tracker.diagnostics if d.switched] == [6]
    assert [d.frame for d in tracker.diagnostics if d.reported_shadow] == [2, 3, 4, 5]
    assert np.array_equal(out[2:6], shadow[2:6])
    assert np.array_equal(out[6:], plain[6:]) and np.array_equal(out[:2], plain[:2])

    world = _parted_world(10.6, 9.5)
    plain, _ = _track(monkeypatch, tmp_path, world, arbitrate=True)
    out, own, shadow, tracker = _track_both(monkeypatch, tmp_path, world, report="shadow")
    assert np.array_equal(own, plain)
    assert not any(d.switched for d in tracker.diagnostics)
    assert [round(d.evidence, 2) for d in tracker.diagnostics if d.evidence is not None] == [-1.53, -3.06]
    assert [d.frame for d in tracker.diagnostics if d.reported_shadow] == list(range(2, 12))
    assert np.array_equal(out[2:], shadow[2:]) and np.array_equal(out[:2], plain[:2])
    centres, own_centres = _centres(out), _centres(plain)
    assert np.abs(centres[2:, 0] - jumped[1]).max() < 1.0  # reported: the look-alike
    assert np.abs(own_centres[2:, 0] - start[1]).max() < 1.0  # the fused track: the target


def test_rule_10_anchored_reports_ann_siamfc_size_where_the_tracks_agree(monkeypatch, tmp_path) -> None:
    """``report="anchored"`` on the jump of the hand-over test, with ANN^SiamFC's size set 10 % larger
    after the first frame (the sizes of two tracks drift apart, rule 9): on frame 1 the tracks agree and
    the box reported is the fused centre with ANN^SiamFC's size, while the fused track keeps its own;
    frames 2-5 apart: ANN^SiamFC's box; the hand-over on frame 6, and after it one track again."""
    world = _parted_world(9.5, 8.8)
    tracker = _world_tracker(monkeypatch, tmp_path, world, arbitrate=True, report="anchored")
    images = _static_frames(12)
    tracker.init(images[0], FIRST_BOX)
    tracker._shadow.target_sz = tracker._shadow.target_sz * 1.1
    out, own, shadow = [], [], []
    for image in images[1:]:
        out.append(tracker.update(image))
        own.append(tracker.branch.box)
        shadow.append(tracker._shadow.box)
    out, own, shadow = np.array(out), np.array(own), np.array(shadow)  # frames 1-11
    assert own[0, 2:] == pytest.approx(FIRST_BOX[2:]) and shadow[0, 2:] == pytest.approx(1.1 * FIRST_BOX[2:])
    assert out[0, 2:] == pytest.approx(shadow[0, 2:])
    assert out[0, :2] + (out[0, 2:] - 1) / 2 == pytest.approx(own[0, :2] + (own[0, 2:] - 1) / 2)
    assert [d.frame for d in tracker.diagnostics if d.reported_shadow] == [2, 3, 4, 5]
    assert [d.frame for d in tracker.diagnostics if d.switched] == [6]
    assert np.array_equal(out[1:], shadow[1:])  # apart, the hand-over, then one track (its size shared)
    assert np.array_equal(own[5:], shadow[5:])


def test_rule_10_verdict_follows_the_fused_track_only_after_h_s_was_rejected(monkeypatch, tmp_path) -> None:
    """``report="verdict"``. (a) The look-alike out-scores the target (10.6 against 9.5) 15 px away:
    ANN^SiamFC takes it on frame 2, the fused track stays on the target, and the evidence -1.53 a frame
    reaches Wald's lower boundary -log 19 on frame 3. Frame 2 (undecided): ANN^SiamFC's box, as
    "anchored"; frames 3-11 (H_S rejected): the fused track's own box, on the target. (b) The dim jump
    (evidence +1.21 a frame for the shadow, its presence never shown): the test runs out its horizon on
    frame 16 and ends for the fused track without a verdict, so ANN^SiamFC's box is reported on every
    parted frame, 2-19, before and after the horizon. The tracks themselves are the default's in both."""
    start, jumped = START, JUMPED
    world = _parted_world(10.6, 9.5)
    plain, _ = _track(monkeypatch, tmp_path, world, arbitrate=True)
    out, own, shadow, tracker = _track_both(monkeypatch, tmp_path, world, report="verdict")
    assert np.array_equal(own, plain)
    assert [round(d.evidence, 2) for d in tracker.diagnostics if d.evidence is not None] == [-1.53, -3.06]
    assert [d.frame for d in tracker.diagnostics if d.reported_shadow] == [2]
    assert np.array_equal(out[2], shadow[2]) and np.array_equal(out[3:], own[3:])
    centres = _centres(out)
    assert np.abs(centres[2, 0] - jumped[1]) < 1.0 and np.abs(centres[3:, 0] - start[1]).max() < 1.0
    assert tracker._parted_verdict

    world = _parted_world(3.05, 2.8, until=20)
    plain, _ = _track(monkeypatch, tmp_path, world, True, frames=20)
    out, own, shadow, tracker = _track_both(monkeypatch, tmp_path, world, frames=20, report="verdict")
    assert np.array_equal(own, plain)
    assert len([d for d in tracker.diagnostics if d.evidence is not None]) == 15  # frames 2-16
    assert tracker._parted_tested and not tracker._parted_verdict
    assert [d.frame for d in tracker.diagnostics if d.reported_shadow] == list(range(2, 20))
    assert np.array_equal(out[2:], shadow[2:])
    anchored, *_ = _track_both(monkeypatch, tmp_path, world, frames=20, report="anchored")
    assert np.array_equal(out, anchored)


def test_rule_10_verdict_is_cleared_when_ann_siamfc_jumps_to_another_object(monkeypatch, tmp_path) -> None:
    """With ``retest_on_jump``: the look-alike (10.6) is rejected on frame 3 as above, and the fused track's
    box reported from there; on frame 6 the look-alike is gone and ANN^SiamFC jumps 15 px on to a third
    object (10.7), still apart from the fused track: a new parting, so the verdict no longer holds and
    ANN^SiamFC's box is reported on frame 6; the new test rejects it on frame 7 (evidence -1.53, -3.06
    again), and the fused track's box is reported from frame 7."""
    start, third = START, (59.5, 109.5)
    world = _parted_world(10.6, 9.5, until=6)
    world.update({t: [(third, 10.7), (start, 9.5)] for t in range(6, 12)})
    params = {"report": "verdict", "retest_on_jump": True}
    out, own, shadow, tracker = _track_both(monkeypatch, tmp_path, world, **params)
    assert [d.frame for d in tracker.diagnostics if d.reported_shadow] == [2, 6]
    assert [round(d.evidence, 2) for d in tracker.diagnostics if d.evidence is not None] == [-1.53, -3.06] * 2
    centres, shadow_centres = _centres(out), _centres(shadow)
    assert np.abs(shadow_centres[6:, 0] - third[1]).max() < 1.0  # ANN^SiamFC on the third object
    assert np.array_equal(out[6], shadow[6])
    assert np.array_equal(out[3:6], own[3:6]) and np.array_equal(out[7:], own[7:])
    assert np.abs(centres[7:, 0] - start[1]).max() < 1.0


@pytest.mark.parametrize("report", ["shadow", "anchored", "corrected", "midpoint"])
def test_rule_10_minimax_report_is_ann_siamfc_apart_and_the_fused_box_within_the_bumps_reach(
    tmp_path: Path, report: str
) -> None:
    """Random weights on a textured scene, where the tracks part: every frame's reported box is the
    separately run ``siamfc`` tracker's where the tracker says the two are apart; elsewhere ``"shadow"``
    reports the default's box (``report="fused"``), ``"anchored"`` the default's centre with the
    ``siamfc`` tracker's size, and ``"corrected"`` the ``siamfc`` tracker's box moved by the frame's fusion
    correction (the fused peak's cells from the ANN's, times the cell): on frames without one, exactly its
    box; ``"midpoint"`` the mean of the default's and the ``siamfc`` tracker's centres; there the centre
    lies within the bump's reach of ANN^SiamFC's."""
    frames, box, weights = _textured_scene_with_random_weights(
        tmp_path, 20, seed=2, shape=(160, 260), start=(60, 60), velocity=(0, 5)
    )
    expected, _ = build_tracker("siamfc", weights=weights, precision="fp32").track(frames, box)
    fused, _ = build_tracker("htnn_adaptive", weights=weights, precision="fp32", report="fused").track(
        frames, box
    )
    tracker = build_tracker("htnn_adaptive", weights=weights, precision="fp32", record=True, report=report)
    out, _ = tracker.track(frames, box)
    apart = np.array([False] + [d.reported_shadow for d in tracker.diagnostics])
    assert apart.any() and (~apart[1:]).any()  # the case holds both kinds of frame
    assert np.allclose(out[apart], expected[apart], atol=1e-9)
    centre = lambda b: b[:, :2] + (b[:, 2:] - 1) / 2  # noqa: E731
    if report == "shadow":
        assert np.array_equal(out[~apart], fused[~apart])
    else:
        assert np.allclose(out[~apart, 2:], expected[~apart, 2:], atol=1e-9)
    if report == "anchored":
        assert np.allclose(centre(out[~apart]), centre(fused[~apart]), atol=1e-9)
    if report == "midpoint":
        mean = (centre(fused[~apart]) + centre(expected[~apart])) / 2
        assert np.allclose(centre(out[~apart]), mean, atol=1e-9)
        assert np.abs(centre(fused[~apart]) - centre(expected[~apart])).max() > 0.1  # the case tests a mean
    if report == "corrected":
        cells = np.array([(0, 0)] + [np.subtract(d.pos_final, d.pos_ann) for d in tracker.diagnostics])
        moved = centre(out) - centre(expected)  # (x, y) pixels against the grid's (row, col) cells
        still = ~apart & ~cells.any(axis=1)
        assert still[1:].any() and np.allclose(out[still], expected[still], atol=1e-9)
        cell = tracker.branch.params.cell_pixels * tracker.branch.x_sz / tracker.branch.params.instance_sz
        for k in np.flatnonzero(~apart & cells.any(axis=1)):
            assert moved[k] == pytest.approx(cells[k, ::-1] * cell, rel=0.15)  # the scale moves little
    reach_px = np.sqrt(tracker._bump_reach_sq()) * tracker.branch.params.cell_pixels
    reach_px *= max(tracker.branch.x_sz, 1.0) / tracker.branch.params.instance_sz
    gap = np.hypot(*(centre(out) - centre(expected)).T)
    assert gap[~apart].max() <= 1.2 * reach_px  # scales differ by at most one step between the two


@pytest.mark.parametrize(("retest", "switched"), [(False, []), (True, [9])])
def test_a_jump_of_ann_siamfc_after_a_decided_test_is_tested_again_only_when_told_to(
    monkeypatch, tmp_path, retest: bool, switched: list[int]
) -> None:
    """Frames 2-4: a look-alike out-scores the target 15 px away (10.6 against 9.5): ANN^SiamFC takes it,
    the fused track stays, and the test decides for the fused track on frame 3 (-1.53 a frame, as above).
    From frame 5 the look-alike is gone, the target is 17.5 px beyond where it was (9.5) and clutter that
    scores 8.8 is left where the fused track is: ANN^SiamFC jumps onto the target (29 cells, beyond the
    bump's reach), the fused track, whose region does not reach it, stays on the clutter. The two never
    met, so by default the parting is not tested again; with ``retest_on_jump`` the jump starts a new test,
    g(0.95) - g(0.88) = 0.73 a frame, and the tracker is handed over on its fifth frame, frame 9."""
    start, look_alike, target = (59.5, 79.5), (59.5, 94.5), (59.5, 112.0)
    world = {0: [(start, 10.0)], 1: [(start, 10.0)]}
    world.update({t: [(look_alike, 10.6), (start, 9.5)] for t in range(2, 5)})
    world.update({t: [(target, 9.5), (start, 8.8)] for t in range(5, 12)})
    out, tracker = _track(monkeypatch, tmp_path, world, True, retest_on_jump=retest)
    assert [d.frame for d in tracker.diagnostics if d.switched] == switched
    assert [round(d.evidence, 2) for d in tracker.diagnostics[1:3]] == [-1.53, -3.06]
    centres = _centres(out)
    assert np.abs(centres[1:9, 0] - start[1]).max() < 1.0
    if switched:
        step = SCORE_LLR[9] - SCORE_LLR[8]
        assert [d.evidence for d in tracker.diagnostics[4:9]] == pytest.approx(
            [step * k for k in range(1, 6)]
        )
        assert np.abs(centres[9:, 0] - target[1]).max() < 1.0
    else:
        assert np.abs(centres[9:, 0] - start[1]).max() < 1.0
