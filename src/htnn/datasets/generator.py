"""A generator of annotated tracking sequences from real photographs, written in the GOT-10k layout.

Backgrounds and object cut-outs come from scikit-image's bundled photographs (``skimage.data``; no
download) and procedural textures; the train, val and test splits use disjoint photographs
(:data:`SPLIT_IMAGES`) and disjoint seeds. Each sequence carries known attributes (:data:`ATTRIBUTES`:
fast motion, scale variation, occlusion, look-alike distractors, motion blur, illumination change, low
resolution, deformation, camera motion, out-of-view) and a frame rate (240 down to 10 fps: one continuous
trajectory simulated at 240 Hz and subsampled). Frames are a pure function of the seed: same config ->
byte-identical files.

Layout (``<root>/<split>/...``, read by ``load_dataset("got10k", root, subset=split)``)::

    manifest.json                       config, seeds, sources, licences, per-sequence and split hashes
    <split>/list.txt                    sequence names
    <split>/attributes.csv              name, fps, frames, one 0/1 column per attribute
    <split>/<seq>/00000001.jpg ...      RGB frames (JPEG, fixed quality, 4:4:4)
    <split>/<seq>/groundtruth.txt       x,y,w,h per frame (4 decimals), every frame, also for ``test``
    <split>/<seq>/absence.label         1 where no target pixel is visible (out of view)
    <split>/<seq>/cover.label           0-8: round(8 x visible fraction), >= 1 when present, 0 when absent
    <split>/<seq>/cut_by_image.label    1 where the object extends beyond the image
    <split>/<seq>/meta_info.ini         GOT-10k keys + fps, attributes, one flag per attribute, seeds

Conventions: boxes are the full object extent clipped to the image, in pixel-edge coordinates (pixel j
spans [j, j+1)); occluders lower ``cover`` but do not shrink the box; motion blur does not grow it.
Absent frames keep a row ``0.0000,0.0000,0.0000,0.0000`` (NaN-free; real GOT-10k has both ``-1`` rows and
zero-size rows there, see got-10k/toolkit issue #10); the GOT-10k loader turns ``absence == 1`` into NaN.
The ``test`` split has full ground truth for every frame; the loader only NaN-pads a test file holding a
single row, so it reads ours as written.
"""

from __future__ import annotations

import csv
import dataclasses
import hashlib
import io
import json
import os
import shutil
import zlib
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field
from pathlib import Path

import cv2
import numpy as np

from htnn.datasets.generator_render import (
    ATTRIBUTES,
    BASE_FPS,
    FPS_CHOICES,
    RenderedSequence,
    SequenceSpec,
    render_sequence,
    stream,
)
from htnn.datasets.generator_sources import (
    EXCLUDED_IMAGES,
    LICENSES,
    SPLIT_IMAGES,
    SPLIT_MASKS,
    TEXTURES,
    split_of_image,
)

__all__ = [
    "ATTRIBUTES",
    "BASE_FPS",
    "FPS_CHOICES",
    "LICENSES",
    "SPLIT_IMAGES",
    "GENERATOR_VERSION",
    "DEFAULT_ATTRIBUTE_PROBS",
    "DEMO_SCHEDULE",
    "TEST_SCHEDULE",
    "PRESETS",
    "SequencePlan",
    "SequenceSpec",
    "RenderedSequence",
    "GeneratorConfig",
    "preset",
    "with_overrides",
    "plan_sequences",
    "render_sequence",
    "generate_sequence",
    "generate_benchmark",
    "read_attributes",
    "sequence_digest",
    "GENERATED_BENCHMARK_LABEL",
    "is_generated_benchmark",
]

GENERATOR_VERSION = "1"
_MARKER = "htnn.datasets.generator"
#: How tables, plot titles and notes name a benchmark written by this generator: it uses the GOT-10k
#: layout (and loader), but it is not GOT-10k, so it is never shown under that name.
GENERATED_BENCHMARK_LABEL = "generated (GOT-10k layout)"
_SPLIT_CODES = {"train": 1, "val": 2, "test": 3}
_SPARSE_ONLY = ("fast_motion", "motion_blur", "out_of_view")  # drawn only with fps <= 30

