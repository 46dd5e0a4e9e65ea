"""NanoTrack online inference as OpenCV's ``cv2.TrackerNano`` runs it, split for a hybrid pipeline.

Per frame the branch crops a square search region around the previous centre (side ``search_factor``
x the context side, resized to 255), runs the network, and exposes the target probability, the box
regression, the change penalty and the decision map on the network's own S x S grid (:class:`NanoFrame`).
Choosing a cell is the caller's: :class:`NanoTrackTracker` takes the decision map's argmax (NanoTrack
alone); a hybrid can pick a cell from another map on the same grid and hand it to ``apply``.

Geometry: cell (i, j) lies at image position (0-based pixel coordinates, row, col)
``crop_centre + ((i, j) - centre_cell) * stride / zoom``, where ``crop_centre`` is the previous target
centre, ``centre_cell`` = S // 2 and ``zoom`` = 127 / context side (search-crop pixels per image pixel,
the factor OpenCV decodes with). Scalar state is float32, like OpenCV's.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass

import numpy as np

from htnn.images import as_rgb
from htnn.nanotrack.boxes import to_opencv_rect
from htnn.nanotrack.crops import crop_origin, subwindow
from htnn.nanotrack.network import NanoTrackNetwork, load_network
from htnn.nanotrack.params import NanoTrackParams
from htnn.nanotrack.scoring import (
    change_penalty,
    decision_map,
    decode_boxes,
    grid_points,
    hann_window,
    size_function,
    target_probability,
)
from htnn.stages import NO_CLOCK, StageClock
from htnn.trackers.base import Tracker

__all__ = ["NanoFrame", "SearchRegion", "NanoTrackBranch", "NanoTrackTracker"]

Loc = tuple[float, float] | np.ndarray
_F32 = np.float32


@dataclass
class NanoFrame:
    """What the NanoTrack branch computed for one frame; maps are S x S float32 on the network's grid.

    Attributes:
        score: target probability per cell (softmax of the two classification logits, channel 1).
        logit: target minus background logit per cell (the log-odds of ``score``; negative on background).
        regression: 4 x S x S distances (left, top, right, bottom) from each cell's grid point to the
            box sides, in search-crop pixels.
        penalty: scale / aspect-ratio change penalty per cell (1 = no change).
        decision: ``(1 - window_influence) * penalty * score + window_influence * window``; NanoTrack
            moves to its argmax.
        corners: 4 x S x S boxes (x1, y1, x2, y2) in search-crop pixels, decoded from ``regression``.
        map_size: S (16 for v2, 15 for v3).
        stride: search-crop pixels per cell (16).
        centre_cell: the cell at the crop centre, S // 2 (8 for v2: the grid is not symmetric).
        instance_size: search-crop side after resizing (255); cell grid points are at
            ``(index - centre_cell) * stride + instance_size // 2``.
        crop_side: side of the square search region in image pixels, before resizing.
        crop_origin: image pixel (row, col) of the region's top-left; it spans ``crop_side`` pixels.
        crop_centre: image position (row, col), 0-based pixel coordinates, that ``centre_cell`` maps
            to: the previous target centre (the region itself is cut at whole pixels, so its own
            centre differs from this by under 1.5 px).
        zoom: search-crop pixels per image pixel used to decode (exemplar_size / context side).
        target_size: the target's (h, w) in image pixels before this frame.
        image_size: the frame's (height, width).
    """

    score: np.ndarray
    logit: np.ndarray
    regression: np.ndarray
    penalty: np.ndarray
    decision: np.ndarray
    corners: np.ndarray
    map_size: int
    stride: int
    centre_cell: int
    instance_size: int
    crop_side: int
    crop_origin: tuple[int, int]
    crop_centre: tuple[float, float]
    zoom: float
    target_size: tuple[float, float]
    image_size: tuple[int, int]

    @property
    def cell_pixels(self) -> float:
        """Image pixels per map cell (stride / zoom)."""
        return self.stride / self.zoom

    def best_cell(self) -> tuple[int, int]:
        """The decision map's argmax (row, col); the first in row-major order on ties, as OpenCV."""
        i, j = np.unravel_index(int(np.argmax(self.decision)), self.decision.shape)
        return int(i), int(j)

    def cell_to_image(self, loc: Loc) -> np.ndarray:
        """Image position (row, col) of cell ``loc`` (fractional cells allowed)."""
        offset = (np.asarray(loc, dtype=np.float64) - self.centre_cell) * self.cell_pixels
        return np.asarray(self.crop_centre, dtype=np.float64) + offset


