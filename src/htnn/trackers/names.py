"""The registry's tracker names, importable without torch (for command-line help and validation).

``VARIANTS`` is the HTNN family's table: name -> (what drives the CANN, which map is decoded), the paper's
ablation. :mod:`htnn.trackers.registry` builds the trackers; a test checks that it registers exactly
:data:`TRACKER_NAMES`.
"""

from __future__ import annotations

__all__ = ["VARIANTS", "ADAPTIVE_VARIANTS", "BASELINES", "TRACKER_NAMES", "DEFAULT_TRACKER"]

#: The HTNN family: name -> (CANN drive, decoded map).
VARIANTS: dict[str, tuple[str, str]] = {
    "htnn": ("fused", "fused"),
    "siamfc": ("none", "ann"),
    "cann_m": ("motion", "cann"),
    "cann_dh": ("ann", "cann"),
    "htnn_rep_only": ("fused", "cann"),
    "htnn_est_only": ("ann", "fused"),
    "htnn_adaptive": ("fused", "fused"),
}

#: Variants built with adaptive fusion (:mod:`htnn.adaptive`); the others keep the paper's fixed parameters.
ADAPTIVE_VARIANTS = frozenset({"htnn_adaptive"})

#: The paper's other baselines (its appendix).
BASELINES = ("flynet", "hstnn")

#: Every registered tracker, in help order.
TRACKER_NAMES = (*VARIANTS, *BASELINES)

#: The tracker ``htnn track`` runs when none is named.
DEFAULT_TRACKER = "htnn"
