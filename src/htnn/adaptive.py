"""Adaptive fusion (``htnn_adaptive``): lambda per frame from the paper's fusion theory, a motion cue
that ignores camera motion, and a CANN state carried with the predicted displacement. The fixed-parameter
``htnn`` is untouched; this only runs when :class:`AdaptiveParams` is set on the pipeline config.

Rule 1: lambda from the MSE-optimal convex weight, estimated online.
    For x_H = lam x_A + (1 - lam) x_C, the MSE (paper Eq. hybrid_mse) is minimised by
        lam* = 1 - (s_A - s_AC) / E|D|^2,     D := x_A - x_C,
    because E|D|^2 = |Bias_C|^2 + s_A + s_C - 2 s_AC and the numerator of Eq. lambda_star is
    E|D|^2 - (s_A - s_AC). In the continuous-time model this is exactly Eq. ct_lambda_star: there
    E D = tau_ct v and Var D = 2 sigma_A^2 eta tau_ct / (1 + eta tau_ct), so lam* = |E D|^2 / E|D|^2.
    E|D|^2 is observed each frame (the ANN argmax against the CANN's peak on the shared grid). The term
    q = s_A - s_AC (the ANN fluctuation the CANN does not share) follows from the one-step model with the
    grid recentred on each estimate (SPEC section 3): x_C = x_A - alpha (x_A - c) + ..., so
    q = alpha s_A, with alpha the CANN's residual (lag) fraction. Both factors are estimated online:
    alpha by regressing D on the ANN displacement d_A = x_A - c (the lag is alpha d_A: the one-step
    analysis' finite-response bias, which grows toward 1 once d_A leaves the bump width a), and s_A from
    second differences of the ANN's own image-space track. For x_A,t = x_t + e_t with white e, a second
    difference at any lag k, e_t - 2 e_(t-k) + e_(t-2k), has mean square 6 s_A; the target's own motion
    adds to it, and under the discrete white-acceleration model (v_t = v_(t-1) + w_t, the standard
    nearly-constant-velocity model) it adds sigma_w^2 at lag 1 and 6 sigma_w^2 at lag 2. The two lags
    separate the terms: s_A = (6 m_1 - m_2) / 30, sigma_w^2 = (m_2 - m_1) / 5 (m_k: mean square of the
    lag-k second difference), clipped at 0 (``fluctuation="two_lag"``). The default, the lag-1 value
    m_1 / 6 (``"one_lag"``), counts the target's acceleration as ANN noise too, so it overstates s_A and
    leans toward the CANN; measured on the 200 generated training sequences the unbiased two-lag value
    moved lam toward the ANN and gave up the gains (adaptive - SiamFC Pr / SR +0.4 / +0.2 with one_lag,
    -0.1 / -0.2 with two_lag; ``docs/results/adaptive/README.md``), so the overstatement is kept as a
    deliberate prior toward the CANN's smoothing. Fast motion or sparse frames make the lag dominate
    E|D|^2 and push lam toward 1; jitter of the ANN around a slow target pulls it toward the CANN.

Rule 2: estimate weight -> map weight.
    HTNN fuses maps, not coordinates. Near two peaks of curvature widths w_A, w_C (peak 1 each), the argmax
    of lam_map S_A + (1 - lam_map) S_C is the precision-weighted mean of the peak positions, i.e. the
    estimate blend with lam_est = lam_map w_A^-2 / (lam_map w_A^-2 + (1 - lam_map) w_C^-2) (second-order
    Taylor expansion). Inverted: lam_map = lam_est w_A^2 / (lam_est w_A^2 + (1 - lam_est) w_C^2), with
    both widths measured on this frame's maps (a sharp ANN peak needs less map weight for the same pull).
    The paper's lam = 0.92 is used until ``warmup`` frames have been seen and the result is kept in
    [lam_min, lam_max].

Rule 1 before its statistics exist (``warmup_lam``).
    For the first ``warmup`` frames there is no E|D|^2 or s_A to estimate lam* from, and the weight is a
    prior. The CANN starts as a bump on the initial box with no motion history, so on those frames it is
    pure lag: in the one-step model alpha = 1 and D = d_A (the whole displacement), which makes
    lam* = 1 - s_A / (|v|^2 + s_A): close to 1 for any target that moves by more than the ANN's own
    scatter per frame, and the CANN's smoothing has nothing to offer before it has followed the target
    once. ``warmup_lam=None`` keeps the paper's lambda there (the fixed HTNN's behaviour); 1.0, the
    default, hands those frames to the ANN alone. With the paper's lambda the first frames of a fast
    target are HTNN's lag, and it shows where the adaptive tracker first parts from ANN^SiamFC: on the
    generated training split its centre was the farther from the ground truth at 74 of 120 such onsets
    (sign test p = 0.013); with this prior and rule 7 at 50 of 93 (p = 0.53;
    ``htnn compare --divergence``).

Rule 4: re-detection beyond the CANN's reach.
    The CANN's pull toward a remote peak is gated by its overlap with the bump (paper Eq.
    remote_peak_pull): it vanishes once the peak is farther than about sqrt(w_A^2 + 2 a^2) from the bump
    centre. That suppresses transient distractors, and it also stops HTNN from re-acquiring a target the
    ANN has found again after a loss (SiamFC recovers by such jumps; HTNN, as measured on MotorRolling,
    does not). The CANN carries no evidence about a location it cannot reach, so there the choice is the
    ANN's alone: when the ANN peak lies beyond that reach from the fused estimate and its raw score above
    the map's median exceeds the fused location's by the factor ``jump_ratio``, the ANN peak is taken.

Rule 5: the scale at the fused location.
    SiamFC takes the scale and the position from one joint argmax of the penalised responses over (scale,
    cell). Once fusion puts the target at a cell other than the ANN's peak, the scale that best explains
    the target there is the conditional argmax over scales of the penalised response at that cell; the
    joint argmax would size the box after whatever the ANN peak sits on (a distractor, or a position the
    fusion rejected). Where the fused cell is the ANN's peak nothing changes, so this reduces to SiamFC.
    Measured on the tuning subset it lowered Pr and SR, so it is available (``rescale=True``) but off.

Rule 3: camera-motion compensation of the motion cue.
    The global translation between consecutive frames (phase correlation of the downscaled frames under a
    flat-top Tukey taper, with the target's neighbourhood, twice its size, filled with the frame mean, so
    the background alone decides) is removed before differencing: the previous frame
    is cropped at centre - shift, so static background cancels and only independently moving things (the
    target) light up M. Shifts with a weak correlation peak (``align_min_response``) are ignored.
    A camera also zooms: a zoom change of z per frame moves a background pixel at distance r from the crop
    centre by z r, which the translation leaves in M, most at the crop's border and at low frame rates.
    ``align_model="affine"`` refines the shift to the affine map W with prev(W p) ~ cur(p) by maximising
    the enhanced correlation coefficient (OpenCV's ECC, target masked as above, started from the shift),
    and crops the previous frame through W; a map that fails to converge or leaves [0.8, 1.25] in scale
    falls back to the shift. Measured worse on the generated training split (camera-motion group and
    overall), so the translation stays the default.

Rule 6: illumination-compensated motion cue.
    The paper's M = |I_k - I_(k-1)| also lights up wherever the illumination changes: under a global
    change of exposure or lighting, I_k = g I_(k-1) + b, every textured pixel differs by
    |(g - 1) I_(k-1) + b|, and the drive nu_M M + nu_AM R M pulls the CANN toward bright clutter. The
    previous crop is therefore matched to the current one photometrically before differencing, as rule 3
    matches it geometrically: I'_(k-1) = mu_k + (sigma_k / sigma_(k-1)) (I_(k-1) - mu_(k-1)), with means
    and standard deviations over the background (pixels inside the image in both crops, the target's box
    left out, as its own motion is the signal). Under a gain/offset change this cancels exactly; with
    constant lighting the moments agree and M is the paper's. Moments (not a regression of I_k on
    I_(k-1)) because a regression shrinks the gain toward 0 wherever the background content changes, and
    M would become the image's own contrast. The gain is kept in [1/4, 4]. Measured, it does not remove
    the loss of the illumination group on the generated training split (the loss is not the motion
    cue's), so it is off (``photometric=True`` turns it on).

Rule 7: transport of the CANN state by the predicted displacement.
    The state lives on a grid recentred on each estimate (SPEC section 3), so it carries the target's
    position but not its motion: a target displaced by d between frames meets a bump still at the old
    position, and the one-step analysis gives a lag that grows with |d| / a and becomes total once d
    leaves the bump's reach. Part of d is known before the frame is integrated: the camera's translation
    (rule 3 measures it) moves a target at rest in the world by exactly that amount, and under the
    nearly-constant-velocity model the target's own motion is predicted by its recent velocity. Rule 7
    moves U by the predicted displacement, in whole cells, before the CANN integrates the frame
    (``camera_transport``: the camera shift; ``velocity_transport``: plus the target's own velocity, an
    EMA with time constant ``velocity_memory`` frames of the decoded displacement less the camera
    shift), so the CANN only has to absorb the prediction error (tested: behind a 10-cell pan the bump
    stays put without the transport and sits on the target with it; a target crossing the scene at 11
    cells per frame is caught within a few frames). The transport only matters where the drive is weak
    or overlaps the bump: a strong remote drive re-forms the bump at the drive's peak in any case. Both
    parts are on by default (measured with the warm-up prior: the fast-motion group of the generated
    validation split moves from -2.4 / -2.5 to +0.1 / -0.1 Pr / SR against ANN^SiamFC).

Rule 8: a sequential test between the fused track and ANN^SiamFC's own track (``arbitrate``).
    Fusion (and rule 4) decide between two remote peaks on one frame's evidence, and the CANN then holds
    whichever was chosen: a wrong rejection of the ANN's choice persists, because once the two tracks are
    a search region apart the fused tracker no longer sees the other peak, while SiamFC, where it took a
    wrong peak, can jump back. Two trackers that share the ANN branch also part without any rejection: a
    sub-cell difference in where their regions are cropped is enough, on a weak response with two peaks,
    to send them to different peaks. So the decision is made sequential, against ANN^SiamFC itself:
    ``shadow="always"`` (the default) runs a SiamFC branch on the same template beside the fused tracker
    from the first frame, updated by the ANN alone (box for box the ``siamfc`` tracker; where its state
    equals the fused tracker's, this frame's response is shared), and a test starts whenever the two
    centres are farther apart than the bump's reach sqrt(2) a (Eq. remote_peak_pull), once per parting.
    ``shadow="on_demand"`` starts a shadow only where fusion or rule 4 overrules the ANN's choice on the
    fused tracker's own region by more than that reach (the shadow starts at the alternative: the ANN's
    choice, or the fused one where rule 4 jumped), so the ANN runs twice only while it lives; it misses
    the partings that need no overruling. Each frame gives a raw score per track, r_S at the shadow's peak
    and r_F, the best within the bump's reach of the fused choice, both as fractions of the first frame's
    peak. Three hypotheses: H_S (the target is on the shadow track, the fused track is elsewhere), H_F
    (the reverse) and H_0 (neither: the target is occluded or out of view). With g(r) = log p(r | on the
    target) / p(r | elsewhere) and frames taken as independent, the log-likelihood ratios after t frames
    are sum (g(r_S) - g(r_F)) for H_S against H_F and sum g(r_S) for H_S against H_0; the latter is run
    as Page's CUSUM (reset at 0), since the shadow may only find the target after a few frames. Wald's
    test hands the tracker to the shadow once both pass A = log((1 - beta) / alpha) (log 19 for
    alpha = beta = 0.05): its centre and size, with the CANN restarted as a bump there, as at
    initialisation, and no velocity. The first ratio falling to -A, ``arbitration_horizon`` frames
    without a decision, or the two tracks meeting again within the bump's reach end the test and the
    fused track goes on. g is not assumed: the equal-variance Gaussian model would make it linear (the
    test would threshold the summed score difference), but measured it rises from -3.4 at r < 0.1 to
    +2.2 at 0.9-1.0 and falls again above 1.1, where distractors that out-score the template live; it is
    calibrated per bin of 0.1 on ANN^SiamFC's frames of the generated validation split (``SCORE_LLR``).
    H_0 is what keeps a shadow on clutter from taking over a fused track whose own score collapses while
    the target deforms or leaves the view.
    The reference of the score fractions (``score_reference``). "first": the first frame's peak, as
    above. A target's own score decays as its appearance drifts from the template (measured on the
    tuning splits: to 0.3-0.6 of the first frame's within 50 frames), and with a fixed reference a well
    tracked target then falls in bins of g that say "elsewhere": H_0 is never rejected and the shadow
    never takes over, however far the evidence of H_S against H_F has gone. "agreed": the median score of
    the fused track over its last ``reference_frames`` frames where the two tracks agreed (within the
    bump's reach), frozen when a test starts: the last evidence both trackers shared about what the target
    scores now; a median so that a few agreed frames on a distractor do not set it. g is then a different
    function of the fraction and is calibrated for that reference (``SCORE_LLR_AGREED``): on ANN^SiamFC's
    frames, each frame t scored against the median of the frames [p - K, p) before every test start p
    within the horizon before t whose K frames held the target (median IoU >= 0.5), weighted
    1 / (number of such p) so that each frame counts once. Measured worse than "first" (the agreed
    frames include occlusions, whose low scores make clutter look like the target): off.
    Rule 8 ending undecided (``arbitration_undecided``). Wald's test of H_S against H_F may pass A while
    H_0 is never rejected (a shadow merely less unlikely than a collapsing fused track); at the horizon, or
    where the two tracks meet again, the test then ends for the fused track. ``"evidence"`` decides such a
    test as a truncated SPRT does, by its statistic: H_F rejected, the shadow takes over. Measured on the
    four tuning splits (660 sequences): 7 change, -10.0 Pr / -0.9 SR points summed over them: off.
    A re-test after a jump (``retest_on_jump``). A test that ended for the fused track was about the pair
    of objects the two tracks were on; where ANN^SiamFC's track then jumps beyond the bump's reach in one
    frame (its own peak farther than sqrt(2) a cells from its grid centre: a re-detection), it is on
    another object and the parting is tested again. Without it, a re-acquisition by ANN^SiamFC after a
    rejected look-alike is never tested while the two stay apart (diagnosed on Synth_Val_000019 of the long
    validation split: -13.5 Pr against ANN^SiamFC, 71.6 / 69.7 with the re-test, ANN^SiamFC 77.4 / 76.1).

Rule 9: ANN^SiamFC's size while the two tracks agree (``share_size``). The shared state space of the
    two branches is the target's position; its size is not fused at all, it is the ANN's scale search
    (three scales, Eq. scale_select) on the tracker's own crops. Two trackers whose centres differ by a
    pixel crop different regions, and where the scale search is near a tie the chosen scales differ; the
    damped size update integrates those choices, so the sizes random-walk apart with nothing to choose
    between them (diagnosed on Surfer, a reported sequence, fp32: on frame 331 the fused box is 25 x 28
    against ANN^SiamFC's 31 x 35, ground truth 42 x 42, centres 5-7 px from the truth for both; -9.8 SR
    at -0.3 Pr over the sequence). While the tracks agree the fused tracker takes the shadow's size after
    each frame, so against ANN^SiamFC the two differ by position only, which is what fusion is about;
    apart, each keeps its own (a size from another region would be wrong for this one). Measured worse
    on the generated validation split (fp32: -0.4 / -0.3 Pr / SR against the default, 27 of 200 sequences
    changed, 13 lower and 4 higher in Pr; box for box ANN^SiamFC's on 170 sequences against the
    default's 165): off.

Rule 10: report the likelier track while the two are apart (``report``).
    Rule 8 commits: a hand-over restarts the CANN on the shadow, and deciding for the fused track ends the
    test for this parting, so both need Wald's boundaries. The box the tracker reports on a frame commits
    to nothing, and can follow the test's posterior frame by frame: with equal priors for H_S and H_F at
    the parting (the onsets are unbiased; rule 1's warm-up prior) and the test's own model (frames
    independent, g per frame), P(H_S | scores) > P(H_F | scores) exactly when the evidence sum g(r_S) -
    g(r_F) since the parting is above 0. ``"likelier"`` reports ANN^SiamFC's box on the frames where the
    two tracks are apart and that evidence (the live test's, or the last one of this parting's ended
    test) is positive, the fused track's box everywhere else; both tracks go on as they are. Under H_0
    neither report is right, so the choice costs nothing there. Measured on the four tuning splits: -0.17
    / +0.07 Pr / SR against the default (the sum of the splits' mean differences; 46 of 660 sequences
    change, 36 of them to ANN^SiamFC's Pr): the sign of the evidence early in a parting is not reliable
    enough to choose a box by: off.
    The minimax form (``"shadow"``, sixteenth session): ANN^SiamFC's box on every frame the two tracks are
    apart, whatever the evidence. The issue's criterion is a worst case against ANN^SiamFC (at least its
    Pr and SR in every setting), not an expected gain. On a frame where the tracks agree the two boxes lie
    within the bump's reach of each other; on a frame where they are apart, reporting the fused box risks
    the frame's whole credit against ANN^SiamFC when H_S holds and gains it when H_F holds, and reporting
    ANN^SiamFC's box has regret 0 against it under every hypothesis: the report that minimises the worst
    case against that baseline. The fused track keeps its place where motion is continuous (the tracks
    agree, the CANN's smoothing is what is reported) and rule 8's hand-over still restarts it on the
    shadow; what is given up is the fused track's wins while apart (a look-alike ANN^SiamFC follows).
    ``"anchored"`` carries the same argument to the size, which is not in the two branches' shared state
    space (rule 9: it is the ANN's scale search on each tracker's own crops, and two tracks a pixel apart
    random-walk to different sizes with nothing to choose between them): where the tracks agree the box
    reported is the fused centre with ANN^SiamFC's size, so against ANN^SiamFC the report differs by the
    fusion's position correction only, less than the bump's reach; unlike rule 9 the fused track keeps
    its own size. Valid with ``shadow="always"`` only (the on-demand shadow does not exist on every
    parting). The default from the sixteenth to the twentieth session (declared rule: on both tuning splits no
    frame-rate or camera group more than half a point below ANN^SiamFC, worst group -0.11 against the previous
    default's -0.41, +0.21 / +0.12 Pr / SR summed against ANN^SiamFC; worst single sequence -2.0 / -2.5
    against the previous default's -24.5 / -30.0; against the previous default itself -0.74 / -0.62 summed,
    the long split's partings it won given up: ``docs/results/adaptive/README.md``); ``report="fused"`` gave
    the previous default.
    ``"corrected"`` (seventeenth session): where the tracks agree, "anchored"'s centre still differs from
    ANN^SiamFC's by more than the frame's fusion correction: each track crops around its own last estimate,
    so the two ANN peaks differ and the gap random-walks within the bump's reach (diagnosed on reported
    sequences, fp32, factor 1: on agreed frames the fused peak is off the ANN's on 10-30 % of frames, by
    1-3 cells, but the two centres differ by 1.0-2.7 px on average; on Surfer the fused centre is the
    farther from the ground truth on 302 of 364 agreed frames). "corrected" reports ANN^SiamFC's box moved
    by this frame's correction alone, (fused peak - ANN peak) cells times the cell: ANN^SiamFC's box
    exactly on every frame the fusion does not move the peak. Measured on the two tuning splits under a
    declared rule: ANN^SiamFC to a tenth of a point (+0.01 / -0.04 and -0.09 / -0.07 Pr / SR), below the
    default (-0.28 / -0.23 summed): the default's gain there is the fused track's own crops, not the
    frame's correction (``docs/results/adaptive/README.md``, Tuning, "Seventeenth session"): off.
    ``"midpoint"`` (eighteenth session): where the tracks agree, the fused centre x_F and ANN^SiamFC's x_S
    are two estimates of one centre, each from its own crops. The convex weight w minimising the MSE of
    w x_F + (1 - w) x_S is w* = (s_S - c) / (s_F + s_S - 2 c) (variances s_F, s_S, covariance c of their
    errors); D = x_F - x_S identifies only E|D|^2 = s_F + s_S - 2 c, not s_F - s_S, and the seventeenth
    session's diagnosis found the two equally far from the ground truth on agreed frames (to 0.1-0.7 px on
    the seven real sequences where they differ), so s_F = s_S and w* = 1/2 whatever c, with MSE (s + c) / 2:
    below either track's s wherever their crops decorrelate the errors (c < s, which a nonzero D shows).
    The midpoint is also the minimax weight when the sign of s_F - s_S is unknown. Reported: the mean of
    the two centres with ANN^SiamFC's size; apart, ANN^SiamFC's box as in "anchored". Measured on the two
    tuning splits under a declared rule: +0.19 / +0.08 Pr / SR summed against ANN^SiamFC, -0.01 / -0.04
    against the default (``docs/results/adaptive/README.md``, Tuning, "Eighteenth session"): off.
    ``"verdict"`` (twentieth session, the default): the minimax argument holds while the test has no
    verdict. Rule 8's test ends for the fused track in two ways: at Wald's lower boundary (the evidence of
    H_S against H_F at or below -A: H_S rejected at error rate beta) or at the horizon without reaching
    either boundary (a truncated test: the fused track goes on, but nothing was rejected, and the
    evidence may even favour the shadow while H_0 was never rejected for it). After a rejection of H_S,
    reporting ANN^SiamFC's box means reporting a track the test has just rejected; so on the parted frames
    after the lower boundary the fused track's own box is reported (apart, ANN^SiamFC's size is another
    region's), and everywhere else the box of "anchored" (a truncated test, or a live one: ANN^SiamFC's box;
    agreed: the fused centre with ANN^SiamFC's size). A new parting, a hand-over, or a re-test after a
    jump of ANN^SiamFC clears the verdict. Diagnosed with ``tuning/partings.py --records`` on the tuning
    data: the nineteenth session's ``decided`` report (the fused box after either ending) lumped the two,
    and its one large loss (Synth_Val_000088, -16.3) followed a truncated test whose evidence was +8.2 for
    the shadow. Adopted under a declared rule (no tuning group more than half a point below ANN^SiamFC,
    worst -0.11; against "anchored" +0.13 / +0.13 Pr / SR on the validation split and +0.80 / +0.76 on
    the long one, none of the 50 recorded sequences lower; ``docs/results/adaptive/README.md``, Tuning,
    "Twentieth session").
    ``--set report=anchored`` gives the previous default.

Rule 11: the motion cue's weight in the drive, by how much of M lies on the target (``motion_weight``).
    Representation fusion (paper Eq. representation_fusion) rests on M marking the target: once rule 3 has
    removed the camera's translation, the target should be the one thing that moves. What rule 3 leaves
    (zoom, parallax, a failed alignment, other movers, an occluder sweeping past) is background motion, and
    nu_M M + nu_AM R M pulls the bump toward it wherever R is not strongly negative. Write M = M_T + M_B,
    M_T supported on the target's trace Omega (where it was and where it now is: in the aligned crops at
    the camera shift c and at c + v, v its own predicted displacement, rule 7), M_B the rest. The share of
    the motion mass on the trace, rho = sum_Omega M / sum M, is rho_T when only the target moves and
    rho_B for an M with no position information (motion all over the crop), both computed for those two
    maps passed through the motion cue's own smoothing (which spreads the target's motion beyond Omega:
    without it a clean cue scored 0.6-0.7 on a constructed scene); so w = clip((rho - rho_B) / (rho_T -
    rho_B), 0, 1) is the share above chance of the drive's motion part that points at the target. The
    motion terms are scaled by it: nu_M -> w nu_M, nu_AM -> w nu_AM (nu_A unchanged), so a frame where the
    motion cue says nothing about where the target is drives the CANN by the ANN's response alone and the
    bump holds its transported position; with a clean cue (rho = rho_T) the drive is the paper's.
    Omega is the target's box about c + v / 2, stretched by |v| / 2 along each axis so that it covers both
    places (the motion crop spans the response's footprint, about twice the target's side, so a larger box
    would leave M nothing to be compared with). Cells of the crops outside the image (M is 0 there by
    construction) are left out of all shares, or a target near the border would look like the only mover.
    A frame with no motion at all keeps the paper's drive (it has no motion part then). Measured (fp32, the
    tuning splits): -0.31 / -0.36 Pr / SR against the default on the validation split (200 x 50 frames,
    interval excluding 0; 30 fps -0.5 / -0.6) and +0.23 / +0.21 on the long validation split (60 x 200
    frames; its 10 fps group +1.2 / +1.1): -0.08 / -0.15 summed: off. Why it mostly costs: on the
    default's own trajectory, on camera-motion frames it tracks within 5 px, w is low (median 0.50 on
    Synth_Val_000065 and 000002) while the drive's motion part, relu(I_ext) - relu(nu_A R), has all its
    mass above chance on the trace (median 1.00). The network's negative output bias already gates the
    background motion out of the drive (nu_M M + nu_AM R M < 0 wherever R < -nu_M / nu_AM = -0.43), so
    scaling by M's share mostly takes motion off the target.

Rule 12: the CANN's steps per frame L from the one-step lag (``adapt_steps``).
    The one-step analysis (paper Proposition cann_bv_2d) gives the CANN's estimate after a response time T
    as x_1 - alpha Delta + noise, alpha = e^(-beta T), T = L dt: of the displacement Delta between where
    the bump starts and where the drive's peak is, the fraction alpha is left as lag. Once rules 3 and 7
    have moved the state, that displacement is observable before the frame is integrated: e = the ANN's
    peak minus the (transported) state's peak, in cells. The lag after L steps is then alpha(L) |e| with
    alpha(L) = alpha_bar^(L / L_bar), alpha_bar the lag fraction measured on the recent frames (the
    regression of the remaining lag D = x_A - x_C on e through the origin, EMAs with rule 1's ``memory``)
    and L_bar the mean of the steps they ran. L is the fewest steps, at least the paper's L, for which the
    predicted lag is below ``lag_tolerance`` cells (half a cell: the decode is an argmax on the integer
    grid, so a smaller lag does not move the CANN's peak):
        L = ceil(L_bar ln(tol / |e|) / ln alpha_bar),  clipped to [L_paper, ``steps_max``].
    More steps only cost the variance factor (1 - alpha)^2 of Eq. sigma_C, which is bounded by 1, while
    the lag term alpha^2 |Delta|^2 they remove grows with the displacement, so the rule only ever adds
    steps. The model holds inside the bump's reach, sqrt(2) a (Eq. remote_peak_pull); a peak beyond it is
    not a displacement of this bump (rule 4 and the drive's own re-formation act there), and frames with
    |e| <= tol carry no lag to measure: both keep the paper's L and are left out of alpha_bar. Before three
    frames in the model's domain have been seen, the paper's L. On tracked sequences the measured lag
    fraction is large (alpha_bar 0.67 and 0.96 at the end of Synth_Val_000019 and 000060 of the long
    validation split), so the rule runs more than 8 steps on about half their frames (99 and 98 of 199).
    The lag target ``lag_target="mse"`` (an option, declared for a screen in the fifteenth session): of
    e = Delta + n, the ANN peak's noise n (variance s, both axes) is not a displacement to absorb. After
    L steps the estimate is x_0 + (1 - alpha_L) e, its squared error alpha_L^2 |Delta|^2 + (1 - alpha_L)^2 s
    (Eq. sigma_C's bias and variance terms), least at alpha_L = s / (|Delta|^2 + s) = s / |e|^2 with
    |Delta|^2 estimated by |e|^2 - s. So the target is max(tol / |e|, s / |e|^2): no more steps than make
    the bump follow the noise more than they remove lag, and where s >= |e|^2 the paper's L. s is rule 13's
    frame fluctuation s_A v_t / v_bar, s_A from the frames before (0 until rule 1 has statistics).
    Off: against the default, -0.33 / -0.18 Pr / SR on the long split's 10 fps sequences and +0.15 / -0.00
    on the validation split's (stage 1, sum below 0).
    Measured (fp32, the tuning splits): -0.26 / -0.34 Pr / SR against the default on the validation split
    and -0.10 / -0.09 on the long one (its 10 fps group +1.4 / +1.4, its 30 fps group -1.0 / -1.2): alone,
    off; with rule 13, on by default (below).

Rule 13: the ANN's fluctuation per frame from its response's confidence (``confidence``).
    Rule 1's s_A is a running mean over the recent frames, so lambda treats every frame's ANN position as
    equally reliable. It is not: the variance of the position of a peak of height h and curvature width w
    found in noise of standard deviation sigma scales as w^2 sigma^2 / h^2 (the Cramer-Rao bound of a
    peak's location, which the argmax attains while the peak stands clear of the noise), and h / sigma is
    the map's peak-to-sidelobe ratio PSR = (peak - mean of the sidelobes) / their standard deviation,
    sidelobes being the cells farther than ``sidelobe_widths`` curvature widths from the peak (3, where a
    Gaussian peak is down to 1 % of its height; a map with less than a tenth of its cells left there
    says nothing, and the frame counts as typical). So
    v_t = w_t^2 / PSR_t^2 is the frame's localisation variance up to a constant, and with v_bar its running
    mean (rule 1's ``memory``) the frame's ANN fluctuation is s_A(t) = s_A v_t / v_bar: the running value
    where the frame is typical, more where its peak is flat or low against clutter, less where it is sharp
    and clear. Both terms of lam* move with it: q = alpha s_A(t), and E|D|^2 holds the ANN's fluctuation as
    alpha^2 s_A (with x_C = (1 - alpha) x_A + alpha c, D = alpha (x_A - c)), so the frame's
    E|D|^2_t = E|D|^2 + alpha^2 (s_A(t) - s_A), floored at ``d_floor``. lam_min still bounds the map
    weight, so a flat frame returns toward the paper's lambda and a clear one toward the ANN. Checked
    against a brute-force simulation (``tests/test_adaptive.py``: a 17 x 17 response upsampled to the
    grid as the tracker's is): over a 4x range of noise the argmax's mean square error grows 8-fold and
    v follows it within a factor 1.3, until the noise's own maxima start to win (the ANN is then lost,
    not noisy, which rules 4 and 8 deal with). Measured (fp32, the tuning splits): -0.20 / -0.20 Pr / SR
    against the default on the validation split (its 120 fps group -0.0 / -0.6) and +0.29 / +0.38 on the
    long one (its 10 fps group +1.8 / +1.6, its 60 fps group -0.9 / +0.7): a group of each split more
    than half a point lower, so alone, off.

Rules 12 and 13 together: on by default (``adapt_steps`` and ``confidence``, fourteenth session).
    Rule 13 lowers the ANN's weight on frames whose peak is flat or buried in clutter, which leaves more of
    the displacement to the bump; rule 12 gives the bump the steps to absorb the lag that leaves. Screened
    both on under the same declared rule (fp32, against the previous default): -0.22 / -0.22 Pr / SR on the
    validation split (no frame-rate or camera group lower by more than half a point; its 30 fps SR -0.45
    the nearest) and +0.41 / +0.50 on the long one (10 fps +2.1 / +1.9; 120 fps Pr -0.36 the lowest):
    +0.19 / +0.28 summed, no group below, so adopted (``docs/results/adaptive/README.md``).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace

import cv2
import numpy as np

__all__ = [
    "AdaptiveParams",
    "AdaptiveLambda",
    "global_shift",
    "global_affine",
    "accept_remote_peak",
    "peak_width_sq",
    "map_weight_from_estimate_weight",
    "estimate_weight_from_map_weight",
    "optimal_estimate_weight",
    "scale_at",
    "match_illumination",
    "ann_fluctuation",
    "FLUCTUATION_ESTIMATORS",
    "TrackArbiter",
    "SCORE_LLR",
    "SCORE_LLR_EDGES",
    "score_log_likelihood_ratio",
    "score_log_likelihood_ratio_table",
    "SCORE_LLR_AGREED",
    "SCORE_REFERENCES",
    "agreed_reference",
    "motion_reliability",
    "AdaptiveSteps",
    "peak_to_sidelobe_ratio",
]


FLUCTUATION_ESTIMATORS = ("two_lag", "one_lag")
ALIGN_MODELS = ("translation", "affine")
SHADOW_MODES = ("always", "on_demand")
ARBITRATION_TESTS = ("cusum", "sprt")
UNDECIDED_VERDICTS = ("fused", "evidence")
#: Rule 12's lag target: the tolerance alone, or the least squared error of the CANN's estimate too.
LAG_TARGETS = ("tolerance", "mse")
REPORTS = ("fused", "likelier", "shadow", "anchored", "corrected", "midpoint", "verdict")
# the reports that are ANN^SiamFC's box on every frame the two tracks are apart (rule 10's minimax forms)
MINIMAX_REPORTS = ("shadow", "anchored", "corrected", "midpoint")
# the reports whose box on an agreed frame is a centre from the two tracks with ANN^SiamFC's size
AGREED_CENTRE_REPORTS = ("anchored", "corrected", "midpoint", "verdict")
SCORE_REFERENCES = ("first", "agreed")


def ann_fluctuation(m1: float, m2: float | None, estimator: str = "two_lag") -> float:
    """s_A from the mean squares of the ANN track's second differences at lags 1 and 2 (rule 1):
    ``(6 m1 - m2) / 30`` clipped at 0, or ``m1 / 6`` (``"one_lag"``, or while m2 is not yet known)."""
    if estimator == "one_lag" or m2 is None:
        return m1 / 6.0
    return max(0.0, (6.0 * m1 - m2) / 30.0)


@dataclass(frozen=True)
class AdaptiveParams:
    """Settings of ``htnn_adaptive`` (rules in the module docstring).

    Attributes:
        adapt_lambda: set lambda per frame (rules 1-2); otherwise the fixed paper lambda.
        align_motion: remove the global camera translation before the frame difference (rule 3).
        memory: time constant (frames) of the running means of D, d_A and the ANN's second difference.
        warmup: frames tracked with the paper's lambda before adapting (the second difference needs 3).
        lam_min, lam_max: bounds of the map weight lambda. The floor is the paper's lambda, so the rule only
            moves weight toward the ANN when the CANN's lag dominates the disagreement: with a floor of 0.80
            MotorRolling (a declared development sequence) fell to 0.074 precision against 0.387 at 0.92.
        d_floor: floor (cells^2) of E|D|^2: the two argmaxes are integer cells, so |D|^2 carries about
            2 x 2/12 cells^2 of quantisation even when the branches agree.
        align_max_side: frames are area-downscaled to this longest side for the shift estimate.
        align_min_response: phase-correlation peak below which the shift is not trusted.
        align_min_shift: shifts below this (image pixels) are treated as zero.
        redetect: take a remote ANN peak beyond the CANN's reach when it clearly out-scores the fused
            location (rule 4).
        redetect_interior: rule 4 takes only a remote ANN peak inside the response map, not on its border:
            the map covers the positions where the exemplar fits inside the search region, so a maximum on
            its border is the edge of a slope whose top may lie outside, not a located object.
        jump_ratio: the score factor of rule 4 (scores measured above the response map's median). 1.5 was
            selected on the declared tuning subset of the generated training split (50 sequences; 2.0, the
            first design value, gave +1.0 / +1.2 Pr / SR over ANN^SiamFC there, 1.5 gave +1.6 / +1.3 and no
            frame-rate or camera group below ANN^SiamFC; ``docs/results/adaptive/README.md``).
        fluctuation: estimator of the ANN's fluctuation s_A (rule 1): ``"one_lag"`` (m_1 / 6, the default)
            or ``"two_lag"`` (separates it from the target's acceleration with lags 1 and 2; measured
            worse on the generated training split, see the module docstring).
        align_model: the camera model of rule 3: ``"translation"`` (phase correlation) or ``"affine"``
            (phase correlation refined by OpenCV's ECC to an affine map, so a zooming camera cancels too).
            Translation by default: on the 200 generated training sequences the affine model lowered the
            camera-motion group from +0.6 / +0.3 to -0.2 / -0.3 Pr / SR against ANN^SiamFC.
        photometric: match the previous crop's brightness and contrast to the current one's before the
            frame difference (rule 6). Off: on the 200 generated training sequences it left the
            illumination group where it was (-1.0 / -0.8 Pr / SR against ANN^SiamFC, -0.9 / -1.0 without)
            and lowered the overall difference from +0.4 / +0.2 to +0.1 / -0.1.
        warmup_lam: the map weight on the ``warmup`` frames before rule 1 has statistics; None keeps the
            paper's lambda. 1.0 (the ANN alone, the one-step model's lam* for a moving target seen by a
            CANN with no motion history): on the 200 generated validation sequences it cut the loss to
            ANN^SiamFC from -0.5 / -0.7 to -0.4 / -0.4 Pr / SR (the 10/30-fps fast-motion sequences that
            HTNN's first-frame lag had sent onto clutter).
        camera_transport: move the CANN state by the camera translation of rule 3 before integrating the
            frame (rule 7).
        velocity_transport: also move it by the target's own recent velocity (rule 7). With
            ``warmup_lam=1`` and both transports the validation split's difference is -0.2 / -0.4, the
            fast-motion group +0.1 / -0.1 (-2.4 / -2.5 with neither, -1.2 / -1.3 with ``warmup_lam``
            alone); on the training split +0.0 / -0.2 against the previous default's +0.4 / +0.2 (a tie
            inside the intervals over the 400 tuning sequences), with no bias left at the divergence
            onsets (rule 1 before its statistics); ``docs/results/adaptive/README.md``.
        velocity_memory: time constant (frames) of the velocity EMA of rule 7.
        arbitrate: run the sequential test of rule 8 between the fused track and the ANN's own track where
            they part beyond the CANN's reach.
        arbitration_threshold: A of rule 8, the test's threshold on log-likelihood ratios: log(19), Wald's
            boundary for error rates alpha = beta = 0.05.
        arbitration_fused_threshold: B, the boundary -B at which Wald's test decides for the fused track;
            None: B = A (alpha = beta). The two errors are not alike against ANN^SiamFC: deciding for the
            fused track where the shadow holds the target leaves ANN^SiamFC's track for good, the other
            error hands the tracker to ANN^SiamFC itself. Wald's boundaries for error rates alpha (wrong
            hand-over) and beta (wrongly kept fused track) are A = log((1 - beta) / alpha) and
            B = log((1 - alpha) / beta); alpha = 0.05 and beta = 0.01 give A = 2.99 (log 19 = 2.94 kept)
            and B = log 95 = 4.55.
        arbitration_presence: hand over only once H_0 (neither track on the target) is rejected too. False:
            on the evidence of H_S against H_F alone: where H_0 holds, the shadow's track is no worse a
            choice than the fused one against ANN^SiamFC, which is that track.
        arbitration_horizon: frames a test lives without a decision (rule 8, ``arbitration_test="sprt"``).
        arbitration_undecided: what a test that ends undecided (the horizon, or the two tracks meeting
            again within the bump's reach) decides: ``"fused"`` keeps the fused track; ``"evidence"`` hands
            over where the evidence of H_S against H_F has reached A by then (H_F rejected, H_0 not: the
            truncated test's choice between the two tracks, as a truncated SPRT decides by its statistic).
        arbitration_test: the form of rule 8's test of H_S against H_F: ``"cusum"`` (Page's CUSUM, run as
            long as the two tracks are apart, so a track that re-finds the target late in a parting is
            still detected) or ``"sprt"`` (Wald's test, once per parting, ended at -A or the horizon).
        shadow: which track rule 8 tests the fused one against: ``"always"`` (ANN^SiamFC's own track, run
            beside the fused one from the first frame; a test whenever the two are apart) or
            ``"on_demand"`` (started only where fusion or rule 4 overrules the ANN's choice on the
            fused track's own search region, so the ANN runs twice only then).
        score_reference: what rule 8's score fractions are taken against: ``"first"`` (the first frame's
            peak) or ``"agreed"`` (the median score of the fused track over its last ``reference_frames``
            frames where the two tracks agreed, frozen when a test starts; g then from
            ``SCORE_LLR_AGREED``).
        reference_frames: K, the agreed frames the ``"agreed"`` reference is the median of.
        retest_on_jump: rule 8 (``shadow="always"``): a test that ended for the fused track covers the pair
            of objects the two tracks were on; where ANN^SiamFC's track then jumps beyond the bump's reach in
            one frame (a re-detection: it is on another object), the parting is tested again.
        report: rule 10: which track's box the tracker reports while the two tracks of rule 8 are apart:
            ``"fused"`` (its own) or ``"likelier"`` (ANN^SiamFC's wherever the evidence of H_S against H_F
            on this parting is above 0, the fused track's otherwise; the tracks themselves go on unchanged) or
            ``"shadow"`` (ANN^SiamFC's on every frame they are apart: the minimax report against it) or
            ``"anchored"`` (as "shadow", and where they agree the fused centre with
            ANN^SiamFC's size) or ``"corrected"`` (as "shadow", and where they agree ANN^SiamFC's box moved by
            the frame's fusion correction) or ``"midpoint"`` (as "shadow", and where they agree the mean
            of the two tracks' centres with ANN^SiamFC's size) or ``"verdict"`` (the default: as "anchored",
            but the fused track's own box on the parted frames after this parting's test reached Wald's lower
            boundary, H_S rejected); all but "fused" need ``shadow="always"``, and without rule
            8 (``arbitrate=False``) there is no shadow and the fused box is reported.
        motion_weight: rule 11: scale the motion terms of the drive (nu_M, nu_AM) per frame by the share
            above chance of the motion cue's mass on the target's trace (module docstring). Off: -0.31 / -0.36
            Pr / SR against the default on the validation split, +0.23 / +0.21 on the long one.
        adapt_steps: rule 12: the CANN's steps per frame L from the one-step lag of the displacement the bump
            has to absorb this frame (module docstring); never fewer than the paper's L. On by default
            with ``confidence`` (the two together: +0.19 / +0.28 Pr / SR summed over the tuning splits
            against both off); alone -0.26 / -0.34 on the validation split, -0.10 / -0.09 on the long one.
        steps_max: the most steps rule 12 gives a frame. 16 (fifteenth session's screen): +0.05 / -0.02
            Pr / SR on the validation split, +0.02 / +0.03 on the long one, but each split's 120 fps group
            more than half a point lower (SR -0.73, Pr -0.72); 24: -0.66 / -0.50 on the long split's
            10 fps sequences, +0.50 / +0.44 on the validation split's (stage 1, sum below 0): 32 kept.
        lag_tolerance: rule 12's target for the lag left after the frame (cells).
        lag_target: rule 12's target lag fraction: ``"tolerance"`` (tol / |e|) or ``"mse"`` (also no
            lower than s / |e|^2, s the frame's ANN fluctuation: where the CANN's squared error
            alpha^2 |Delta|^2 + (1 - alpha)^2 s is least; module docstring). Off: stage 1 of the fifteenth
            session's screen, -0.33 / -0.18 Pr / SR on the long split's 10 fps sequences, +0.15 / -0.00 on
            the validation split's.
        confidence: rule 13: rule 1's s_A scaled per frame by the ANN map's localisation variance
            w^2 / PSR^2 against its running mean (module docstring). On by default with ``adapt_steps``;
            alone -0.20 / -0.20 Pr / SR against both off on the validation split, +0.29 / +0.38 on the long
            one, a group of each lower by more than half a point.
        sidelobe_widths: rule 13's sidelobes are the cells farther than this many curvature widths w
            from the peak (3: where a Gaussian peak has fallen to 1 % of its height).
        share_size: rule 9: while the two tracks of rule 8 agree (``shadow="always"``, centres within the
            bump's reach), the fused tracker takes ANN^SiamFC's size (target size and crop sizes) after
            each frame. No effect without an always-on shadow. Off: -0.4 / -0.3 on the validation split.
        rescale: pick the scale at the fused location (rule 5). Off: on the declared tuning subset of the
            generated training split it cost 1.5 Pr / 1.3 SR points against leaving it off
            (``docs/results/adaptive/README.md``).
    """

    adapt_lambda: bool = True
    align_motion: bool = True
    memory: float = 10.0
    warmup: int = 5
    lam_min: float = 0.92
    lam_max: float = 1.0
    d_floor: float = 0.5
    align_max_side: int = 320
    align_min_response: float = 0.05
    align_min_shift: float = 0.25
    redetect: bool = True
    jump_ratio: float = 1.5
    redetect_interior: bool = False
    rescale: bool = False
    fluctuation: str = "one_lag"
    photometric: bool = False
    align_model: str = "translation"
    camera_transport: bool = True
    velocity_transport: bool = True
    velocity_memory: float = 2.0
    warmup_lam: float | None = 1.0
    arbitrate: bool = True
    arbitration_threshold: float = math.log(19.0)
    arbitration_fused_threshold: float | None = None
    arbitration_presence: bool = True
    arbitration_horizon: int = 15
    arbitration_undecided: str = "fused"
    shadow: str = "always"
    arbitration_test: str = "sprt"
    score_reference: str = "first"
    reference_frames: int = 15
    share_size: bool = False
    report: str = "verdict"
    retest_on_jump: bool = False
    motion_weight: bool = False
    adapt_steps: bool = True
    steps_max: int = 32
    lag_tolerance: float = 0.5
    lag_target: str = "tolerance"
    confidence: bool = True
    sidelobe_widths: float = 3.0

    def __post_init__(self) -> None:
        if not self.memory >= 1.0:
            raise ValueError(f"memory must be >= 1 frame, got {self.memory}")
        if not 0.0 <= self.lam_min <= self.lam_max <= 1.0:
            raise ValueError(f"need 0 <= lam_min <= lam_max <= 1, got {self.lam_min}, {self.lam_max}")
        if self.warmup < 0 or self.align_max_side < 16 or self.d_floor <= 0:
            raise ValueError("warmup must be >= 0, align_max_side >= 16 and d_floor > 0")
        if self.align_model not in ALIGN_MODELS:
            raise ValueError(f"align_model must be one of {ALIGN_MODELS}, got {self.align_model!r}")
        if not self.velocity_memory >= 1.0:
            raise ValueError(f"velocity_memory must be >= 1 frame, got {self.velocity_memory}")
        if self.warmup_lam is not None and not (
            isinstance(self.warmup_lam, (int, float)) and 0.0 <= self.warmup_lam <= 1.0
        ):
            raise ValueError(f"warmup_lam must be in [0, 1] or None, got {self.warmup_lam}")
        if not self.arbitration_threshold > 0 or self.arbitration_horizon < 1:
            raise ValueError(
                "arbitration_threshold must be > 0 and arbitration_horizon >= 1, got "
                f"{self.arbitration_threshold}, {self.arbitration_horizon}"
            )
        if self.arbitration_fused_threshold is not None and not self.arbitration_fused_threshold > 0:
            raise ValueError(
                f"arbitration_fused_threshold must be > 0, got {self.arbitration_fused_threshold}"
            )
        if self.arbitration_test not in ARBITRATION_TESTS:
            raise ValueError(
                f"arbitration_test must be one of {ARBITRATION_TESTS}, got {self.arbitration_test!r}"
            )
        if self.arbitration_undecided not in UNDECIDED_VERDICTS:
            raise ValueError(
                f"arbitration_undecided must be one of {UNDECIDED_VERDICTS}, "
                f"got {self.arbitration_undecided!r}"
            )
        if self.report not in REPORTS:
            raise ValueError(f"report must be one of {REPORTS}, got {self.report!r}")
        if self.report != "fused" and self.shadow != "always":
            raise ValueError(
                f"report={self.report!r} needs shadow='always' (a shadow on every parting); with "
                f"shadow={self.shadow!r} set report='fused'"
            )
        if self.score_reference not in SCORE_REFERENCES:
            raise ValueError(
                f"score_reference must be one of {SCORE_REFERENCES}, got {self.score_reference!r}"
            )
        if self.reference_frames < 1:
            raise ValueError(f"reference_frames must be >= 1, got {self.reference_frames}")
        if self.shadow not in SHADOW_MODES:
            raise ValueError(f"shadow must be one of {SHADOW_MODES}, got {self.shadow!r}")
        if not self.sidelobe_widths > 0:
            raise ValueError(f"sidelobe_widths must be > 0, got {self.sidelobe_widths}")
        if self.steps_max < 1 or not self.lag_tolerance > 0:
            raise ValueError(
                f"steps_max must be >= 1 and lag_tolerance > 0, got {self.steps_max}, {self.lag_tolerance}"
            )
        if self.lag_target not in LAG_TARGETS:
            raise ValueError(f"lag_target must be one of {LAG_TARGETS}, got {self.lag_target!r}")
        if self.fluctuation not in FLUCTUATION_ESTIMATORS:
            raise ValueError(f"fluctuation must be one of {FLUCTUATION_ESTIMATORS}, got {self.fluctuation!r}")

    def with_(self, **changes: object) -> AdaptiveParams:
        return replace(self, **changes)


# --- rule 8: sequential test between the fused and the ANN's own track --------------------------------


#: Rule 8's score model: log p(r | on the target) / p(r | elsewhere) for the raw peak score r as a fraction
#: of the first frame's, on the bins [0, 0.1), [0.1, 0.2), ..., [1.1, 1.2), [1.2, inf) (scores below 0 count
#: in the first). Calibrated with ANN^SiamFC on the 200 sequences of the generated validation split (the
#: tuning split; ``docs/results/adaptive/tuning/calibrate_scores.py``): 6,450 frames with IoU >= 0.5
#: against 1,867 with IoU 0, add-one smoothing (:func:`score_log_likelihood_ratio_table`).
SCORE_LLR_EDGES = (0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0, 1.1, 1.2)
SCORE_LLR = (-3.36, -2.99, -2.59, -1.38, -1.28, -0.71, -0.19, 0.83, 1.46, 2.19, 0.66, -0.93, -0.05)
#: g for ``score_reference="agreed"``: the same bins, fractions of the median score of the K = 15 frames
#: before a test start, on the same split with ANN^SiamFC (fp32), where those K frames held the target
#: (median IoU >= 0.5): 6,157 frames with IoU >= 0.5 against 803 with IoU 0, each frame counted once over
#: the test starts within 15 frames before it (``calibrate_scores.py --reference agreed``).
SCORE_LLR_AGREED = (-3.36, -2.5, -2.85, -2.43, -1.85, -1.61, -0.99, -0.28, 0.32, 1.7, 1.17, 0.84, 0.33)


def score_log_likelihood_ratio_table(
    on_target: np.ndarray,
    elsewhere: np.ndarray,
    edges: tuple[float, ...] = SCORE_LLR_EDGES,
    on_weights: np.ndarray | None = None,
    elsewhere_weights: np.ndarray | None = None,
) -> np.ndarray:
    """Per-bin log p(r | on) / p(r | elsewhere) from two samples of score fractions (add-one smoothing);
    bins [e_k, e_k+1) and a last one [e_last, inf); values below e_0 count in the first bin. Optional
    weights count a sample fractionally (one frame scored against several references)."""
    bins = np.r_[np.asarray(edges, float), np.inf]
    counts = []
    for sample, weights in ((on_target, on_weights), (elsewhere, elsewhere_weights)):
        h, _ = np.histogram(np.clip(np.asarray(sample, float), edges[0], None), bins, weights=weights)
        counts.append((h + 1.0) / (h.sum() + len(h)))
    return np.log(counts[0] / counts[1])


def score_log_likelihood_ratio(fraction: float, table: tuple[float, ...] = SCORE_LLR) -> float:
    """g(r): rule 8's per-frame log-likelihood ratio of "on the target" for a score fraction r."""
    k = int(np.searchsorted(SCORE_LLR_EDGES, fraction, side="right")) - 1
    return table[min(max(k, 0), len(table) - 1)]


def agreed_reference(agreed_scores: list[float] | np.ndarray, first: float) -> float:
    """The ``"agreed"`` reference of rule 8: the median of the fused track's scores on its last agreed
    frames (the caller keeps the last K), or the first frame's score where there are none or the median
    is not positive."""
    if len(agreed_scores) == 0:
        return first
    median = float(np.median(np.asarray(agreed_scores, float)))
    return median if math.isfinite(median) and median > 0 else first


class TrackArbiter:
    """The sequential test of rule 8 on the per-frame raw scores of two tracks (module docstring).

    ``step(r_shadow, r_fused)`` adds g(r_S) - g(r_F) to the evidence of H_S against H_F and g(r_S) to the
    CUSUM of H_S against H_0 (neither track on the target), g read from ``table``; it returns
    ``"shadow"`` once both reach the threshold, ``"fused"`` once the evidence falls to -fused_threshold
    (default: -threshold) or after ``horizon`` frames undecided (there ``"shadow"`` with
    ``undecided="evidence"`` where the evidence has reached the threshold), else ``None``. With
    ``cusum=True`` the evidence is Page's CUSUM too (reset at 0): the test never decides for the fused
    track and runs as long as it is stepped. Scores are taken as fractions of ``reference`` (the first
    frame's peak, or the agreed frames' median: ``score_reference``).
    """

    def __init__(
        self,
        reference: float,
        threshold: float,
        horizon: int,
        cusum: bool = False,
        table: tuple[float, ...] = SCORE_LLR,
        fused_threshold: float | None = None,
        require_presence: bool = True,
        undecided: str = "fused",
    ) -> None:
        if not (math.isfinite(reference) and reference > 0):
            raise ValueError(f"the reference score must be finite and > 0, got {reference}")
        if len(table) != len(SCORE_LLR_EDGES):
            raise ValueError(f"the score table needs {len(SCORE_LLR_EDGES)} bins, got {len(table)}")
        self.reference = reference
        self.table = tuple(table)
        self.threshold = threshold
        self.fused_threshold = threshold if fused_threshold is None else fused_threshold
        self.require_presence = require_presence
        if undecided not in UNDECIDED_VERDICTS:
            raise ValueError(f"undecided must be one of {UNDECIDED_VERDICTS}, got {undecided!r}")
        self.undecided = undecided
        self.horizon = horizon
        self.cusum = cusum
        self.evidence = 0.0  # log-likelihood ratio of H_S against H_F
        self.presence = 0.0  # CUSUM of H_S against H_0
        self.frames = 0

    def step(self, r_shadow: float, r_fused: float) -> str | None:
        g_shadow = score_log_likelihood_ratio(r_shadow / self.reference, self.table)
        self.evidence += g_shadow - score_log_likelihood_ratio(r_fused / self.reference, self.table)
        if self.cusum:
            self.evidence = max(0.0, self.evidence)
        self.presence = max(0.0, self.presence + g_shadow)
        self.frames += 1
        if self.evidence >= self.threshold and (self.presence >= self.threshold or not self.require_presence):
            return "shadow"
        if self.cusum:
            return None
        if self.evidence <= -self.fused_threshold:
            return "fused"
        if self.frames >= self.horizon:
            return self.undecided_verdict()
        return None

    def undecided_verdict(self) -> str:
        """The decision of a test ended without reaching a boundary (the horizon, or the tracks meeting)."""
        if self.undecided == "evidence" and self.evidence >= self.threshold:
            return "shadow"
        return "fused"


# --- rule 11: the motion cue's weight in the drive ------------------------------------------------------


def motion_reliability(
    M: np.ndarray,
    centre: tuple[float, float],
    half: tuple[float, float],
    valid: np.ndarray | None = None,
    smooth: Callable[[np.ndarray], np.ndarray] | None = None,
) -> tuple[float, float]:
    """Rule 11: (w, rho) for a motion map M and the target's trace Omega, the box ``centre`` +- ``half``
    (cells, (row, col), clipped to the map), over the ``valid`` cells (where both crops lie inside the
    image; default all). rho = sum_(Omega, valid) M / sum_valid M; the references are the same share for
    the motion of the trace alone, rho_T, and for motion all over the valid cells, rho_B, each passed
    through ``smooth`` (the motion cue's smoothing; default none) as M was: w = clip((rho - rho_B) /
    (rho_T - rho_B), 0, 1). No motion at all, or a trace that covers every valid cell, gives w = 1."""
    M = np.maximum(np.asarray(M, np.float64), 0.0)
    valid = np.ones(M.shape, bool) if valid is None else np.asarray(valid, bool)
    if valid.shape != M.shape:
        raise ValueError(f"the valid mask has shape {valid.shape}, the motion map {M.shape}")
    rows, cols = M.shape
    trace = np.zeros(M.shape, bool)
    r0, r1 = max(0, math.ceil(centre[0] - half[0])), min(rows, math.floor(centre[0] + half[0]) + 1)
    c0, c1 = max(0, math.ceil(centre[1] - half[1])), min(cols, math.floor(centre[1] + half[1]) + 1)
    trace[r0:r1, c0:c1] = True
    trace &= valid

    def share(m: np.ndarray) -> float:
        m = np.where(valid, np.asarray(m, np.float64), 0.0)
        total = float(m.sum())
        return float(m[trace].sum()) / total if total > 0 else 1.0

    def reference(mask: np.ndarray) -> float:  # the share of a map that moves exactly on ``mask``
        m = mask.astype(np.float32)
        return share(smooth(m) if smooth is not None else m)

    rho = share(M)
    if float(M[valid].sum()) <= 0 or not (valid & ~trace).any():
        return 1.0, rho  # no motion, or nothing but the trace to compare it with
    if not trace.any():
        return 0.0, 0.0  # the trace lies off the map: none of the motion is the target's
    rho_T, rho_B = reference(trace), reference(valid)
    if rho_T <= rho_B:  # the smoothing leaves the trace no more motion than the background: nothing to tell
        return 1.0, rho
    return float(min(1.0, max(0.0, (rho - rho_B) / (rho_T - rho_B)))), rho


# --- rule 5: the scale at the fused location --------------------------------------------------------


def scale_at(responses: np.ndarray, loc: tuple[int, int]) -> int:
    """Index of the scale whose penalised response (S x N x N) is highest at cell ``loc`` (rule 5)."""
    return int(np.argmax(responses[:, loc[0], loc[1]]))


# --- rule 1 and 2: the fusion weight -------------------------------------------------------------------


def optimal_estimate_weight(mean_sq_disagreement: float, unshared_ann_variance: float) -> float:
    """lam* = 1 - q / E|D|^2 clipped to [0, 1] (module docstring, rule 1)."""
    if mean_sq_disagreement <= 0:
        return 1.0
    return float(min(1.0, max(0.0, 1.0 - unshared_ann_variance / mean_sq_disagreement)))


def map_weight_from_estimate_weight(lam_est: float, w_ann_sq: float, w_cann_sq: float) -> float:
    """lam_map giving the argmax of the map blend the position lam_est x_A + (1 - lam_est) x_C (rule 2)."""
    num = lam_est * w_ann_sq
    den = num + (1.0 - lam_est) * w_cann_sq
    return float(num / den) if den > 0 else 1.0


def estimate_weight_from_map_weight(lam_map: float, w_ann_sq: float, w_cann_sq: float) -> float:
    """Inverse of :func:`map_weight_from_estimate_weight`."""
    num = lam_map / w_ann_sq
    den = num + (1.0 - lam_map) / w_cann_sq
    return float(num / den) if den > 0 else 1.0


def peak_width_sq(S: np.ndarray, step: int = 2, lo: float = 1.0, hi: float = 400.0) -> float:
    """Squared curvature width w^2 = -S(p) h^2 / (S(p+h) + S(p-h) - 2 S(p)) at the argmax, averaged over
    the two axes (a Gaussian exp(-d^2 / 2 w^2) gives w^2 up to O(h^2 / w^2)); circular indexing."""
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
            # exact for a Gaussian: log-ratio of the peak to its neighbours
            ratio = peak / max(1e-12, 0.5 * (float(a) + float(b)))
            w2 = step * step / (2.0 * math.log(ratio)) if ratio > 1.0 + 1e-12 else hi
            widths.append(w2)
        else:
            widths.append(hi)
    return float(min(hi, max(lo, 0.5 * (widths[0] + widths[1]))))


def peak_to_sidelobe_ratio(S: np.ndarray, w_sq: float, widths: float = 3.0) -> float:
    """PSR = (peak - mean of the sidelobes) / their standard deviation, sidelobes being the cells farther
    than ``widths`` x sqrt(``w_sq``) from the argmax (rule 13); inf where the sidelobes are flat, nan
    where they are less than a tenth of the map."""
    n0, n1 = S.shape
    r, c = divmod(int(np.argmax(S)), n1)
    rows, cols = np.ogrid[:n0, :n1]
    side = S[(rows - r) ** 2 + (cols - c) ** 2 > widths * widths * w_sq]
    if side.size < max(2, S.size // 10):
        return math.nan
    spread = float(side.std())
    lift = float(S[r, c]) - float(side.mean())
    return lift / spread if spread > 0 else math.inf


def _running_mean(old: float, new: float, samples: int, rate: float) -> float:
    """The plain mean while fewer than 1 / ``rate`` samples exist, an EMA of rate ``rate`` afterwards."""
    return old + max(rate, 1.0 / samples) * (new - old)


class AdaptiveLambda:
    """Online estimate of the fusion weight (rules 1-2); one instance per tracked sequence."""

    def __init__(self, params: AdaptiveParams, lam_paper: float) -> None:
        self.params = params
        self.lam_paper = lam_paper
        self.rate = 1.0 / params.memory
        self.frames = 0
        self.mean_D2 = 0.0  # E|D|^2 (cells^2)
        self.mean_DdA = 0.0  # E[D . d_A]
        self.mean_dA2 = 0.0  # E|d_A|^2
        self.mean_acc2 = 0.0  # E|second difference of the ANN track|^2 (cells^2), lag 1
        self.mean_acc2_lag2 = 0.0  # the same at lag 2
        self.track: list[np.ndarray] = []  # last five ANN positions (image pixels)
        self.mean_v = 0.0  # rule 13: running mean of the localisation variance factor w^2 / PSR^2
        self.confident_frames = 0  # rule 13: frames behind mean_v
        self.last: dict[str, float] = {}

    def _ema(self, old: float, new: float, samples: int) -> float:
        return _running_mean(old, new, samples, self.rate)

    def observe(
        self, d_ann: np.ndarray, d_cann: np.ndarray, ann_image_pos: np.ndarray, cell_px: float
    ) -> None:
        """One frame: ANN and CANN peak offsets from the grid centre (cells), the ANN's image position."""
        self.frames += 1
        D = np.asarray(d_ann, float) - np.asarray(d_cann, float)
        dA = np.asarray(d_ann, float)
        self.mean_D2 = self._ema(self.mean_D2, float(D @ D), self.frames)
        self.mean_DdA = self._ema(self.mean_DdA, float(D @ dA), self.frames)
        self.mean_dA2 = self._ema(self.mean_dA2, float(dA @ dA), self.frames)
        self.track = [*self.track[-4:], np.asarray(ann_image_pos, float)]
        x, cell = self.track, max(cell_px, 1e-9)
        if len(x) >= 3:
            acc = (x[-1] - 2 * x[-2] + x[-3]) / cell
            self.mean_acc2 = self._ema(self.mean_acc2, float(acc @ acc), self.frames - 2)
        if len(x) == 5:
            acc = (x[-1] - 2 * x[-3] + x[-5]) / cell
            self.mean_acc2_lag2 = self._ema(self.mean_acc2_lag2, float(acc @ acc), self.frames - 4)

    def observe_confidence(self, S_A: np.ndarray, w_ann_sq: float) -> float:
        """Rule 13, once per frame: v_t / v_bar for the ANN map ``S_A`` of squared curvature width
        ``w_ann_sq`` (1 without ``confidence``, or where the map has no sidelobes to judge by)."""
        if not self.params.confidence:
            return 1.0
        psr = peak_to_sidelobe_ratio(S_A, w_ann_sq, self.params.sidelobe_widths)
        if not (math.isfinite(psr) and psr > 0):
            return 1.0
        self.confident_frames += 1
        v = w_ann_sq / psr**2  # this frame's localisation variance against the recent frames'
        self.mean_v = self._ema(self.mean_v, v, self.confident_frames)
        return v / self.mean_v if self.mean_v > 0 else 1.0

    def _fluctuation(self) -> float:
        """Rule 1's s_A from the statistics observed so far."""
        m2 = self.mean_acc2_lag2 if self.frames >= 5 else None
        return ann_fluctuation(self.mean_acc2, m2, self.params.fluctuation)

    def frame_fluctuation(self, v_ratio: float) -> float | None:
        """This frame's ANN fluctuation s_A v_t / v_bar (cells^2, rule 13; ``v_ratio`` from
        :meth:`observe_confidence`) with s_A from the frames before it, for rule 12 before the frame is
        integrated (before :meth:`observe`); None while rule 1 has no statistics."""
        if self.frames < max(self.params.warmup, 3):
            return None
        return self._fluctuation() * v_ratio

    def weight(
        self,
        S_A: np.ndarray,
        S_C: np.ndarray,
        w_ann_sq: float | None = None,
        v_ratio: float | None = None,
    ) -> float:
        """lambda for this frame's map fusion (call after :meth:`observe`); ``w_ann_sq`` is
        ``peak_width_sq(S_A)`` and ``v_ratio`` this frame's :meth:`observe_confidence` where the caller
        already has them (rule 13's running mean takes each frame once)."""
        p = self.params
        wa = peak_width_sq(S_A) if w_ann_sq is None else w_ann_sq
        if v_ratio is None:
            v_ratio = self.observe_confidence(S_A, wa)
        if self.frames < max(p.warmup, 3):
            lam0 = self.lam_paper if p.warmup_lam is None else p.warmup_lam
            self.last = {"lam": lam0}
            return lam0
        alpha = min(1.0, max(0.0, self.mean_DdA / self.mean_dA2)) if self.mean_dA2 > 0 else 1.0
        s_A = self._fluctuation()
        s_frame = s_A * v_ratio
        E_D2 = self.mean_D2 + alpha * alpha * (s_frame - s_A)  # rule 13; rule 1 where v_ratio = 1
        lam_est = optimal_estimate_weight(max(E_D2, p.d_floor), alpha * s_frame)
        wc = peak_width_sq(S_C)
        lam = map_weight_from_estimate_weight(lam_est, wa, wc)
        lam = float(min(p.lam_max, max(p.lam_min, lam)))
        self.last = {
            "lam": lam,
            "lam_est": lam_est,
            "alpha": alpha,
            "s_A": s_A,
            "E_D2": E_D2,  # this frame's, rule 13's where it is on
            "mean_D2": self.mean_D2,  # rule 1's running E|D|^2
            "v_ratio": v_ratio,
        }
        return lam


class AdaptiveSteps:
    """Rule 12: the CANN's steps per frame from the one-step lag; one instance per tracked sequence.

    ``paper_steps`` is the paper's L, ``reach_sq`` the bump's reach 2 a^2 in cells^2.
    """

    def __init__(self, params: AdaptiveParams, paper_steps: int, reach_sq: float) -> None:
        self.params = params
        self.paper_steps = paper_steps
        self.reach_sq = reach_sq
        self.rate = 1.0 / params.memory
        self.samples = 0
        self.mean_De = 0.0  # E[D . e]: the lag left after the frame against the displacement before it
        self.mean_ee = 0.0  # E|e|^2
        self.mean_steps = float(paper_steps)  # L_bar: the steps the frames behind alpha_bar ran

    def _in_model(self, e2: float) -> bool:
        """``e2`` = |e|^2: a displacement within the bump's reach and above the tolerance."""
        return self.params.lag_tolerance**2 < e2 <= self.reach_sq

    def lag_fraction(self) -> float | None:
        """alpha_bar, the share of the displacement left as lag after L_bar steps (None before 3 frames)."""
        if self.samples < 3 or self.mean_ee <= 0:
            return None
        return min(1.0, max(0.0, self.mean_De / self.mean_ee))

    def target_lag_fraction(self, e2: float, noise: float | None = None) -> float:
        """The lag fraction the frame's steps aim at for a displacement |e|^2 = ``e2``: tol / |e|, and with
        ``lag_target="mse"`` no lower than s / |e|^2 (s = ``noise``, the ANN's fluctuation, cells^2),
        the least of alpha^2 (|e|^2 - s) + (1 - alpha)^2 s."""
        target = self.params.lag_tolerance / math.sqrt(e2)
        if self.params.lag_target == "mse" and noise is not None and noise > 0:
            target = max(target, noise / e2)
        return target

    def steps(self, e: np.ndarray, noise: float | None = None) -> int:
        """L for a frame whose drive peak lies ``e`` cells from the state's peak; ``noise``: the frame's
        ANN fluctuation s (cells^2; ``lag_target="mse"`` only, None: unknown)."""
        e = np.asarray(e, float)
        e2 = float(e @ e)
        alpha = self.lag_fraction()
        if alpha is None or not self._in_model(e2) or alpha <= 0.0:
            return self.paper_steps
        target = self.target_lag_fraction(e2, noise)
        if target >= 1.0:  # the noise outweighs the displacement: no lag worth removing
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
        self.mean_De = _running_mean(self.mean_De, float(lag @ e), n, rate)
        self.mean_ee = _running_mean(self.mean_ee, e2, n, rate)
        self.mean_steps = _running_mean(self.mean_steps, steps, n, rate)


def accept_remote_peak(
    R: np.ndarray,
    pos_ann: tuple[int, int],
    pos_fused: tuple[int, int],
    reach_sq: float,
    ratio: float,
    interior: bool = False,
) -> bool:
    """Rule 4: True when the ANN peak is beyond the CANN's reach (squared cells) from the fused estimate
    and out-scores it by ``ratio`` above the map's median (with ``interior``, only a peak off the map's
    border: a maximum on the border is a slope cut off by the search region, not a located object)."""
    if interior and (min(pos_ann) == 0 or pos_ann[0] == R.shape[0] - 1 or pos_ann[1] == R.shape[1] - 1):
        return False
    d = np.subtract(pos_ann, pos_fused).astype(float)
    if float(d @ d) <= reach_sq:
        return False
    med = float(np.median(R))
    top, here = float(R[pos_ann]) - med, float(R[pos_fused]) - med
    return top > 0 and top > ratio * max(here, 0.0)


def global_affine(
    prev_gray: np.ndarray,
    gray: np.ndarray,
    params: AdaptiveParams | None = None,
    exclude: tuple[float, float, float, float] | None = None,
) -> tuple[np.ndarray, bool]:
    """2 x 3 affine W (x, y image pixels) with ``prev_gray(W p) ~ gray(p)`` (rule 3, affine model), and
    whether the ECC refinement was kept (False: W is the translation of :func:`global_shift`)."""
    p = params or AdaptiveParams()
    a, b, f, region = _downscaled_pair(prev_gray, gray, p, exclude)
    shift, _ = _phase_shift(a, b, f, region, p)
    W = np.array([[1.0, 0.0, -shift[1]], [0.0, 1.0, -shift[0]]])
    mask = np.ones(a.shape, np.uint8)
    if region is not None:
        mask[region] = 0
    init = np.array([[1.0, 0.0, W[0, 2] / f], [0.0, 1.0, W[1, 2] / f]], np.float32)
    criteria = (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, 50, 1e-4)
    try:
        _, warp = cv2.findTransformECC(b, a, init, cv2.MOTION_AFFINE, criteria, mask, 5)
    except cv2.error:
        return W, False
    warp = warp.astype(np.float64)
    scale = math.sqrt(abs(np.linalg.det(warp[:, :2])))
    if not np.isfinite(warp).all() or not 0.8 <= scale <= 1.25:
        return W, False
    return np.hstack([warp[:, :2], warp[:, 2:] * f]), True


# --- rule 6: illumination ----------------------------------------------------------------------------


def match_illumination(
    prev_crop: np.ndarray,
    curr_crop: np.ndarray,
    valid: np.ndarray | None = None,
    exclude: tuple[int, int, int, int] | None = None,
    max_gain: float = 4.0,
) -> np.ndarray:
    """The previous crop with the current crop's background mean and standard deviation (rule 6).

    ``valid``: pixels inside the image in both crops (others keep their value); ``exclude``: the target's
    box (r0, r1, c0, c1) in crop cells, left out of the moments unless too few pixels would remain."""
    prev = prev_crop.astype(np.float32)
    curr = curr_crop.astype(np.float32)
    use = np.ones(prev.shape, bool) if valid is None else valid.astype(bool)
    if exclude is not None:
        r0, r1, c0, c1 = exclude
        bg = use.copy()
        bg[max(0, r0) : max(0, r1), max(0, c0) : max(0, c1)] = False
        if bg.sum() >= 0.25 * use.sum():
            use = bg
    if use.sum() < 16:
        return prev
    p, c = prev[use], curr[use]
    sp, sc = float(p.std()), float(c.std())
    gain = sc / sp if sp > 1e-3 else 1.0
    gain = float(min(max_gain, max(1.0 / max_gain, gain)))
    out = float(c.mean()) + gain * (prev - float(p.mean()))
    return out if valid is None else np.where(valid.astype(bool), out, prev)


# --- rule 3: camera motion -----------------------------------------------------------------------------


def _small(gray: np.ndarray, max_side: int) -> tuple[np.ndarray, float]:
    h, w = gray.shape[:2]
    f = min(1.0, max_side / max(h, w))
    if f >= 1.0:
        return gray.astype(np.float32), 1.0
    size = (max(16, int(round(w * f))), max(16, int(round(h * f))))
    return cv2.resize(gray, size, interpolation=cv2.INTER_AREA).astype(np.float32), w / size[0]


def _taper(shape: tuple[int, int], fraction: float = 0.25) -> np.ndarray:
    """Separable Tukey window: flat in the middle so a target near the frame centre does not dominate."""
    from scipy.signal.windows import tukey

    return np.outer(tukey(shape[0], fraction), tukey(shape[1], fraction)).astype(np.float32)


def _downscaled_pair(
    prev_gray: np.ndarray,
    gray: np.ndarray,
    p: AdaptiveParams,
    exclude: tuple[float, float, float, float] | None,
) -> tuple[np.ndarray, np.ndarray, float, tuple[slice, slice] | None]:
    """Both frames area-downscaled (factor f: full = small * f) and the excluded region (cy, cx, h, w in
    image pixels) as slices of the small frames, None when absent or empty."""
    if prev_gray.shape != gray.shape:
        raise ValueError(f"frames differ in size: {prev_gray.shape} vs {gray.shape}")
    a, f = _small(prev_gray, p.align_max_side)
    b, _ = _small(gray, p.align_max_side)
    region = None
    if exclude is not None:
        cy, cx, h, w = (v / f for v in exclude)
        y0, y1 = int(max(0, cy - h / 2)), int(min(a.shape[0], cy + h / 2 + 1))
        x0, x1 = int(max(0, cx - w / 2)), int(min(a.shape[1], cx + w / 2 + 1))
        if y1 > y0 and x1 > x0:
            region = (slice(y0, y1), slice(x0, x1))
    return a, b, f, region


def _phase_shift(
    a: np.ndarray, b: np.ndarray, f: float, region: tuple[slice, slice] | None, p: AdaptiveParams
) -> tuple[np.ndarray, float]:
    """:func:`global_shift` on the downscaled pair: the region filled with each frame's mean, then phase
    correlation under the taper, scaled back to image pixels and gated."""
    if region is not None:
        a, b = a.copy(), b.copy()
        a[region] = a.mean()
        b[region] = b.mean()
    (dx, dy), response = cv2.phaseCorrelate(a, b, _taper(a.shape))
    shift = np.array([dy, dx], dtype=np.float64) * f
    if not np.isfinite(shift).all() or response < p.align_min_response:
        return np.zeros(2), float(response)
    if float(np.hypot(*shift)) < p.align_min_shift:
        shift = np.zeros(2)
    return shift, float(response)


def global_shift(
    prev_gray: np.ndarray,
    gray: np.ndarray,
    params: AdaptiveParams | None = None,
    exclude: tuple[float, float, float, float] | None = None,
) -> tuple[np.ndarray, float]:
    """Camera translation (dy, dx) in image pixels such that ``gray(p) ~ prev_gray(p - shift)``, and the
    phase-correlation peak. ``exclude`` = (cy, cx, h, w): a region (the target, enlarged by the caller)
    filled with each frame's mean first, so the estimate sees only the background. Untrusted or
    negligible shifts come back as zeros."""
    p = params or AdaptiveParams()
    a, b, f, region = _downscaled_pair(prev_gray, gray, p, exclude)
    return _phase_shift(a, b, f, region, p)
