"""Trackers: the got10k-style interface, the HTNN family's pipeline and the registry.

The names below are imported on first use, so ``import htnn.trackers`` (and the command line's help)
does not load torch.
"""

from __future__ import annotations

import importlib
from typing import Any

_EXPORTS = {
    "Tracker": "htnn.trackers.base",
    "BoxError": "htnn.boxes",
    "validate_box": "htnn.boxes",
    "HybridConfig": "htnn.trackers.hybrid",
    "HybridTracker": "htnn.trackers.hybrid",
    "TRACKERS": "htnn.trackers.registry",
    "VARIANTS": "htnn.trackers.names",
    "build_tracker": "htnn.trackers.registry",
    "make_config": "htnn.trackers.registry",
    "register": "htnn.trackers.registry",
}

__all__ = list(_EXPORTS)


def __getattr__(name: str) -> Any:
    if name in _EXPORTS:
        return getattr(importlib.import_module(_EXPORTS[name]), name)
    raise AttributeError(f"module 'htnn.trackers' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(__all__)
