"""Benchmark runner: track every (tracker, sequence), resumably and in parallel, then report.

:func:`run_evaluation` ties the pieces together: the specs (:mod:`htnn.evaluation.specs`) say what to
run, the result store (:mod:`htnn.evaluation.store`) holds ``OUT/results/<tracker>/`` and says what is
done, a backend (:mod:`htnn.evaluation.backends`) tracks the rest, and the reports
(:mod:`htnn.evaluation.reports`) are written from the files. ``OUT/config.json`` records the whole run.

Guarantees of a run on ``OUT``:

* Everything it writes is under ``OUT``: sequence names and tracker labels are plain file names
  (:func:`~htnn.evaluation.specs.check_plain_name`), checked before anything is written.
* One run at a time: ``OUT/.htnn.lock`` is held for the whole run, and a second run on the same folder is
  refused at once with the first one's PID (:class:`~htnn.evaluation.store.OutputLock`).
* Resumable: each finished sequence is on disk (atomic writes, times first, boxes last); a rerun skips
  complete sequences whose tracker directory's configuration hash matches, and removes temporary files a
  killed run left behind. A mismatch raises :class:`ConfigMismatchError`; ``force=True`` deletes that one
  tracker directory (``OUT/results/<label>/``, every sequence in it) and nothing else.

The public names of the pieces are importable from here as well.
"""

from __future__ import annotations

import dataclasses
import os
from pathlib import Path
from typing import Any

from htnn.evaluation.backends import (
    BACKENDS,
    BackendUnavailableError,
    TrackingError,
    execute,
    run_item,
)
from htnn.evaluation.drift import DriftParams
from htnn.evaluation.metrics import absent_mask
from htnn.evaluation.reports import evaluate_results, write_reports
from htnn.evaluation.specs import (
    DatasetSpec,
    TrackerSpec,
    UnsafeNameError,
    WorkItem,
    check_plain_name,
    parse_assignments,
    parse_value,
    parse_variant,
    require_unique_labels,
)
from htnn.evaluation.store import (
    ConfigMismatchError,
    OutputBusyError,
    ResultStore,
    config_hash,
    json_text,
    remove_stale_temporaries,
    result_paths,
    tracker_config,
    tracker_record,
    weights_sha256,
)
from htnn.files import atomic_write_text, sha256_file
from htnn.progress import progress_bar

