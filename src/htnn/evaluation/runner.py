"""Benchmark runner: track every (tracker, sequence), resumably and in parallel, then report.

Layout of ``OUT`` (the got10k toolkit's ``ExperimentOTB`` result layout for the raw results):

* ``results/<tracker>/<seq>.txt``: one ``x,y,w,h`` line per frame (``%.3f``, comma-separated);
  ``results/<tracker>/times/<seq>_time.txt``: per-frame seconds (``%.8f``);
  ``results/<tracker>/config.json``: that tracker's configuration and its hash.
* ``summary.json``: ``{"dataset", "trackers": {NAME: {sequences, frames, precision, success_rate, auc,
  vne, fps}}}``. Every value is the *mean over sequences of the per-sequence value* (the paper's mean
  precision etc.); ``frames`` is the number of frames tracked (after ``stride``); ``fps`` is the mean of
  per-sequence ``frames / total seconds``. A value undefined for every sequence is ``null``.
* ``per_sequence.csv``, ``per_attribute.csv``, ``drift.json``, ``precision_plots.png``,
  ``success_plots.png`` and ``config.json`` (the whole run's configuration).

Resuming: each finished sequence is written atomically (tmp file + ``os.replace``; times first, boxes last)
by the worker that tracked it, so an interruption loses no finished sequence. A rerun skips sequences
whose two files exist with one line per frame, provided the tracker directory's config hash matches
(tracker, factory, parameters, for registry trackers every setting with its defaults resolved and the
sha256 of parameter files, weights sha256, dataset name and options, stride, seed; *not* the dataset
root, so data may move): a default changed in the code is a different configuration. A mismatch raises
:class:`ConfigMismatchError`; ``force=True`` discards that tracker's old results.

Work items carry only specs (names, parameters, paths); workers rebuild the dataset (cached per process)
and the tracker themselves.
"""

from __future__ import annotations

import csv
import dataclasses
import hashlib
import importlib
import json
import os
import random
import shutil
import sys
import tempfile
from collections.abc import Callable, Iterable
from collections.abc import Sequence as SequenceABC
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from htnn.evaluation.drift import DriftParams, analyze_drift, drift_counts
from htnn.evaluation.metrics import CE_THRESHOLDS, IOU_THRESHOLDS, SequenceMetrics, evaluate_sequence

__all__ = [
    "BACKENDS",
    "ConfigMismatchError",
    "BackendUnavailableError",
    "TrackerSpec",
    "DatasetSpec",
    "WorkItem",
    "run_item",
    "run_evaluation",
    "evaluate_results",
    "parse_value",
    "parse_assignments",
    "parse_variant",
    "require_unique_labels",
    "sha256_file",
    "atomic_write_text",
    "result_paths",
    "absent_mask",
]

BACKENDS = ("local", "dask", "ray")
SUMMARY_KEYS = ("precision", "success_rate", "auc", "vne", "fps")


class ConfigMismatchError(RuntimeError):
    """Existing results in an output directory were produced by a different configuration."""


class BackendUnavailableError(ImportError):
    """An optional parallel backend is not installed."""


# ----------------------------------------------------------------------------- small helpers


def parse_value(text: str) -> Any:
    """``--set`` value: bool (true/false/yes/no), None (none/null), int, float, else the string."""
    low = text.strip().lower()
    if low in ("true", "yes", "on"):
        return True
    if low in ("false", "no", "off"):
        return False
    if low in ("none", "null"):
        return None
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            pass
    return text


def parse_assignments(items: Iterable[str] | None) -> dict[str, Any]:
    """``["a=1", "b=x"]`` -> ``{"a": 1, "b": "x"}``; raises ValueError on a missing ``=``."""
    out: dict[str, Any] = {}
    for item in items or ():
        if "=" not in item:
            raise ValueError(f"expected PARAM=VALUE, got {item!r}")
        key, value = item.split("=", 1)
        if not key.strip():
            raise ValueError(f"empty parameter name in {item!r}")
        out[key.strip()] = parse_value(value)
    return out


