"""The dict round trip of an architecture config that a tracker checkpoint carries.

FlyNet and the HSTNN head save their frozen config dataclass beside the weights; loading rebuilds it from
the stored dict. A key the class does not know means the checkpoint was made for another architecture, so
it raises instead of being dropped: a silently ignored setting would load weights into the wrong network.
"""

from __future__ import annotations

import dataclasses
from typing import Any, TypeVar

__all__ = ["CheckpointConfig"]

C = TypeVar("C", bound="CheckpointConfig")


class CheckpointConfig:
    """Mixin of a config dataclass stored in checkpoints: :meth:`to_dict` and a strict :meth:`from_dict`.

    Error messages name the architecture by the class name without its ``Config`` suffix
    (``FlyNetConfig`` -> ``unknown FlyNet config keys: ...``).
    """

    def to_dict(self) -> dict[str, Any]:
        """The fields as a JSON-ready dict."""
        return dataclasses.asdict(self)  # type: ignore[call-overload]

    @classmethod
    def from_dict(cls: type[C], data: dict[str, Any]) -> C:
        """The config of a stored dict; missing keys take their defaults, unknown keys raise ValueError."""
        names = {f.name for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
        unknown = sorted(set(data) - names)
        if unknown:
            what = cls.__name__.removesuffix("Config")
            raise ValueError(f"unknown {what} config keys: {', '.join(unknown)}")
        return cls(**data)
