"""``htnn demo``: the embedded default job, real tracking with the bundled weights on generated data.

1. Generates (or reuses a cached copy of) the ``demo`` preset of the generated benchmark (GOT-10k layout).
2. Runs HTNN and every baseline over SiamFC that has bundled weights, and the NanoTrack family (the
   bundled NanoTrack v2 network), over it, in parallel, resumably.
3. Writes the paper-style overall table, the ablations over both branches, precision/success plots, the
   drift curves and one annotated video under the output folder, then prints a terminal-width summary of
   the tables and notes in plain words, and names the folder.
"""

from __future__ import annotations

import os
import time
import warnings
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from htnn.experiments.common import ExperimentResult

__all__ = ["ASSETS", "bundled", "default_cache", "closing_summary", "run_demo", "DEMO_NANOTRACK_ROLES"]

#: The NanoTrack family beside the paper's trackers in the demo's overall table (its ablation has its own).
DEMO_NANOTRACK_ROLES = ("nanotrack", "htnn_nano", "htnn_adaptive_nano")
#: The tracker of the demo's annotated video (its S_A, M, S_C, S_H maps are shown below the frame).
VIDEO_TRACKER = "htnn_nano"
#: The SiamFC network's arithmetic in the demo: int8 is the fastest on both CPU classes (1.6x fp32 end to
#: end on AVX2-only CPUs, 2x bf16 on AVX-512 ones), which keeps the demo within 3 minutes. It is not free
#: on AVX2-only CPUs: -2.1 Pr / -2.5 SR points against fp32 on the 29 real sequences (on AVX-512 within
#: 0.6 point of bf16 on 15; docs/results/bench/README.md), so the trackers' own default stays fp32 there.
DEMO_PRECISION = "int8"

ASSETS = Path(__file__).resolve().parent / "assets"
BUNDLED = {
    "siamfc": "siamfc_htnn.pth",
    "flynet": "flynet_htnn.pth",
    "hstnn": "hstnn_head.pth",
}


def bundled(kind: str) -> Path | None:
    """Path of a bundled checkpoint (``siamfc``, ``flynet``, ``hstnn``), or None when not shipped."""
    p = ASSETS / BUNDLED[kind]
    return p if p.is_file() else None


def default_cache() -> Path:
    """Where generated demo data is cached: ``$HTNN_CACHE`` or ``~/.cache/htnn``."""
    return Path(os.environ.get("HTNN_CACHE", Path.home() / ".cache" / "htnn"))


def _annotated_video(tracker_name: str, seq: Any, path: Path, fps: float) -> Path | None:
    """A tracker's track of ``seq`` with its maps as a video (bundled weights); returns the path written
    (see :mod:`htnn.viz`)."""
    from htnn.trackers.registry import build_tracker
    from htnn.viz import VideoAnnotator

    tracker = build_tracker(tracker_name, record=True)
    with VideoAnnotator(path, fps=fps, title=tracker_name) as video:
        for i in range(len(seq)):
            image = seq.frame(i)
            if i == 0:
                tracker.init(image, seq.boxes[0])
                box, diag = seq.boxes[0], None
            else:
                box = tracker.update(image)
                diag = tracker.diagnostics.pop() if tracker.diagnostics else None
            video.write(video.compose(image, box, seq.boxes[i], diag, frame=i + 1))
    return video.path


def _curve_plots(ctx: Any, roles: tuple[str, ...], out: Path) -> list[Path]:
    """Precision (0-50 px) and success (IoU 0-1) plots of every role, toolkit style, each legend naming
    its score (Pr@20px, AUC): the eval report's plots with the paper's tracker names."""
    from htnn.evaluation.metrics import absent_mask, evaluate_sequence
    from htnn.evaluation.reports import plot_precision_and_success
    from htnn.experiments.common import LABELS

    sel = ctx.selections[0]
    precision: dict[str, tuple[np.ndarray, float]] = {}
    success: dict[str, tuple[np.ndarray, float]] = {}
    for role in roles:
        spec = ctx.spec(role)
        if spec is None:
            continue
        metrics = []
        for name in sel.names():
            seq = sel.dataset.sequence(name)
            boxes = ctx.cache.boxes(spec, sel, name)
            metrics.append(evaluate_sequence(boxes, seq.boxes, absent=absent_mask(seq), skip_first=True))
        label = LABELS.get(role, role)
        precision[label] = (
            np.nanmean([m.precision_curve for m in metrics], 0),
            float(np.nanmean([m.precision for m in metrics])),
        )
        success[label] = (
            np.nanmean([m.success_curve for m in metrics], 0),
            float(np.nanmean([m.auc for m in metrics])),
        )
    return plot_precision_and_success(out, precision, success, sel.label)