def require_unique_labels(labels: SequenceABC[str]) -> None:
    """Refuse a tracker label given twice (its result directory and summary rows would be overwritten)."""
    seen: set[str] = set()
    for label in labels:
        if label in seen:
            raise ValueError(f"tracker names must be unique: {label!r} given twice, in {list(labels)}")
        seen.add(label)


def parse_variant(text: str) -> tuple[str, str, dict[str, Any]]:
    """``"LABEL=NAME:P=V,P=V"`` -> ``(LABEL, NAME, {P: V, ...})``: a registry tracker under its own label
    with its own parameters (``"LABEL=NAME"`` for none), so two settings of one tracker can run side by
    side. Raises ValueError naming the part at fault."""
    from htnn.trackers.registry import tracker_names

    label, sep, rest = text.partition("=")
    name, _, assignments = rest.partition(":")
    label, name = label.strip(), name.strip()
    if not sep or not label or not name:
        raise ValueError(f"expected a variant LABEL=NAME[:PARAM=VALUE,...], got {text!r}")
    if name not in tracker_names():
        raise ValueError(f"variant {label!r}: unknown tracker {name!r}; known: {', '.join(tracker_names())}")
    try:
        params = parse_assignments(a for a in assignments.split(",") if a.strip())
    except ValueError as exc:
        raise ValueError(f"variant {label!r}: {exc}") from None
    return label, name, params


def sha256_file(path: str | os.PathLike) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def atomic_write_text(path: str | os.PathLike, text: str) -> None:
    """Write ``text`` to ``path`` atomically (hidden tmp file in the same folder + ``os.replace``)."""
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{p.name}.", suffix=".tmp", dir=p.parent)
    try:
        with os.fdopen(fd, "w") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, p)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def _json_default(o: Any) -> Any:
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, Path):
        return str(o)
    return str(o)


def _dumps(obj: Any) -> str:
    return json.dumps(obj, indent=2, sort_keys=False, default=_json_default, allow_nan=False) + "\n"


def _finite_or_none(v: float) -> float | None:
    return float(v) if v is not None and np.isfinite(v) else None


def _import_path(path: str) -> Any:
    module, _, attr = path.partition(":")
    if not module or not attr:
        raise ValueError(f"expected an import path 'module:attribute', got {path!r}")
    obj: Any = importlib.import_module(module)
    for part in attr.split("."):
        obj = getattr(obj, part)
    return obj


def _callable_path(fn: Callable) -> str:
    return f"{fn.__module__}:{fn.__qualname__}"


def result_paths(tracker_dir: str | os.PathLike, sequence: str) -> tuple[Path, Path]:
    """``(boxes file, times file)`` of one sequence in the got10k ``ExperimentOTB`` layout."""
    d = Path(tracker_dir)
    return d / f"{sequence}.txt", d / "times" / f"{sequence}_time.txt"


def _count_lines(path: Path) -> int:
    with open(path, "rb") as f:
        return sum(1 for line in f if line.strip())


def _is_complete(tracker_dir: Path, sequence: str, frames: int) -> bool:
    boxes, times = result_paths(tracker_dir, sequence)
    try:
        return _count_lines(boxes) == frames and _count_lines(times) == frames
    except OSError:
        return False


def absent_mask(seq: Any) -> np.ndarray | None:
    """Frames flagged absent by the benchmark: ``extra["absence"]`` true or ``extra["cover"] == 0``."""
    extra = getattr(seq, "extra", None) or {}
    mask = None
    if "absence" in extra:
        mask = np.asarray(extra["absence"]).astype(bool).reshape(-1)
    if "cover" in extra:
        cov = np.asarray(extra["cover"], dtype=np.float64).reshape(-1) == 0
        mask = cov if mask is None else mask | cov
    return mask


# ----------------------------------------------------------------------------- specs


