"""``htnn track``: track one object through an image folder, a video file or a camera.

What ran is said twice: printed at the start (tracker, weights, arithmetic, device) and the end (frames,
frames per second), and written beside the result file as ``NAME.run.json``. A frame that cannot be
decoded mid-sequence is skipped with a warning naming it: its line repeats the last box, the tracker is
not updated on it, and the run's JSON lists it; an undecodable first frame, or frames that change size,
stop the run with the frame named. The result file is written whole at the end (a failed run leaves
neither it nor a half-written video behind).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
import warnings
from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING

from htnn.commands import add_repeated

if TYPE_CHECKING:
    import numpy as np

__all__ = ["register", "run"]


def _box(text: str) -> np.ndarray:
    from htnn.boxes import BoxError, validate_box

    try:
        values = [float(v) for v in text.replace(" ", "").split(",")]
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"--box expects x,y,w,h numbers, got {text!r}") from exc
    if len(values) != 4:
        raise argparse.ArgumentTypeError(f"--box expects four numbers x,y,w,h, got {text!r}")
    try:
        return validate_box(values, where="--box")
    except BoxError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number of frames, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected at least 1 frame, got {value}")
    return value


def register(sub: argparse._SubParsersAction) -> None:
    from htnn.trackers.names import DEFAULT_TRACKER, TRACKER_NAMES

    p = sub.add_parser(
        "track",
        help="track an object in an image folder, a video or a camera",
        description=__doc__.split("\n\n", 1)[1],
    )
    p.add_argument(
        "--tracker",
        default=DEFAULT_TRACKER,
        choices=TRACKER_NAMES,
        metavar="NAME",
        help=f"tracker: {', '.join(TRACKER_NAMES)} (default: {DEFAULT_TRACKER})",
    )
    p.add_argument(
        "--weights",
        default=None,
        help="the ANN branch's checkpoint (.pth); default: the package's bundled weights for the tracker",
    )
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument("--sequence", type=Path, help="image folder in any supported benchmark layout")
    src.add_argument("--video", type=Path, help="video file (anything OpenCV's FFmpeg reads)")
    src.add_argument("--camera", type=int, help="camera index (0 for the first camera)")
    p.add_argument(
        "--box",
        type=_box,
        default=None,
        help="first-frame box x,y,w,h, 1-based pixels (default: the sequence's annotation, else a selection "
        "window where a display exists); negative values work as --box=-5,10,40,40",
    )
    p.add_argument("--out", type=Path, required=True, help="result file: one x,y,w,h line per frame")
    p.add_argument(
        "--viz",
        type=Path,
        default=None,
        help="annotated video with the boxes and the S_A / M / S_C / S_H maps (.webm, or .mp4 where OpenCV "
        "has H.264, else written as .webm beside it)",
    )
    p.add_argument("--max-frames", type=_positive_int, default=None, help="track at most this many frames")
    add_repeated(
        p,
        "--set",
        "PARAM=VALUE",
        dest="overrides",
        help="tracker parameter, e.g. --set lambda=0.9 --set tau_c=0.7 (repeatable; htnn params lists them)",
    )
    p.set_defaults(func=run)


def _video_frames(source: Path | int) -> tuple[Iterator[np.ndarray], float, int | None]:
    """Frames (RGB) of a video file or camera, its frame rate and frame count where known."""
    import cv2

    name = str(source) if isinstance(source, Path) else f"camera {source}"
    if isinstance(source, Path) and not source.is_file():
        raise FileNotFoundError(f"video file not found: {source}")
    cap = cv2.VideoCapture(str(source) if isinstance(source, Path) else source)
    if not cap.isOpened():
        raise FileNotFoundError(f"cannot open {name} as a video (not a video, or no such camera)")
    fps = cap.get(cv2.CAP_PROP_FPS) or 25.0
    total = int(cap.get(cv2.CAP_PROP_FRAME_COUNT)) or None

    def frames() -> Iterator[np.ndarray]:
        try:
            while True:
                ok, frame = cap.read()
                if not ok:
                    return
                yield cv2.cvtColor(frame, cv2.COLOR_BGR2RGB)
        finally:
            cap.release()

    return frames(), fps, total


def _select_box(image: np.ndarray) -> np.ndarray:
    """Interactive selection where a display exists (OpenCV with GUI support)."""
    import cv2
    import numpy as np

    from htnn.boxes import BoxError

    if not os.environ.get("DISPLAY") and sys.platform.startswith("linux"):
        raise BoxError("no first box: pass --box x,y,w,h (no display for an interactive selection)")
    try:
        x, y, w, h = cv2.selectROI("htnn: select the target, then press ENTER", image[:, :, ::-1], False)
        cv2.destroyAllWindows()
    except cv2.error as exc:
        raise BoxError(
            f"no first box: pass --box x,y,w,h (interactive selection unavailable: {exc})"
        ) from exc
    return np.array([x + 1, y + 1, w, h], dtype=np.float64)


class _Source:
    """The frames to track, with what is known of them before tracking starts."""

    def __init__(self, args: argparse.Namespace) -> None:
        import numpy as np

        self.truth: np.ndarray | None = None
        self.annotated_box: np.ndarray | None = None
        self.fps = 25.0
        if args.sequence is not None:
            from htnn.datasets.registry import open_sequence

            seq = open_sequence(args.sequence)
            self.truth, self.fps, self.total = seq.boxes, seq.fps or 25.0, len(seq)
            self.paths = list(seq.frame_paths)
            self._sequence = seq
            self.frames = None
            first = seq.boxes[0] if len(seq) else None
            if first is not None and np.isfinite(first).all():
                self.annotated_box = first
        else:
            self._sequence = None
            self.paths = []
            self.frames, self.fps, self.total = _video_frames(
                args.video if args.video is not None else args.camera
            )
        if args.max_frames is not None:
            self.total = args.max_frames if self.total is None else min(self.total, args.max_frames)

    def __iter__(self) -> Iterator[tuple[int, np.ndarray | None, str]]:
        """(index, frame or None where it cannot be decoded, what it is called)."""
        if self._sequence is None:
            for i, frame in enumerate(self.frames):
                yield i, frame, f"frame {i + 1}"
            return
        from htnn.datasets.base import FrameError

        for i in range(len(self._sequence)):
            try:
                yield i, self._sequence.frame(i), str(self.paths[i])
            except FrameError:
                yield i, None, str(self.paths[i])


def _run_json_path(out: Path) -> Path:
    return out.with_name(out.stem + ".run.json")


def run(args: argparse.Namespace) -> int:
    import numpy as np

    from htnn.boxes import BoxError, validate_box
    from htnn.evaluation.runner import parse_assignments
    from htnn.files import atomic_write_text

    overrides = parse_assignments(args.overrides)
    source = _Source(args)
    frames = iter(source)
    first = next(frames, None)
    if first is None:
        raise RuntimeError(f"no frames to track in {args.sequence or args.video or f'camera {args.camera}'}")
    _, image, where = first
    if image is None:
        raise RuntimeError(f"the first frame cannot be decoded (corrupt or not an image): {where}")
    if args.box is not None:
        first_box = args.box
    elif source.annotated_box is not None:
        first_box = source.annotated_box
    elif source.truth is not None and np.isfinite(source.truth).all(axis=1).any():
        raise BoxError(f"the annotation of {args.sequence} has no valid first box: pass --box x,y,w,h")
    else:
        first_box = _select_box(image)
    first_box = validate_box(first_box, image.shape, where="initial box")

    from htnn.trackers.registry import build_tracker, describe_run

    tracker = build_tracker(args.tracker, weights=args.weights, record=args.viz is not None, **overrides)
    info = describe_run(tracker, args.tracker, args.weights)
    print(
        f"htnn track: {info['tracker']} | weights {info['weights']} | precision {info['precision']} | "
        f"device {info['device']}",
        file=sys.stderr,
    )
    annotator = None
    if args.viz is not None:
        from htnn.viz import VideoAnnotator

        annotator = VideoAnnotator(args.viz, fps=source.fps, title=args.tracker)
    lines: list[str] = []
    skipped: list[str] = []
    shape = image.shape
    box = first_box
    from tqdm import tqdm

    started = time.perf_counter()
    try:
        with tqdm(total=source.total, desc=args.tracker, unit="frame", file=sys.stderr) as bar:
            for i, image, where in [first, *frames]:
                if args.max_frames is not None and i >= args.max_frames:
                    break
                if image is None:
                    warnings.warn(
                        f"skipped {where}: cannot be decoded; its box repeats the last", stacklevel=1
                    )
                    skipped.append(where)
                elif image.shape[:2] != shape[:2]:
                    raise ValueError(
                        f"{where} is {image.shape[1]}x{image.shape[0]}, the first frame "
                        f"{shape[1]}x{shape[0]}: frames must keep one size"
                    )
                elif i == 0:
                    tracker.init(image, first_box)
                else:
                    box = tracker.update(image)
                lines.append(",".join(f"{v:.3f}" for v in box))
                if annotator is not None and image is not None:
                    diags = getattr(tracker, "diagnostics", None)
                    diag = diags[-1] if diags else None
                    if diags:
                        diags.clear()  # keep only the current frame's maps in memory
                    truth = None if source.truth is None or i >= len(source.truth) else source.truth[i]
                    annotator.write(annotator.compose(image, box, truth, diag, frame=i + 1))
                bar.update(1)
    except BaseException:
        if annotator is not None:
            annotator.abort()
        raise
    seconds = time.perf_counter() - started
    atomic_write_text(args.out, "\n".join(lines) + "\n")
    video = annotator.close() if annotator is not None else None
    fps = len(lines) / seconds if seconds > 0 else float("nan")
    info.update(
        frames=len(lines),
        seconds=round(seconds, 3),
        fps=round(fps, 2),
        skipped_frames=skipped,
        first_box=[float(v) for v in first_box],
        source=str(args.sequence or args.video or f"camera {args.camera}"),
        boxes=str(args.out),
        video=None if video is None else str(video),
        parameters={k: v for k, v in overrides.items()},
    )
    atomic_write_text(_run_json_path(args.out), json.dumps(info, indent=2, default=str) + "\n")
    if video is not None:
        print(f"wrote {video}")
    print(f"tracked {len(lines)} frames with {args.tracker} at {fps:.1f} frames/s; boxes in {args.out}")
    return 0
