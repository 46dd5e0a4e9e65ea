"""Reports of an evaluation: metrics from result files, ``summary.json``, CSVs, drift, plots.

Files written in ``OUT`` (each atomically):

* ``summary.json``: ``{"dataset", "trackers": {NAME: {sequences, frames, precision, success_rate, auc,
  vne, fps}}}``. Every value is the *mean over sequences of the per-sequence value* (the paper's mean
  precision etc.); ``frames`` is the number of frames tracked (after ``stride``); ``fps`` is the mean of
  per-sequence ``frames / total seconds``. A value undefined for every sequence is ``null``.
* ``per_sequence.csv`` (tracker, sequence, frames, precision, success_rate, auc, vne, vse, fps) and
  ``per_attribute.csv`` (tracker, attribute, sequences, precision, success_rate, vne); undefined values
  are empty cells.
* ``drift.json``: the drift parameters and, per tracker, the failure counts and per-sequence onsets.
* ``precision_plots.png`` and ``success_plots.png``: the toolkit-style curves, best tracker first, the
  legend naming its score (precision at 20 px, ``Pr@20px``; area under the success curve, ``AUC``).
"""

from __future__ import annotations

import csv
import dataclasses
import io
import os
import sys
from collections.abc import Iterable
from collections.abc import Sequence as SequenceABC
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from htnn.evaluation.drift import DriftParams, analyze_drift, drift_counts
from htnn.evaluation.metrics import (
    CE_THRESHOLDS,
    IOU_THRESHOLDS,
    PRECISION_THRESHOLD,
    SequenceMetrics,
    absent_mask,
    evaluate_sequence,
)
from htnn.evaluation.store import TrackerResults, json_text
from htnn.files import atomic_write, atomic_write_text

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = [
    "SUMMARY_KEYS",
    "mean_finite",
    "finite_or_none",
    "evaluate_tracker",
    "evaluate_results",
    "csv_text",
    "pyplot",
    "save_figure",
    "curves_figure",
    "save_curves",
    "plot_precision_and_success",
    "write_reports",
]

SUMMARY_KEYS = ("precision", "success_rate", "auc", "vne", "fps")


def mean_finite(values: Iterable[float | None]) -> float:
    """Mean of the finite values (None and NaN left out); NaN when there is none."""
    v = np.array([x for x in values if x is not None and np.isfinite(x)], dtype=np.float64)
    return float(v.mean()) if len(v) else float("nan")


def finite_or_none(v: float | None) -> float | None:
    """``v`` as a float, None where it is undefined (JSON has no NaN)."""
    return float(v) if v is not None and np.isfinite(v) else None


def evaluate_tracker(
    results: TrackerResults,
    sequences: SequenceABC[Any],
    skip_first: bool = False,
    inclusive: bool = False,
) -> dict[str, SequenceMetrics]:
    """Metrics of one tracker directory's results for the given Sequence objects (by sequence name)."""
    out: dict[str, SequenceMetrics] = {}
    for seq in sequences:
        boxes, times = results.load(seq.name)
        gt = np.asarray(seq.boxes, dtype=np.float64)
        if len(boxes) != len(gt):
            raise ValueError(f"{results.paths(seq.name)[0]} has {len(boxes)} boxes for {len(gt)} frames")
        out[seq.name] = evaluate_sequence(
            boxes, gt, absent=absent_mask(seq), skip_first=skip_first, times=times, inclusive=inclusive
        )
    return out


def evaluate_results(
    results_dir: str | os.PathLike,
    tracker: str,
    sequences: SequenceABC[Any],
    skip_first: bool = False,
    inclusive: bool = False,
) -> dict[str, SequenceMetrics]:
    """Metrics of ``tracker``'s result files under ``results_dir`` (``OUT/results``)."""
    return evaluate_tracker(TrackerResults(Path(results_dir) / tracker), sequences, skip_first, inclusive)


def csv_text(header: SequenceABC[str], rows: Iterable[SequenceABC[Any]]) -> str:
    """CSV text (``\\n`` line ends) with non-finite floats as empty cells."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(header)
    for row in rows:
        w.writerow(["" if isinstance(v, float) and not np.isfinite(v) else v for v in row])
    return buf.getvalue()


def pyplot() -> Any:
    """``matplotlib.pyplot`` on the non-interactive Agg backend (unless one was chosen already)."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    return plt


def save_figure(fig: Any, path: str | os.PathLike, dpi: int = 120, **savefig: Any) -> Path:
    """Save ``fig`` as PNG to ``path`` atomically (a unique temporary file, then a rename; concurrent
    writers of one path never collide) and close it. ``savefig`` defaults to ``bbox_inches="tight"``."""
    path = Path(path)
    options = {"bbox_inches": "tight", **savefig}
    atomic_write(path, lambda f: fig.savefig(f, format="png", dpi=dpi, **options))
    plt = sys.modules.get("matplotlib.pyplot")
    if plt is not None:
        plt.close(fig)
    return path


def curves_figure(
    x: np.ndarray,
    curves: dict[str, tuple[np.ndarray, float]],
    xlabel: str,
    ylabel: str,
    title: str,
    score_label: str,
) -> Figure:
    """One toolkit-style plot: a curve per tracker, the legend ranked by the score beside each name.

    The legend names the score (``score_label``, e.g. ``AUC`` or ``Pr@20px``), so a reader does not take
    a success plot's AUC for the success rate at IoU 0.5 that the tables report. A figure of its own
    (not pyplot's global state), so plots can be made from any thread."""
    from matplotlib.figure import Figure

    styles = [c + m for m in ("-", "--", "-.") for c in [""] * 10]
    order = sorted(curves, key=lambda k: -np.nan_to_num(curves[k][1], nan=-1.0))
    fig = Figure()
    ax = fig.subplots()
    lines, legends = [], []
    for i, name in enumerate(order):
        (line,) = ax.plot(x, curves[name][0], styles[i % len(styles)])
        lines.append(line)
        legends.append(f"{name}: {score_label} {curves[name][1]:.3f}")
    ax.legend(lines, legends, loc="center left", bbox_to_anchor=(1, 0.5), fontsize=7.4)
    ax.set(xlabel=xlabel, ylabel=ylabel, xlim=(x.min(), x.max()), ylim=(0, 1), title=title)
    ax.grid(True)
    fig.tight_layout()
    return fig


