"""Where the default's two tracks part, which one holds the target, by the state of rule 8's test.

The anchored form (``htnn_adaptive``, ``report=anchored``; the default from the sixteenth to the twentieth
session, pinned here) runs ANN^SiamFC beside the fused track; on a frame
where the two are farther apart than the bump's reach the box reported is ANN^SiamFC's, whatever rule 8's
test between them says. Rule 10 changes only the box reported, never the tracks, so one pass per sequence
gives, frame by frame, both tracks' boxes and the test's state: still undecided, or decided for the fused
track (a decision for ANN^SiamFC hands the tracker over, and the tracks agree again). From those the
script counts, on the parted frames with ground truth, the frames where each track is within 20 px of the
target (Pr's hit) and overlaps it by more than 0.5 (SR's), by state and by frames since the parting began;
and, exactly, the Pr and SR of three reports of the same tracks:

- ``anchored``: the box the tracker returned (ANN^SiamFC's apart; where the tracks agree the
  fused centre with ANN^SiamFC's size), checked against ``--check CSV`` (an ``htnn eval`` per_sequence.csv);
- ``decided``: as anchored, but the fused box on the parted frames after the test decided for the fused
  track (the report follows the test's verdict; while it is undecided, the minimax choice);
- ``fused``: the fused track's own box on every frame (``report=fused``, the fourteenth session's default).

Boxes are scored unrounded; ``htnn eval`` scores them rounded to 3 decimals, so a frame at a threshold can
count differently (factor 3's Woman: one frame of SR, IoU 0.49999 against 0.500003).

Every finished sequence is one JSON line in ``OUT/partings.jsonl`` (an interrupted run resumes where it
stopped); ``OUT/partings.csv`` holds the per-sequence counts and metrics.

    python docs/results/adaptive/tuning/partings.py --dataset got10k --root /tmp/gen_long \\
        --dataset-opt subset=val --weights ../shared/weights/siamfc_original/siamfc_alexnet_original.pth \\
        --out /tmp/partings_long \\
        --sequences Synth_Val_000026 Synth_Val_000060
    python docs/results/adaptive/tuning/partings.py --dataset dev --root ../shared/data --stride 1 ...
"""

from __future__ import annotations

import argparse
import csv
import json
import multiprocessing as mp
from pathlib import Path

import numpy as np
from tqdm import tqdm

from htnn.adaptive import AdaptiveParams
from htnn.datasets.registry import load_dataset
from htnn.evaluation.metrics import (
    PRECISION_THRESHOLD,
    SUCCESS_THRESHOLD,
    center_error,
    evaluate_sequence,
    evaluation_mask,
    iou,
)
from htnn.evaluation.runner import absent_mask
from htnn.trackers.base import validate_box
from htnn.trackers.registry import build_tracker

#: frames since the parting began, in bins of this many
BIN = 5
#: the last bin holds every later frame
LAST_BIN = 5


def _options(pairs: list[str]) -> dict[str, str]:
    return dict(p.split("=", 1) for p in pairs)


def _sequence(args: argparse.Namespace, name: str):
    seq = load_dataset(args.dataset, args.root, **_options(args.dataset_opt))[name]
    return seq.subsample(args.stride) if args.stride != 1 else seq


