"""Trackers: the got10k-style interface, the HTNN family pipeline and the registry."""

from htnn.trackers.base import BoxError, Tracker, validate_box
from htnn.trackers.hybrid import HybridConfig, HybridTracker
from htnn.trackers.registry import TRACKERS, VARIANTS, build_tracker, make_config, register

__all__ = [
    "Tracker",
    "BoxError",
    "validate_box",
    "HybridConfig",
    "HybridTracker",
    "TRACKERS",
    "VARIANTS",
    "build_tracker",
    "make_config",
    "register",
]
