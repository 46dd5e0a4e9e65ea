"""The experiments' result cache and the benchmark selections they track.

The cache (``CACHE/<hash>/``) is a folder of the result store's tracker directories
(:class:`htnn.evaluation.store.TrackerResults`), one per *configuration hash*
(:func:`htnn.evaluation.store.config_hash`: tracker name, factory, the registry tracker's settings with
every default resolved, weights sha256, dataset name/options/stride, seed), so a cached run and an
``htnn eval`` run of one configuration are the same files. Every experiment asks the cache for (tracker
spec, dataset spec, sequences); only missing sequences are tracked, in one parallel batch, while the cache
holds its folder's lock. Result directories of ``htnn eval`` runs (``OUT/results/<tracker>/``) whose
``config.json`` hash matches are imported (copied) instead of re-tracked.
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from htnn.evaluation.backends import execute
from htnn.evaluation.metrics import SequenceMetrics
from htnn.evaluation.reports import evaluate_tracker
from htnn.evaluation.specs import DatasetSpec, TrackerSpec, WorkItem
from htnn.evaluation.store import (
    OutputLock,
    TrackerResults,
    config_hash,
    index_by_run,
    remove_stale_temporaries,
    run_identity,
    tracker_config,
    tracker_record,
    weights_sha256,
)
from htnn.progress import progress_bar

__all__ = ["Selection", "ResultCache"]


@dataclass(frozen=True)
class Selection:
    """One benchmark of an experiment: the dataset spec and the sequences reported (None: all)."""

    dataset: DatasetSpec
    sequences: tuple[str, ...] | None = None

    @property
    def name(self) -> str:
        """The dataset's name: the key of results, hashes and file names."""
        return self.dataset.name

    @property
    def label(self) -> str:
        """How tables, plot titles and notes name the benchmark (:attr:`DatasetSpec.display_name`)."""
        return self.dataset.display_name

    def names(self) -> list[str]:
        """The selected sequence names (validated against the dataset)."""
        return self.dataset.select(self.sequences)

    def with_stride(self, stride: int) -> Selection:
        return Selection(dataclasses.replace(self.dataset, stride=stride), self.sequences)

    def with_phase(self, stride: int, offset: int, sequences: Iterable[str]) -> Selection:
        """``sequences`` subsampled by ``stride`` from frame ``offset`` (one phase of the subsampling)."""
        ds = dataclasses.replace(self.dataset, stride=stride, stride_offset=offset)
        return Selection(ds, tuple(sequences))

    def describe(self) -> dict[str, Any]:
        d = self.dataset
        return {
            "name": d.name,
            "root": str(d.root),
            "options": d.options,
            "stride": d.stride,
            "loader": d.loader_path(),
            "sequences": self.names(),
        }


class ResultCache:
    """Per-sequence tracking results keyed by the configuration hash (module docstring)."""

    def __init__(
        self,
        root: str | os.PathLike,
        imports: Iterable[str | os.PathLike] = (),
        seed: int = 0,
        workers: int = 1,
        backend: str = "local",
        progress: bool = False,
        address: str | None = None,
        batch: int = 1,
    ) -> None:
        self.root = Path(root)
        self.root.mkdir(parents=True, exist_ok=True)
        self.imports = [Path(p) for p in imports]
        self.seed = seed
        self.workers = workers
        self.backend = backend
        self.address = address
        self.batch = batch
        self.progress = progress
        self.tracked = 0  # sequences tracked by this cache object (tests, logs)
        self.imported = 0
        self._sha: dict[str, str | None] = {}
        self._import_index: dict[str, TrackerResults] | None = None

    # -------------------------------------------------------------------------------- keys
    def weights_sha(self, weights: str | None) -> str | None:
        """sha256 of a weights file (or folder), computed once per path; None when none is given."""
        if weights is None:
            return None
        if weights not in self._sha:
            self._sha[weights] = weights_sha256(weights)
        return self._sha[weights]

    def config(self, spec: TrackerSpec, dataset: DatasetSpec) -> tuple[dict, str]:
        """The tracker configuration and its hash."""
        cfg = tracker_config(spec, dataset, self.seed, self.weights_sha(spec.weights))
        return cfg, config_hash(cfg)

    def results(self, spec: TrackerSpec, dataset: DatasetSpec) -> TrackerResults:
        """The tracker directory of ``spec`` on ``dataset``."""
        return TrackerResults(self.root / self.config(spec, dataset)[1])

    def directory(self, spec: TrackerSpec, dataset: DatasetSpec) -> Path:
        return self.results(spec, dataset).directory

    def describe(self, spec: TrackerSpec, dataset: DatasetSpec) -> dict[str, Any]:
        cfg, digest = self.config(spec, dataset)
        return tracker_record(spec, cfg, digest)

    # -------------------------------------------------------------------------------- imports
    def _try_import(self, cfg: dict[str, Any], target: TrackerResults, seq: Any) -> bool:
        if self._import_index is None:
            self._import_index = index_by_run(self.imports)
        source = self._import_index.get(run_identity(cfg))
        if source is None or not source.is_complete(seq.name, len(seq)):
            return False
        target.copy_sequence(source, seq.name)
        self.imported += 1
        return True

    # -------------------------------------------------------------------------------- running
    def ensure(self, requests: Iterable[tuple[TrackerSpec, Selection]]) -> int:
        """Track every missing (spec, sequence) of ``requests`` in one batch; returns the number tracked.

        Holds the cache folder's lock meanwhile: another process using the same cache is refused
        (:class:`htnn.evaluation.store.OutputBusyError`) instead of writing the same files."""
        with OutputLock(self.root):
            items: list[WorkItem] = []
            seen: set[tuple[str, str]] = set()
            total = 0
            prepared: set[str] = set()
            for spec, sel in requests:
                cfg, digest = self.config(spec, sel.dataset)
                target = TrackerResults(self.root / digest)
                if digest not in prepared:
                    target.prepare(cfg, digest)
                    remove_stale_temporaries([target.directory, target.directory / "times"])
                    prepared.add(digest)
                for name in sel.names():
                    if (digest, name) in seen:
                        continue
                    seen.add((digest, name))
                    total += 1
                    seq = sel.dataset.sequence(name)
                    if target.is_complete(name, len(seq)) or self._try_import(cfg, target, seq):
                        continue
                    items.append(
                        WorkItem(spec, sel.dataset, name, str(target.directory), self.seed, frames=len(seq))
                    )
            if items:
                with progress_bar(total, total - len(items), "track", self.progress) as bar:
                    try:
                        execute(
                            items, self.backend, self.workers, bar, address=self.address, batch=self.batch
                        )
                    except BaseException:  # the local workers are stopped: what they were writing is stale
                        folders = [self.root / d for d in prepared]
                        remove_stale_temporaries(folders + [f / "times" for f in folders])
                        raise
                self.tracked += len(items)
        return len(items)

    # -------------------------------------------------------------------------------- reading
    def boxes(self, spec: TrackerSpec, sel: Selection, name: str) -> np.ndarray:
        return self.results(spec, sel.dataset).load(name)[0]

    def metrics(self, spec: TrackerSpec, sel: Selection) -> dict[str, SequenceMetrics]:
        """Per-sequence metrics (tracks what is missing first)."""
        self.ensure([(spec, sel)])
        sequences = [sel.dataset.sequence(name) for name in sel.names()]
        return evaluate_tracker(self.results(spec, sel.dataset), sequences, sel.dataset.skips_first_frame)
