"""``htnn train nanotrack``: label assignment, losses, training, resume, export and tracking with the result.

The data is a tiny generated training split (3 sequences of 12 frames); the runs are a few iterations of
small batches, and every network starts from the bundled ``nanotrackv2.pth``.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest
import torch

from htnn.datasets.registry import load_dataset
from htnn.nanotrack.network import NanoTrackV2, TorchNanoTrack, load_network, network_state, read_checkpoint
from htnn.nanotrack.weights import bundled_weights, weights_in
from htnn.training.config import NanoTrackTrainConfig
from htnn.training.nanotrack import build_nanotrack_dataset, mean_loss, starting_state, train_nanotrack
from htnn.training.nanotrack_losses import linear_iou_loss, nanotrack_loss, select_cross_entropy
from htnn.training.nanotrack_targets import IGNORED, NEGATIVE, POSITIVE, point_labels
from htnn.training.pairs import PairDataset

pytestmark = pytest.mark.usefixtures("one_torch_thread")

# 2 pairs a step, 3 steps an epoch, 2 epochs; the warm-up is the first epoch and the backbone's last block
# trains from the second, so a run crosses both switches.
TINY = dict(
    epochs=2, batch_size=2, pairs_per_epoch=6, warmup_epochs=1, train_layers=1, train_layers_epoch=1,
    progress=False, device="cpu",
)  # fmt: skip


@pytest.fixture(scope="module")
def data(tmp_path_factory: pytest.TempPathFactory) -> Path:
    from htnn.datasets.generator import generate_benchmark, preset, with_overrides

    root = tmp_path_factory.mktemp("generated")
    generate_benchmark(root, with_overrides(preset("train"), n_sequences=3, n_frames=12), progress=False)
    return root


@pytest.fixture(scope="module")
def trained(data: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The output folder of one short fine-tuning run."""
    out = tmp_path_factory.mktemp("trained")
    train_nanotrack(NanoTrackTrainConfig(data=str(data), out=str(out), **TINY))
    return out


def _crops(seed: int = 1) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    return rng.integers(0, 256, (127, 127, 3), dtype=np.uint8), rng.integers(
        0, 256, (255, 255, 3), dtype=np.uint8
    )