@dataclass(frozen=True)
class TrackerSpec:
    """How to build one tracker in any process.

    ``factory`` is ``None`` (``name``, or ``base`` where given, is a ``htnn.trackers.registry`` name), an
    import path ``"module:attr"``, or a module-level callable; it is called as
    ``factory(weights=..., **params)`` (``weights`` only when given). ``name`` labels the result
    directory; ``base`` lets a labelled variant of a registry tracker (``parse_variant``) run beside it.
    """

    name: str
    factory: str | Callable[..., Any] | None = None
    params: dict[str, Any] = field(default_factory=dict)
    weights: str | None = None
    base: str | None = None

    def build(self) -> Any:
        kwargs = dict(self.params)
        if self.factory is None:
            from htnn.trackers.registry import build_tracker

            return build_tracker(self.base or self.name, weights=self.weights, **kwargs)
        fn = _import_path(self.factory) if isinstance(self.factory, str) else self.factory
        if self.weights is not None:
            kwargs["weights"] = self.weights
        return fn(**kwargs)

    def describe(self) -> dict[str, Any]:
        fac = self.factory
        if fac is None:
            fac_s = f"registry:{self.base or self.name}"
        elif isinstance(fac, str):
            fac_s = fac
        else:
            fac_s = _callable_path(fac)
        return {"name": self.name, "factory": fac_s, "params": dict(sorted(self.params.items()))}


@dataclass(frozen=True)
class DatasetSpec:
    """How to load the dataset in any process: ``loader(root, **options)`` or
    ``htnn.datasets.registry.load_dataset(name, root, **options)`` when ``loader`` is None."""

    name: str
    root: str
    options: dict[str, Any] = field(default_factory=dict)
    stride: int = 1
    loader: str | Callable[..., Any] | None = None
    #: first frame of the subsampling (0 <= stride_offset < stride): the phase of a frame-rate reduction
    stride_offset: int = 0

    def key(self) -> str:
        loader = (
            self.loader
            if isinstance(self.loader, str) or self.loader is None
            else _callable_path(self.loader)
        )
        return json.dumps([self.name, str(self.root), self.options, loader], sort_keys=True, default=str)

    def load(self) -> Any:
        """The dataset collection (cached per process)."""
        k = self.key()
        if k not in _DATASETS:
            if self.loader is None:
                from htnn.datasets.registry import load_dataset

                _DATASETS[k] = load_dataset(self.name, self.root, **self.options)
            else:
                fn = _import_path(self.loader) if isinstance(self.loader, str) else self.loader
                _DATASETS[k] = fn(self.root, **self.options)
        return _DATASETS[k]

    def sequence(self, name: str) -> Any:
        """Sequence ``name``, subsampled by ``stride``."""
        ds = self.load()
        try:
            seq = ds[name]
        except (TypeError, IndexError):
            seq = ds[list(ds.names).index(name)]
        return seq.subsample(self.stride, self.stride_offset) if self.stride != 1 else seq

    def names(self) -> list[str]:
        return list(self.load().names)


_DATASETS: dict[str, Any] = {}


@dataclass(frozen=True)
class WorkItem:
    """One unit of work: track ``sequence`` with ``tracker`` and write the result files."""

    tracker: TrackerSpec
    dataset: DatasetSpec
    sequence: str
    tracker_dir: str
    seed: int = 0


def _seed_everything(seed: int) -> None:
    random.seed(seed)
    np.random.seed(seed % (2**32))
    torch = sys.modules.get("torch")
    if torch is not None:
        torch.manual_seed(seed)


