"""ANN^SiamFC's own track beside the fused one: the sequential test between them and the box reported."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch
from scipy import stats

from htnn.adaptive.comparison import (
    SCORE_LLR,
    SCORE_LLR_EDGES,
    TrackArbiter,
    score_log_likelihood_ratio,
    score_log_likelihood_ratio_table,
)
from htnn.fusion import normalise_ann_response
from htnn.siamfc import SiamNet
from htnn.siamfc.branch import AnnFrame, SiamFCBranch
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
    H_F but none against H_0 (neither on the target), so it is never handed the tracker: the test runs
    out its horizon undecided."""
    A = np.log(19.0)
    for shadow, fused, verdict in ((9.5, 5.5, "shadow"), (5.5, 9.5, "fused")):
        arbiter = TrackArbiter(reference=10.0, threshold=A, horizon=50)
        assert [arbiter.step(shadow, fused) for _ in range(2)] == [None, verdict]
        g_s, g_f = score_log_likelihood_ratio(shadow / 10), score_log_likelihood_ratio(fused / 10)
        assert arbiter.evidence == pytest.approx(2 * (g_s - g_f))
    neither = TrackArbiter(reference=10.0, threshold=A, horizon=6)
    assert [neither.step(3.5, 0.5) for _ in range(6)] == [None] * 5 + ["undecided"]
    assert neither.evidence > A and neither.presence == 0.0
    with pytest.raises(ValueError, match="reference"):
        TrackArbiter(reference=0.0, threshold=A, horizon=6)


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


def _world_tracker(monkeypatch, tmp_path: Path, world, arbitrate: bool, **params):
    """htnn_adaptive (random weights) seeing ``world`` through the stand-in response."""
    monkeypatch.setattr(SiamFCBranch, "respond", _world_respond(world))
    torch.manual_seed(0)
    weights = tmp_path / "random.pth"
    torch.save(SiamNet().state_dict(), weights)
    return build_tracker(
        "htnn_adaptive", weights=weights, record=True, precision="fp32",
        nu_A=0.0, nu_M=0.0, nu_AM=0.0,  # a CANN with memory only: the fused track cannot follow a jump
        redetect=False, adapt_lambda=False, velocity_transport=False, arbitrate=arbitrate,
        **params,
    )  # fmt: skip


def _track_both(monkeypatch, tmp_path: Path, world, frames: int = 12, arbitrate: bool = True, **params):
    """Frame by frame: the boxes reported, the fused track's own and ANN^SiamFC's (None without it)."""
    tracker = _world_tracker(monkeypatch, tmp_path, world, arbitrate, **params)
    images = _static_frames(frames)
    tracker.init(images[0], FIRST_BOX)
    reported, own, shadow = [FIRST_BOX], [FIRST_BOX], [FIRST_BOX]
    for image in images[1:]:
        reported.append(tracker.update(image))
        own.append(tracker.branch.box)
        shadow.append(tracker.comparison.shadow.box if tracker.comparison else None)
    return np.array(reported), np.array(own), shadow, tracker


def _track(monkeypatch, tmp_path: Path, world, arbitrate: bool, frames: int = 12, **params):
    """The fused track's own boxes (what the test decides about) and the tracker."""
    _, own, _, tracker = _track_both(monkeypatch, tmp_path, world, frames, arbitrate, **params)
    return own, tracker


def test_the_shadow_track_takes_over_when_the_target_jumped_beyond_the_cann(monkeypatch, tmp_path) -> None:
    """The target (score 10 on frame 1, the reference) jumps 15 px (25 cells, beyond the bump's 7.7) at
    frame 2 and scores 9.5 there; a look-alike (8.8) stays where it was. The ANN chooses the target (its
    S_A is 4 % higher); the CANN's bump (lambda 0.92) keeps the fused estimate on the look-alike, and
    without the comparison it stays there. With it, ANN^SiamFC's own track follows the jump at frame 2,
    the tracks part and the test starts: each frame adds g(0.95) - g(0.88) = 2.19 - 1.46 = 0.73 to the
    evidence, which passes log 19 on the fifth, frame 6."""
    start, jumped = START, JUMPED
    world = _parted_world(9.5, 8.8)
    out, tracker = _track(monkeypatch, tmp_path, world, arbitrate=False)
    centres = _centres(out)
    assert np.abs(centres[1:, 0] - start[1]).max() < 1.0  # held on the look-alike throughout
    assert tracker.diagnostics[1].pos_ann[1] > 42 + 20  # while the ANN itself chose the jumped target

    out, tracker = _track(monkeypatch, tmp_path, world, arbitrate=True)
    centres = _centres(out)
    last = 6
    assert [d.frame for d in tracker.diagnostics if d.switched] == [last]  # five steps
    evidence = [d.evidence for d in tracker.diagnostics if d.evidence is not None]
    step = SCORE_LLR[9] - SCORE_LLR[8]
    assert evidence == pytest.approx([step * k for k in range(1, 6)])
    assert np.abs(centres[1:last, 0] - start[1]).max() < 1.0
    assert np.abs(centres[last:, 0] - jumped[1]).max() < 1.0
    assert np.abs(centres[last:, 1] - jumped[0]).max() < 1.0