def _outputs(net, crops: tuple[np.ndarray, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    return net.respond(net.template(crops[0]), net.search(crops[1]))


# --- labels and losses --------------------------------------------------------------------------------
def test_label_assignment_on_a_constructed_box() -> None:
    """Box centre (135, 127), 80 x 48: the central ellipse (semi-axes 20, 12) holds the grid points
    (127, 127) and (143, 127) only, cells (8, 8) and (8, 9); 14 points lie inside or on the box's ellipse
    (semi-axes 40, 24): 6 on row 8 (x - 135 = -40 .. 40), 4 on rows 7 and 9 each; the 242 others are
    negative."""
    labels, targets = point_labels((95, 103, 175, 151), max_positives=99, max_negatives=999)
    assert labels.shape == (16, 16) and targets.shape == (4, 16, 16)
    assert sorted(zip(*np.nonzero(labels == POSITIVE), strict=True)) == [(8, 8), (8, 9)]
    assert (labels == IGNORED).sum() == 12 and (labels == NEGATIVE).sum() == 242
    assert labels[8, 10] == IGNORED and labels[8, 11] == IGNORED  # x - 135 = 24; 40 (on the ellipse)
    assert labels[8, 12] == NEGATIVE and labels[10, 8] == NEGATIVE and labels[9, 8] == IGNORED
    np.testing.assert_array_equal(targets[:, 8, 8], [127 - 95, 127 - 103, 175 - 127, 151 - 127])
    np.testing.assert_array_equal(targets[:, 0, 0], [-1 - 95, -1 - 103, 175 + 1, 151 + 1])  # point (-1, -1)

    rng = np.random.default_rng(0)
    kept, _ = point_labels((95, 103, 175, 151), rng, max_positives=1, max_negatives=48)
    assert (kept == POSITIVE).sum() == 1 and (kept == NEGATIVE).sum() == 48
    assert set(zip(*np.nonzero(kept == POSITIVE), strict=True)) <= {(8, 8), (8, 9)}
    assert np.all(labels[kept == NEGATIVE] == NEGATIVE)
    negative_pair, _ = point_labels((95, 103, 175, 151), rng, negative=True)
    assert sorted(zip(*np.nonzero(negative_pair == NEGATIVE), strict=True)) == [(8, 8), (8, 9)]
    assert (negative_pair == IGNORED).sum() == 254


def test_iou_loss_is_zero_when_perfect_and_matches_a_hand_computation() -> None:
    target = torch.tensor([[2.0, 2.0, 2.0, 2.0], [1.0, 2.0, 1.0, 2.0]])
    assert float(linear_iou_loss(target, target)) == 0.0
    # Row 1: a 2 x 2 box inside a 4 x 4 one, I = 4, U = 16: 1 - 5/17. Row 2: areas 5 x 2 and 2 x 4,
    # I = (1 + 1)(1 + 1) = 4, U = 10 + 8 - 4 = 14: 1 - 5/15.
    predicted = torch.tensor([[1.0, 1.0, 1.0, 1.0], [2.0, 1.0, 3.0, 1.0]])
    assert float(linear_iou_loss(predicted, target)) == pytest.approx((12 / 17 + 10 / 15) / 2, rel=1e-6)


def test_cross_entropy_halves_positives_and_negatives_and_ignores_the_rest() -> None:
    logits = torch.zeros(1, 2, 2, 2)
    logits[0, 1, 0, 0] = 3.0  # a confident target at the positive cell
    labels = torch.tensor([[[POSITIVE, NEGATIVE], [NEGATIVE, IGNORED]]])
    positive = -torch.log_softmax(torch.tensor([0.0, 3.0]), 0)[1]
    expected = 0.5 * positive + 0.5 * np.log(2.0)
    assert float(select_cross_entropy(logits, labels)) == pytest.approx(float(expected), rel=1e-6)
    # The regression counts at positive cells only; without positives it is 0 and keeps the graph.
    distances = torch.full((1, 4, 2, 2), 2.0, requires_grad=True)
    total, cls, loc = nanotrack_loss(logits, distances, labels, torch.full((1, 4, 2, 2), 2.0))
    assert float(loc.detach()) == 0.0 and float(total.detach()) == pytest.approx(float(cls.detach()))
    _, _, none = nanotrack_loss(logits, distances, torch.full((1, 2, 2), NEGATIVE), distances.detach())
    none.backward()
    assert float(none.detach()) == 0.0 and distances.grad is not None


def test_negative_pairs_take_the_search_frame_from_another_sequence(data: Path) -> None:
    sequences = load_dataset("got10k", data, subset="train")
    seen: list[bool] = []

    def record(rng, image_z, image_x, box_z, box_x, negative):
        seen.append(negative)
        return box_z, box_x

    items = PairDataset(sequences, record, pairs_per_epoch=6, negative_fraction=1.0)
    for i in range(len(items)):
        box_z, box_x = items[i]
        sequence = i % 3
        assert np.any(np.all(sequences[sequence].boxes == box_z, axis=1))
        assert not np.any(np.all(sequences[sequence].boxes == box_x, axis=1))
    assert seen == [True] * 6


# --- training -----------------------------------------------------------------------------------------
def test_a_few_iterations_lower_the_loss(data: Path, tmp_path: Path) -> None:
    """Four steps of 8 pairs lower the loss, in eval mode, on 16 fixed pairs of the training data."""
    cfg = NanoTrackTrainConfig(
        data=str(data), out=str(tmp_path), epochs=4, batch_size=8, pairs_per_epoch=8, warmup_epochs=0,
        lr_start=1e-3, lr_end=1e-3, progress=False, device="cpu",
    )  # fmt: skip
    pairs = build_nanotrack_dataset(cfg)
    net = NanoTrackV2()
    net.load_state_dict(network_state(starting_state(cfg)))
    before = mean_loss(net, pairs, cfg, 16)
    result = train_nanotrack(cfg)
    assert result.iteration == 4 and len(result.losses) == 4
    net.load_state_dict(network_state(read_checkpoint(result.checkpoint)))
    after = mean_loss(net, pairs, cfg, 16)
    assert after[0] < 0.95 * before[0], (before, after)


def _log_losses(out: Path) -> list[str]:
    with (out / "log.csv").open(newline="") as f:
        return [row["loss"] for row in csv.DictReader(f)]


def test_a_resumed_run_reproduces_the_uninterrupted_one_bit_for_bit(data: Path, tmp_path: Path) -> None:
    """Stopped mid-epoch in the warm-up, resumed and stopped again past the backbone's switch (epoch 2,
    first step), resumed to the end: the same weights, batch-norm statistics and log as one run."""
    whole, pieces = tmp_path / "whole", tmp_path / "pieces"
    train_nanotrack(NanoTrackTrainConfig(data=str(data), out=str(whole), **TINY))
    for limit in (2, 4, None):
        cfg = NanoTrackTrainConfig(data=str(data), out=str(pieces), max_iterations=limit, resume=True, **TINY)
        result = train_nanotrack(cfg)
    assert result.start_iteration == 4 and result.iteration == 6
    a, b = read_checkpoint(whole / "nanotrackv2.pth"), read_checkpoint(pieces / "nanotrackv2.pth")
    assert list(a) == list(b)
    assert all(torch.equal(a[k], b[k]) for k in a)
    assert _log_losses(whole) == _log_losses(pieces) and len(_log_losses(whole)) == 6
    start = read_checkpoint(bundled_weights().checkpoint)
    block = "backbone.features.8.conv.0.weight"  # the last block: trained in epoch 2 only
    assert not torch.equal(a[block], start[block])
    assert torch.equal(a["backbone.features.7.conv.0.weight"], start["backbone.features.7.conv.0.weight"])


def test_zero_iterations_leave_the_bundled_network(data: Path, tmp_path: Path) -> None:
    """No step: the folder's checkpoint is the bundled one (keys, order, tensors), every engine's outputs
    are the bundled network's, and the unfolded trainable module computes what the folded port does."""
    cfg = NanoTrackTrainConfig(data=str(data), out=str(tmp_path), max_iterations=0, **TINY)
    train_nanotrack(cfg)
    written, bundled = (
        read_checkpoint(tmp_path / "nanotrackv2.pth"),
        read_checkpoint(bundled_weights().checkpoint),
    )
    assert list(written) == list(bundled) and all(torch.equal(written[k], bundled[k]) for k in bundled)
    crops = _crops()
    folder = weights_in(tmp_path)
    reference = _outputs(TorchNanoTrack(bundled_weights()), crops)
    for engine in ("torch", "onnx", "opencv"):
        ours, theirs = _outputs(load_network(engine, folder), crops), _outputs(load_network(engine), crops)
        for a, b in zip(ours, theirs, strict=True):
            np.testing.assert_allclose(a, b, rtol=1e-4, atol=1e-4)
    trainable = NanoTrackV2()
    trainable.load_state_dict(network_state(starting_state(cfg)))
    trainable.eval()
    with torch.no_grad():
        z, x = (torch.from_numpy(c.transpose(2, 0, 1)[None].astype(np.float32)) for c in crops)
        cls, reg = trainable(z, x)
    np.testing.assert_allclose(cls[0].numpy(), reference[0], rtol=1e-4, atol=1e-4)
    np.testing.assert_allclose(reg[0].numpy(), reference[1], rtol=1e-4, atol=1e-3)


# --- the output folder --------------------------------------------------------------------------------
def test_exported_onnx_pair_reproduces_the_torch_network(trained: Path) -> None:
    import onnx

    def signature(path: Path) -> list[tuple[str, list[int]]]:
        graph = onnx.load(str(path)).graph
        return [
            (v.name, [d.dim_value for d in v.type.tensor_type.shape.dim])
            for v in [*graph.input, *graph.output]
        ]

    folder, bundled = weights_in(trained), bundled_weights()
    assert not folder.missing()
    assert signature(folder.backbone_onnx) == signature(bundled.backbone_onnx)
    assert signature(folder.head_onnx) == signature(bundled.head_onnx)
    crops = _crops(2)
    torch_outputs = _outputs(TorchNanoTrack(folder), crops)
    for engine in ("onnx", "opencv"):
        for ours, exported in zip(torch_outputs, _outputs(load_network(engine, folder), crops), strict=True):
            np.testing.assert_allclose(exported, ours, rtol=1e-4, atol=1e-3 * float(np.abs(ours).max()))
    fine_tuned, original = torch_outputs, _outputs(TorchNanoTrack(bundled), crops)
    assert not np.allclose(fine_tuned[0], original[0], atol=1e-4)  # the folder holds the trained network
    config = json.loads((trained / "config.json").read_text())
    assert config["train_layers"] == 1 and (trained / "nanotrack_e2.pth").is_file()


def test_the_trained_folder_tracks(trained: Path, data: Path, tmp_path: Path) -> None:
    """``build_tracker("nanotrack", weights=folder)`` runs the fine-tuned network in every engine, and so
    does ``htnn track --tracker nanotrack --weights folder``."""
    from htnn.cli import main
    from htnn.evaluation.metrics import iou
    from htnn.trackers.registry import build_tracker

    seq = load_dataset("got10k", data, subset="train")[0]
    frames = [seq.frame(i) for i in range(len(seq))]
    tracks = {}
    for engine in ("opencv", "onnx", "torch"):
        tracker = build_tracker("nanotrack", weights=trained, engine=engine)
        fine_tuned = _outputs(tracker.branch.network, _crops(3))
        np.testing.assert_allclose(fine_tuned[0], _outputs(TorchNanoTrack(weights_in(trained)), _crops(3))[0],
                                   rtol=1e-4, atol=1e-3)  # fmt: skip
        tracks[engine] = tracker.track(frames, seq.boxes[0])[0]
        assert tracks[engine].shape == (len(seq), 4) and np.isfinite(tracks[engine]).all()
    assert float(np.mean(iou(tracks["onnx"], tracks["opencv"]))) > 0.9
    assert float(np.mean(iou(tracks["opencv"], seq.boxes))) > 0.5
    out = tmp_path / "boxes.txt"
    args = [
        "track",
        "--tracker",
        "nanotrack",
        "--weights",
        str(trained),
        "--sequence",
        str(seq.frame_paths[0].parent),
    ]
    assert main([*args, "--out", str(out)]) == 0
    np.testing.assert_allclose(np.loadtxt(out, delimiter=","), tracks["opencv"], atol=1.0)
