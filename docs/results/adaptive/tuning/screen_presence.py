"""ANN^SiamFC, htnn_adaptive and three variants of rules 8 and 10 from one pass per sequence.

Five trackers for little more than the price of one (fp32 on an AVX2-only CPU makes a 200-sequence run of
each cost 20-40 minutes):

- ANN^SiamFC is the default tracker's shadow (rule 8, ``shadow="always"``), which reproduces the
  ``siamfc`` tracker box for box (tests/test_pipeline.py); its box is read after every frame.
- The variant hands over on the evidence of H_S against H_F alone. Up to the first frame where the
  default's test has that evidence at or above A without handing over (the presence CUSUM below A), the
  two trackers take the same decisions on the same inputs, so their boxes are identical; only sequences
  with such a frame are run again with the variant.
- ``arbitration_undecided=evidence`` differs from the default only where a test ends undecided with that
  evidence at or above A, a frame at or after the one above: the same sequences are run again with it.
- ``report=likelier`` (rule 10) changes only the box reported, never the tracks: the pass runs with it,
  and the default's box is the fused track's own (``tracker.branch.box``) after every frame.
- ``--unchanged-from CSV`` (an earlier ``per_sequence.csv`` of the same trackers and code) skips the
  sequences where ANN^SiamFC and the default have the same Pr and SR there and copies their rows to every
  tracker: rule 10 reports one of the two tracks' boxes on each frame, so it can change Pr or SR only
  where they differ on some frame (per-sequence equality is taken for per-frame equality; a tracker the
  CSV lacks is copied as the default).

Writes ``per_sequence.csv`` in ``htnn eval``'s layout (trackers ``siamfc``, ``htnn_adaptive``,
``htnn_adaptive_nopresence``; boxes rounded to the runner's 3 decimals, the first frame not scored on
GOT-10k: as ``htnn eval``), so
``htnn compare OUT --tracker ... --baseline siamfc`` reads it. Every finished sequence is kept as a JSON
line in ``OUT/sequences.jsonl`` (boxes of all three, the frame of divergence), so an interrupted run
resumes where it stopped.

    python docs/results/adaptive/tuning/screen_presence.py --root /tmp/gen_val200 --dataset-opt subset=val \\
        --weights ../shared/weights/siamfc_original/siamfc_alexnet_original.pth --out /tmp/screen_val
    python docs/results/adaptive/tuning/screen_presence.py --dataset dev --root ../shared/data --stride 3 ...
"""

from __future__ import annotations

import argparse
import csv
import json
import multiprocessing as mp
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from htnn.evaluation.metrics import evaluate_sequence
from htnn.evaluation.runner import DatasetSpec, absent_mask, parse_assignments
from htnn.trackers.registry import build_tracker

TRACKERS = (
    "siamfc",
    "htnn_adaptive",
    "htnn_adaptive_nopresence",
    "htnn_adaptive_likelier",
    "htnn_adaptive_undecided",
)
RERUN = {
    "htnn_adaptive_nopresence": {"arbitration_presence": False},
    "htnn_adaptive_undecided": {"arbitration_undecided": "evidence"},
}
_ARGS: argparse.Namespace | None = None
_DATASET: DatasetSpec | None = None


def first_divergence(evidence: list[float | None], switched: list[bool], threshold: float) -> int | None:
    """Index of the first frame where the default's evidence of H_S against H_F reached ``threshold``
    without a hand-over (so the presence CUSUM held it back), or None."""
    for i, (e, s) in enumerate(zip(evidence, switched, strict=True)):
        if e is not None and e >= threshold and not s:
            return i
    return None


def _track(name: str) -> dict:
    torch.set_num_threads(1)  # as `htnn eval --workers 2`
    seq = _DATASET.sequence(name)
    tracker = build_tracker("htnn_adaptive", weights=_ARGS.weights, record=True, report="likelier")
    if tracker.config.adaptive.shadow != "always":
        raise SystemExit("the default htnn_adaptive must run its shadow always for this screen")
    tracker.init(seq.frame(0), seq.init_box)
    first = np.asarray(seq.init_box, float)
    default, shadow, likelier = [first], [first], [first]
    for i in range(1, len(seq)):
        likelier.append(np.asarray(tracker.update(seq.frame(i)), float))
        default.append(np.asarray(tracker.branch.box, float))  # the fused track's own: the default's
        shadow.append(np.asarray(tracker._shadow.box, float))
    diags = tracker.diagnostics
    diverged = first_divergence(
        [d.evidence for d in diags],
        [d.switched for d in diags],
        tracker.config.adaptive.arbitration_threshold,
    )
    boxes = {"siamfc": shadow, "htnn_adaptive": default, "htnn_adaptive_likelier": likelier}
    for variant, params in RERUN.items():
        boxes[variant] = default
        if diverged is not None:
            boxes[variant], _ = build_tracker("htnn_adaptive", weights=_ARGS.weights, **params).track(
                iter(seq), seq.init_box
            )
    return {
        "name": name,
        "diverged_frame": None if diverged is None else diags[diverged].frame,
        "boxes": {t: np.asarray(boxes[t]).tolist() for t in TRACKERS},
    }


