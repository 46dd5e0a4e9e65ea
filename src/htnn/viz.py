"""Annotated tracking video: the frame with the track and the ground truth, and the maps below it.

Each video frame is a canvas: a header with the frame number, the tracker and a legend of the boxes; the
frame itself, never drawn over except by the two box outlines; and a strip of the S_A, M, S_C and S_H maps
below it, each with its title and a colour bar of its value range. The file plays in a browser: WebM
(VP9) for a ``.webm`` path; for ``.mp4`` H.264 where the installed OpenCV can encode it, and otherwise the
video is written as VP9 WebM beside the requested path (``NAME.webm``; :attr:`VideoAnnotator.path` tells
which), because OpenCV's pip wheels ship without an H.264 encoder and MPEG-4 Part 2 (``mp4v``) does not
play in browsers. The video is written to a hidden temporary file and renamed on :meth:`close`, so a
failed run leaves no truncated video behind.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import cv2
import numpy as np

__all__ = ["VideoAnnotator", "map_panel", "TRACK_COLOUR", "TRUTH_COLOUR"]

PANEL_MAPS = (
    ("S_A", "S_A  ANN response"),
    ("M", "M  motion cue"),
    ("S_C", "S_C  CANN"),
    ("S_H", "S_H  fused"),
)
TRACK_COLOUR = (60, 255, 60)  # RGB
TRUTH_COLOUR = (255, 60, 60)
_BACKGROUND = 24
_FONT = cv2.FONT_HERSHEY_SIMPLEX
_BAR = 10  # colour bar width (pixels)
_HEADER = 24


def _text(
    canvas: np.ndarray, text: str, xy: tuple[int, int], scale: float = 0.42, colour=(230, 230, 230)
) -> None:
    cv2.putText(canvas, text, xy, _FONT, scale, colour, 1, cv2.LINE_AA)


def _viridis(values: np.ndarray) -> np.ndarray:
    """Values in [0, 1] as RGB uint8 colours of OpenCV's viridis map."""
    return cv2.applyColorMap((np.clip(values, 0, 1) * 255).astype(np.uint8), cv2.COLORMAP_VIRIDIS)[..., ::-1]