def track(job: tuple[argparse.Namespace, str, bool]) -> dict:
    """One pass of the anchored form over sequence ``name``, analysed (:func:`analyse`)."""
    args, name, skip_first = job
    seq = _sequence(args, name)
    # the anchored form, pinned: the reports below are defined from its box (the default before "verdict")
    tracker = build_tracker("htnn_adaptive", weights=args.weights, report="anchored")
    tracker.record = True
    first = seq.frame(0)
    init = validate_box(seq.init_box, first.shape, where="initial box")
    tracker.init(first, init)
    nan = float("nan")
    rec: dict[str, list] = {key: [init] for key in ("reported", "fused", "shadow")}  # frame 0
    rec.update({key: [False] for key in ("parted", "decided", "switched")})
    scores = ("evidence", "score_shadow", "score_fused", "score_reference")
    rec.update({key: [nan] for key in (*scores, "reach_px")})
    reach_cells = float(np.sqrt(tracker._bump_reach_sq()))
    for i in range(1, len(seq)):
        rec["reported"].append(np.asarray(tracker.update(seq.frame(i))))  # the anchored box
        rec["fused"].append(tracker.branch.box)
        rec["shadow"].append(tracker._shadow.box)
        d = tracker.diagnostics[-1]
        rec["parted"].append(bool(d.reported_shadow))
        rec["decided"].append(bool(tracker._parted_tested))  # this parting's test ended for the fused track
        rec["switched"].append(bool(d.switched))
        for key in scores:
            v = getattr(d, key)
            rec[key].append(nan if v is None else float(v))
        b = tracker._shadow  # the bump's reach in image pixels at ANN^SiamFC's next search scale
        rec["reach_px"].append(reach_cells * b.params.cell_pixels * b.x_sz / b.params.instance_sz)
        tracker.diagnostics.clear()  # the maps are not needed: keep memory flat on long sequences
    arrays = {k: np.asarray(v) for k, v in rec.items()}
    absent = absent_mask(seq)
    if args.records is not None:  # every frame of both tracks, for reports computed afterwards
        extra = {} if absent is None else {"absent": absent}
        path = args.records / f"{name}.npz"
        np.savez_compressed(path, gt=seq.boxes, skip_first=skip_first, **arrays, **extra)
    return analyse(name, arrays, seq.boxes, absent, skip_first)


def verdicts(rec: dict[str, np.ndarray]) -> np.ndarray:
    """Per frame: this parting's test has ended at Wald's lower boundary (H_S rejected), not at the horizon
    (the pipeline's ``_parted_verdict``); from the recorded test state and evidence."""
    params = AdaptiveParams()
    lower = -(params.arbitration_fused_threshold or params.arbitration_threshold)
    out = np.zeros(len(rec["decided"]), bool)
    for i in range(1, len(out)):
        if rec["decided"][i]:
            # the frame the test ended holds its last evidence; later decided frames keep its outcome
            out[i] = out[i - 1] if rec["decided"][i - 1] else bool(rec["evidence"][i] <= lower)
    return out


