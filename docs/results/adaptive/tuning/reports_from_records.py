"""Per-sequence rows of reports computed from ``partings.py --records``, scored as ``htnn eval`` would.

Rule 10 changes only the box reported, never the tracks, so one recorded pass of the default gives every
report's boxes (``partings.reports``). This writes a ``per_sequence.csv`` that ``htnn compare`` reads: the
rows of ``--base`` (an ``htnn eval`` per_sequence.csv holding the default, ``--default``, and the
baselines) and, for each report, a tracker ``htnn_adaptive_<report>`` whose row is the default's stored row
where the sequence was not recorded (taken as unchanged: say so where it is used) and, where it was, the
metrics of the report's boxes rounded to 3 decimals (``htnn eval`` writes and scores ``%.3f`` boxes). The
``anchored`` report is the default itself: its recorded rows must equal the stored ones, which is checked.

    python docs/results/adaptive/tuning/reports_from_records.py --records /tmp/P_val200/rec \\
        --base stored_default.csv --base stored_siamfc.csv --out merged.csv --reports verdict decided
"""

from __future__ import annotations

import argparse
import csv
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from partings import reports  # noqa: E402

from htnn.evaluation.metrics import evaluate_sequence  # noqa: E402

FIELDS = ("tracker", "sequence", "frames", "precision", "success_rate", "auc", "vne", "vse", "fps")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--records", type=Path, required=True, help="the npz folder of partings.py --records")
    ap.add_argument("--base", type=Path, action="append", required=True, help="htnn eval per_sequence.csv")
    ap.add_argument("--default", default="htnn_adaptive_anchored", help="the default's label in --base")
    ap.add_argument("--reports", nargs="+", default=["verdict"])
    ap.add_argument("--out", type=Path, required=True)
    args = ap.parse_args()
    rows: list[dict] = []
    for path in args.base:
        rows += list(csv.DictReader(path.open()))
    default = {r["sequence"]: r for r in rows if r["tracker"] == args.default}
    if not default:
        raise SystemExit(f"no rows of {args.default!r} in {[str(p) for p in args.base]}")
    recorded = sorted(args.records.glob("*.npz"))
    mismatched = []
    new: dict[str, dict[str, dict]] = {label: {} for label in args.reports}
    for f in recorded:
        d = dict(np.load(f))
        name = f.stem
        if name not in default:
            raise SystemExit(f"{f}: sequence {name!r} has no {args.default} row in --base")
        boxes = reports(d)
        absent = d.get("absent")
        for label in ["anchored", *args.reports]:
            m = evaluate_sequence(
                np.round(boxes[label], 3), d["gt"], absent=absent, skip_first=bool(d["skip_first"])
            )
            row = dict(default[name], tracker=f"htnn_adaptive_{label}")
            row.update(precision=m.precision, success_rate=m.success_rate, auc=m.auc, vne=m.vne, vse=m.vse)
            if label == "anchored":
                stored = default[name]
                if (
                    max(
                        abs(m.precision - float(stored["precision"])),
                        abs(m.success_rate - float(stored["success_rate"])),
                    )
                    > 1e-9
                ):
                    mismatched.append(name)
            else:
                new[label][name] = row
    print(
        f"{len(recorded)} recorded sequences; the default reproduced on {len(recorded) - len(mismatched)}"
        + (f"; differs on {mismatched}" if mismatched else "")
    )
    out = list(rows)
    for label, recs in new.items():
        changed = 0
        for name, stored in default.items():
            row = recs.get(name, dict(stored, tracker=f"htnn_adaptive_{label}"))
            changed += name in recs and (
                row["precision"] != float(stored["precision"])
                or row["success_rate"] != float(stored["success_rate"])
            )
            out.append(row)
        print(f"{label}: {changed} sequences differ from the default in Pr or SR")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    with args.out.open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=FIELDS, extrasaction="ignore")
        w.writeheader()
        w.writerows(out)


if __name__ == "__main__":
    main()