@dataclass
class SearchRegion:
    """One frame's search crop and where it came from (continuous OpenCV coordinates, float32 state).

    Attributes:
        crop: instance_size x instance_size x 3 uint8, the network's input (RGB; BGR with ``bgr_input``).
        side: the square region's side in image pixels before resizing.
        origin_xy: image pixel (x, y) of the region's top-left.
        zoom: exemplar_size / context side (search-crop pixels per image pixel, as decoded).
        pos, size: the target's centre (x, y) and size (w, h) the region was cut for.
        image_size: the frame's (height, width).
    """

    crop: np.ndarray
    side: int
    origin_xy: tuple[int, int]
    zoom: np.float32
    pos: np.ndarray
    size: np.ndarray
    image_size: tuple[int, int]


def _sample(maps: np.ndarray, loc: Loc) -> np.ndarray:
    """Values of (..., S, S) ``maps`` at cell ``loc``: exact at integer cells, bilinear between them."""
    r, c = (float(v) for v in np.asarray(loc, dtype=np.float64).reshape(2))
    n_r, n_c = maps.shape[-2:]
    if r.is_integer() and c.is_integer() and 0 <= r < n_r and 0 <= c < n_c:
        return maps[..., int(r), int(c)]
    r, c = min(max(r, 0.0), n_r - 1.0), min(max(c, 0.0), n_c - 1.0)
    r0, c0 = min(int(r), n_r - 2), min(int(c), n_c - 2)
    fr, fc = _F32(r - r0), _F32(c - c0)
    top = maps[..., r0, c0] * (1 - fc) + maps[..., r0, c0 + 1] * fc
    bottom = maps[..., r0 + 1, c0] * (1 - fc) + maps[..., r0 + 1, c0 + 1] * fc
    return top * (1 - fr) + bottom * fr