def reports(rec: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """The reports of one recorded pass (N x 4 boxes, frame 0 the initial box)."""
    follow = (rec["parted"] & rec["decided"])[:, None]  # apart, and the test kept the fused track
    out = {
        "anchored": rec["reported"],
        "decided": np.where(follow, rec["fused"], rec["reported"]),
        "fused": rec["fused"],
    }
    if "evidence" in rec:  # apart, and the test rejected H_S (``report="verdict"``)
        out["verdict"] = np.where((rec["parted"] & verdicts(rec))[:, None], rec["fused"], rec["reported"])
    return out


def analyse(
    name: str, rec: dict[str, np.ndarray], gt: np.ndarray, absent: np.ndarray | None, skip_first: bool
) -> dict:
    """Counts by state and frames since the parting, and the three reports' Pr / SR (percent)."""
    out: dict = {"sequence": name, "frames": len(gt)}
    for label, p in reports(rec).items():
        m = evaluate_sequence(p, gt, absent=absent, skip_first=skip_first)
        out[f"{label}_pr"], out[f"{label}_sr"] = 100.0 * m.precision, 100.0 * m.success_rate
    valid = evaluation_mask(gt, absent, skip_first=True)  # frame 0 is never parted
    hit = {
        "fused_pr": center_error(rec["fused"], gt) < PRECISION_THRESHOLD,
        "shadow_pr": center_error(rec["shadow"], gt) < PRECISION_THRESHOLD,
        "fused_sr": iou(rec["fused"], gt) > SUCCESS_THRESHOLD,
        "shadow_sr": iou(rec["shadow"], gt) > SUCCESS_THRESHOLD,
    }
    counts: dict[str, list[int]] = {}
    k = 0
    for i, p in enumerate(rec["parted"]):
        k = k + 1 if p else 0
        if not (p and valid[i]):
            continue
        state = "decided" if rec["decided"][i] else "undecided"
        key = f"{state}:{min((k - 1) // BIN, LAST_BIN)}"
        row = counts.setdefault(key, [0, 0, 0, 0, 0])
        row[0] += 1
        for j, h in enumerate(("fused_pr", "shadow_pr", "fused_sr", "shadow_sr")):
            row[j + 1] += int(hit[h][i])
    out["counts"] = counts
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--dataset", default="got10k")
    ap.add_argument("--root", required=True)
    ap.add_argument("--dataset-opt", action="append", default=[])
    ap.add_argument("--stride", type=int, default=1)
    ap.add_argument("--weights", required=True)
    ap.add_argument("--out", required=True, type=Path)
    ap.add_argument("--sequences", nargs="*")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument(
        "--records",
        type=Path,
        help="also write RECORDS/<sequence>.npz: both tracks' boxes, rule 8's state and scores per frame",
    )
    ap.add_argument("--check", type=Path, help="per_sequence.csv of the anchored form: Pr / SR must match")
    ap.add_argument(
        "--check-tracker", default="htnn_adaptive_anchored", help="the anchored form's label in --check"
    )
    args = ap.parse_args()
    ds = load_dataset(args.dataset, args.root, **_options(args.dataset_opt))
    names = args.sequences or list(ds.names)
    skip_first = "got" in ds.name.lower().replace("-", "")
    args.out.mkdir(parents=True, exist_ok=True)
    if args.records is not None:
        args.records.mkdir(parents=True, exist_ok=True)
    log = args.out / "partings.jsonl"
    done = {}
    if log.is_file():
        for line in log.read_text().splitlines():
            r = json.loads(line)
            done[r["sequence"]] = r
    todo = [n for n in names if n not in done]
    with mp.Pool(args.workers) as pool, log.open("a") as fh:
        jobs = [(args, n, skip_first) for n in todo]
        for r in tqdm(pool.imap_unordered(track, jobs), total=len(todo), desc="partings"):
            fh.write(json.dumps(r) + "\n")
            fh.flush()
            done[r["sequence"]] = r
    rows = [done[n] for n in names]
    total: dict[str, np.ndarray] = {}
    for r in rows:
        for key, c in r["counts"].items():
            total[key] = total.get(key, np.zeros(5, int)) + c
    print("parted frames with ground truth, by the test's state and frames since the parting began:")
    print("state:bin  frames  fused Pr hits  ANN^SiamFC Pr hits  fused SR hits  ANN^SiamFC SR hits")
    for key in sorted(total):
        state, b = key.split(":")
        lo = int(b) * BIN + 1
        span = f"{lo}-{lo + BIN - 1}" if int(b) < LAST_BIN else f"{lo}+"
        print(f"{state:>9} {span:>6} " + " ".join(f"{v:>8d}" for v in total[key]))
    n = len(rows)
    for label in ("decided", "fused"):
        dpr = sum(r[f"{label}_pr"] - r["anchored_pr"] for r in rows) / n
        dsr = sum(r[f"{label}_sr"] - r["anchored_sr"] for r in rows) / n
        print(f"{label} - anchored over the {n} sequences run: {dpr:+.2f} / {dsr:+.2f} (mean Pr / SR points)")
    if args.check is not None:
        stored = {
            r["sequence"]: (100 * float(r["precision"]), 100 * float(r["success_rate"]))
            for r in csv.DictReader(args.check.open())
            if r["tracker"] == args.check_tracker
        }
        bad = [
            r["sequence"]
            for r in rows
            if max(
                abs(r["anchored_pr"] - stored[r["sequence"]][0]),
                abs(r["anchored_sr"] - stored[r["sequence"]][1]),
            )
            > 1e-6
        ]
        print(
            f"anchored against {args.check}: {n - len(bad)} of {n} identical"
            + (f"; differ: {bad}" if bad else "")
        )
    with (args.out / "partings.csv").open("w", newline="") as fh:
        keys = ["sequence", "frames"] + [
            f"{a}_{m}" for a in ("anchored", "decided", "fused") for m in ("pr", "sr")
        ]
        w = csv.writer(fh)
        w.writerow(keys + ["parted_frames", "decided_frames"])
        for r in rows:
            parted = sum(c[0] for c in r["counts"].values())
            dec = sum(c[0] for k, c in r["counts"].items() if k.startswith("decided"))
            w.writerow([r[k] if not isinstance(r[k], float) else f"{r[k]:.4f}" for k in keys] + [parted, dec])


if __name__ == "__main__":
    main()
