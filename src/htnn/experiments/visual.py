"""Visual analytics: response-map panels over consecutive frames and trajectory / offset / IoU triptychs.

Intervals are chosen from the cached results unless given: for HTNN vs ANN^SiamFC (and vs CANN^DH) the
window where HTNN's IoU exceeds the other's by the most. The panels re-track the chosen sequence from its
first frame with ``record=True`` (diagnostics: S_A, S_C, S_H of every frame) up to the window's end; the
boxes and the window's maps are kept beside the tracker's cached results
(``CACHE/<hash>/recorded/<sequence>_<first>_<last>.npz``), so a warm cache draws the panels again without
tracking.
"""

from __future__ import annotations

import dataclasses
from types import SimpleNamespace
from typing import Any

import numpy as np

from htnn.evaluation.metrics import centers, iou
from htnn.evaluation.reports import pyplot, save_figure
from htnn.experiments.cache import Selection
from htnn.experiments.common import LABELS, ExperimentContext, ExperimentResult
from htnn.experiments.tables import write_config, write_json
from htnn.files import atomic_write

__all__ = ["best_window", "choose_intervals", "record_run", "recorded_run", "run_visual"]

#: The response maps the panels draw.
MAPS = ("S_A", "S_C", "S_H")

COLORS = {"gt": "lime", "htnn": "red", "siamfc": "deepskyblue", "cann_dh": "orange"}


def best_window(gain: np.ndarray, length: int, max_end: int | None = None) -> tuple[int, float]:
    """Start of the ``length``-frame window (frames >= 1) with the largest mean ``gain``; (start, mean)."""
    g = np.nan_to_num(np.asarray(gain, float), nan=0.0)
    n = len(g) if max_end is None else min(len(g), max_end)
    if n - 1 < length:
        return 1, float(np.mean(g[1:n])) if n > 1 else float("nan")
    c = np.concatenate([[0.0], np.cumsum(g[:n])])
    means = (c[length + 1 :] - c[1 : n - length + 1]) / length  # windows starting at 1 .. n-length
    s = int(np.argmax(means))
    return s + 1, float(means[s])


def choose_intervals(
    ctx: ExperimentContext,
    sel: Selection,
    specs: dict[str, Any],
    other: str,
    length: int,
    count: int = 1,
    max_end: int | None = None,
    exclude: tuple[str, ...] = (),
) -> list[dict[str, Any]]:
    """The ``count`` sequences (distinct) whose best ``length``-frame window of IoU(HTNN) - IoU(other)
    is largest, with that window."""
    cands = []
    for n in sel.names():
        if n in exclude:
            continue
        gt = sel.dataset.sequence(n).boxes
        ih = iou(ctx.cache.boxes(specs["htnn"], sel, n), gt)
        io = iou(ctx.cache.boxes(specs[other], sel, n), gt)
        start, gain = best_window(ih - io, length, max_end)
        cands.append({"dataset": sel.name, "sequence": n, "start": start, "length": length, "gain": gain})
    cands.sort(key=lambda c: -np.nan_to_num(c["gain"], nan=-np.inf))
    return cands[:count]


def record_run(spec: Any, seq: Any, last: int) -> tuple[np.ndarray, dict[int, Any]]:
    """Track ``seq`` frames 0..last with ``record=True``; (boxes, {frame: FrameDiagnostics})."""
    tracker = dataclasses.replace(spec, params={**spec.params, "record": True}).build()
    boxes = [np.asarray(seq.init_box, float)]
    tracker.init(seq.frame(0), seq.init_box)
    for i in range(1, last + 1):
        boxes.append(np.asarray(tracker.update(seq.frame(i)), float))
    diags = {int(d.frame): d for d in getattr(tracker, "diagnostics", []) or []}
    return np.stack(boxes), diags


def recorded_run(
    ctx: ExperimentContext, spec: Any, sel: Selection, seq: Any, first: int, last: int
) -> tuple[np.ndarray, dict[int, Any]]:
    """:func:`record_run` up to ``last``, its boxes and the maps of frames ``first..last`` kept in the
    cache (module docstring) and read from there when present."""
    path = ctx.cache.directory(spec, sel.dataset) / "recorded" / f"{seq.name}_{first}_{last}.npz"
    if path.is_file():
        with np.load(path) as f:
            maps = {
                t: {k: f[f"{k}_{t}"] for k in MAPS if f"{k}_{t}" in f.files} for t in range(first, last + 1)
            }
            return f["boxes"], {t: SimpleNamespace(frame=t, **m) for t, m in maps.items()}
    boxes, diags = record_run(spec, seq, last)
    arrays = {"boxes": boxes}
    for t in range(first, last + 1):
        for k in MAPS:
            m = getattr(diags.get(t), k, None)
            if m is not None:
                arrays[f"{k}_{t}"] = np.asarray(m)
    atomic_write(path, lambda f: np.savez_compressed(f, **arrays))
    return boxes, diags