DEFAULT_ATTRIBUTE_PROBS: dict[str, float] = {
    "fast_motion": 0.25,
    "scale_variation": 0.3,
    "occlusion": 0.3,
    "distractors": 0.3,
    "motion_blur": 0.25,
    "illumination": 0.3,
    "low_resolution": 0.15,
    "deformation": 0.3,
    "camera_motion": 0.4,
    "out_of_view": 0.2,
}


@dataclass(frozen=True)
class SequencePlan:
    """One entry of an explicit schedule: attributes, frame rate, optional frame count and scene.

    Entries with the same ``scene`` share the scene seed, hence background, target, trajectory and
    events: e.g. the same plan with and without ``camera_motion`` is a camera on/off pair.
    """

    attributes: tuple[str, ...] = ()
    fps: int = 30
    n_frames: int | None = None
    scene: int | None = None


@dataclass(frozen=True)
class GeneratorConfig:
    """What to generate.

    Args:
        seed: base seed (sequence seeds derive from it, the split and the scene index).
        split: ``"train"``, ``"val"`` or ``"test"`` (selects the source images and the folder).
        n_sequences: number of sequences; the first ones follow ``schedule``, the rest are drawn.
        n_frames: frames per sequence, or an inclusive (min, max) range drawn per sequence.
        image_size: (width, height) of the frames.
        attribute_probs: per-attribute probability for drawn sequences (missing = 0).
        schedule: explicit per-sequence plans (:class:`SequencePlan`) used before drawing.
        fps_choices: frame rates drawn sequences choose from (each must divide 240).
        jpeg_quality: JPEG quality of the frames.
        name_prefix: sequences are named ``<prefix>_<Split>_<index:06d>``.
        texture_background_prob: chance a drawn scene has a procedural texture as background.
    """

    seed: int = 0
    split: str = "test"
    n_sequences: int = 12
    n_frames: int | tuple[int, int] = (60, 120)
    image_size: tuple[int, int] = (320, 240)
    attribute_probs: Mapping[str, float] = field(default_factory=lambda: dict(DEFAULT_ATTRIBUTE_PROBS))
    schedule: tuple[SequencePlan, ...] = ()
    fps_choices: tuple[int, ...] = FPS_CHOICES
    jpeg_quality: int = 90
    name_prefix: str = "Synth"
    texture_background_prob: float = 0.3

    def to_dict(self) -> dict:
        """A JSON-ready dict of the config."""
        d = asdict(self)
        d["attribute_probs"] = dict(sorted(dict(self.attribute_probs).items()))
        return d


def _p(attrs: str, fps: int, frames: int, scene: int) -> SequencePlan:
    return SequencePlan(tuple(a for a in attrs.split() if a), fps, frames, scene)


def _camera_pair(attrs: str, fps: int, frames: int, scene: int) -> tuple[SequencePlan, SequencePlan]:
    """A plan and the same plan with ``camera_motion`` added: one scene, so the pair isolates the camera."""
    return _p(attrs, fps, frames, scene), _p(f"{attrs} camera_motion", fps, frames, scene)


# 12 test sequences: every attribute at least once, 240/60/30/10 fps, four camera on/off pairs.
TEST_SCHEDULE: tuple[SequencePlan, ...] = (
    *_camera_pair("", 240, 120, 0),
    *_camera_pair("scale_variation deformation", 60, 100, 1),
    *_camera_pair("occlusion distractors", 30, 90, 2),
    *_camera_pair("fast_motion motion_blur", 10, 60, 3),
    _p("out_of_view illumination", 30, 90, 4),
    _p("low_resolution distractors", 10, 60, 5),
    _p("illumination occlusion low_resolution", 60, 100, 6),
    _p("out_of_view scale_variation camera_motion", 10, 60, 7),
)

# The same 12 plans with a fifth of the frames (210 in all instead of 1,050): `htnn demo` tracks them with
# 14 trackers (7 on the SiamFC weights), within 3 minutes on 2 cores of an AVX2-only CPU.
DEMO_SCHEDULE: tuple[SequencePlan, ...] = tuple(
    dataclasses.replace(p, n_frames=int(round(0.2 * p.n_frames))) for p in TEST_SCHEDULE
)

PRESETS: dict[str, GeneratorConfig] = {
    "demo": GeneratorConfig(seed=0, split="test", n_sequences=len(DEMO_SCHEDULE), schedule=DEMO_SCHEDULE),
    "test": GeneratorConfig(seed=0, split="test", n_sequences=len(TEST_SCHEDULE), schedule=TEST_SCHEDULE),
    "train": GeneratorConfig(seed=1, split="train", n_sequences=200, n_frames=50),
}