def closing_summary(results: list[ExperimentResult], notes: list[str]) -> str:
    """What the demo prints at the end: each result's tables as a terminal shows them (at most
    ``TERMINAL_WIDTH`` characters a line; the full tables are in the files it lists) and the notes,
    wrapped to the same width."""
    import textwrap

    from htnn.experiments.tables import TERMINAL_WIDTH

    parts = [table for result in results for table in result.printed]
    parts += [
        "\n".join(textwrap.wrap(f"note: {note}", TERMINAL_WIDTH, subsequent_indent="  ")) for note in notes
    ]
    return "\n".join(parts) + "\n"


def run_demo(
    out: str | Path = "htnn_demo",
    data: str | Path | None = None,
    weights: str | Path | None = None,
    workers: int = 2,
    progress: bool = True,
    sequences: int | None = None,
    frames: int | None = None,
) -> dict[str, Any]:
    """Run the demo; returns {"out", "overall", "seconds", "video"}.

    ``sequences``/``frames`` shrink the generated benchmark (quick checks); the default is the full preset.
    """
    from htnn.datasets.generator import generate_benchmark, preset, with_overrides
    from htnn.datasets.registry import load_dataset
    from htnn.evaluation.specs import DatasetSpec
    from htnn.experiments.ablation import NANOTRACK_ABLATION_ROLES, run_ablation
    from htnn.experiments.cache import ResultCache, Selection
    from htnn.experiments.common import ExperimentContext
    from htnn.experiments.drift import run_drift
    from htnn.experiments.overall import OVERALL_ROLES, run_overall

    start = time.perf_counter()
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    weights = Path(weights) if weights is not None else bundled("siamfc")
    if weights is None:
        raise FileNotFoundError(f"no bundled SiamFC weights in {ASSETS}; pass --weights FILE.pth")
    data_root = Path(data) if data is not None else default_cache() / "demo"
    config = with_overrides(preset("demo"), n_sequences=sequences, n_frames=frames)
    print(f"[1/4] generated benchmark: {data_root} (reused when already complete)")
    generate_benchmark(data_root, config, progress=progress)
    split = config.split

    flynet, hstnn = bundled("flynet"), bundled("hstnn")
    dataset = DatasetSpec("got10k", str(data_root), options={"subset": split})
    ctx = ExperimentContext(
        selections=[Selection(dataset)],
        out=out,
        cache=ResultCache(out / "cache", seed=0, workers=workers, progress=progress),
        weights=str(weights),
        flynet_weights=None if flynet is None else str(flynet),
        hstnn_head=None if hstnn is None else str(hstnn),
        params={"precision": DEMO_PRECISION},
        argv=["htnn", "demo", "--out", str(out)],
    )
    roles = (*OVERALL_ROLES, *DEMO_NANOTRACK_ROLES)
    print(
        f"[2/4] tracking with HTNN, the baselines (SiamFC network in {DEMO_PRECISION}) and the NanoTrack "
        f"family ({workers} worker(s))"
    )
    overall = run_overall(ctx, roles)
    print("[3/4] ablations, drift analysis, precision/success plots")
    ablation = run_ablation(ctx)
    ablation_nano = run_ablation(ctx, NANOTRACK_ABLATION_ROLES, name="ablation_nano")
    drift = run_drift(ctx)
    _curve_plots(ctx, roles, out)

    seqs = load_dataset("got10k", data_root, subset=split)
    # The annotated video: the sequence where HTNN's continuity matters most is the smoothest one.
    name = seqs.names[0]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        seq = seqs[name]
    video = out / f"{VIDEO_TRACKER}_{name}.webm"
    print(f"[4/4] annotated video of {name} ({VIDEO_TRACKER})")
    video = _annotated_video(VIDEO_TRACKER, seq, video, fps=10.0)

    print()
    print(closing_summary([overall, ablation, ablation_nano], overall.notes + drift.notes))
    seconds = time.perf_counter() - start
    print(f"\nwrote everything under {out.resolve()} ({seconds:.0f} s):")
    for p in sorted(out.rglob("*")):
        if (
            p.is_file()
            and "cache" not in p.parts
            and p.suffix in (".png", ".md", ".csv", ".webm", ".mp4", ".json")
        ):
            print(f"  {p.relative_to(out)}")
    return {"out": str(out), "overall": overall.data, "seconds": seconds, "video": str(video)}
