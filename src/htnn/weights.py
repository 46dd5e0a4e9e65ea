"""Which weights a tracker runs with: the file given, ``$HTNN_WEIGHTS``, or the checkpoints the package ships.

The bundled checkpoints (``htnn/assets``, described in ``assets/MODEL_CARD.md``) are this project's own,
trained on its generated benchmark; they make every tracker runnable in a fresh clone, but on real video
the SiamFC one is well below the original network, so every command says which weights it used.
"""

from __future__ import annotations

import os
from pathlib import Path

__all__ = ["ASSETS", "WEIGHTS_ENV", "WeightsError", "bundled", "resolve_weights", "describe_weights"]

#: The package's bundled checkpoints.
ASSETS = Path(__file__).resolve().parent / "assets"
#: Environment variable naming default SiamFC weights when --weights is not given.
WEIGHTS_ENV = "HTNN_WEIGHTS"

#: Bundled checkpoint per role, and a one-line caution where it is weaker than the published network.
_BUNDLED = {
    "siamfc": (
        "siamfc_htnn.pth",
        "trained on generated data only: on real video well below the original SiamFC",
    ),
    "flynet": ("flynet_htnn.pth", "trained on generated data only"),
    "hstnn_head": ("hstnn_head.pth", "trained on generated data only, on the bundled SiamFC"),
}


class WeightsError(FileNotFoundError):
    """No usable weights file was given or found."""


def bundled(role: str = "siamfc") -> Path:
    """The bundled checkpoint for ``role`` (``siamfc``, ``flynet``, ``hstnn_head``)."""
    name, _ = _BUNDLED[role]
    path = ASSETS / name
    if not path.is_file():
        raise WeightsError(f"the bundled {role} checkpoint {path} is missing from this installation")
    return path


def resolve_weights(weights: str | os.PathLike | None, role: str = "siamfc") -> Path:
    """The weights file to use: the argument, else ``$HTNN_WEIGHTS`` (SiamFC only), else the bundled one."""
    if weights is None and role == "siamfc":
        weights = os.environ.get(WEIGHTS_ENV)
    if weights is None:
        return bundled(role)
    p = Path(weights)
    if not p.is_file():
        raise WeightsError(f"weights file not found: {p}")
    return p


def describe_weights(path: str | os.PathLike) -> str:
    """``"bundled: NAME (caution)"`` for a bundled checkpoint, else the path."""
    p = Path(path).resolve()
    for name, caution in _BUNDLED.values():
        if p == (ASSETS / name).resolve():
            return f"bundled: {name} ({caution})"
    return str(path)