def run_item(item: WorkItem) -> dict[str, Any]:
    """Track one sequence and write its result files atomically (runs in any worker)."""
    seq = item.dataset.sequence(item.sequence)
    _seed_everything(item.seed)
    tracker = item.tracker.build()
    _seed_everything(item.seed)
    boxes, times = tracker.track(iter(seq), seq.init_box)
    boxes = np.asarray(boxes, dtype=np.float64).reshape(-1, 4)
    times = np.asarray(times, dtype=np.float64).reshape(-1)
    if len(boxes) != len(seq) or len(times) != len(seq):
        raise RuntimeError(
            f"tracker {item.tracker.name!r} returned {len(boxes)} boxes / {len(times)} times "
            f"for {len(seq)} frames of {item.sequence!r}"
        )
    box_file, time_file = result_paths(item.tracker_dir, item.sequence)
    atomic_write_text(time_file, "".join(f"{t:.8f}\n" for t in times))
    atomic_write_text(box_file, "".join(",".join(f"{v:.3f}" for v in b) + "\n" for b in boxes))
    return {
        "tracker": item.tracker.name,
        "sequence": item.sequence,
        "frames": len(seq),
        "seconds": float(times.sum()),
        "pid": os.getpid(),
    }


# ----------------------------------------------------------------------------- backends


def _limit_threads(threads: int) -> None:
    """Cap a worker's BLAS/OpenMP/torch threads (env for libraries not yet imported)."""
    for var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
        os.environ[var] = str(threads)
    torch = sys.modules.get("torch")
    if torch is not None:
        torch.set_num_threads(threads)


def _progress(total: int, initial: int, desc: str, enabled: bool):
    from tqdm.auto import tqdm

    return tqdm(total=total, initial=initial, desc=desc, unit="seq", disable=not enabled, dynamic_ncols=True)


def _execute(
    items: list[WorkItem],
    backend: str,
    workers: int,
    bar: Any,
    threads_per_worker: int = 1,
) -> list[dict[str, Any]]:
    if backend not in BACKENDS:
        raise ValueError(f"unknown backend {backend!r}; choose one of {', '.join(BACKENDS)}")
    done: list[dict[str, Any]] = []

    def finished(info: dict[str, Any]) -> None:
        done.append(info)
        bar.set_postfix_str(f"{info['tracker']}/{info['sequence']}", refresh=False)
        bar.update(1)

    if not items:
        return done
    if backend == "local" and workers <= 1:
        for item in items:
            finished(run_item(item))
    elif backend == "local":
        import multiprocessing as mp
        from concurrent.futures import ProcessPoolExecutor, as_completed

        pool = ProcessPoolExecutor(
            max_workers=workers,
            mp_context=mp.get_context("spawn"),
            initializer=_limit_threads,
            initargs=(threads_per_worker,),
        )
        try:
            futures = [pool.submit(run_item, item) for item in items]
            for fut in as_completed(futures):
                finished(fut.result())
        except BaseException:
            pool.shutdown(wait=False, cancel_futures=True)
            raise
        pool.shutdown(wait=True)
    elif backend == "dask":
        try:
            from distributed import Client, LocalCluster
            from distributed import as_completed as dask_completed
        except ImportError as exc:
            raise BackendUnavailableError(
                "the dask backend needs dask.distributed: pip install 'htnn[dask]'"
            ) from exc
        with (
            LocalCluster(
                host="127.0.0.1",
                processes=True,
                n_workers=max(workers, 1),
                threads_per_worker=1,
                dashboard_address=None,
            ) as cluster,
            Client(cluster) as client,
        ):
            client.run(_limit_threads, threads_per_worker)
            futures = client.map(run_item, items, pure=False)
            try:
                for fut in dask_completed(futures):
                    finished(fut.result())
            except BaseException:
                client.cancel(futures)
                raise
    else:  # ray
        os.environ.setdefault("RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER", "0")
        os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
        try:
            import ray
        except ImportError as exc:
            raise BackendUnavailableError("the ray backend needs ray: pip install 'htnn[ray]'") from exc
        started = not ray.is_initialized()
        if started:
            ray.init(num_cpus=max(workers, 1), include_dashboard=False, log_to_driver=False)
        try:

            def _ray_item(item: WorkItem) -> dict[str, Any]:
                _limit_threads(threads_per_worker)
                return run_item(item)

            remote = ray.remote(num_cpus=1)(_ray_item)
            pending = [remote.remote(item) for item in items]
            try:
                while pending:
                    ready, pending = ray.wait(pending, num_returns=1)
                    finished(ray.get(ready[0]))
            except BaseException:
                for ref in pending:
                    ray.cancel(ref, force=True)
                raise
        finally:
            if started:
                ray.shutdown()
    return done


