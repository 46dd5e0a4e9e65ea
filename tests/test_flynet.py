"""FlyNet (paper appendix, "FlyNet feature branch"): coding statistics, checkpoints, training, tracking."""

from __future__ import annotations

import argparse
import json
from collections.abc import Iterator
from pathlib import Path

import cv2
import numpy as np
import pytest
import torch

from htnn.datasets.base import Sequence
from htnn.siamfc.checkpoints import CheckpointError
from htnn.trackers.flynet import (
    FlyNet,
    FlyNetConfig,
    FlyNetTracker,
    flynet_sidecar_path,
    gray_patch,
    load_flynet,
    pair_vectors,
    patch_vector,
    save_flynet,
    winner_take_all,
)
from htnn.trackers.registry import build_tracker
from htnn.training.flynet import FlyNetPairTransform, FlyNetTrainConfig, train_flynet
from htnn.training.losses import logistic_labels
from htnn.training.scaffold import parameter_digest

from conftest import check_pinned_digest


def make_frames(n: int = 10, size: tuple[int, int] = (160, 200), seed: int = 0) -> tuple[list, np.ndarray]:
    """A textured 32 x 28 square moving over a smooth background; returns frames and 1-based boxes."""
    rng = np.random.default_rng(seed)
    h, w = size
    bg = cv2.GaussianBlur(rng.uniform(0, 255, (h, w, 3)).astype(np.float32), (0, 0), 6)
    bg = cv2.normalize(bg, None, 40, 160, cv2.NORM_MINMAX)
    ow, oh = 32, 28
    obj = cv2.resize(rng.uniform(0, 255, (oh // 4, ow // 4, 3)).astype(np.float32), (ow, oh),
                     interpolation=cv2.INTER_NEAREST)  # fmt: skip
    obj[:, :, 0] = 255
    frames, boxes = [], []
    for f in range(n):
        x0, y0 = int(60 + 3 * f), int(50 + 2 * f)
        img = bg.copy()
        img[y0 : y0 + oh, x0 : x0 + ow] = obj
        frames.append(img.astype(np.uint8))
        boxes.append([x0 + 1, y0 + 1, ow, oh])
    return frames, np.asarray(boxes, dtype=np.float64)


def write_sequences(root: Path, n_seq: int = 3, n_frames: int = 12) -> list[Sequence]:
    seqs = []
    for s in range(n_seq):
        frames, boxes = make_frames(n_frames, seed=s)
        d = root / f"seq{s}"
        d.mkdir(parents=True)
        paths = []
        for i, f in enumerate(frames):
            p = d / f"{i + 1:08d}.png"
            cv2.imwrite(str(p), cv2.cvtColor(f, cv2.COLOR_RGB2BGR))
            paths.append(p)
        seqs.append(Sequence(name=f"seq{s}", frame_paths=paths, boxes=boxes, dataset="synthetic"))
    return seqs


@pytest.fixture(autouse=True, scope="module")
def _one_thread() -> Iterator[None]:
    """One intra-op thread: these models are tiny, and on a shared CPU extra threads only spin."""
    n = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(n)


@pytest.fixture(scope="module")
def net() -> FlyNet:
    torch.manual_seed(0)
    return FlyNet(FlyNetConfig(seed=7))


# --- the coding stage -------------------------------------------------------------------------------


def test_dimensions_follow_the_appendix() -> None:
    c = FlyNetConfig()
    assert (c.cells, c.patch_dim, c.input_dim) == (63, 3969, 7938)
    assert c.samples_per_unit == round(0.1 * 7938) == 794
    assert (c.code_dim, c.winners, c.hidden, c.response_sz) == (512, 256, 1024, 17)


def test_projection_rows_have_exactly_ten_percent_ones(net: FlyNet) -> None:
    p = net.projection
    assert p.shape == (512, 7938) and p.dtype == torch.uint8
    assert set(torch.unique(p).tolist()) == {0, 1}
    assert (p.sum(dim=1) == round(0.1 * 7938)).all()
    # sampled independently per unit: every input feeds some unit (about 51 on average), rows differ
    assert (p.sum(dim=0) > 0).all()
    assert len({tuple(torch.nonzero(row).flatten().tolist()) for row in p}) == 512


def test_projection_is_seeded_and_saved(net: FlyNet, tmp_path: Path) -> None:
    assert torch.equal(FlyNet(FlyNetConfig(seed=7)).projection, net.projection)
    assert not torch.equal(FlyNet(FlyNetConfig(seed=8)).projection, net.projection)
    assert "projection" in net.state_dict()
    path = save_flynet(net, tmp_path / "f.pth")
    side = json.loads(flynet_sidecar_path(path).read_text())
    assert side["config"]["seed"] == 7 and side["config"]["code_dim"] == 512
    # the buffer is restored from the file, not regenerated: tamper with it and reload
    state = torch.load(path, weights_only=True)
    state["state_dict"]["projection"] = torch.flip(state["state_dict"]["projection"], dims=[1])
    torch.save(state, tmp_path / "g.pth")
    loaded = load_flynet(tmp_path / "g.pth")
    assert torch.equal(loaded.projection, torch.flip(net.projection, dims=[1]))
    back = load_flynet(path)
    x = torch.rand(3, 7938)
    torch.testing.assert_close(back(x), net(x))


def test_winner_take_all_keeps_exactly_half(net: FlyNet) -> None:
    x = torch.rand(16, 7938, generator=torch.Generator().manual_seed(1))
    code = net.encode(x)
    assert code.shape == (16, 512)
    assert set(torch.unique(code).tolist()) == {0.0, 1.0}
    assert (code.sum(dim=1) == 256).all()
    act = net.project(x)
    for a, c in zip(act, code, strict=True):
        assert a[c == 1].min() >= a[c == 0].max()
    # ties still give exactly k winners
    assert winner_take_all(torch.zeros(2, 512), 256).sum(dim=1).tolist() == [256.0, 256.0]


def test_preprocessing_gray_pad_and_area_downsample() -> None:
    c = FlyNetConfig()
    red = np.zeros((4, 4, 3), np.float32)
    red[..., 0] = 255
    np.testing.assert_allclose(gray_patch(red), 0.299, rtol=1e-6)
    rgb = np.random.default_rng(0).uniform(0, 255, (127, 127, 3)).astype(np.float32)
    g = (rgb @ np.array([0.299, 0.587, 0.114], np.float32)) / 255
    expected = cv2.resize(np.pad(g, 64), (63, 63), interpolation=cv2.INTER_AREA).reshape(-1)
    np.testing.assert_allclose(patch_vector(rgb, c), expected, rtol=1e-5, atol=1e-6)
    ex = patch_vector(np.full((127, 127, 3), 255, np.float32), c).reshape(63, 63)
    assert ex[31, 31] == pytest.approx(1.0) and ex[0, 0] == 0.0 and ex[62, 62] == 0.0
    assert patch_vector(np.zeros((255, 255, 3), np.float32), c).shape == (3969,)
    pv = pair_vectors(rgb, np.zeros((3, 255, 255, 3), np.float32), c)
    assert pv.shape == (3, 7938)
    np.testing.assert_allclose(pv[:, :3969], np.broadcast_to(expected, (3, 3969)), rtol=1e-5, atol=1e-6)


def test_response_map_shape(net: FlyNet) -> None:
    assert net(torch.rand(4, 7938)).shape == (4, 1, 17, 17)
    shapes = [tuple(m.weight.shape) for m in net.mlp if isinstance(m, torch.nn.Linear)]
    assert shapes == [(1024, 512), (1024, 1024), (289, 1024)]


def test_loading_names_bad_keys(net: FlyNet, tmp_path: Path) -> None:
    path = save_flynet(net, tmp_path / "f.pth")
    obj = torch.load(path, weights_only=True)
    obj["state_dict"]["mlp.0.weight"] = torch.zeros(3, 3)
    del obj["state_dict"]["mlp.4.bias"]
    torch.save(obj, tmp_path / "bad.pth")
    with pytest.raises(CheckpointError, match=r"mlp\.4\.bias") as err:
        load_flynet(tmp_path / "bad.pth")
    assert "mlp.0.weight" in str(err.value)
    with pytest.raises(CheckpointError, match="not found"):
        load_flynet(tmp_path / "missing.pth")
    assert build_tracker("flynet").name == "flynet"  # without weights: the bundled checkpoint


# --- training ---------------------------------------------------------------------------------------


def test_shifted_labels() -> None:
    lab = logistic_labels(17, center=(2.0, -3.0))
    assert lab.sum() == 13
    ys, xs = np.nonzero(lab.numpy())
    assert (ys.mean(), xs.mean()) == (10.0, 5.0)


def test_transform_labels_follow_the_displaced_target() -> None:
    img = np.zeros((300, 300, 3), np.uint8)
    img[140:160, 130:150] = 255  # 20 x 20 target
    box = np.array([131, 141, 20, 20], np.float64)
    tf = FlyNetPairTransform(FlyNetTrainConfig(max_translation=40.0, max_stretch=0.0))
    cells = FlyNetConfig().cells
    for seed in range(4):
        vec, lab = tf(np.random.default_rng(seed), img, img, box, box)
        assert vec.shape == (7938,) and lab.shape == (1, 17, 17)
        search = vec[3969:].numpy().reshape(cells, cells)
        ys, xs = np.nonzero(search > 0.5)
        # bright centroid in crop pixels relative to the crop centre, in response cells (8 px)
        scale = 255 / cells
        dy = ((ys.mean() + 0.5) * scale - 127.5) / 8
        dx = ((xs.mean() + 0.5) * scale - 127.5) / 8
        ly, lx = np.nonzero(lab[0].numpy() == 1)
        assert abs(ly.mean() - 8 - dy) < 0.6 and abs(lx.mean() - 8 - dx) < 0.6, (seed, dy, dx)


def test_training_lowers_the_loss_and_resumes(tmp_path: Path) -> None:
    seqs = write_sequences(tmp_path / "data")
    # small translations and a high lr so that 24 iterations make visible progress
    common = dict(batch_size=8, pairs_per_epoch=48, lr_start=0.1, lr_end=0.05, noise_filter=False,
                  max_translation=8.0, progress=False, device="cpu", seed=1)  # fmt: skip
    full = train_flynet(FlyNetTrainConfig(out=str(tmp_path / "full"), epochs=4, **common), seqs)
    losses = np.array(full.losses)
    assert len(losses) == 24 and full.epoch == 4 and np.isfinite(losses).all()
    assert losses[-6:].mean() < losses[:6].mean() - 0.02, losses.round(3)

    out = tmp_path / "full"
    for name in ("flynet_e1", "flynet_e4", "flynet_last"):
        assert (out / f"{name}.pth").is_file() and (out / f"{name}.json").is_file()
    assert FlyNetTrainConfig.from_json((out / "config.json").read_text()).epochs == 4
    assert len((out / "log.csv").read_text().splitlines()) == 25

    part = tmp_path / "part"
    r1 = train_flynet(FlyNetTrainConfig(out=str(part), epochs=4, max_iterations=9, **common), seqs)
    with pytest.raises(FileExistsError):
        train_flynet(FlyNetTrainConfig(out=str(part), epochs=4, **common), seqs)
    r2 = train_flynet(FlyNetTrainConfig(out=str(part), epochs=4, resume=True, **common), seqs)
    assert (r1.iteration, r2.start_iteration, r2.iteration) == (9, 9, 24)
    np.testing.assert_allclose(r1.losses + r2.losses, full.losses, rtol=1e-5)
    a, b = (
        load_flynet(out / "flynet_last.pth").state_dict(),
        load_flynet(part / "flynet_last.pth").state_dict(),
    )
    for k in a:
        torch.testing.assert_close(a[k], b[k], msg=k)
    # bit for bit, and as the code before training had its own package
    digest = parameter_digest(load_flynet(out / "flynet_last.pth"))
    assert parameter_digest(load_flynet(part / "flynet_last.pth")) == digest
    check_pinned_digest(digest, "5e73299a7415d0cbb355186f71ab860d52e1d60b9c0c866f723f6048c2c18d4f")


def test_cli_train_flynet(tmp_path: Path) -> None:
    from htnn.commands import train as cmd

    seqs = write_sequences(tmp_path / "train", n_seq=2, n_frames=6)
    (tmp_path / "train" / "list.txt").write_text("\n".join(s.name for s in seqs) + "\n")
    for s in seqs:  # GOT-10k layout: groundtruth.txt beside the frames
        lines = [",".join(f"{v:g}" for v in b) for b in s.boxes]
        (s.frame_paths[0].parent / "groundtruth.txt").write_text("\n".join(lines) + "\n")
    parser = argparse.ArgumentParser()
    cmd.register(parser.add_subparsers(dest="command"))
    out = tmp_path / "cli"
    args = parser.parse_args(
        f"train flynet --data {tmp_path} --out {out} --epochs 1 --batch-size 2 --pairs-per-epoch 4 "
        "--no-noise-filter --no-progress --device cpu".split()
    )
    assert args.func(args) == 0
    assert (out / "flynet_last.pth").is_file() and (out / "config.json").is_file()
    assert isinstance(load_flynet(out / "flynet_e1.pth"), FlyNet)


# --- tracking ---------------------------------------------------------------------------------------


def test_tracker_runs_end_to_end(net: FlyNet, tmp_path: Path) -> None:
    path = save_flynet(net, tmp_path / "f.pth")
    tracker = build_tracker("flynet", weights=path, scale_step=1.05)
    assert isinstance(tracker, FlyNetTracker)
    frames, boxes = make_frames(10)
    out, times = tracker.track(frames, boxes[0])
    assert out.shape == (10, 4) and np.isfinite(out).all() and len(times) == 10
    assert (out[:, 2:] > 0).all()
    np.testing.assert_array_equal(out[0], boxes[0])
    # the branch's response is FlyNet's (sigmoid), upsampled onto the 85-cell grid
    frame = tracker.branch.respond(frames[1])
    assert frame.R.shape == (85, 85) and 0 <= frame.R.min() and frame.R.max() <= 1
    with pytest.raises(KeyError, match="unknown flynet parameter"):
        build_tracker("flynet", weights=path, nonsense=1)