def test_a_transient_distractor_is_tested_and_rejected(monkeypatch, tmp_path) -> None:
    """A distractor (score 10.6) flashes 15 px away on frame 1 only; the target (10) stays put. The ANN
    takes the flash, fusion does not, and the flash becomes a shadow track. On frame 2 the shadow, a
    SiamFC track, finds only the target in its region and jumps back onto it; the two tracks meet, which
    ends the test, and the fused track, which never moved, goes on: boxes identical to the tracker
    without the comparison (ANN^SiamFC took the flash itself on frame 1: tested there, back with the
    fused track on frame 2)."""
    start, flash = (59.5, 79.5), (59.5, 94.5)
    world = {0: [(start, 10.0)], 1: [(start, 10.0), (flash, 10.6)]}
    world.update({t: [(start, 10.0)] for t in range(2, 12)})
    plain, _ = _track(monkeypatch, tmp_path, world, arbitrate=False)
    out, tracker = _track(monkeypatch, tmp_path, world, arbitrate=True)
    assert not any(d.switched for d in tracker.diagnostics)
    assert tracker.diagnostics[0].pos_ann[1] > 42 + 20  # the ANN took the flash on frame 1
    assert np.allclose(out, plain)
    assert tracker.comparison.arbiter is None  # the test ended
    assert [d.evidence is not None for d in tracker.diagnostics[:3]] == [True, False, False]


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


@pytest.mark.slow
def test_the_shadow_is_ann_siamfc_itself(tmp_path: Path) -> None:
    """The shadow track reproduces the ``siamfc`` tracker box for box (random weights on a textured scene,
    so the two trackers do part)."""
    frames, box, weights = _textured_scene_with_random_weights(tmp_path, 10)
    siamfc = build_tracker("siamfc", weights=weights, precision="fp32")
    expected, _ = siamfc.track(frames, box)
    tracker = build_tracker("htnn_adaptive", weights=weights, precision="fp32")
    tracker.init(frames[0], box)
    shadow_boxes = [box]
    for frame in frames[1:]:
        tracker.update(frame)
        shadow_boxes.append(tracker.comparison.shadow.box)
    assert np.allclose(np.array(shadow_boxes), expected, atol=1e-9)


def test_a_dim_shadow_that_never_shows_the_target_is_not_handed_the_tracker(monkeypatch, tmp_path) -> None:
    """The target jumps 15 px at frame 2 and is dim there (3.05, 0.305 of the first frame's score); the
    look-alike the fused track holds scores 2.8 (0.28). ANN^SiamFC follows the jump, the fused track
    (memory only) does not: the evidence gains g(0.305) - g(0.28) = 1.21 a frame, the presence nothing
    (g(0.305) < 0). The test lives frames 2-16 (horizon 15) and ends undecided: the fused track goes on."""
    start = START
    world = _parted_world(3.05, 2.8, until=20)
    out, tracker = _track(monkeypatch, tmp_path, world, True, frames=20)
    centres = _centres(out)
    assert not any(d.switched for d in tracker.diagnostics)
    evidence = [d.evidence for d in tracker.diagnostics if d.evidence is not None]
    step = score_log_likelihood_ratio(0.305) - score_log_likelihood_ratio(0.28)
    assert step == pytest.approx(SCORE_LLR[3] - SCORE_LLR[2]) and SCORE_LLR[3] < 0
    assert evidence == pytest.approx([step * k for k in range(1, 16)])
    assert np.abs(centres[1:, 0] - start[1]).max() < 1.0