# ----------------------------------------------------------------------------- reporting


def _load_result(tracker_dir: Path, sequence: str) -> tuple[np.ndarray, np.ndarray | None]:
    box_file, time_file = result_paths(tracker_dir, sequence)
    boxes = np.loadtxt(box_file, delimiter=",", ndmin=2)
    times = np.loadtxt(time_file, ndmin=1) if time_file.is_file() else None
    return boxes, times


def _mean(values: Iterable[float]) -> float:
    v = np.array([x for x in values if x is not None and np.isfinite(x)], dtype=np.float64)
    return float(v.mean()) if len(v) else float("nan")


def evaluate_results(
    results_dir: str | os.PathLike,
    tracker: str,
    sequences: SequenceABC[Any],
    skip_first: bool = False,
    inclusive: bool = False,
) -> dict[str, SequenceMetrics]:
    """Metrics of ``tracker``'s result files under ``results_dir`` for the given Sequence objects."""
    out: dict[str, SequenceMetrics] = {}
    tdir = Path(results_dir) / tracker
    for seq in sequences:
        boxes, times = _load_result(tdir, seq.name)
        gt = np.asarray(seq.boxes, dtype=np.float64)
        if len(boxes) != len(gt):
            raise ValueError(f"{tdir}/{seq.name}.txt has {len(boxes)} boxes for {len(gt)} frames")
        out[seq.name] = evaluate_sequence(
            boxes, gt, absent=absent_mask(seq), skip_first=skip_first, times=times, inclusive=inclusive
        )
    return out


def _write_csv(path: Path, header: list[str], rows: list[list[Any]]) -> None:
    import io

    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(header)
    for row in rows:
        w.writerow(["" if isinstance(v, float) and not np.isfinite(v) else v for v in row])
    atomic_write_text(path, buf.getvalue())


def _plot(
    path: Path,
    x: np.ndarray,
    curves: dict[str, tuple[np.ndarray, float]],
    xlabel: str,
    ylabel: str,
    title: str,
) -> None:
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    styles = [c + m for m in ("-", "--", "-.") for c in [""] * 10]
    order = sorted(curves, key=lambda k: -np.nan_to_num(curves[k][1], nan=-1.0))
    fig, ax = plt.subplots()
    lines, legends = [], []
    for i, name in enumerate(order):
        (line,) = ax.plot(x, curves[name][0], styles[i % len(styles)])
        lines.append(line)
        legends.append(f"{name}: [{curves[name][1]:.3f}]")
    legend = ax.legend(lines, legends, loc="center left", bbox_to_anchor=(1, 0.5), fontsize=7.4)
    ax.set(xlabel=xlabel, ylabel=ylabel, xlim=(x.min(), x.max()), ylim=(0, 1), title=title)
    ax.grid(True)
    fig.tight_layout()
    tmp = path.with_name(f".{path.name}.tmp.png")
    fig.savefig(tmp, bbox_extra_artists=(legend,), bbox_inches="tight", dpi=150)
    plt.close(fig)
    os.replace(tmp, path)


