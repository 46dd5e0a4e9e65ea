"""``htnn demo``: the embedded default job, real tracking with the bundled weights on generated data.

1. Generates (or reuses a cached copy of) the ``demo`` preset of the generated benchmark (GOT-10k layout).
2. Runs HTNN and every baseline that has bundled weights over it, in parallel, resumably.
3. Prints the paper-style overall table (Pr, SR, VNE) and writes precision/success plots, the ablation
   table, the drift curves and one annotated video under the output folder, which it names at the end.
"""

from __future__ import annotations

import os
import time
import warnings
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["ASSETS", "bundled", "default_cache", "run_demo"]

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


def _annotated_video(weights: str, seq: Any, path: Path, fps: float) -> Path | None:
    """HTNN's track of ``seq`` with its maps as a video; returns the path written (see :mod:`htnn.viz`)."""
    from htnn.trackers.registry import build_tracker
    from htnn.viz import VideoAnnotator

    tracker = build_tracker("htnn", weights=weights, record=True)
    with VideoAnnotator(path, fps=fps, title="htnn") as video:
        for i in range(len(seq)):
            image = seq.frame(i)
            if i == 0:
                tracker.init(image, seq.boxes[0])
                box, diag = seq.boxes[0], None
            else:
                box = tracker.update(image)
                diag = tracker.diagnostics.pop() if tracker.diagnostics else None
            video.write(image, box, seq.boxes[i], diag, frame=i + 1)
    return video.path


def _curve_plots(ctx: Any, roles: tuple[str, ...], out: Path) -> list[Path]:
    """Precision (0-50 px) and success (IoU 0-1) plots of every role, toolkit style, AUC in the legend."""
    from htnn.evaluation.metrics import CE_THRESHOLDS, IOU_THRESHOLDS, absent_mask, evaluate_sequence
    from htnn.experiments.common import LABELS, pyplot, save_figure

    plt = pyplot()
    sel = ctx.selections[0]
    curves: dict[str, tuple[np.ndarray, np.ndarray, float, float]] = {}
    for role in roles:
        spec = ctx.spec(role)
        if spec is None:
            continue
        pcs, scs, aucs, precs = [], [], [], []
        for name in sel.names():
            seq = sel.dataset.sequence(name)
            m = evaluate_sequence(
                ctx.cache.boxes(spec, sel, name), seq.boxes, absent=absent_mask(seq), skip_first=True
            )
            pcs.append(m.precision_curve)
            scs.append(m.success_curve)
            aucs.append(m.auc)
            precs.append(m.precision)
        curves[role] = (
            np.nanmean(pcs, 0),
            np.nanmean(scs, 0),
            float(np.nanmean(aucs)),
            float(np.nanmean(precs)),
        )
    paths = []
    for kind in ("precision", "success"):
        fig, ax = plt.subplots(figsize=(5.5, 4.2))
        order = sorted(curves, key=lambda r: -(curves[r][3] if kind == "precision" else curves[r][2]))
        for role in order:
            pc, sc, auc_, pr = curves[role]
            label = LABELS.get(role, role)
            if kind == "precision":
                ax.plot(CE_THRESHOLDS, pc, label=f"{label} [{pr:.3f}]")
            else:
                ax.plot(IOU_THRESHOLDS, sc, label=f"{label} [{auc_:.3f}]")
        if kind == "precision":
            ax.set(xlabel="location error threshold (px)", ylabel="precision", title="Precision plots (demo)")
        else:
            ax.set(xlabel="overlap threshold", ylabel="success rate", title="Success plots (demo)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, loc="lower right" if kind == "precision" else "lower left")
        paths.append(save_figure(fig, out / f"{kind}_plots.png"))
    return paths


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
    from htnn.experiments.ablation import run_ablation
    from htnn.experiments.common import ExperimentContext, ResultCache, Selection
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
        argv=["htnn", "demo", "--out", str(out)],
    )
    print(f"[2/4] tracking with HTNN and the baselines ({workers} worker(s))")
    overall = run_overall(ctx)
    print("[3/4] ablation, drift analysis, precision/success plots")
    ablation = run_ablation(ctx)
    drift = run_drift(ctx)
    _curve_plots(ctx, OVERALL_ROLES, out)

    seqs = load_dataset("got10k", data_root, subset=split)
    # The annotated video: the sequence where HTNN's continuity matters most is the smoothest one.
    name = seqs.names[0]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        seq = seqs[name]
    video = out / f"htnn_{name}.webm"
    print(f"[4/4] annotated video of {name}")
    _annotated_video(str(weights), seq, video, fps=10.0)

    print()
    for result in (overall, ablation):
        for table in result.tables:
            print(table)
            print()
    for note in overall.notes + drift.notes:
        print(f"note: {note}")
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