def preset(name: str) -> GeneratorConfig:
    """The named preset config (``test``: 12 test sequences, 1,050 frames; ``demo``: the same plans with 20 %
    of the frames; ``train``: 200 x 50-frame training sequences)."""
    if name not in PRESETS:
        raise ValueError(f"unknown generator preset {name!r}; use one of {sorted(PRESETS)}")
    return PRESETS[name]


def with_overrides(
    config: GeneratorConfig,
    seed: int | None = None,
    n_sequences: int | None = None,
    n_frames: int | None = None,
    split: str | None = None,
) -> GeneratorConfig:
    """``config`` with the given fields replaced (``n_frames`` also overrides the schedule's counts)."""
    changes: dict = {}
    if seed is not None:
        changes["seed"] = int(seed)
    if n_sequences is not None:
        changes["n_sequences"] = int(n_sequences)
    if split is not None:
        changes["split"] = split
    if n_frames is not None:
        changes["n_frames"] = int(n_frames)
        changes["schedule"] = tuple(dataclasses.replace(p, n_frames=None) for p in config.schedule)
    return dataclasses.replace(config, **changes)


# ------------------------------------------------------------------------------------------ planning


def _scene_seed(config: GeneratorConfig, scene: int) -> int:
    code = _SPLIT_CODES.get(config.split, zlib.crc32(config.split.encode()))
    state = np.random.SeedSequence([int(config.seed), code, int(scene)]).generate_state(2, np.uint32)
    return int(state[0]) | (int(state[1]) << 32)


def _validate(config: GeneratorConfig) -> None:
    if config.n_sequences < 0:
        raise ValueError("n_sequences must be >= 0")
    frames = config.n_frames if isinstance(config.n_frames, int) else tuple(config.n_frames)
    if (isinstance(frames, int) and frames < 2) or (not isinstance(frames, int) and min(frames) < 2):
        raise ValueError("sequences need at least 2 frames")
    w, h = config.image_size
    if w < 64 or h < 64:
        raise ValueError("image_size must be at least 64 x 64")
    bad = [f for f in config.fps_choices if f not in FPS_CHOICES]
    if bad or not config.fps_choices:
        raise ValueError(f"fps_choices must be taken from {FPS_CHOICES}, got {config.fps_choices}")
    unknown = set(config.attribute_probs) - set(ATTRIBUTES)
    if unknown:
        raise ValueError(f"unknown attributes {sorted(unknown)}; known: {ATTRIBUTES}")
    for plan in config.schedule:
        if set(plan.attributes) - set(ATTRIBUTES):
            raise ValueError(f"unknown attributes in schedule entry {plan}")
        if plan.fps not in FPS_CHOICES:
            raise ValueError(f"schedule fps must be one of {FPS_CHOICES}, got {plan.fps}")
    if not (1 <= config.jpeg_quality <= 100):
        raise ValueError("jpeg_quality must be in 1..100")


def _draw_plan(config: GeneratorConfig, rng: np.random.Generator) -> SequencePlan:
    fps = int(rng.choice(config.fps_choices))
    attrs = [a for a in ATTRIBUTES if rng.random() < float(config.attribute_probs.get(a, 0.0))]
    if fps > 30 and any(a in _SPARSE_ONLY for a in attrs):
        sparse = [f for f in config.fps_choices if f <= 30]
        if sparse:
            fps = int(rng.choice(sparse))
        else:
            attrs = [a for a in attrs if a not in _SPARSE_ONLY]
    return SequencePlan(tuple(attrs), fps)