def _tile(m: np.ndarray | None, title: str, size: int) -> np.ndarray:
    """One map: title above, the map scaled to its own range, a colour bar with the range beside it."""
    tile = np.full((size + 34, size + _BAR + 48, 3), _BACKGROUND, np.uint8)
    _text(tile, title, (2, 12))
    if m is None:
        _text(tile, "not used", (size // 4, 16 + size // 2), colour=(150, 150, 150))
        return tile
    m = np.asarray(m, dtype=np.float32)
    lo, hi = float(m.min()), float(m.max())
    scaled = np.zeros_like(m) if hi <= lo else (m - lo) / (hi - lo)
    tile[16 : 16 + size, :size] = cv2.resize(_viridis(scaled), (size, size), interpolation=cv2.INTER_NEAREST)
    bar = _viridis(np.linspace(1, 0, size)[:, None].repeat(_BAR, axis=1))
    tile[16 : 16 + size, size + 2 : size + 2 + _BAR] = bar
    _text(tile, f"{hi:.2g}", (size + _BAR + 4, 24), 0.33)
    _text(tile, f"{lo:.2g}", (size + _BAR + 4, 16 + size), 0.33)
    return tile


def map_panel(diag: object | None, size: int = 96) -> np.ndarray:
    """A 1 x 4 strip of the current S_A, M, S_C, S_H maps (RGB uint8), each titled, with a colour bar."""
    tiles = [
        _tile(getattr(diag, attr, None) if diag is not None else None, title, size)
        for attr, title in PANEL_MAPS
    ]
    return np.concatenate(tiles, axis=1)


def _even(n: int) -> int:
    return n + (n % 2)


def _box_outline(
    canvas: np.ndarray, box: np.ndarray, origin: tuple[int, int], colour: tuple[int, int, int]
) -> None:
    x, y, w, h = (float(v) for v in box)
    ox, oy = origin
    p0 = (int(round(x - 1)) + ox, int(round(y - 1)) + oy)  # 1-based box -> 0-based pixels
    p1 = (int(round(x + w - 2)) + ox, int(round(y + h - 2)) + oy)
    cv2.rectangle(canvas, p0, p1, colour, 2)


class VideoAnnotator:
    """Writes the annotated video (module docstring); use as a context manager or call :meth:`close`."""

    def __init__(self, path: str | Path, fps: float = 25.0, panel_size: int = 96, title: str = "") -> None:
        self.requested = Path(path)
        self.fps = float(fps) if fps and np.isfinite(fps) and fps > 0 else 25.0
        self.panel_size = panel_size
        self.title = title
        self.path = self.requested  # where the video is written (see the module docstring)
        self.frames = 0
        self.writer: cv2.VideoWriter | None = None
        self._tmp: Path | None = None
        self.frame_origin = (0, _HEADER)  # where the frame sits on the canvas (x, y)
        self.size: tuple[int, int] | None = None

    # --- the canvas ---------------------------------------------------------------------------------------
    def compose(
        self,
        image: np.ndarray,
        box: np.ndarray | None,
        gt: np.ndarray | None = None,
        diag: object | None = None,
        frame: int | None = None,
    ) -> np.ndarray:
        """The canvas of one video frame (RGB uint8)."""
        h, w = image.shape[:2]
        panel = map_panel(diag, self.panel_size)
        width = _even(max(w, panel.shape[1]))
        height = _even(_HEADER + h + panel.shape[0])
        canvas = np.full((height, width, 3), _BACKGROUND, np.uint8)
        ox = (width - w) // 2
        self.frame_origin = (ox, _HEADER)
        canvas[_HEADER : _HEADER + h, ox : ox + w] = image[..., :3]
        if gt is not None and np.isfinite(gt).all():
            _box_outline(canvas, gt, self.frame_origin, TRUTH_COLOUR)
        if box is not None and np.isfinite(box).all():
            _box_outline(canvas, box, self.frame_origin, TRACK_COLOUR)
        canvas[_HEADER + h : _HEADER + h + panel.shape[0], : panel.shape[1]] = panel
        label = f"#{frame}" if frame is not None else ""
        _text(canvas, f"{label}  {self.title}".strip(), (4, 16), 0.45)
        legend_x = max(120, width - 230)
        cv2.rectangle(canvas, (legend_x, 7), (legend_x + 16, 17), TRACK_COLOUR, 2)
        _text(canvas, "track", (legend_x + 22, 17))
        cv2.rectangle(canvas, (legend_x + 80, 7), (legend_x + 96, 17), TRUTH_COLOUR, 2)
        _text(canvas, "ground truth", (legend_x + 102, 17))
        return canvas

    # --- the file -----------------------------------------------------------------------------------------
    def _open(self, size: tuple[int, int]) -> None:
        self.requested.parent.mkdir(parents=True, exist_ok=True)
        candidates = [("VP90", ".webm")]
        if self.requested.suffix.lower() != ".webm":
            candidates.insert(0, ("avc1", self.requested.suffix or ".mp4"))
        for fourcc, suffix in candidates:
            fd, tmp = tempfile.mkstemp(
                prefix=f".{self.requested.stem}.", suffix=f".tmp{suffix}", dir=self.requested.parent
            )
            os.close(fd)
            writer = cv2.VideoWriter(tmp, cv2.VideoWriter_fourcc(*fourcc), self.fps, size)
            if writer.isOpened():
                self.writer, self._tmp = writer, Path(tmp)
                self.path = (
                    self.requested
                    if suffix == (self.requested.suffix or ".mp4")
                    else self.requested.with_suffix(suffix)
                )
                self.size = size
                return
            writer.release()
            Path(tmp).unlink(missing_ok=True)
        raise OSError(
            f"cannot write a video to {self.requested}: this OpenCV has neither H.264 nor VP9 encoders"
        )

    def write(self, canvas: np.ndarray) -> None:
        """Append one canvas of :meth:`compose` (the video keeps the first canvas's size)."""
        size = (canvas.shape[1], canvas.shape[0])
        if self.writer is None:
            self._open(size)
        if size != self.size:
            canvas = cv2.resize(canvas, self.size)
        self.writer.write(np.ascontiguousarray(canvas[:, :, ::-1]))
        self.frames += 1

    def close(self) -> Path | None:
        """Finish the file and move it to :attr:`path`; returns that path (None when nothing was written)."""
        if self.writer is None:
            return None
        self.writer.release()
        self.writer = None
        os.replace(self._tmp, self.path)
        self._tmp = None
        return self.path

    def abort(self) -> None:
        """Discard the video being written (a failed run leaves nothing behind)."""
        if self.writer is not None:
            self.writer.release()
            self.writer = None
        if self._tmp is not None:
            self._tmp.unlink(missing_ok=True)
            self._tmp = None

    def __enter__(self) -> VideoAnnotator:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()
