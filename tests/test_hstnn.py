"""HSTNN (paper appendix, "HSTNN temporal branch"): the LIF unit by hand, the head, checkpoints, training,
tracking."""

from __future__ import annotations

import argparse
from collections.abc import Iterator
from pathlib import Path

import cv2
import numpy as np
import pytest
import torch

from htnn.datasets.base import Sequence
from htnn.files import sha256_file
from htnn.siamfc.checkpoints import CheckpointError
from htnn.siamfc.network import SiamNet
from htnn.trackers.hstnn import (
    ConvLIFCell,
    HSTNNConfig,
    HSTNNHead,
    HSTNNTracker,
    load_hstnn_head,
    minmax_normalise,
    save_hstnn_head,
    spike_fn,
)
from htnn.trackers.registry import build_tracker
from htnn.training.hstnn import HSTNNTrainConfig, gaussian_target, train_hstnn
from htnn.training.scaffold import parameter_digest

from conftest import check_pinned_digest

# Small crops keep training cheap: 87 / 119 crops give 1 x 1 exemplar features, 5 x 5 responses, a
# 25-cell grid; one scale (the CLI test runs the default 127 / 255 crops and three scales).
TINY = dict(exemplar_sz=87, instance_sz=119, scale_num=1, progress=False, device="cpu", num_workers=0)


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
    vx, vy = rng.uniform(-4, 4, 2)
    frames, boxes = [], []
    for f in range(n):
        x0, y0 = int(round(80 + vx * f)), int(round(60 + vy * f))
        img = bg.copy()
        img[y0 : y0 + oh, x0 : x0 + ow] = obj
        frames.append(img.astype(np.uint8))
        boxes.append([x0 + 1, y0 + 1, ow, oh])
    return frames, np.asarray(boxes, dtype=np.float64)


def write_sequences(root: Path, n_seq: int = 3, n_frames: int = 10) -> list[Sequence]:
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
        (d / "groundtruth.txt").write_text("\n".join(",".join(f"{v:g}" for v in b) for b in boxes) + "\n")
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
def siamfc_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    torch.manual_seed(0)
    path = tmp_path_factory.mktemp("siamfc") / "random_siamfc.pth"
    torch.save(SiamNet().state_dict(), path)
    return path


@pytest.fixture(scope="module")
def sequences(tmp_path_factory: pytest.TempPathFactory) -> list[Sequence]:
    return write_sequences(tmp_path_factory.mktemp("data"))


# --- the LIF unit by hand ---------------------------------------------------------------------------


def _identity_lif(ws: float) -> ConvLIFCell:
    """LIF with W_x = identity-like (3 x 3 centre 1, no bias) and W_s = ws * identity-like."""
    cell = ConvLIFCell(1, 2, 3, decay=0.85, threshold=1.0)
    with torch.no_grad():
        cell.w_x.weight.zero_()
        cell.w_x.weight[:, 0, 1, 1] = 1.0
        cell.w_x.bias.zero_()
        cell.w_s.weight.zero_()
        for c in range(2):
            cell.w_s.weight[c, c, 1, 1] = ws
    return cell


@torch.no_grad()
def _run(cell: ConvLIFCell, steps: int, value: float = 0.4) -> tuple[list[float], list[float], list[float]]:
    x = torch.full((1, 1, 4, 4), value)
    u = torch.zeros(1, 2, 4, 4)
    s = torch.zeros(1, 2, 4, 4)
    pots, spikes, mems = [], [], []
    for _ in range(steps):
        pots.append(float(cell.potential(x, u, s)[0, 0, 2, 2]))
        s, u = cell(x, u, s)
        spikes.append(float(s[0, 0, 2, 2]))
        mems.append(float(u[0, 0, 2, 2]))
        assert torch.equal(s, s[0, 0, 2, 2] * torch.ones_like(s))  # same everywhere
    return pots, spikes, mems


def test_lif_integrates_spikes_and_resets() -> None:
    pots, spikes, mems = _run(_identity_lif(0.0), 6)
    # u1 = 0.4; u2 = 0.85 * 0.4 + 0.4 = 0.74; u3 = 0.85 * 0.74 + 0.4 = 1.029 >= 1 -> spike, reset to 0
    np.testing.assert_allclose(pots, [0.4, 0.74, 1.029, 0.4, 0.74, 1.029], rtol=1e-6)
    assert spikes == [0.0, 0.0, 1.0, 0.0, 0.0, 1.0]
    np.testing.assert_allclose(mems, [0.4, 0.74, 0.0, 0.4, 0.74, 0.0], rtol=1e-6, atol=1e-7)


def test_lif_recurrent_spike_term() -> None:
    pots, spikes, mems = _run(_identity_lif(0.5), 5)
    # after the spike at step 3: u4 = 0.85 * 0 + 0.4 + 0.5 * 1 = 0.9; u5 = 0.85 * 0.9 + 0.4 + 0 = 1.165
    np.testing.assert_allclose(pots, [0.4, 0.74, 1.029, 0.9, 1.165], rtol=1e-6)
    assert spikes == [0.0, 0.0, 1.0, 0.0, 1.0]
    np.testing.assert_allclose(mems, [0.4, 0.74, 0.0, 0.9, 0.0], rtol=1e-6, atol=1e-7)


