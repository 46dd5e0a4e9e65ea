"""Benchmark registry (name -> loader class); :func:`open_sequence` opens a single sequence folder."""

from __future__ import annotations

from pathlib import Path

from htnn.datasets._common import BenchmarkDataset
from htnn.datasets.devdata import DevData
from htnn.datasets.dtb70 import DTB70
from htnn.datasets.got10k import GOT10k
from htnn.datasets.lasot import LaSOT
from htnn.datasets.nfs import NfS30, NfS240
from htnn.datasets.otb import OTB, OTB50, OTB100, OTB2013
from htnn.datasets.sequence_folder import open_sequence
from htnn.datasets.tcolor128 import TColor128
from htnn.datasets.trackingnet import TrackingNet
from htnn.datasets.uav123 import UAV20L, UAV123, UAV123_10fps
from htnn.datasets.vot import VOT2015, VOT2019

__all__ = ["DATASETS", "canonical_name", "load_dataset", "open_sequence"]

DATASETS: dict[str, type[BenchmarkDataset]] = {
    "otb": OTB,
    "otb50": OTB50,
    "otb100": OTB100,
    "otb2013": OTB2013,
    "got10k": GOT10k,
    "lasot": LaSOT,
    "tcolor128": TColor128,
    "uav123": UAV123,
    "uav123_10fps": UAV123_10fps,
    "uav20l": UAV20L,
    "nfs30": NfS30,
    "nfs240": NfS240,
    "vot2019": VOT2019,
    "vot2015": VOT2015,
    "trackingnet": TrackingNet,
    "dtb70": DTB70,
    "dev": DevData,
}

_ALIASES = {
    "otb2015": "otb100",
    "tb100": "otb100",
    "tb50": "otb50",
    "got_10k": "got10k",
    "tc128": "tcolor128",
    "nfs": "nfs240",
    "vot": "vot2019",
}


def canonical_name(name: str) -> str:
    """The :data:`DATASETS` key a benchmark name stands for (case, ``-``, ``@``, spaces and aliases
    such as ``OTB2015`` resolved); unknown names come back normalised but unchanged otherwise."""
    key = name.strip().lower().replace("-", "").replace("@", "_").replace(" ", "")
    return _ALIASES.get(key, key)


def load_dataset(name: str, root: str | Path, **options: object) -> BenchmarkDataset:
    """The benchmark ``name`` (a :data:`DATASETS` key, case-insensitive; ``GOT-10k`` works) at ``root``."""
    key = canonical_name(name)
    if key not in DATASETS:
        raise ValueError(f"unknown dataset {name!r}; known: {', '.join(sorted(DATASETS))}")
    return DATASETS[key](root, **options)  # type: ignore[call-arg]