def plan_sequences(config: GeneratorConfig) -> list[SequenceSpec]:
    """The :class:`SequenceSpec` of every sequence ``config`` generates (no rendering)."""
    _validate(config)
    if config.split not in SPLIT_IMAGES:
        raise ValueError(f"split must be one of {sorted(SPLIT_IMAGES)}, got {config.split!r}")
    images = SPLIT_IMAGES[config.split]
    masks = SPLIT_MASKS[config.split]
    w, h = config.image_size
    k = min(w, h) / 240
    specs: list[SequenceSpec] = []
    for i in range(config.n_sequences):
        if i < len(config.schedule):
            plan = config.schedule[i]
            scene = plan.scene if plan.scene is not None else i
        else:
            scene = 10_000 + i
            plan = _draw_plan(config, stream(_scene_seed(config, scene), "attributes"))
        seed = _scene_seed(config, scene)
        rng = stream(seed, "plan")
        if plan.n_frames is not None:
            n_frames = int(plan.n_frames)
        elif isinstance(config.n_frames, int):
            n_frames = int(config.n_frames)
        else:
            lo, hi = config.n_frames
            n_frames = int(rng.integers(lo, hi + 1))
        obj = images[int(rng.integers(len(images)))]
        others = [im for im in images if im != obj] or list(images)
        use_texture = rng.random() < config.texture_background_prob
        texture = TEXTURES[int(rng.integers(len(TEXTURES)))]
        photo = others[int(rng.integers(len(others)))]
        background = f"texture:{texture}" if use_texture else photo
        mask = masks[int(rng.integers(len(masks)))]
        speed = float(rng.uniform(60, 200) * k)
        fast_disp = float(rng.uniform(16, 28) * k)
        if "fast_motion" in plan.attributes:
            speed = fast_disp * plan.fps
        specs.append(
            SequenceSpec(
                name=f"{config.name_prefix}_{config.split.capitalize()}_{i + 1:06d}",
                split=config.split,
                seed=seed,
                n_frames=n_frames,
                fps=int(plan.fps),
                attributes=tuple(a for a in ATTRIBUTES if a in plan.attributes),
                width=int(w),
                height=int(h),
                background=background,
                object_source=obj,
                mask=mask,
                speed=round(speed, 4),
            )
        )
    return specs


# ------------------------------------------------------------------------------------------- writing


def _versions() -> dict[str, str]:
    import skimage

    return {"generator": GENERATOR_VERSION, "scikit-image": skimage.__version__, "opencv": cv2.__version__}


def _hash(obj: object) -> str:
    return hashlib.sha256(json.dumps(obj, sort_keys=True, default=str).encode("utf-8")).hexdigest()


def _spec_hash(spec: SequenceSpec, jpeg_quality: int) -> str:
    return _hash({"spec": asdict(spec), "jpeg_quality": jpeg_quality, "versions": _versions()})


def _encode_jpeg(frame: np.ndarray, quality: int) -> bytes:
    params = [cv2.IMWRITE_JPEG_QUALITY, int(quality)]
    if hasattr(cv2, "IMWRITE_JPEG_SAMPLING_FACTOR"):
        params += [cv2.IMWRITE_JPEG_SAMPLING_FACTOR, cv2.IMWRITE_JPEG_SAMPLING_FACTOR_444]
    ok, buf = cv2.imencode(".jpg", cv2.cvtColor(frame, cv2.COLOR_RGB2BGR), params)
    if not ok:
        raise RuntimeError("JPEG encoding failed")
    return buf.tobytes()


def _meta_text(spec: SequenceSpec, rendered: RenderedSequence, spec_hash: str) -> str:
    stats = rendered.stats
    motion = stats["mean_motion_px"]
    adverb = "slowly" if motion < 2 else ("steadily" if motion < 10 else "quickly")
    lines = [
        "[METAINFO]",
        f"url: generated://htnn/{spec.split}/{spec.name}",
        "begin_time: 0",
        f"end_time: {int(round(1000 * (spec.n_frames - 1) / spec.fps))}",
        f"anno_fps: {spec.fps}Hz",
        f"object_class: skimage.{spec.object_source} cut-out",
        "motion_class: moving",
        "major_class: synthetic",
        "root_class: object",
        f"motion_adverb: {adverb}",
        f"resolution: ({spec.width}, {spec.height})",
        f"fps: {spec.fps}",
        f"attributes: {','.join(spec.attributes)}",
    ]
    lines += [f"{a}: {int(spec.has(a))}" for a in ATTRIBUTES]
    lines += [
        f"seed: {spec.seed}",
        f"background: {spec.background}",
        f"object_source: {spec.object_source}",
        f"mask: {spec.mask}",
        f"speed_px_per_s: {spec.speed:.4f}",
    ]
    lines += [f"{key}: {value:.4f}" for key, value in stats.items()]
    lines += [f"generator: {_MARKER}", f"generator_version: {GENERATOR_VERSION}", f"spec_hash: {spec_hash}"]
    return "\n".join(lines) + "\n"