def _report(
    out: Path,
    dataset: DatasetSpec,
    trackers: list[TrackerSpec],
    sequences: list[Any],
    skip_first: bool,
    inclusive: bool,
    plots: bool,
    drift_params: DriftParams | None,
) -> dict[str, Any]:
    summary: dict[str, Any] = {"dataset": dataset.name, "trackers": {}}
    per_seq_rows: list[list[Any]] = []
    per_attr_rows: list[list[Any]] = []
    prec_curves: dict[str, tuple[np.ndarray, float]] = {}
    succ_curves: dict[str, tuple[np.ndarray, float]] = {}
    drift: dict[str, Any] = {}
    results_dir = out / "results"
    for spec in trackers:
        metrics = evaluate_results(results_dir, spec.name, sequences, skip_first, inclusive)
        ms = list(metrics.values())
        summary["trackers"][spec.name] = {
            "sequences": len(ms),
            "frames": int(sum(m.frames for m in ms)),
            **{k: _finite_or_none(_mean(getattr(m, k) for m in ms)) for k in SUMMARY_KEYS},
        }
        for seq in sequences:
            m = metrics[seq.name]
            per_seq_rows.append(
                [spec.name, seq.name, m.frames, m.precision, m.success_rate, m.auc, m.vne, m.vse, m.fps]
            )
        attrs = sorted({a for seq in sequences for a in seq.attributes})
        for a in attrs:
            sel = [metrics[s.name] for s in sequences if a in s.attributes]
            per_attr_rows.append(
                [
                    spec.name,
                    a,
                    len(sel),
                    _mean(m.precision for m in sel),
                    _mean(m.success_rate for m in sel),
                    _mean(m.vne for m in sel),
                ]
            )
        valid_p = [m.precision_curve for m in ms if np.isfinite(m.precision_curve).all()]
        valid_s = [m.success_curve for m in ms if np.isfinite(m.success_curve).all()]
        if valid_p:
            pc = np.mean(valid_p, axis=0)
            prec_curves[spec.name] = (pc, _mean(m.precision for m in ms))
        if valid_s:
            sc = np.mean(valid_s, axis=0)
            succ_curves[spec.name] = (sc, float(np.mean(sc)))
        analyses = []
        for seq in sequences:
            boxes, _ = _load_result(results_dir / spec.name, seq.name)
            analyses.append(analyze_drift(boxes, seq.boxes, drift_params, absent=absent_mask(seq)))
        counts = drift_counts(analyses)
        drift[spec.name] = {
            **counts.as_dict(),
            "per_sequence": {
                s.name: {
                    "failed": a.failed,
                    "onset": a.onset,
                    "critical_ratio": _finite_or_none(a.critical_ratio),
                }
                for s, a in zip(sequences, analyses, strict=True)
            },
        }
    atomic_write_text(out / "summary.json", _dumps(summary))
    _write_csv(
        out / "per_sequence.csv",
        ["tracker", "sequence", "frames", "precision", "success_rate", "auc", "vne", "vse", "fps"],
        per_seq_rows,
    )
    _write_csv(
        out / "per_attribute.csv",
        ["tracker", "attribute", "sequences", "precision", "success_rate", "vne"],
        per_attr_rows,
    )
    atomic_write_text(
        out / "drift.json", _dumps({"params": dataclasses.asdict(drift_params or DriftParams()), **drift})
    )
    if plots and prec_curves:
        _plot(
            out / "precision_plots.png",
            CE_THRESHOLDS,
            prec_curves,
            "Location error threshold",
            "Precision",
            f"Precision plots of OPE on {dataset.name}",
        )
    if plots and succ_curves:
        _plot(
            out / "success_plots.png",
            IOU_THRESHOLDS,
            succ_curves,
            "Overlap threshold",
            "Success rate",
            f"Success plots of OPE on {dataset.name}",
        )
    return summary


# ----------------------------------------------------------------------------- the run


def _weights_info(trackers: list[TrackerSpec]) -> dict[str, dict[str, Any]]:
    info: dict[str, dict[str, Any]] = {}
    for spec in trackers:
        w = spec.weights
        if w is None or w in info:
            continue
        info[w] = {"path": str(Path(w).resolve()), "sha256": sha256_file(w) if Path(w).is_file() else None}
    return info