def _crop(image: np.ndarray, boxes: list[np.ndarray]) -> tuple[np.ndarray, float, float]:
    b = np.stack(boxes)
    c = centers(b[:1])[0]
    side = max(4.0 * float(np.sqrt(max(b[0, 2] * b[0, 3], 1.0))), 60.0)
    h, w = image.shape[:2]
    x0, y0 = int(max(0, c[0] - side / 2)), int(max(0, c[1] - side / 2))
    x1, y1 = int(min(w, c[0] + side / 2)), int(min(h, c[1] + side / 2))
    return image[y0:y1, x0:x1], float(x0), float(y0)


def _panel(
    seq: Any, start: int, frames: int, other: str, runs: dict[str, tuple[np.ndarray, dict]], title: str
) -> Any:
    plt = pyplot()
    from matplotlib.patches import Rectangle

    rows: list[tuple[str, str, str]] = [("image", "", "")]
    rows += [(other, "S_A", f"{LABELS[other]} S_A")]
    if other != "siamfc":
        rows += [(other, "S_C", f"{LABELS[other]} S_C")]
    rows += [("htnn", "S_A", "HTNN S_A"), ("htnn", "S_C", "HTNN S_C"), ("htnn", "S_H", "HTNN S_H")]
    fig, axes = plt.subplots(len(rows), frames, figsize=(2.0 * frames, 2.0 * len(rows)), squeeze=False)
    for j in range(frames):
        t = start + j
        gt = seq.boxes[t]
        img = seq.frame(t)
        crop, x0, y0 = _crop(img, [gt])
        ax = axes[0, j]
        ax.imshow(crop)
        for key, box in (("gt", gt), ("htnn", runs["htnn"][0][t]), (other, runs[other][0][t])):
            ax.add_patch(
                Rectangle((box[0] - x0, box[1] - y0), box[2], box[3], fill=False, ec=COLORS[key], lw=1.2)
            )
        for key in ("htnn", other):
            tr = centers(runs[key][0][max(0, t - 8) : t + 1])
            ax.plot(tr[:, 0] - x0, tr[:, 1] - y0, "-", c=COLORS[key], lw=0.8)
        trg = centers(seq.boxes[max(0, t - 8) : t + 1])
        ax.plot(trg[:, 0] - x0, trg[:, 1] - y0, "-", c=COLORS["gt"], lw=0.8)
        ax.set_title(f"#{t}", fontsize=8)
        for i, (role, key, label) in enumerate(rows[1:], start=1):
            ax = axes[i, j]
            d = runs[role][1].get(t)
            m = None if d is None else getattr(d, key, None)
            if m is not None:
                ax.imshow(m, cmap="jet")
                r, c = np.unravel_index(int(np.argmax(m)), m.shape)
                ax.plot(c, r, "w+", ms=6)
            else:
                ax.text(0.5, 0.5, "n/a", ha="center", va="center", transform=ax.transAxes)
            if j == 0:
                ax.set_ylabel(label, fontsize=8)
    for ax in axes.flat:
        ax.set_xticks([])
        ax.set_yticks([])
    axes[0, 0].set_ylabel("frame (GT green)", fontsize=8)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    return fig


def _triptych(
    ctx: ExperimentContext, sel_by_name: dict[str, Selection], specs: dict, picks: list[dict], context: int
) -> Any:
    plt = pyplot()
    fig, axes = plt.subplots(3, len(picks), figsize=(4.2 * len(picks), 10), squeeze=False)
    for j, p in enumerate(picks):
        sel = sel_by_name[p["dataset"]]
        seq = sel.dataset.sequence(p["sequence"])
        lo, hi = max(0, p["start"] - context), min(len(seq), p["start"] + p["length"] + context)
        gt = seq.boxes
        cg = centers(gt)
        ax_t, ax_o, ax_i = axes[0, j], axes[1, j], axes[2, j]
        ax_t.plot(cg[lo:hi, 0], cg[lo:hi, 1], "k-", lw=1.5, label="ground truth")
        for role in ("htnn", p["other"]):
            b = ctx.cache.boxes(specs[role], sel, p["sequence"])
            c = centers(b)
            ax_t.plot(c[lo:hi, 0], c[lo:hi, 1], "-", c=COLORS[role], lw=1, label=LABELS[role])
            off = c[lo:hi] - cg[lo:hi]
            ax_o.scatter(off[:, 0], off[:, 1], s=6, c=COLORS[role], label=LABELS[role], alpha=0.7)
            ax_i.plot(np.arange(lo, hi), iou(b, gt)[lo:hi], "-", c=COLORS[role], label=LABELS[role])
        ax_t.invert_yaxis()
        ax_t.set(title=f"{p['sequence']} ({ctx.display(p['dataset'])})", xlabel="x (px)", ylabel="y (px)")
        ax_o.axhline(0, c="gray", lw=0.6)
        ax_o.axvline(0, c="gray", lw=0.6)
        ax_o.set(xlabel="dx to GT centre (px)", ylabel="dy (px)")
        ax_i.axvspan(p["start"], p["start"] + p["length"] - 1, color="yellow", alpha=0.35)
        ax_i.set(xlabel="frame", ylabel="IoU with the ground truth", ylim=(0, 1))
        for ax in (ax_t, ax_o, ax_i):
            ax.grid(True, alpha=0.3)
            ax.legend(fontsize=7)
    fig.tight_layout()
    return fig