def test_tracks_that_meet_again_end_the_test_for_the_fused_track(monkeypatch, tmp_path) -> None:
    """The dim jump above (1.21 of evidence a frame, no presence) for frames 2-5, then the target is back
    where the fused track is and nothing is left where ANN^SiamFC went: ANN^SiamFC jumps back on frame 6
    and the two tracks meet. The evidence is past log 19 by then (4.84), but H_0 was never rejected, so
    the meeting ends the test without a hand-over."""
    start = START
    world = _parted_world(3.05, 2.8, until=6)
    world.update({t: [(start, 3.05)] for t in range(6, 12)})
    out, tracker = _track(monkeypatch, tmp_path, world, True)
    assert not any(d.switched for d in tracker.diagnostics)
    assert max(d.evidence for d in tracker.diagnostics if d.evidence is not None) > np.log(19.0)
    centres = _centres(out)
    assert np.abs(centres[6:, 0] - start[1]).max() < 1.0  # both tracks are back on the target


def test_where_the_tracks_agree_the_fused_centre_is_reported_with_ann_siamfc_size(monkeypatch, tmp_path):
    """The jump of the hand-over test, with ANN^SiamFC's size set 10 % larger after the first frame (the
    sizes of two tracks drift apart): on frame 1 the tracks agree and the box reported is the fused
    centre with ANN^SiamFC's size, while the fused track keeps its own; frames 2-5 apart and undecided:
    ANN^SiamFC's box; the hand-over on frame 6, and after it one track again."""
    world = _parted_world(9.5, 8.8)
    tracker = _world_tracker(monkeypatch, tmp_path, world, arbitrate=True)
    images = _static_frames(12)
    tracker.init(images[0], FIRST_BOX)
    shadow_branch = tracker.comparison.shadow
    shadow_branch.target_sz = shadow_branch.target_sz * 1.1
    out, own, shadow = [], [], []
    for image in images[1:]:
        out.append(tracker.update(image))
        own.append(tracker.branch.box)
        shadow.append(tracker.comparison.shadow.box)
    out, own, shadow = np.array(out), np.array(own), np.array(shadow)  # frames 1-11
    assert own[0, 2:] == pytest.approx(FIRST_BOX[2:]) and shadow[0, 2:] == pytest.approx(1.1 * FIRST_BOX[2:])
    assert out[0, 2:] == pytest.approx(shadow[0, 2:])
    assert out[0, :2] + (out[0, 2:] - 1) / 2 == pytest.approx(own[0, :2] + (own[0, 2:] - 1) / 2)
    assert [d.frame for d in tracker.diagnostics if d.reported_shadow] == [2, 3, 4, 5]
    assert [d.frame for d in tracker.diagnostics if d.switched] == [6]
    assert np.array_equal(out[1:], shadow[1:])  # apart, the hand-over, then one track (its size shared)
    assert np.array_equal(own[5:], shadow[5:])


def test_after_h_s_is_rejected_the_fused_track_is_reported(monkeypatch, tmp_path) -> None:
    """(a) The look-alike out-scores the target (10.6 against 9.5) 15 px away: ANN^SiamFC takes it on
    frame 2, the fused track stays on the target, and the evidence -1.53 a frame reaches Wald's lower
    boundary -log 19 on frame 3. Frame 2 (undecided): ANN^SiamFC's box; frames 3-11 (H_S rejected): the
    fused track's own box, on the target. (b) The dim jump (evidence +1.21 a frame for the shadow, its
    presence never shown): the test runs out its horizon on frame 16 and ends for the fused track without
    rejecting H_S, so ANN^SiamFC's box is reported on every parted frame, 2-19, before and after the
    horizon. The tracks themselves are the same as without the comparison's report in both."""
    start, jumped = START, JUMPED
    world = _parted_world(10.6, 9.5)
    out, own, shadow, tracker = _track_both(monkeypatch, tmp_path, world)
    shadow = np.array(shadow)
    assert [round(d.evidence, 2) for d in tracker.diagnostics if d.evidence is not None] == [-1.53, -3.06]
    assert [d.frame for d in tracker.diagnostics if d.reported_shadow] == [2]
    assert np.array_equal(out[2], shadow[2]) and np.array_equal(out[3:], own[3:])
    centres = _centres(out)
    assert np.abs(centres[2, 0] - jumped[1]) < 1.0 and np.abs(centres[3:, 0] - start[1]).max() < 1.0
    assert tracker.comparison.rejected

    world = _parted_world(3.05, 2.8, until=20)
    out, own, shadow, tracker = _track_both(monkeypatch, tmp_path, world, frames=20)
    shadow = np.array(shadow)
    assert len([d for d in tracker.diagnostics if d.evidence is not None]) == 15  # frames 2-16
    assert tracker.comparison.tested and not tracker.comparison.rejected
    assert [d.frame for d in tracker.diagnostics if d.reported_shadow] == list(range(2, 20))
    assert np.array_equal(out[2:], shadow[2:])
    assert np.abs(_centres(own)[1:, 0] - start[1]).max() < 1.0  # the fused track stayed