def _resolved(spec: TrackerSpec) -> dict[str, Any] | None:
    """The registry tracker's full settings, defaults resolved (None for custom factories), plus the
    sha256 of every parameter naming a file (an HSTNN head, say), so neither a changed default nor a
    retrained file reuses old results."""
    if spec.factory is not None:
        return None
    from htnn.trackers.registry import resolved_parameters

    resolved = resolved_parameters(spec.base or spec.name, spec.params)
    files = {
        k: sha256_file(v)
        for k, v in sorted(spec.params.items())
        if isinstance(v, str | os.PathLike) and k != "weights" and Path(v).is_file()
    }
    if resolved is not None and files:
        resolved = {**resolved, "file_sha256": files}
    return resolved


def _tracker_config(spec: TrackerSpec, dataset: DatasetSpec, seed: int, weights_sha: str | None) -> dict:
    """What keys a tracker's results. For registry trackers the resolved settings stand for the
    parameters (kept as ``params_given``, not hashed): spelling out a default is the same run."""
    tracker = spec.describe()
    resolved = _resolved(spec)
    given = None
    if resolved is not None:
        given = tracker.pop("params")
    return {
        "tracker": tracker,
        "resolved": resolved,
        **({"params_given": given} if given is not None else {}),
        "weights_sha256": weights_sha,
        "dataset": {
            "name": dataset.name,
            "options": dict(sorted(dataset.options.items())),
            "stride": dataset.stride,
            **({"stride_offset": dataset.stride_offset} if dataset.stride_offset else {}),
        },
        "seed": seed,
    }


def _config_hash(cfg: dict) -> str:
    keyed = {k: v for k, v in cfg.items() if k != "params_given"}
    return hashlib.sha256(json.dumps(keyed, sort_keys=True, default=_json_default).encode()).hexdigest()[:16]


def _flatten(cfg: object, prefix: str = "") -> dict[str, object]:
    if isinstance(cfg, dict):
        flat: dict[str, object] = {}
        for k, v in cfg.items():
            flat.update(_flatten(v, f"{prefix}.{k}" if prefix else str(k)))
        return flat
    return {prefix: cfg}


def _config_differences(old: dict, new: dict, limit: int = 6) -> list[str]:
    """``"key: old -> new"`` for each setting (dotted path) that differs between two stored configs."""
    a, b = (
        _flatten({k: v for k, v in old.items() if k not in ("hash", "params_given")}),
        _flatten(json.loads(_dumps({k: v for k, v in new.items() if k != "params_given"}))),
    )
    keys = [k for k in sorted(set(a) | set(b)) if a.get(k, "<absent>") != b.get(k, "<absent>")]
    shown = [f"{k}: {a.get(k, '<absent>')!r} -> {b.get(k, '<absent>')!r}" for k in keys[:limit]]
    return shown + ([f"... and {len(keys) - limit} more"] if len(keys) > limit else [])


def _prepare_tracker_dir(tdir: Path, cfg: dict, digest: str, force: bool, out: Path) -> None:
    cfg_file = tdir / "config.json"
    if cfg_file.is_file():
        try:
            stored = json.loads(cfg_file.read_text())
            old = stored.get("hash")
        except (OSError, ValueError, AttributeError):
            stored, old = None, None
        if old != digest:
            if not force:
                changed = _config_differences(stored, cfg) if isinstance(stored, dict) else []
                raise ConfigMismatchError(
                    f"{tdir} holds results of another configuration (hash {old}, now {digest}"
                    + (f"; changed: {'; '.join(changed)}" if changed else "")
                    + f"); pick another --out than {out} or pass --force to discard them"
                )
            shutil.rmtree(tdir)
    elif tdir.is_dir() and any(tdir.glob("*.txt")):
        if not force:
            raise ConfigMismatchError(
                f"{tdir} holds results without a config.json; pick another --out or pass --force"
            )
        shutil.rmtree(tdir)
    tdir.mkdir(parents=True, exist_ok=True)
    atomic_write_text(cfg_file, _dumps({"hash": digest, **cfg}))