def run_visual(
    ctx: ExperimentContext,
    frames: int = 6,
    highlight: int = 30,
    context: int = 40,
    sequence: str | None = None,
    start: int | None = None,
    max_end: int | None = None,
) -> ExperimentResult:
    """Response-map panels (HTNN vs ANN^SiamFC, HTNN vs CANN^DH) and the triptych of trajectories."""
    out = ctx.dir("visual")
    roles = ("htnn", "siamfc", "cann_dh")
    specs = {r: ctx.spec(r) for r in roles}
    sels = ctx.selections
    sel_by_name = {s.name: s for s in sels}
    ctx.cache.ensure((specs[r], s) for r in roles for s in sels)
    notes: list[str] = []
    figures = []
    # triptych: two HTNN-vs-ANN sequences, one HTNN-vs-CANN^DH sequence
    picks: list[dict] = []
    for other, count in (("siamfc", 2), ("cann_dh", 1)):
        cands = []
        for s in sels:
            cands += choose_intervals(
                ctx, s, specs, other, highlight, count, None, tuple(p["sequence"] for p in picks)
            )
        if len(cands) < count:  # too few sequences: allow one already shown
            for s in sels:
                cands += choose_intervals(ctx, s, specs, other, highlight, count, None)
        cands.sort(key=lambda c: -np.nan_to_num(c["gain"], nan=-np.inf))
        picks += [{**c, "other": other} for c in cands[:count]]
    fig = _triptych(ctx, sel_by_name, specs, picks, context)
    figures.append(save_figure(fig, out / "trajectories.png"))
    for p in picks:
        notes.append(
            f"trajectory panel: {p['sequence']} frames {p['start']}-{p['start'] + p['length'] - 1}, "
            f"HTNN vs {LABELS[p['other']]} mean IoU gain {p['gain']:+.3f}"
        )
    panels = []
    for other in ("siamfc", "cann_dh"):
        if sequence is not None:
            sel = next((s for s in sels if sequence in s.names()), None)
            if sel is None:
                raise KeyError(f"no benchmark given has sequence {sequence!r}")
            seq = sel.dataset.sequence(sequence)
            st = (
                start
                if start is not None
                else choose_intervals(
                    ctx, Selection(sel.dataset, (sequence,)), specs, other, frames, 1, max_end
                )[0]["start"]
            )
            pick = {"dataset": sel.name, "sequence": sequence, "start": int(st), "length": frames}
        else:
            cands = []
            for s in sels:
                cands += choose_intervals(ctx, s, specs, other, frames, 1, max_end)
            cands.sort(key=lambda c: -np.nan_to_num(c["gain"], nan=-np.inf))
            pick = cands[0]
            sel = sel_by_name[pick["dataset"]]
            seq = sel.dataset.sequence(pick["sequence"])
        st = max(1, min(pick["start"], len(seq) - frames))
        last = st + frames - 1
        runs = {r: recorded_run(ctx, specs[r], sel, seq, st, last) for r in ("htnn", other)}
        fig = _panel(
            seq,
            st,
            frames,
            other,
            runs,
            f"{seq.name}: HTNN vs {LABELS[other]}, frames {st}-{last} (GT green, HTNN red, "
            f"{LABELS[other]} {'blue' if other == 'siamfc' else 'orange'})",
        )
        path = save_figure(fig, out / f"response_maps_{other}.png")
        figures.append(path)
        panels.append({**pick, "start": st, "other": other})
        cached = ctx.cache.boxes(specs["htnn"], sel, seq.name)[: last + 1]
        if not np.allclose(cached, runs["htnn"][0], atol=1e-2):
            notes.append(f"warning: the recorded HTNN run on {seq.name} differs from the cached result")
        notes.append(f"response maps vs {LABELS[other]}: {seq.name} frames {st}-{last}")
    write_json(out / "visual.json", {"trajectories": picks, "panels": panels})
    write_config(
        out,
        {
            **ctx.base_config("visual", [(specs[r], s) for r in roles for s in sels]),
            "frames": frames,
            "highlight": highlight,
            "context": context,
            "sequence": sequence,
            "start": start,
            "max_end": max_end,
        },
    )
    return ExperimentResult(
        "visual", "Visual analytics", out, [], figures, notes, {"picks": picks, "panels": panels}
    )
