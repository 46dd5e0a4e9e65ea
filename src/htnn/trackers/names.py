"""The registry's tracker names, importable without torch (for command-line help and validation).

``VARIANTS`` is the HTNN family's table: name -> (what drives the CANN, which map is decoded), the paper's
ablation, over two ANN branches: SiamFC (the paper's) and NanoTrack (the ``_nano`` names).
:mod:`htnn.trackers.registry` builds the trackers; a test checks that it registers exactly
:data:`TRACKER_NAMES`.
"""

from __future__ import annotations

__all__ = [
    "VARIANTS",
    "NANOTRACK_VARIANTS",
    "ADAPTIVE_VARIANTS",
    "ANN_TRACKERS",
    "BASELINES",
    "TRACKER_NAMES",
    "DEFAULT_TRACKER",
]

#: The HTNN family: name -> (CANN drive, decoded map).
VARIANTS: dict[str, tuple[str, str]] = {
    "htnn": ("fused", "fused"),
    "siamfc": ("none", "ann"),
    "cann_m": ("motion", "cann"),
    "cann_dh": ("ann", "cann"),
    "htnn_rep_only": ("fused", "cann"),
    "htnn_est_only": ("ann", "fused"),
    "htnn_adaptive": ("fused", "fused"),
    "htnn_nano": ("fused", "fused"),
    "cann_dh_nano": ("ann", "cann"),
    "htnn_nano_rep_only": ("fused", "cann"),
    "htnn_nano_est_only": ("ann", "fused"),
    "htnn_adaptive_nano": ("fused", "fused"),
}

#: Variants over the NanoTrack branch (:mod:`htnn.nanotrack.grid`); the others run over SiamFC.
NANOTRACK_VARIANTS = frozenset(name for name in VARIANTS if name.endswith("_nano") or "_nano_" in name)

#: Variants built with adaptive fusion (:mod:`htnn.adaptive`); the others keep the paper's fixed parameters.
ADAPTIVE_VARIANTS = frozenset({"htnn_adaptive", "htnn_adaptive_nano"})

#: ANN branches alone, outside the hybrid pipeline: NanoTrack as OpenCV's ``cv2.TrackerNano`` runs it.
ANN_TRACKERS = ("nanotrack",)

#: The paper's other baselines (its appendix).
BASELINES = ("flynet", "hstnn")

#: Every registered tracker, in help order.
TRACKER_NAMES = (*VARIANTS, *ANN_TRACKERS, *BASELINES)

#: The tracker ``htnn track`` runs when none is named.
DEFAULT_TRACKER = "htnn_adaptive_nano"
