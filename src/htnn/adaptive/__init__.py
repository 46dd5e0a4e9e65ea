"""Adaptive fusion (``htnn_adaptive``): the hybrid's parameters set per frame from the fusion theory.

One module per part of the method: :mod:`~htnn.adaptive.weight` (lambda), :mod:`~htnn.adaptive.camera`
(the camera's translation), :mod:`~htnn.adaptive.transport` (the CANN state carried with the predicted
displacement), :mod:`~htnn.adaptive.steps` (the CANN's steps per frame), :mod:`~htnn.adaptive.redetection`
(remote ANN peaks), :mod:`~htnn.adaptive.comparison` (ANN^SiamFC's own track and the sequential test),
and :mod:`~htnn.adaptive.tracker`, which runs them at the pipeline's extension points. The method and its
derivations: ``docs/adaptive.md``.
"""

from htnn.adaptive.params import AdaptiveParams
from htnn.adaptive.tracker import AdaptiveDiagnostics, AdaptiveTracker

__all__ = ["AdaptiveParams", "AdaptiveTracker", "AdaptiveDiagnostics"]