def _unchanged_rows(path: Path, names: list[str]) -> dict[str, dict[str, list]]:
    """Rows of ``path`` for the sequences where ANN^SiamFC and the default agree in Pr and SR, per tracker."""
    rows: dict[str, dict[str, list]] = {}
    with open(path, newline="") as fh:
        for r in csv.DictReader(fh):
            metrics = (float(r[k]) for k in ("precision", "success_rate", "auc", "vne", "vse"))
            rows.setdefault(r["sequence"], {})[r["tracker"]] = [int(r["frames"]), *metrics, ""]
    copied = {}
    for name in names:
        own = rows.get(name, {})
        if "siamfc" in own and "htnn_adaptive" in own and own["siamfc"][1:3] == own["htnn_adaptive"][1:3]:
            default = own["htnn_adaptive"]
            copied[name] = {"siamfc": own["siamfc"], **{t: own.get(t, default) for t in TRACKERS[1:]}}
    return copied


def main() -> None:
    global _ARGS, _DATASET
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--dataset", default="got10k")
    parser.add_argument("--root", required=True)
    parser.add_argument("--dataset-opt", action="append", default=[], help="KEY=VALUE, as `htnn eval`")
    parser.add_argument("--stride", type=int, default=1)
    parser.add_argument("--weights", required=True)
    parser.add_argument("--out", required=True, type=Path)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--sequences", help="comma-separated names (default: all)")
    parser.add_argument("--unchanged-from", type=Path, help="an earlier per_sequence.csv (see above)")
    _ARGS = parser.parse_args()
    _DATASET = DatasetSpec(_ARGS.dataset, _ARGS.root, parse_assignments(_ARGS.dataset_opt), _ARGS.stride)
    names = _ARGS.sequences.split(",") if _ARGS.sequences else _DATASET.names()
    skip_first = "got" in _ARGS.dataset.lower().replace("-", "")  # as `htnn eval` (SPEC section 9)
    _ARGS.out.mkdir(parents=True, exist_ok=True)
    cache = _ARGS.out / "sequences.jsonl"
    done = {}
    if cache.exists():
        for line in cache.read_text().splitlines():
            if line.strip():
                row = json.loads(line)
                done[row["name"]] = row
    copied = _unchanged_rows(_ARGS.unchanged_from, names) if _ARGS.unchanged_from else {}
    todo = [n for n in names if n not in done and n not in copied]
    with mp.get_context("fork").Pool(_ARGS.workers) as pool, cache.open("a") as f:
        for row in tqdm(pool.imap_unordered(_track, todo), total=len(todo), desc="screen"):
            f.write(json.dumps(row) + "\n")
            f.flush()
            done[row["name"]] = row
    rows = []
    for tracker in TRACKERS:
        for name in names:
            if name in copied:
                rows.append([tracker, name, *copied[name][tracker]])
                continue
            seq = _DATASET.sequence(name)
            boxes = np.round(np.asarray(done[name]["boxes"][tracker]), 3)
            m = evaluate_sequence(
                boxes, np.asarray(seq.boxes, float), absent=absent_mask(seq), skip_first=skip_first
            )
            rows.append([tracker, name, m.frames, m.precision, m.success_rate, m.auc, m.vne, m.vse, ""])
    with open(_ARGS.out / "per_sequence.csv", "w", newline="") as fh:
        w = csv.writer(fh, lineterminator="\n")
        w.writerow(["tracker", "sequence", "frames", "precision", "success_rate", "auc", "vne", "vse", "fps"])
        w.writerows(rows)
    diverged = sorted(n for n in names if n in done and done[n]["diverged_frame"] is not None)
    print(f"{len(todo)} sequences tracked, {len(copied)} copied from {_ARGS.unchanged_from}")
    print(
        f"{len(diverged)} of {len(names)} sequences diverge without the presence test: {','.join(diverged)}"
    )
    for tracker in TRACKERS:
        pr = np.mean([r[3] for r in rows if r[0] == tracker]) * 100
        sr = np.mean([r[4] for r in rows if r[0] == tracker]) * 100
        print(f"{tracker:26s} Pr {pr:5.1f}  SR {sr:5.1f}")


if __name__ == "__main__":
    main()