def _read_meta(seq_dir: Path) -> dict[str, str]:
    path = seq_dir / "meta_info.ini"
    if not path.is_file():
        return {}
    out: dict[str, str] = {}
    for line in path.read_text(encoding="utf-8", errors="replace").splitlines():
        key, sep, value = line.partition(":")
        if sep and not line.startswith("["):
            out[key.strip()] = value.strip()
    return out


def _is_ours(seq_dir: Path) -> bool:
    return _read_meta(seq_dir).get("generator") == _MARKER


def _is_complete(seq_dir: Path, spec: SequenceSpec, spec_hash: str) -> bool:
    meta = _read_meta(seq_dir)
    if meta.get("spec_hash") != spec_hash:
        return False
    names = ["groundtruth.txt", "absence.label", "cover.label", "cut_by_image.label"]
    names += [f"{k:08d}.jpg" for k in range(1, spec.n_frames + 1)]
    return (
        all((seq_dir / n).is_file() for n in names)
        and not (seq_dir / f"{spec.n_frames + 1:08d}.jpg").exists()
    )


def sequence_digest(seq_dir: str | Path) -> str:
    """SHA-256 over the names and bytes of a sequence folder's files (sorted by name)."""
    h = hashlib.sha256()
    for path in sorted(p for p in Path(seq_dir).iterdir() if p.is_file()):
        h.update(path.name.encode("utf-8") + b"\0")
        h.update(path.read_bytes())
    return h.hexdigest()


def generate_sequence(
    spec: SequenceSpec,
    root: str | Path,
    jpeg_quality: int = 90,
    target_rgb: np.ndarray | None = None,
) -> Path:
    """Render ``spec`` and write it to ``<root>/<spec.split>/<spec.name>`` (atomically; replaces an
    earlier generated copy). Returns the sequence folder. ``target_rgb`` replaces the target's texture."""
    rendered = render_sequence(spec, target_rgb=target_rgb)
    split_dir = Path(root) / spec.split
    split_dir.mkdir(parents=True, exist_ok=True)
    final = split_dir / spec.name
    tmp = split_dir / f".{spec.name}.tmp-{os.getpid()}"
    if tmp.exists():
        shutil.rmtree(tmp)
    tmp.mkdir()
    try:
        for k, frame in enumerate(rendered.frames, start=1):
            (tmp / f"{k:08d}.jpg").write_bytes(_encode_jpeg(frame, jpeg_quality))
        gt = "".join(f"{x:.4f},{y:.4f},{w:.4f},{h:.4f}\n" for x, y, w, h in rendered.boxes)
        (tmp / "groundtruth.txt").write_text(gt)
        for key, values in (
            ("absence", rendered.absence),
            ("cover", rendered.cover),
            ("cut_by_image", rendered.cut_by_image),
        ):
            (tmp / f"{key}.label").write_text("".join(f"{int(v)}\n" for v in values))
        spec_hash = _spec_hash(spec, jpeg_quality) if target_rgb is None else "custom-target"
        (tmp / "meta_info.ini").write_text(_meta_text(spec, rendered, spec_hash))
        if final.exists():
            if not _is_ours(final):
                raise RuntimeError(f"{final} exists and was not written by the generator; not replacing it")
            shutil.rmtree(final)
        os.replace(tmp, final)
    finally:
        if tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)
    return final


def _load_manifest(root: Path) -> dict:
    path = root / "manifest.json"
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
        return data if isinstance(data, dict) else {}
    except (OSError, ValueError):
        return {}


def _sources() -> dict:
    images = {name: {"licence": lic, "split": split_of_image(name)} for name, lic in sorted(LICENSES.items())}
    return {
        "package": "scikit-image (skimage.data, bundled files only)",
        "images": images,
        "split_images": {k: list(v) for k, v in SPLIT_IMAGES.items()},
        "split_masks": {k: list(v) for k, v in SPLIT_MASKS.items()},
        "textures": list(TEXTURES),
        "excluded": EXCLUDED_IMAGES,
    }