def save_curves(fig: Figure, path: str | os.PathLike) -> Path:
    """A :func:`curves_figure` saved as a PNG at ``path``, its legend (outside the axes) included."""
    return save_figure(fig, path, dpi=150, bbox_extra_artists=(fig.axes[0].get_legend(),))


def plot_precision_and_success(
    out: Path,
    precision: dict[str, tuple[np.ndarray, float]],
    success: dict[str, tuple[np.ndarray, float]],
    dataset_label: str,
) -> list[Path]:
    """``OUT/precision_plots.png`` (mean precision curve over 0-50 px, legend: Pr@20px) and
    ``OUT/success_plots.png`` (mean success curve over IoU 0-1, legend: AUC) of each tracker
    (name -> (curve, score)); a plot without any curve is not written."""
    paths = []
    if precision:
        paths.append(
            save_curves(
                curves_figure(
                    CE_THRESHOLDS,
                    precision,
                    "Location error threshold (px)",
                    "Precision (fraction of frames)",
                    f"Precision plots of OPE on {dataset_label}",
                    f"Pr@{PRECISION_THRESHOLD:g}px",
                ),
                out / "precision_plots.png",
            )
        )
    if success:
        paths.append(
            save_curves(
                curves_figure(
                    IOU_THRESHOLDS,
                    success,
                    "Overlap threshold (IoU)",
                    "Success rate (fraction of frames)",
                    f"Success plots of OPE on {dataset_label}",
                    "AUC",
                ),
                out / "success_plots.png",
            )
        )
    return paths


def write_reports(
    out: Path,
    dataset_name: str,
    trackers: dict[str, TrackerResults],
    sequences: list[Any],
    skip_first: bool,
    inclusive: bool = False,
    plots: bool = True,
    drift_params: DriftParams | None = None,
    dataset_label: str | None = None,
) -> dict[str, Any]:
    """Write every report file of the module docstring for ``trackers`` (label -> its results) on
    ``sequences``; returns the summary. ``dataset_name`` is recorded in ``summary.json``; the plots'
    titles name the dataset by ``dataset_label`` where given (a generated benchmark's display name)."""
    summary: dict[str, Any] = {"dataset": dataset_name, "trackers": {}}
    per_seq_rows: list[list[Any]] = []
    per_attr_rows: list[list[Any]] = []
    prec_curves: dict[str, tuple[np.ndarray, float]] = {}
    succ_curves: dict[str, tuple[np.ndarray, float]] = {}
    drift: dict[str, Any] = {}
    attrs = sorted({a for seq in sequences for a in seq.attributes})
    for name, results in trackers.items():
        metrics = evaluate_tracker(results, sequences, skip_first, inclusive)
        ms = list(metrics.values())
        summary["trackers"][name] = {
            "sequences": len(ms),
            "frames": int(sum(m.frames for m in ms)),
            **{k: finite_or_none(mean_finite(getattr(m, k) for m in ms)) for k in SUMMARY_KEYS},
        }
        for seq in sequences:
            m = metrics[seq.name]
            per_seq_rows.append(
                [name, seq.name, m.frames, m.precision, m.success_rate, m.auc, m.vne, m.vse, m.fps]
            )
        for a in attrs:
            sel = [metrics[s.name] for s in sequences if a in s.attributes]
            per_attr_rows.append(
                [
                    name,
                    a,
                    len(sel),
                    mean_finite(m.precision for m in sel),
                    mean_finite(m.success_rate for m in sel),
                    mean_finite(m.vne for m in sel),
                ]
            )
        valid_p = [m.precision_curve for m in ms if np.isfinite(m.precision_curve).all()]
        valid_s = [m.success_curve for m in ms if np.isfinite(m.success_curve).all()]
        if valid_p:
            prec_curves[name] = (np.mean(valid_p, axis=0), mean_finite(m.precision for m in ms))
        if valid_s:
            sc = np.mean(valid_s, axis=0)
            succ_curves[name] = (sc, float(np.mean(sc)))
        analyses = [
            analyze_drift(results.load(seq.name)[0], seq.boxes, drift_params, absent=absent_mask(seq))
            for seq in sequences
        ]
        drift[name] = {
            **drift_counts(analyses).as_dict(),
            "per_sequence": {
                s.name: {
                    "failed": a.failed,
                    "onset": a.onset,
                    "critical_ratio": finite_or_none(a.critical_ratio),
                }
                for s, a in zip(sequences, analyses, strict=True)
            },
        }
    atomic_write_text(out / "summary.json", json_text(summary))
    atomic_write_text(
        out / "per_sequence.csv",
        csv_text(
            ["tracker", "sequence", "frames", "precision", "success_rate", "auc", "vne", "vse", "fps"],
            per_seq_rows,
        ),
    )
    atomic_write_text(
        out / "per_attribute.csv",
        csv_text(["tracker", "attribute", "sequences", "precision", "success_rate", "vne"], per_attr_rows),
    )
    atomic_write_text(
        out / "drift.json", json_text({"params": dataclasses.asdict(drift_params or DriftParams()), **drift})
    )
    if plots:
        plot_precision_and_success(out, prec_curves, succ_curves, dataset_label or dataset_name)
    return summary