class NanoTrackBranch:
    """The NanoTrack state of one tracked object: template features, centre and size.

    Internally the centre is OpenCV's continuous (x, y) and the size (w, h), both float32; the
    ``center`` / ``target_sz`` properties give the SiamFC branch's conventions.
    """

    def __init__(self, network: NanoTrackNetwork | None = None, params: NanoTrackParams | None = None):
        self.network = network if network is not None else load_network()
        self.params = params or NanoTrackParams()
        p = self.params
        if p.score_size != self.network.score_size:
            raise ValueError(
                f"params.score_size {p.score_size} does not match the {self.network.version} network's "
                f"{self.network.score_size} x {self.network.score_size} maps"
            )
        self.window = hann_window(p.score_size, p.sqrt_window)
        self.grid_x, self.grid_y = grid_points(p.score_size, p.stride, p.instance_size)
        self.template = None
        self.clock = NO_CLOCK  # a htnn.stages.StageClock times the frame's stages
        self._pos = np.zeros(2, dtype=_F32)
        self._size = np.ones(2, dtype=_F32)

    # --- state ------------------------------------------------------------------------------------
    def init(self, image: np.ndarray, box: np.ndarray | tuple[float, float, float, float]) -> None:
        """Template from the first frame; ``box`` is [x, y, w, h], 1-based (annotation convention)."""
        p = self.params
        image = as_rgb(image)
        if p.snap_initial_box:
            x0, y0, w, h = (float(v) for v in to_opencv_rect(box))
        else:
            x, y, w, h = (float(v) for v in box)
            x0, y0 = x - 1.0, y - 1.0
        if not (math.isfinite(w) and math.isfinite(h) and w > 0 and h > 0):
            raise ValueError(f"box must have a positive finite size, got {box!r}")
        self._size = np.array([w, h], dtype=_F32)
        self._pos = np.array([x0, y0], dtype=_F32) + self._size * _F32(0.5)
        total = self._size[0] + self._size[1]
        extent = self._size + _F32(p.context_amount) * total
        side = int(np.sqrt(extent[0] * extent[1]))
        crop = subwindow(image, (self._pos[0], self._pos[1]), side, p.exemplar_size)
        self.template = self.network.template(crop[:, :, ::-1] if p.bgr_input else crop)

    def fork(self) -> NanoTrackBranch:
        """A second branch on the same template and network, with a copy of this one's state."""
        twin = copy.copy(self)
        twin._pos = self._pos.copy()
        twin._size = self._size.copy()
        return twin

    @property
    def center(self) -> np.ndarray:
        """The centre as 0-based pixel-index (row, col), float64 (SiamFC branch convention)."""
        return np.array([self._pos[1] - 0.5, self._pos[0] - 0.5], dtype=np.float64)

    @property
    def target_sz(self) -> np.ndarray:
        """The size (h, w) in image pixels, float64."""
        return np.array([self._size[1], self._size[0]], dtype=np.float64)

    @property
    def box(self) -> np.ndarray:
        """The current box [x, y, w, h], 1-based; OpenCV's truncated integers when ``integer_boxes``."""
        return self.box_of(self.center, self.target_sz)

    def box_of(self, center: np.ndarray, target_sz: np.ndarray) -> np.ndarray:
        """The box NanoTrack reports for a 0-based (row, col) centre and an (h, w) size (float32 state, as
        OpenCV's; truncated to integers when ``integer_boxes``)."""
        pos = np.array([center[1] + 0.5, center[0] + 0.5], dtype=_F32)
        w, h = _F32(target_sz[1]), _F32(target_sz[0])
        x0, y0 = pos[0] - w / _F32(2), pos[1] - h / _F32(2)
        if self.params.integer_boxes:
            x0, y0, w, h = (math.trunc(float(v)) for v in (x0, y0, w, h))
        return np.array([float(x0) + 1.0, float(y0) + 1.0, float(w), float(h)], dtype=np.float64)

    # --- one frame --------------------------------------------------------------------------------
    def search_region(self, image: np.ndarray) -> SearchRegion:
        """The search crop around the current centre and its geometry (first stage of ``respond``)."""
        p = self.params
        image = as_rgb(image)
        w, h = self._size
        pad = _F32(p.context_amount) * (w + h)
        context = np.sqrt((w + pad) * (h + pad))
        side = int(context * _F32(p.search_factor))
        pos = (self._pos[0], self._pos[1])
        crop = subwindow(image, pos, side, p.instance_size)
        return SearchRegion(
            crop=crop[:, :, ::-1] if p.bgr_input else crop,
            side=side,
            origin_xy=crop_origin(pos, side),
            zoom=_F32(p.exemplar_size) / context,
            pos=self._pos.copy(),
            size=self._size.copy(),
            image_size=(int(image.shape[0]), int(image.shape[1])),
        )

    def frame_from_outputs(self, cls: np.ndarray, reg: np.ndarray, region: SearchRegion) -> NanoFrame:
        """The frame's maps from the head's outputs on ``region`` (last stage of ``respond``)."""
        p = self.params
        score = target_probability(cls)
        corners = decode_boxes(reg, self.grid_x, self.grid_y)
        w_crop, h_crop = region.size * region.zoom
        reference = size_function(w_crop, h_crop)
        penalty = change_penalty(corners, float(reference), float(w_crop / h_crop), p.penalty_k)
        x0, y0 = region.origin_xy
        return NanoFrame(
            score=score,
            logit=cls[1].astype(np.float32) - cls[0].astype(np.float32),
            regression=reg,
            penalty=penalty,
            decision=decision_map(score, penalty, self.window, p.window_influence),
            corners=corners,
            map_size=p.score_size,
            stride=p.stride,
            centre_cell=p.centre_cell,
            instance_size=p.instance_size,
            crop_side=region.side,
            crop_origin=(y0, x0),
            crop_centre=(float(region.pos[1]) - 0.5, float(region.pos[0]) - 0.5),
            zoom=float(region.zoom),
            target_size=(float(region.size[1]), float(region.size[0])),
            image_size=region.image_size,
        )

    def respond(self, image: np.ndarray) -> NanoFrame:
        """Maps of the search region around the current centre (nothing is moved yet); the stages are
        timed on :attr:`clock` (crops, network, maps)."""
        if self.template is None:
            raise RuntimeError("NanoTrackBranch.respond called before init")
        with self.clock("crops"):
            region = self.search_region(image)
        with self.clock("network"):
            cls, reg = self.network.respond(self.template, self.network.search(region.crop))
        with self.clock("maps"):
            return self.frame_from_outputs(cls, reg, region)

    def cell_to_displacement(self, loc: Loc, frame: NanoFrame) -> np.ndarray:
        """Image displacement (dy, dx) of cell ``loc``'s grid point from the crop centre (no regression)."""
        return (np.asarray(loc, dtype=np.float64) - frame.centre_cell) * frame.cell_pixels

    def _regressed(self, loc: Loc, frame: NanoFrame) -> tuple[np.ndarray, np.ndarray]:
        """Centre (x, y) and size (w, h) in continuous image coordinates regressed at ``loc`` (float32)."""
        x1, y1, x2, y2 = _sample(frame.corners, loc)
        zoom = _F32(frame.zoom)
        half = _F32(frame.instance_size // 2)
        centre = np.array([(x1 + x2) / _F32(2), (y1 + y2) / _F32(2)], dtype=_F32)
        anchor = np.array([frame.crop_centre[1] + 0.5, frame.crop_centre[0] + 0.5], dtype=_F32)
        size = np.array([(x2 - x1) / zoom, (y2 - y1) / zoom], dtype=_F32)
        return anchor + (centre - half) / zoom, size

    def box_at(self, loc: Loc, frame: NanoFrame) -> np.ndarray:
        """The box [x, y, w, h] (1-based, float) the regression gives at cell ``loc``, undamped, unclipped."""
        (cx, cy), (w, h) = self._regressed(loc, frame)
        return np.array([cx - w / 2 + 1.0, cy - h / 2 + 1.0, w, h], dtype=np.float64)

    def apply(self, loc: Loc, frame: NanoFrame) -> np.ndarray:
        """Move to the box regressed at cell ``loc`` and update the size as NanoTrack does; returns the box.

        The centre jumps to the regressed centre; the size moves towards the regressed size with rate
        ``lr * penalty * score`` at the cell; then, as OpenCV clips, the centre is limited to
        [0, width] x [0, height] and each side to at most the image side and at least ``min_size``.
        Fractional cells take bilinear values of the maps.
        """
        p = self.params
        centre, size = self._regressed(loc, frame)
        rate = _sample(frame.penalty, loc) * _sample(frame.score, loc) * _F32(p.lr)
        zoom = _F32(frame.zoom)
        previous = np.array([frame.target_size[1], frame.target_size[0]], dtype=_F32) * zoom / zoom
        new_size = size * rate + (_F32(1) - rate) * previous
        height, width = frame.image_size
        limits = np.array([width, height], dtype=_F32)
        self._pos = np.maximum(_F32(0), np.minimum(limits, centre)).astype(_F32)
        self._size = np.maximum(_F32(p.min_size), np.minimum(limits, new_size)).astype(_F32)
        if not (np.isfinite(self._pos).all() and np.isfinite(self._size).all()):
            raise FloatingPointError("NanoTrack state became non-finite")
        return self.box


class NanoTrackTracker(Tracker):
    """NanoTrack alone: each frame moves to the decision map's argmax (``cv2.TrackerNano``'s behaviour)."""

    name = "nanotrack"

    def __init__(
        self,
        network: NanoTrackNetwork | None = None,
        params: NanoTrackParams | None = None,
        engine: str = "opencv",
        threads: int | None = 1,
    ) -> None:
        self.branch = NanoTrackBranch(network or load_network(engine, threads=threads), params)
        self.last_frame: NanoFrame | None = None
        self.tracking_score = float("nan")
        self.clock = NO_CLOCK

    def attach_clock(self, clock: StageClock) -> None:
        """Time this tracker's stages (crops, network, maps, move) on ``clock`` from now on."""
        self.clock = clock
        self.branch.clock = clock

    def init(self, image: np.ndarray, box: np.ndarray) -> None:
        self.branch.init(image, box)

    def update(self, image: np.ndarray) -> np.ndarray:
        frame = self.branch.respond(image)
        loc = frame.best_cell()
        self.last_frame = frame
        self.tracking_score = float(frame.decision[loc])
        with self.clock("move"):
            return self.branch.apply(loc, frame)