@pytest.mark.slow
def test_the_report_is_ann_siamfc_apart_and_the_fused_centre_within_the_bumps_reach(tmp_path: Path) -> None:
    """Random weights on a textured scene, where the tracks part: every frame's reported box is the
    separately run ``siamfc`` tracker's where the tracker says it reported ANN^SiamFC's; on the frames the
    tracks agree, it has the ``siamfc`` tracker's size and the fused track's centre, which lies within the
    bump's reach of ANN^SiamFC's."""
    frames, box, weights = _textured_scene_with_random_weights(
        tmp_path, 20, seed=2, shape=(160, 260), start=(60, 60), velocity=(0, 5)
    )
    expected, _ = build_tracker("siamfc", weights=weights, precision="fp32").track(frames, box)
    tracker = build_tracker("htnn_adaptive", weights=weights, precision="fp32", record=True)
    tracker.init(frames[0], box)
    out, own = [box], [box]
    for frame in frames[1:]:
        out.append(tracker.update(frame))
        own.append(tracker.branch.box)
    out, own = np.array(out), np.array(own)
    reported = np.array([False] + [d.reported_shadow for d in tracker.diagnostics])
    parted = np.array([False] + [d.parted or d.switched for d in tracker.diagnostics])
    assert reported.any() and (~parted[1:]).any()  # the case holds both kinds of frame
    assert np.allclose(out[reported], expected[reported], atol=1e-9)
    centre = lambda b: b[:, :2] + (b[:, 2:] - 1) / 2  # noqa: E731
    agreed = ~parted
    assert np.allclose(out[agreed, 2:], expected[agreed, 2:], atol=1e-9)
    assert np.allclose(centre(out[agreed]), centre(own[agreed]), atol=1e-9)
    reach_px = np.sqrt(tracker.reach_sq) * tracker.branch.params.cell_pixels
    reach_px *= max(tracker.branch.x_sz, 1.0) / tracker.branch.params.instance_sz
    gap = np.hypot(*(centre(out) - centre(expected)).T)
    assert gap[agreed].max() <= 1.2 * reach_px  # scales differ by at most one step between the two


def test_a_parting_already_tested_is_not_tested_again_while_the_tracks_stay_apart(monkeypatch, tmp_path):
    """Frames 2-4: a look-alike out-scores the target 15 px away (10.6 against 9.5): ANN^SiamFC takes it,
    the fused track stays, and the test decides for the fused track on frame 3 (-1.53 a frame, as above).
    From frame 5 the look-alike is gone, the target is 17.5 px beyond where it was (9.5) and clutter that
    scores 8.8 is left where the fused track is: ANN^SiamFC jumps onto the target, the fused track, whose
    region does not reach it, stays on the clutter. The two never met, so the parting is not tested again
    and the fused track stays where it is."""
    start, look_alike, target = (59.5, 79.5), (59.5, 94.5), (59.5, 112.0)
    world = {0: [(start, 10.0)], 1: [(start, 10.0)]}
    world.update({t: [(look_alike, 10.6), (start, 9.5)] for t in range(2, 5)})
    world.update({t: [(target, 9.5), (start, 8.8)] for t in range(5, 12)})
    out, tracker = _track(monkeypatch, tmp_path, world, True)
    assert not any(d.switched for d in tracker.diagnostics)
    assert [round(d.evidence, 2) for d in tracker.diagnostics[1:3]] == [-1.53, -3.06]
    assert all(d.evidence is None for d in tracker.diagnostics[3:])
    assert np.abs(_centres(out)[1:, 0] - start[1]).max() < 1.0
