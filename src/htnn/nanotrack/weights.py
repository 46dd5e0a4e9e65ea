"""Where NanoTrack's weight files live: the bundled v2 set, or a folder laid out like the published one.

The package ships NanoTrack v2 (Apache-2.0, see ``htnn/assets/nanotrack/NOTICE.md``): the ONNX pair
OpenCV's ``cv2.TrackerNano`` loads and the PyTorch checkpoint of the same network. v3 is not bundled;
point :func:`weights_in` at a folder holding its files (``../shared/weights/nanotrack/v3``).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

__all__ = ["NanoTrackWeights", "BUNDLED_DIR", "bundled_weights", "weights_in"]

#: The folder of the bundled v2 weights inside the installed package.
BUNDLED_DIR: Path = Path(__file__).resolve().parents[1] / "assets" / "nanotrack"

# Published file names per version: (backbone ONNX, neck + head ONNX, PyTorch checkpoint).
_FILE_NAMES: dict[str, tuple[str, str, str]] = {
    "v2": ("nanotrack_backbone_sim.onnx", "nanotrack_head_sim.onnx", "nanotrackv2.pth"),
    "v3": ("nanotrack_backbone.onnx", "nanotrack_head.onnx", "nanotrackv3.pth"),
}


@dataclass(frozen=True)
class NanoTrackWeights:
    """The files of one NanoTrack version.

    Attributes:
        version: ``"v2"`` or ``"v3"``.
        backbone_onnx: backbone graph (crop -> features), OpenCV's ``backbone``.
        head_onnx: neck + head graph (template and search features -> classification, regression),
            OpenCV's ``neckhead``.
        checkpoint: the PyTorch checkpoint of the same network (``state_dict`` inside).
    """

    version: str
    backbone_onnx: Path
    head_onnx: Path
    checkpoint: Path

    def missing(self) -> list[Path]:
        """The files that do not exist (empty when the set is complete)."""
        return [p for p in (self.backbone_onnx, self.head_onnx, self.checkpoint) if not p.is_file()]


def weights_in(folder: str | Path, version: str = "v2") -> NanoTrackWeights:
    """The weight files of ``version`` under ``folder``, by their published names."""
    if version not in _FILE_NAMES:
        raise ValueError(f"unknown NanoTrack version {version!r}; expected one of {sorted(_FILE_NAMES)}")
    base = Path(folder)
    backbone, head, checkpoint = _FILE_NAMES[version]
    return NanoTrackWeights(version, base / backbone, base / head, base / checkpoint)


def bundled_weights() -> NanoTrackWeights:
    """The v2 weights shipped in ``htnn/assets/nanotrack``."""
    return weights_in(BUNDLED_DIR, "v2")