def generate_benchmark(root: str | Path, config: GeneratorConfig, progress: bool = True) -> list[str]:
    """Generate (or reuse) every sequence of ``config`` under ``root``; returns the sequence names.

    Sequences already on disk with the same spec hash (config, generator, scikit-image and OpenCV
    versions) are kept, so a second call is a cache hit; changed ones are regenerated and sequences of
    an earlier config that are no longer planned are removed. Writes ``<split>/list.txt``,
    ``<split>/attributes.csv`` and ``manifest.json`` (one section per split).
    """
    from htnn.progress import progress_bar

    root = Path(root)
    specs = plan_sequences(config)
    split_dir = root / config.split
    split_dir.mkdir(parents=True, exist_ok=True)
    manifest = _load_manifest(root)
    old_split = manifest.get("splits", {}).get(config.split, {})
    old_seqs = old_split.get("sequences", {}) if isinstance(old_split, dict) else {}
    entries: dict[str, dict] = {}
    with progress_bar(len(specs), 0, f"generate {config.split}", progress) as bar:
        for spec in specs:
            spec_hash = _spec_hash(spec, config.jpeg_quality)
            seq_dir = split_dir / spec.name
            old = old_seqs.get(spec.name, {})
            if _is_complete(seq_dir, spec, spec_hash):
                digest = old.get("digest") if old.get("spec_hash") == spec_hash else None
                digest = digest or sequence_digest(seq_dir)
            else:
                seq_dir = generate_sequence(spec, root, jpeg_quality=config.jpeg_quality)
                digest = sequence_digest(seq_dir)
            entries[spec.name] = {
                "fps": spec.fps,
                "n_frames": spec.n_frames,
                "attributes": list(spec.attributes),
                "background": spec.background,
                "object_source": spec.object_source,
                "mask": spec.mask,
                "speed_px_per_s": spec.speed,
                "seed": spec.seed,
                "spec_hash": spec_hash,
                "digest": digest,
            }
            bar.update(1)
    for name in set(old_seqs) - set(entries):
        stale = split_dir / name
        if stale.is_dir() and _is_ours(stale):
            shutil.rmtree(stale)
    names = [s.name for s in specs]
    (split_dir / "list.txt").write_text("".join(f"{n}\n" for n in names))
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(["name", "fps", "n_frames", *ATTRIBUTES])
    for s in specs:
        writer.writerow([s.name, s.fps, s.n_frames, *(int(s.has(a)) for a in ATTRIBUTES)])
    (split_dir / "attributes.csv").write_text(buf.getvalue())
    content = hashlib.sha256("".join(f"{n}:{entries[n]['digest']}\n" for n in names).encode()).hexdigest()
    splits = manifest.get("splits") if isinstance(manifest.get("splits"), dict) else {}
    splits[config.split] = {
        "config": config.to_dict(),
        "config_hash": _hash({"config": config.to_dict(), "versions": _versions()}),
        "seed": config.seed,
        "images": list(SPLIT_IMAGES[config.split]),
        "sequences": entries,
        "content_hash": content,
    }
    manifest = {
        "generator": _MARKER,
        "versions": _versions(),
        "layout": "GOT-10k",
        "conventions": {
            "boxes": "x,y,w,h, pixel-edge coordinates, full object extent clipped to the image",
            "absent": "absence.label 1, cover 0, groundtruth row 0,0,0,0 (the GOT-10k loader reads NaN)",
            "cover": "round(8 x visible fraction of the target's alpha), at least 1 when present",
            "cut_by_image": "1 where the object extends beyond the image",
            "fps": f"trajectories simulated at {BASE_FPS} Hz and subsampled; fps in meta_info.ini",
        },
        "sources": _sources(),
        "licenses": dict(LICENSES),
        "splits": dict(sorted(splits.items())),
    }
    (root / "manifest.json").write_text(json.dumps(manifest, indent=2, sort_keys=False) + "\n")
    return names


def is_generated_benchmark(root: str | Path) -> bool:
    """Whether ``root`` holds this generator's ``manifest.json``: how a display name tells the generated
    benchmark from real GOT-10k data in the same layout (both load with the ``got10k`` loader)."""
    return _load_manifest(Path(root).expanduser()).get("generator") == _MARKER


def read_attributes(root: str | Path, split: str) -> dict[str, dict[str, int]]:
    """``attributes.csv`` of a generated split: name -> {fps, n_frames, <attribute>: 0/1, ...}."""
    path = Path(root) / split / "attributes.csv"
    with open(path, encoding="utf-8", newline="") as fh:
        return {row["name"]: {k: int(v) for k, v in row.items() if k != "name"} for row in csv.DictReader(fh)}