def _resolve_registry_weights(trackers: list[TrackerSpec]) -> list[TrackerSpec]:
    """Pin registry trackers' default weights ($HTNN_WEIGHTS or bundled) to a concrete path."""
    out = []
    for spec in trackers:
        if spec.factory is None and spec.weights is None:
            try:
                from htnn.weights import resolve_weights

                spec = dataclasses.replace(spec, weights=str(resolve_weights(None)))
            except Exception:  # no default weights: the tracker may not need any
                pass
        out.append(spec)
    return out


def run_evaluation(
    dataset: DatasetSpec,
    trackers: list[TrackerSpec],
    out: str | os.PathLike,
    sequences: list[str] | None = None,
    workers: int = 1,
    backend: str = "local",
    seed: int = 0,
    force: bool = False,
    skip_first: bool | None = None,
    inclusive: bool = False,
    progress: bool = True,
    plots: bool = True,
    export: str | None = None,
    threads_per_worker: int = 1,
    drift_params: DriftParams | None = None,
) -> dict[str, Any]:
    """Track, resume, report; returns the summary (the content of ``OUT/summary.json``).

    ``skip_first`` None means: True for GOT-10k (SPEC section 9), else False. ``export`` is ``"got10k"``
    or ``"trackingnet"`` (see :mod:`htnn.evaluation.export`).
    """
    from htnn import __version__

    if backend not in BACKENDS:
        raise ValueError(f"unknown backend {backend!r}; choose one of {', '.join(BACKENDS)}")
    if not trackers:
        raise ValueError("no trackers given")
    require_unique_labels([t.name for t in trackers])
    if skip_first is None:
        skip_first = "got" in dataset.name.lower().replace("-", "")
    out = Path(out)
    trackers = _resolve_registry_weights(trackers)
    all_names = dataset.names()
    if sequences:
        unknown = [s for s in sequences if s not in all_names]
        if unknown:
            raise KeyError(f"{dataset.name} has no sequence(s) {', '.join(unknown)}")
        selected = list(dict.fromkeys(sequences))
    else:
        selected = all_names
    seqs = [dataset.sequence(n) for n in selected]
    weights = _weights_info(trackers)

    results_dir = out / "results"
    items: list[WorkItem] = []
    tracker_cfgs = []
    skipped = 0
    for spec in trackers:
        wsha = weights[spec.weights]["sha256"] if spec.weights else None
        cfg = _tracker_config(spec, dataset, seed, wsha)
        digest = _config_hash(cfg)
        tdir = results_dir / spec.name
        _prepare_tracker_dir(tdir, cfg, digest, force, out)
        tracker_cfgs.append(
            {**spec.describe(), "weights": spec.weights, "weights_sha256": wsha, "hash": digest}
        )
        for seq in seqs:
            if _is_complete(tdir, seq.name, len(seq)):
                skipped += 1
            else:
                items.append(WorkItem(spec, dataset, seq.name, str(tdir), seed))

    run_cfg = {
        "dataset": dataset.name,
        "root": str(Path(dataset.root).resolve()),
        "dataset_options": dataset.options,
        "loader": None if dataset.loader is None else json.loads(dataset.key())[3],
        "stride": dataset.stride,
        "stride_offset": dataset.stride_offset,
        "seed": seed,
        "sequences": selected,
        "skip_first": skip_first,
        "trackers": tracker_cfgs,
        "weights": weights,
        "backend": backend,
        "workers": workers,
        "htnn_version": __version__,
    }
    atomic_write_text(out / "config.json", _dumps(run_cfg))

    with _progress(len(items) + skipped, skipped, f"eval {dataset.name}", progress) as bar:
        _execute(items, backend, workers, bar, threads_per_worker)

    summary = _report(out, dataset, trackers, seqs, skip_first, inclusive, plots, drift_params)
    if export:
        from htnn.evaluation.export import export_results

        if dataset.stride != 1:
            raise ValueError("server submissions need every frame: export only results with stride 1")
        for spec in trackers:
            export_results(export, results_dir / spec.name, out / "export" / export, selected, name=spec.name)
    return summary
