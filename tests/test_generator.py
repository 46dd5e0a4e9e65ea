"""The synthetic benchmark generator: determinism, exact ground truth, attributes, layout and loading."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from htnn.datasets.base import read_frame
from htnn.datasets.generator import (
    ATTRIBUTES,
    DEMO_SCHEDULE,
    LICENSES,
    SPLIT_IMAGES,
    GeneratorConfig,
    SequencePlan,
    SequenceSpec,
    generate_benchmark,
    generate_sequence,
    plan_sequences,
    preset,
    read_attributes,
    render_sequence,
    with_overrides,
)
from htnn.datasets.generator_sources import SPLIT_MASKS, split_of_image
from htnn.datasets.registry import load_dataset

MAGENTA = np.zeros((4, 4, 3), np.uint8)
MAGENTA[..., 0] = 255
MAGENTA[..., 2] = 255


def _spec(attributes: tuple[str, ...] = (), fps: int = 30, n: int = 16, seed: int = 5, **kw) -> SequenceSpec:
    base = dict(name="Probe", split="test", seed=seed, n_frames=n, fps=fps, attributes=attributes,
                background="camera", object_source="coffee", mask="ellipse", speed=120.0)  # fmt: skip
    base.update(kw)
    return SequenceSpec(**base)


def _magenta_mask(frame: np.ndarray) -> np.ndarray:
    f = frame.astype(np.int32)
    return (f[..., 0] - f[..., 1] > 60) & (f[..., 2] - f[..., 1] > 60)


def _files(folder) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir())}


def test_same_seed_same_bytes_different_seed_different(tmp_path):
    attrs = ("occlusion", "distractors", "motion_blur", "deformation", "camera_motion", "illumination")
    spec = _spec(attrs, fps=10, n=8, background="texture:noise")
    a = _files(generate_sequence(spec, tmp_path / "a"))
    b = _files(generate_sequence(spec, tmp_path / "b"))
    assert a == b and len([n for n in a if n.endswith(".jpg")]) == 8
    c = _files(generate_sequence(dataclasses.replace(spec, seed=6), tmp_path / "c"))
    assert all(a[f"{k:08d}.jpg"] != c[f"{k:08d}.jpg"] for k in range(1, 9))


@pytest.mark.parametrize(
    "attributes, mask, tol",
    [((), "ellipse", 1.0), ((), "roundrect", 1.0), (("deformation", "scale_variation"), "ellipse", 1.5)],
)
def test_box_encloses_uniquely_coloured_target(tmp_path, attributes, mask, tol):
    spec = _spec(attributes, mask=mask, n=12)
    seq_dir = generate_sequence(spec, tmp_path, target_rgb=MAGENTA)
    gt = np.loadtxt(seq_dir / "groundtruth.txt", delimiter=",")
    assert gt.shape == (12, 4)
    for k in range(12):
        ys, xs = np.nonzero(_magenta_mask(read_frame(seq_dir / f"{k + 1:08d}.jpg")))
        x, y, w, h = gt[k]
        found = np.array([xs.min(), ys.min(), xs.max() + 1, ys.max() + 1], float)
        assert np.abs(found - [x, y, x + w, y + h]).max() <= tol, (k, found, gt[k])


def test_rendered_box_is_subpixel_accurate():
    r = render_sequence(_spec(n=6), target_rgb=MAGENTA)
    for k, frame in enumerate(r.frames):
        a = (frame[..., 0].astype(float) - frame[..., 1]) / 255.0  # the target's alpha over a grey image

        def edges(p: np.ndarray) -> tuple[float, float]:
            i0, i1 = np.flatnonzero(p >= 0.5)[[0, -1]]
            lo = i0 - 1 + (0.5 - p[i0 - 1]) / (p[i0] - p[i0 - 1])
            hi = i1 + (p[i1] - 0.5) / (p[i1] - p[i1 + 1])
            return lo + 0.5, hi + 0.5

        x0, x1 = edges(a.max(axis=0))
        y0, y1 = edges(a.max(axis=1))
        x, y, w, h = r.boxes[k]
        assert np.abs(np.array([x0, y0, x1, y1]) - [x, y, x + w, y + h]).max() < 0.3


def test_camera_motion_moves_background_and_box_follows_object():
    import cv2

    plain = render_sequence(_spec(n=12, seed=11), target_rgb=MAGENTA)
    cam = render_sequence(_spec(("camera_motion",), n=12, seed=11), target_rgb=MAGENTA)
    assert np.array_equal(plain.frames[0], cam.frames[0])  # a camera on/off pair shares the scene
    H, W = plain.frames[0].shape[:2]

    def background_change(r) -> float:
        keep = np.ones((H, W), bool)
        for j in (0, len(r.frames) - 1):
            x, y, w, h = r.boxes[j].astype(int)
            keep[max(0, y - 3) : y + h + 4, max(0, x - 3) : x + w + 4] = False
        return float(np.abs(r.frames[-1].astype(int) - r.frames[0].astype(int))[keep].mean())

    assert background_change(plain) < 0.5
    assert background_change(cam) > 5.0
    for k in range(1, 12):
        shift, _ = cv2.phaseCorrelate(cam.frames[k - 1].mean(2), cam.frames[k].mean(2))
        expected = -cam.camera[k, 2] * (cam.camera[k, :2] - cam.camera[k - 1, :2])
        assert np.abs(np.array(shift) - expected).max() < 0.75
        ys, xs = np.nonzero(_magenta_mask(cam.frames[k]))
        x, y, w, h = cam.boxes[k]
        found = np.array([xs.min(), ys.min(), xs.max() + 1, ys.max() + 1], float)
        assert np.abs(found - [x, y, x + w, y + h]).max() <= 1.0


@pytest.mark.parametrize("attributes", [("out_of_view",), ("motion_blur", "out_of_view")])
def test_out_of_view_frames_have_the_target_outside(tmp_path, attributes):
    spec = _spec(attributes, fps=10, n=30, seed=3)
    seq_dir = generate_sequence(spec, tmp_path, target_rgb=MAGENTA)
    absence = np.loadtxt(seq_dir / "absence.label").astype(int)
    cover = np.loadtxt(seq_dir / "cover.label").astype(int)
    gt = np.loadtxt(seq_dir / "groundtruth.txt", delimiter=",")
    assert absence.sum() >= 3 and absence[0] == 0
    r = render_sequence(spec, target_rgb=MAGENTA)
    for k in range(30):
        n_target = int(_magenta_mask(read_frame(seq_dir / f"{k + 1:08d}.jpg")).sum())
        if absence[k]:
            assert n_target == 0 and cover[k] == 0 and np.all(gt[k] == 0)
            x, y, w, h = r.amodal_boxes[k]
            assert x + w <= 0.5 or y + h <= 0.5 or x >= 319.5 or y >= 239.5
        else:
            assert n_target > 0 and cover[k] >= 1 and gt[k, 2] > 0
    seq = load_dataset("got10k", tmp_path, subset="test")["Probe"]
    assert np.isnan(seq.boxes[absence == 1]).all() and np.isfinite(seq.boxes[absence == 0]).all()


def test_frame_rate_subsamples_one_trajectory():
    fast = render_sequence(_spec(fps=240, n=30, seed=2, background="texture:noise", speed=150.0))
    slow = render_sequence(_spec(fps=10, n=30, seed=2, background="texture:noise", speed=150.0))
    assert np.allclose(slow.centers[1], fast.centers[24])  # 10 fps frame 1 = 240 fps frame 24

    def motion(r) -> float:
        c = r.boxes[:, :2] + r.boxes[:, 2:] / 2
        return float(np.hypot(*np.diff(c, axis=0).T).mean())

    assert motion(fast) == pytest.approx(150.0 / 240, rel=0.05)
    assert 20.0 < motion(slow) / motion(fast) <= 24.5


def test_split_sources_are_disjoint():
    sets = {k: set(v) for k, v in SPLIT_IMAGES.items()}
    assert not (sets["train"] & sets["test"]) and not (sets["train"] & sets["val"])
    assert not (sets["val"] & sets["test"])
    assert all(name in LICENSES for names in SPLIT_IMAGES.values() for name in names)
    assert "cat" not in LICENSES  # the same photograph as chelsea
    assert "horse" in SPLIT_MASKS["test"] and all("horse" not in SPLIT_MASKS[s] for s in ("train", "val"))
    seeds = {}
    for split in ("train", "val", "test"):
        specs = plan_sequences(GeneratorConfig(seed=0, split=split, n_sequences=30, n_frames=10))
        for s in specs:
            assert split_of_image(s.object_source) == split
            if not s.background.startswith("texture:"):
                assert split_of_image(s.background) == split
            assert s.mask in SPLIT_MASKS[split]
        seeds[split] = {s.seed for s in specs}
    assert not (seeds["train"] & seeds["test"]) and not (seeds["train"] & seeds["val"])


def test_demo_preset_covers_every_attribute_and_frame_rate():
    specs = plan_sequences(preset("test"))
    assert len(specs) == 12 and all(60 <= s.n_frames <= 120 and s.split == "test" for s in specs)
    demo = plan_sequences(preset("demo"))
    assert [s.attributes for s in demo] == [s.attributes for s in specs]
    assert sum(s.n_frames for s in demo) == 210 and sum(s.n_frames for s in specs) == 1050
    assert set(ATTRIBUTES) <= {a for s in specs for a in s.attributes}
    assert {240, 60, 30, 10} <= {s.fps for s in specs}
    pairs = [p.scene for p in DEMO_SCHEDULE if "camera_motion" in p.attributes]
    plain = {p.scene for p in DEMO_SCHEDULE if "camera_motion" not in p.attributes}
    assert len(set(pairs) & plain) >= 3
    train = plan_sequences(preset("train"))
    assert len(train) == 200 and all(s.n_frames == 50 for s in train)
    assert not ({s.object_source for s in train} & {s.object_source for s in specs})


def test_attributes_are_realised():
    specs = {s.attributes: s for s in plan_sequences(with_overrides(preset("demo"), n_frames=40))}
    r = {k: render_sequence(s) for k, s in specs.items() if set(k) & {"occlusion", "scale_variation",
         "fast_motion", "low_resolution"} and "camera_motion" not in k}  # fmt: skip
    occ = r[("occlusion", "distractors")]
    assert occ.cover.min() < 7 and occ.absence.sum() == 0
    assert r[("scale_variation", "deformation")].stats["scale_ratio"] > 1.6
    assert r[("fast_motion", "motion_blur")].stats["mean_motion_px"] > 12
    assert r[("distractors", "low_resolution")].stats["mean_size_px"] < 25


def test_benchmark_layout_loader_and_cache(tmp_path):
    schedule = (
        SequencePlan(("out_of_view",), 10),
        SequencePlan((), 240),
        SequencePlan(("camera_motion",), 30),
    )
    config = GeneratorConfig(seed=4, split="test", n_sequences=3, n_frames=12, schedule=schedule)
    names = generate_benchmark(tmp_path, config, progress=False)
    assert (tmp_path / "test" / "list.txt").read_text().split() == names
    ds = load_dataset("got10k", tmp_path, subset="test")
    assert list(ds.names) == names
    for name in names:
        seq = ds[name]
        gt = np.loadtxt(tmp_path / "test" / name / "groundtruth.txt", delimiter=",")
        absent = seq.extra["absence"] == 1
        assert len(seq) == 12 and seq.frame(0).shape == (240, 320, 3)
        assert np.allclose(seq.boxes[~absent], gt[~absent]) and np.isnan(seq.boxes[absent]).all()
        assert ds.meta(name)["fps"] == str(config.schedule[names.index(name)].fps)
    assert ds[names[0]].extra["absence"].sum() > 0
    attrs = read_attributes(tmp_path, "test")
    assert attrs[names[0]]["out_of_view"] == 1 and attrs[names[2]]["camera_motion"] == 1
    # tables name it as generated, not after the GOT-10k layout it is read with; its key stays got10k
    from htnn.datasets.generator import GENERATED_BENCHMARK_LABEL
    from htnn.evaluation.specs import DatasetSpec

    spec = DatasetSpec("got10k", str(tmp_path), {"subset": "test"})
    assert spec.display_name == GENERATED_BENCHMARK_LABEL and spec.name == "got10k"
    assert DatasetSpec("got10k", str(tmp_path / "test")).display_name == "got10k"
    manifest = json.loads((tmp_path / "manifest.json").read_text())
    section = manifest["splits"]["test"]
    assert section["config"]["seed"] == 4 and set(section["sequences"]) == set(names)
    assert manifest["licenses"]["astronaut"].startswith("Public domain")

    # cache: a second call rewrites nothing; a changed config regenerates and drops stale sequences
    first = tmp_path / "test" / names[1] / "00000001.jpg"
    stamp = first.stat().st_mtime_ns
    assert generate_benchmark(tmp_path, config, progress=False) == names
    assert first.stat().st_mtime_ns == stamp
    again = json.loads((tmp_path / "manifest.json").read_text())["splits"]["test"]
    assert again["content_hash"] == section["content_hash"]
    smaller = dataclasses.replace(config, n_sequences=2, n_frames=8)
    names2 = generate_benchmark(tmp_path, smaller, progress=False)
    assert names2 == names[:2] and not (tmp_path / "test" / names[2]).exists()
    assert len(load_dataset("got10k", tmp_path, subset="test")[names[1]]) == 8

    # a training split beside it, in the same root
    train = generate_benchmark(
        tmp_path, GeneratorConfig(seed=1, split="train", n_sequences=1, n_frames=6), False
    )
    assert len(load_dataset("got10k", tmp_path, subset="train")[train[0]]) == 6
    assert set(json.loads((tmp_path / "manifest.json").read_text())["splits"]) == {"test", "train"}


def test_cli_generate(tmp_path, capsys):
    from htnn.cli import main

    out = tmp_path / "bench"
    argv = ["generate", "--out", str(out), "--sequences", "2", "--frames", "6", "--seed", "3"]
    assert main([*argv, "--no-progress"]) == 0
    assert main([*argv, "--quiet"]) == 0  # the same switch under its short name
    assert len((out / "test" / "list.txt").read_text().split()) == 2
    assert "2 test sequences" in capsys.readouterr().out
    assert main(["generate", "--out", str(out), "--frames", "1", "--quiet"]) == 2