def test_fast_sigmoid_surrogate_gradient() -> None:
    v = torch.tensor([-1.0, -0.1, 0.0, 0.2, 2.0], requires_grad=True)
    s = spike_fn(v, slope=10.0)
    assert s.tolist() == [0.0, 0.0, 1.0, 1.0, 1.0]
    s.sum().backward()
    torch.testing.assert_close(v.grad, 1.0 / (1.0 + 10.0 * v.detach().abs()) ** 2)


# --- the head ---------------------------------------------------------------------------------------


def test_head_architecture_and_shapes() -> None:
    head = HSTNNHead()
    c = head.config
    assert (c.hidden, c.kernel, c.decay, c.threshold) == (16, 3, 0.85, 1.0)
    assert head.gru.gates.weight.shape == (32, 17, 3, 3) and head.gru.candidate.weight.shape == (16, 17, 3, 3)
    assert head.lif.w_x.weight.shape == (16, 1, 3, 3) and head.lif.w_s.weight.shape == (16, 16, 3, 3)
    assert head.fuse[0].weight.shape == (16, 32, 1, 1) and head.fuse[2].weight.shape == (1, 16, 1, 1)
    assert isinstance(head.fuse[1], torch.nn.ReLU)
    r = torch.rand(2, 1, 85, 85)
    out, state = head(r)
    assert out.shape == (2, 1, 85, 85)
    assert all(t.shape == (2, 16, 85, 85) for t in state)
    out2, _ = head(r, state)
    assert not torch.equal(out, out2)  # the state carries over


def test_minmax_and_gaussian_target() -> None:
    r = np.array([[1.0, 3.0], [2.0, 5.0]])
    np.testing.assert_allclose(minmax_normalise(r), [[0, 0.5], [0.25, 1.0]])
    g = gaussian_target(torch.tensor([[40.0, 45.0]]), 85, 2.0)[0]
    assert float(g.sum()) == pytest.approx(1.0)
    assert divmod(int(g.argmax()), 85) == (40, 45)
    ys = torch.arange(85.0)
    var = float((g.sum(1) * (ys - 40) ** 2).sum())
    assert var == pytest.approx(4.0, rel=1e-3)


# --- checkpoints ------------------------------------------------------------------------------------


def test_head_checkpoint_round_trip(siamfc_file: Path, tmp_path: Path) -> None:
    head = HSTNNHead(HSTNNConfig(hidden=8))
    path = save_hstnn_head(head, tmp_path / "h.pth", siamfc_file)
    back, meta = load_hstnn_head(path)
    assert back.config.hidden == 8
    assert meta["siamfc"] == {"path": str(siamfc_file.resolve()), "sha256": sha256_file(siamfc_file)}
    for k, v in head.state_dict().items():
        torch.testing.assert_close(back.state_dict()[k], v)
    obj = torch.load(path, weights_only=True)
    obj["state_dict"]["fuse.0.weight"] = torch.zeros(1)
    del obj["state_dict"]["lif.w_s.weight"]
    torch.save(obj, tmp_path / "bad.pth")
    with pytest.raises(CheckpointError, match=r"lif\.w_s\.weight") as err:
        load_hstnn_head(tmp_path / "bad.pth")
    assert "fuse.0.weight" in str(err.value)


def test_factory_defaults_to_the_bundled_head_and_warns_on_a_foreign_siamfc(
    siamfc_file: Path, tmp_path: Path
) -> None:
    with pytest.warns(UserWarning, match="was trained on SiamFC"):  # the bundled head, on other weights
        build_tracker("hstnn", weights=siamfc_file)
    assert build_tracker("hstnn").name == "hstnn"  # both bundled: no warning needed
    other = tmp_path / "other.pth"
    torch.save(SiamNet().state_dict(), other)
    head = save_hstnn_head(HSTNNHead(), tmp_path / "h.pth", other)
    with pytest.warns(UserWarning, match="was trained on SiamFC"):
        build_tracker("hstnn", weights=siamfc_file, head=head)


def test_the_report_names_the_heads_network_and_flags_a_mismatch(siamfc_file: Path, tmp_path: Path) -> None:
    from htnn.experiments.cache import ResultCache
    from htnn.experiments.common import ExperimentContext
    from htnn.experiments.provenance import checkpoint_lines

    other = tmp_path / "other.pth"
    torch.save(SiamNet().state_dict(), other)
    own = save_hstnn_head(HSTNNHead(), tmp_path / "own.pth", siamfc_file)
    foreign = save_hstnn_head(HSTNNHead(), tmp_path / "foreign.pth", other)

    def lines(head: Path | None) -> str:
        ctx = ExperimentContext(
            [],
            tmp_path,
            ResultCache(tmp_path / "cache"),
            weights=str(siamfc_file),
            hstnn_head=None if head is None else str(head),
        )
        return "\n".join(checkpoint_lines(ctx))

    assert f"sha256 {sha256_file(siamfc_file)[:12]}" in lines(own)
    assert f"Trained on the SiamFC network above ({siamfc_file.name})" in lines(own)
    assert "**Trained on another SiamFC network** (other.pth" in lines(foreign)
    assert "- HSTNN temporal head: none given." in lines(None)


