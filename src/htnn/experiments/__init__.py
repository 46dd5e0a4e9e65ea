"""The paper's Results experiments as reproducible commands (``htnn experiment NAME``).

Each experiment takes an :class:`~htnn.experiments.common.ExperimentContext` (benchmarks, trackers' sources,
a shared result cache, the output folder) and writes its tables (Markdown, CSV, LaTeX), figures (PNG) and
``config.json`` under ``OUT/<experiment>/``; ``all`` runs them in turn and writes ``OUT/report.md``.
"""

from htnn.experiments.cache import ResultCache, Selection
from htnn.experiments.common import ExperimentContext, ExperimentResult

__all__ = ["ExperimentContext", "ExperimentResult", "ResultCache", "Selection"]