__all__ = [
    "BACKENDS",
    "ConfigMismatchError",
    "BackendUnavailableError",
    "OutputBusyError",
    "TrackingError",
    "UnsafeNameError",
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

#: Export formats whose submission must hold every sequence of the split.
EXPORT_FORMATS = ("got10k", "trackingnet")
_SEED_RANGE = (-(2**63), 2**63 - 1)


def _resolve_registry_weights(trackers: list[TrackerSpec]) -> list[TrackerSpec]:
    """Pin registry trackers' default SiamFC weights ($HTNN_WEIGHTS or bundled) to a concrete path (so
    the config hash records them); NanoTrack's trackers keep their own bundled network."""
    from htnn.trackers.names import ANN_TRACKERS, NANOTRACK_VARIANTS

    nanotrack = {*NANOTRACK_VARIANTS, *ANN_TRACKERS}
    out = []
    for spec in trackers:
        registry_name = spec.base or spec.name
        if spec.factory is None and spec.weights is None and registry_name in nanotrack:
            from htnn.nanotrack.weights import BUNDLED_DIR

            out.append(dataclasses.replace(spec, weights=str(BUNDLED_DIR)))
            continue
        if spec.factory is None and spec.weights is None and registry_name != "flynet":
            try:
                from htnn.weights import resolve_weights

                spec = dataclasses.replace(spec, weights=str(resolve_weights(None)))
            except Exception:  # no default weights: the tracker may not need any
                pass
        out.append(spec)
    return out


def _check_arguments(
    dataset: DatasetSpec,
    trackers: list[TrackerSpec],
    backend: str,
    workers: int,
    seed: int,
    export: str | None,
    address: str | None,
) -> None:
    """Refuse bad arguments before anything is written, each with the value at fault."""
    if backend not in BACKENDS:
        raise ValueError(f"unknown backend {backend!r}; choose one of {', '.join(BACKENDS)}")
    if address is not None and backend == "local":
        raise ValueError(f"a cluster address ({address}) needs the dask or ray backend, not local")
    if not trackers:
        raise ValueError("no trackers given")
    if not isinstance(workers, int) or workers < 1:
        raise ValueError(f"workers must be an integer >= 1, got {workers!r}")
    if not isinstance(seed, int) or not _SEED_RANGE[0] <= seed <= _SEED_RANGE[1]:
        raise ValueError(f"seed must be a 64-bit integer, got {seed!r}")
    if not isinstance(dataset.stride, int) or dataset.stride < 1:
        raise ValueError(f"stride must be an integer >= 1, got {dataset.stride!r}")
    if not 0 <= dataset.stride_offset < dataset.stride:
        raise ValueError(f"stride offset must be in [0, {dataset.stride}), got {dataset.stride_offset}")
    if export is not None and export not in EXPORT_FORMATS:
        raise ValueError(f"unknown export format {export!r}; choose one of {', '.join(EXPORT_FORMATS)}")
    if export is not None and dataset.stride != 1:
        raise ValueError("server submissions need every frame: export only results with stride 1")
    require_unique_labels([t.name for t in trackers])
    for spec in trackers:
        check_plain_name(spec.name, "tracker label")
        if spec.weights is not None and not Path(spec.weights).is_file():
            raise FileNotFoundError(f"weights file of tracker {spec.name!r} not found: {spec.weights}")
        spec.factory_callable()  # an import path that does not import fails here, not in a worker


def _check_export_covers(dataset: DatasetSpec, selected: list[str], export: str) -> None:
    """A submission holds every sequence of the split: refuse a subset or sequences the root lacks."""
    missing = dataset.missing()
    if missing:
        raise ValueError(
            f"--export {export}: {len(missing)} sequence(s) of the {dataset.name} listing are absent under "
            f"{dataset.root} ({', '.join(missing[:5])}{', ...' if len(missing) > 5 else ''}); a submission "
            "without them would be rejected"
        )
    left_out = [n for n in dataset.names() if n not in selected]
    if left_out:
        raise ValueError(
            f"--export {export}: a submission needs every sequence, but the selection leaves out "
            f"{len(left_out)} ({', '.join(left_out[:5])}{', ...' if len(left_out) > 5 else ''}); "
            "drop --sequences or --export"
        )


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
    address: str | None = None,
    batch: int = 1,
) -> dict[str, Any]:
    """Track, resume, report; returns the summary (the content of ``OUT/summary.json``).

    ``skip_first`` None means the dataset's protocol (:attr:`DatasetSpec.skips_first_frame`: GOT-10k
    leaves out frame 0). ``export`` is ``"got10k"`` or ``"trackingnet"`` (:mod:`htnn.evaluation.export`):
    a zip per tracker under ``OUT/export/<format>/``, refused unless every sequence of the split is
    tracked. ``address`` is a Dask scheduler or Ray cluster address for those backends. ``batch`` > 1
    tracks that many sequences of a tracker in lock-step per worker, their network calls batched
    (:mod:`htnn.evaluation.lockstep`; the same boxes).
    """
    from htnn import __version__

    _check_arguments(dataset, trackers, backend, workers, seed, export, address)
    if not str(out).strip():
        raise ValueError("empty output folder name")
    if skip_first is None:
        skip_first = dataset.skips_first_frame
    trackers = _resolve_registry_weights(trackers)
    selected = dataset.select(sequences)
    if export:
        _check_export_covers(dataset, selected, export)
    seqs = [dataset.sequence(n) for n in selected]

    store = ResultStore(out)
    with store.lock():
        remove_stale_temporaries(store.temporary_folders())
        weights = {
            w: {"path": str(Path(w).resolve()), "sha256": weights_sha256(w)}
            for w in dict.fromkeys(t.weights for t in trackers if t.weights is not None)
        }
        items: list[WorkItem] = []
        tracker_cfgs = []
        results = {}
        skipped = 0
        hint = f"pick another --out than {out} or pass --force to discard them"
        for spec in trackers:
            wsha = weights[spec.weights]["sha256"] if spec.weights else None
            cfg = tracker_config(spec, dataset, seed, wsha)
            digest = config_hash(cfg)
            tracker_results = store.tracker(spec.name)
            tracker_results.prepare(cfg, digest, force, hint)
            results[spec.name] = tracker_results
            tracker_cfgs.append(tracker_record(spec, cfg, digest))
            for seq in seqs:
                if tracker_results.is_complete(seq.name, len(seq)):
                    skipped += 1
                else:
                    folder = str(tracker_results.directory)
                    items.append(WorkItem(spec, dataset, seq.name, folder, seed, frames=len(seq)))

        run_cfg = {
            "dataset": dataset.name,
            "root": str(Path(dataset.root).resolve()),
            "dataset_options": dataset.options,
            "loader": dataset.loader_path(),
            "stride": dataset.stride,
            "stride_offset": dataset.stride_offset,
            "seed": seed,
            "sequences": selected,
            "skip_first": skip_first,
            "trackers": tracker_cfgs,
            "weights": weights,
            "backend": backend,
            "workers": workers,
            "batch": batch,
            "htnn_version": __version__,
        }
        atomic_write_text(store.out / "config.json", json_text(run_cfg))

        with progress_bar(len(items) + skipped, skipped, f"eval {dataset.name}", progress) as bar:
            try:
                execute(items, backend, workers, bar, threads_per_worker, address, batch)
            except BaseException:  # the local workers are stopped: what they were writing is stale
                remove_stale_temporaries(store.temporary_folders())
                raise

        summary = write_reports(
            store.out,
            dataset.name,
            results,
            seqs,
            skip_first,
            inclusive,
            plots,
            drift_params,
            dataset_label=dataset.display_name,
        )
        if export:
            from htnn.evaluation.export import export_results

            for spec in trackers:
                export_results(
                    export,
                    results[spec.name].directory,
                    store.out / "export" / export,
                    selected,
                    name=spec.name,
                )
    return summary