# --- training ---------------------------------------------------------------------------------------


def test_training_lowers_the_loss_and_resumes(
    siamfc_file: Path, sequences: list[Sequence], tmp_path: Path
) -> None:
    common = dict(siamfc=str(siamfc_file), batch_size=2, segment_len=4, lr=1e-2, seed=2, save_every=5, **TINY)
    full = train_hstnn(HSTNNTrainConfig(out=str(tmp_path / "full"), iterations=15, **common), sequences)
    losses = np.array(full.losses)
    assert len(losses) == 15 and np.isfinite(losses).all()
    assert losses[-4:].mean() < losses[:4].mean() - 0.1, losses.round(3)
    out = tmp_path / "full"
    for name in ("hstnn_it5", "hstnn_it15", "hstnn_last"):
        assert (out / f"{name}.pth").is_file()
    _, meta = load_hstnn_head(out / "hstnn_last.pth")
    assert meta["siamfc"]["sha256"] == sha256_file(siamfc_file) and meta["iteration"] == 15
    assert HSTNNTrainConfig.from_json((out / "config.json").read_text()).iterations == 15
    assert len((out / "log.csv").read_text().splitlines()) == 16

    part = tmp_path / "part"
    r1 = train_hstnn(HSTNNTrainConfig(out=str(part), iterations=7, **common), sequences)
    with pytest.raises(FileExistsError):
        train_hstnn(HSTNNTrainConfig(out=str(part), iterations=15, **common), sequences)
    r2 = train_hstnn(HSTNNTrainConfig(out=str(part), iterations=15, resume=True, **common), sequences)
    assert (r2.start_iteration, r2.iteration) == (7, 15)
    np.testing.assert_allclose(r1.losses + r2.losses, full.losses, rtol=1e-4)
    # bit for bit, and as the code before training had its own package
    digest = parameter_digest(load_hstnn_head(out / "hstnn_last.pth")[0])
    assert parameter_digest(load_hstnn_head(part / "hstnn_last.pth")[0]) == digest
    check_pinned_digest(digest, "6bfe0ebad02b13db96bd663ad21df1b8f681eeefd508ef1a98a7416c3a74bb7b")


def test_cli_train_hstnn(siamfc_file: Path, tmp_path: Path) -> None:
    from htnn.commands import train as cmd

    seqs = write_sequences(tmp_path / "got10k" / "train", n_seq=2, n_frames=4)
    (tmp_path / "got10k" / "train" / "list.txt").write_text("\n".join(s.name for s in seqs) + "\n")
    root = tmp_path / "got10k"
    parser = argparse.ArgumentParser()
    cmd.register(parser.add_subparsers(dest="command"))
    out = tmp_path / "cli"
    args = parser.parse_args(
        f"train hstnn --data {root} --siamfc {siamfc_file} --out {out} --iterations 2 --batch-size 1 "
        "--segment-len 3 --save-every 1 --no-progress --device cpu".split()
    )
    assert args.func(args) == 0
    assert (out / "hstnn_it1.pth").is_file() and (out / "hstnn_last.pth").is_file()
    assert (out / "config.json").is_file() and (out / "train_state.pt").is_file()


# --- tracking ---------------------------------------------------------------------------------------


def test_tracker_runs_end_to_end_and_resets(siamfc_file: Path, tmp_path: Path) -> None:
    torch.manual_seed(3)
    head = save_hstnn_head(HSTNNHead(), tmp_path / "h.pth", siamfc_file)
    tracker = build_tracker("hstnn", weights=siamfc_file, head=head)
    assert isinstance(tracker, HSTNNTracker)
    frames, boxes = make_frames(10)
    out, _ = tracker.track(frames, boxes[0])
    assert out.shape == (10, 4) and np.isfinite(out).all() and (out[:, 2:] > 0).all()
    assert tracker.state is not None and tracker.refined is not None and tracker.refined.shape == (85, 85)
    tracker.init(frames[0], boxes[0])
    assert tracker.state is None
    again, _ = tracker.track(frames, boxes[0])
    np.testing.assert_allclose(again, out)


@pytest.mark.shared
def test_tracker_with_the_original_siamfc_weights(tmp_path: Path, original_weights: Path) -> None:
    torch.manual_seed(0)
    head = save_hstnn_head(HSTNNHead(), tmp_path / "h.pth", original_weights)
    tracker = build_tracker("hstnn", weights=original_weights, head=head)
    frames, boxes = make_frames(6)
    out, _ = tracker.track(frames, boxes[0])
    assert out.shape == (6, 4) and np.isfinite(out).all()
