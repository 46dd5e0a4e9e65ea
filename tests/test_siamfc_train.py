"""SiamFC training pieces: labels, balanced loss, pair sampling, transforms, config, command line."""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np
import pytest
import torch
import torch.nn.functional as F

from htnn.datasets.base import Sequence
from htnn.training.cli import config_from_args
from htnn.training.config import SiamFCTrainConfig
from htnn.training.losses import BalancedLoss, balanced_bce_loss, balanced_weights, logistic_labels
from htnn.training.pairs import PairDataset, sample_pair, valid_frame_mask
from htnn.training.transforms import SiamFCTrainTransform, box_center_yx, response_size

# --- labels and loss -------------------------------------------------------------------------------


def test_labels_3x3_hand_computed() -> None:
    # r_pos = 8 px = 1 cell: the centre and its 4 neighbours (L1 distance <= 1) are positive.
    lab = logistic_labels(3, r_pos=8, r_neg=0, total_stride=8)
    assert lab.tolist() == [[0, 1, 0], [1, 1, 1], [0, 1, 0]]


def test_default_labels_have_13_positives_at_the_centre() -> None:
    for size in (15, 17):
        lab = logistic_labels(size)  # r_pos 16 px / stride 8 = 2 cells, L1 distance
        assert lab.shape == (size, size)
        assert int(lab.sum()) == 13
        c = size // 2
        assert lab[c, c] == 1 and lab[c, c + 2] == 1 and lab[c + 1, c + 1] == 1
        assert lab[c, c + 3] == 0 and lab[c + 2, c + 1] == 0 and lab[0, 0] == 0
        assert set(torch.unique(lab).tolist()) == {0.0, 1.0}


def test_labels_ignore_band_between_r_pos_and_r_neg() -> None:
    lab = logistic_labels(5, r_pos=8, r_neg=24, total_stride=8)  # d <= 1: 1, 1 < d < 3: 0.5, else 0
    assert int((lab == 1).sum()) == 5
    assert int((lab == 0.5).sum()) == 8  # the cells at L1 distance 2
    assert int((lab == 0).sum()) == 12
    w = balanced_weights(lab)
    assert float(w[lab == 0.5].sum()) == 0.0
    assert math.isclose(float(w[lab == 1].sum()), 0.5, rel_tol=1e-6)
    assert math.isclose(float(w[lab == 0].sum()), 0.5, rel_tol=1e-6)


def _softplus(v: float) -> float:
    return math.log1p(math.exp(v))


def test_balanced_bce_hand_computed() -> None:
    logits = torch.tensor([[0.0, 1.0, 0.0], [-1.0, 2.0, 1.0], [0.0, 0.0, 3.0]]).view(1, 1, 3, 3)
    lab = logistic_labels(3, r_pos=8, total_stride=8)
    # BCE(l, 1) = softplus(-l) on the 5 positives, BCE(l, 0) = softplus(l) on the 4 corners.
    pos = [_softplus(-v) for v in (1.0, -1.0, 2.0, 1.0, 0.0)]
    neg = [_softplus(v) for v in (0.0, 0.0, 0.0, 3.0)]
    expected = 0.5 * sum(pos) / 5 + 0.5 * sum(neg) / 4
    assert math.isclose(float(balanced_bce_loss(logits, lab)), expected, rel_tol=1e-6)
    # zero logits: every cell costs log 2
    assert math.isclose(float(balanced_bce_loss(torch.zeros(2, 1, 3, 3), lab)), math.log(2), rel_tol=1e-6)


def test_balanced_loss_matches_siamfc_pytorch_formula() -> None:
    torch.manual_seed(0)
    logits = torch.randn(4, 1, 15, 15)
    crit = BalancedLoss()
    labels = crit.labels(15, 15).expand(4, 1, 15, 15)
    # siamfc-pytorch BalancedLoss: weights 1/npos, 1/nneg over the whole batch, normalised, summed.
    pos, neg = labels == 1, labels == 0
    w = torch.zeros_like(labels)
    w[pos] = 1 / pos.sum()
    w[neg] = 1 / neg.sum()
    w /= w.sum()
    ref = F.binary_cross_entropy_with_logits(logits, labels, w, reduction="sum")
    assert torch.allclose(crit(logits), ref, rtol=1e-5)
    assert crit(logits.bfloat16()).dtype == torch.float32


# --- pairs -----------------------------------------------------------------------------------------


def _seq(name: str, boxes: np.ndarray, extra: dict | None = None) -> Sequence:
    return Sequence(name=name, frame_paths=[Path(f"/nonexistent/{i}.jpg") for i in range(len(boxes))],
                    boxes=boxes, extra=extra or {})  # fmt: skip


def test_valid_frames_and_skipped_sequences() -> None:
    boxes = np.tile([10.0, 10.0, 20.0, 20.0], (6, 1))
    boxes[1] = np.nan
    boxes[2, 2] = 0.0
    boxes[3, 3] = -1.0
    extra = {"absence": np.array([0, 0, 0, 0, 1, 0])}
    assert valid_frame_mask(_seq("a", boxes, extra)).tolist() == [True, False, False, False, False, True]
    lonely = np.full((5, 4), np.nan)
    lonely[2] = [1, 1, 5, 5]
    ds = PairDataset([_seq("lonely", lonely), _seq("a", boxes, extra)], pairs_per_epoch=50)
    assert ds.num_sequences == 1
    for i in range(50):
        s, iz, ix, _ = ds.pair_indices(i)
        assert s == 1 and {iz, ix} <= {0, 5}
    with pytest.raises(ValueError, match="two frames"):
        PairDataset([_seq("lonely", lonely)])


def test_pairs_respect_the_gap_and_are_deterministic() -> None:
    boxes = np.tile([10.0, 10.0, 20.0, 20.0], (400, 1))
    seqs = [_seq(f"s{k}", boxes) for k in range(3)]
    ds = PairDataset(seqs, max_frame_gap=100, pairs_per_epoch=300, seed=7)
    gaps = []
    for i in range(300):
        s, iz, ix, _ = ds.pair_indices(i)
        assert s == i % 3
        assert 0 < abs(ix - iz) <= 100
        gaps.append(ix - iz)
    assert min(gaps) < -50 and max(gaps) > 50  # both directions, the whole range
    again = PairDataset(seqs, max_frame_gap=100, pairs_per_epoch=300, seed=7)
    assert [again.pair_indices(i)[:3] for i in range(20)] == [ds.pair_indices(i)[:3] for i in range(20)]
    # epoch-global indices address another epoch; set_epoch does the same for plain indices
    other = [ds.pair_indices(ds.global_index(1, i))[:3] for i in range(20)]
    assert other != [ds.pair_indices(i)[:3] for i in range(20)]
    ds.set_epoch(1)
    assert [ds.pair_indices(i)[:3] for i in range(20)] == other


def test_sample_pair_edge_cases() -> None:
    rng = np.random.default_rng(0)
    assert sample_pair(rng, np.array([3, 200]), 100) in ((3, 3), (200, 200))
    assert sorted(sample_pair(rng, np.array([3, 50]), 100)) == [3, 50]


def test_noise_filter_uses_image_size(tmp_path: Path) -> None:
    import cv2

    paths = []
    for i in range(4):
        p = tmp_path / f"{i:08d}.png"
        cv2.imwrite(str(p), np.zeros((100, 100, 3), np.uint8))
        paths.append(p)
    # 10 px boxes are too small for siamfc-pytorch's filter (>= 20 px), 30 px boxes pass
    boxes = np.array([[5, 5, 10, 10], [5, 5, 30, 30], [5, 5, 30, 30], [5, 5, 10, 10]], float)
    seq = Sequence(name="s", frame_paths=paths, boxes=boxes)
    ds = PairDataset([seq], pairs_per_epoch=20, noise_filter=True)
    for i in range(20):
        _, iz, ix, _ = ds.pair_indices(i)
        assert {iz, ix} <= {1, 2}


# --- transforms ------------------------------------------------------------------------------------


def _square_image(cy: int, cx: int, side: int, shape: tuple[int, int] = (300, 400)) -> np.ndarray:
    img = np.zeros((*shape, 3), np.uint8)
    img[cy - side // 2 : cy - side // 2 + side, cx - side // 2 : cx - side // 2 + side] = 255
    return img


def _bright_centroid(t: torch.Tensor) -> tuple[float, float, float]:
    m = (t.mean(0) > 127).numpy()
    ys, xs = np.nonzero(m)
    return float(ys.mean()), float(xs.mean()), float(m.sum())


def test_transform_shapes_and_dtype() -> None:
    img = _square_image(150, 200, 40)
    box = np.array([181.0, 131.0, 40.0, 40.0])
    z, x = SiamFCTrainTransform()(np.random.default_rng(0), img, img, box, box)
    assert z.shape == (3, 127, 127) and x.shape == (3, 239, 239)
    assert z.dtype == torch.float32 and float(z.max()) <= 255.0 and float(z.min()) >= 0.0
    assert float(x.max()) > 200  # 0..255 RGB, not normalised
    z2, x2 = SiamFCTrainTransform(search_size=255)(np.random.default_rng(0), img, img, box, box)
    assert x2.shape == (3, 255, 255)
    assert response_size(127, 239) == 15 and response_size(127, 255) == 17


def test_box_center_convention() -> None:
    # 1-based box [x, y, w, h] = [11, 21, 10, 4] covers 0-based pixels x 10..19, y 20..23
    assert box_center_yx([11, 21, 10, 4]).tolist() == [21.5, 14.5]


def test_target_stays_centred_without_jitter() -> None:
    img = _square_image(100, 150, 40)  # pixels 80..119 x 130..169 (0-based)
    box = np.array([131.0, 81.0, 40.0, 40.0])  # 1-based
    tf = SiamFCTrainTransform(crop_margin=0, max_stretch=0.0, random_interpolation=False)
    z, x = tf(np.random.default_rng(0), img, img, box, box)
    cy, cx, area = _bright_centroid(z)
    assert abs(cy - 63) < 0.6 and abs(cx - 63) < 0.6
    # context 0.5 on a square: the exemplar covers 2 x the side, so the target is ~127/2 px wide
    assert abs(math.sqrt(area) - 63.5) < 2
    cy, cx, _ = _bright_centroid(x)
    assert abs(cy - 119) < 0.6 and abs(cx - 119) < 0.6


@pytest.mark.parametrize("seed", range(6))
def test_target_stays_centred_with_augmentation(seed: int) -> None:
    img = _square_image(140, 170, 36)
    box = np.array([153.0, 123.0, 36.0, 36.0])
    z, x = SiamFCTrainTransform()(np.random.default_rng(seed), img, img, box, box)
    for t, c in ((z, 63), (x, 119)):
        cy, cx, area = _bright_centroid(t)
        # random crop: +-4 px (crop_margin / 2), stretch <= 5% about the crop centre, interpolation
        assert abs(cy - c) <= 5.5 and abs(cx - c) <= 5.5
    side = math.sqrt(_bright_centroid(z)[2])
    assert 63.5 * 0.93 < side < 63.5 * 1.07


# --- config and command line -----------------------------------------------------------------------


def test_config_schedule_and_json() -> None:
    cfg = SiamFCTrainConfig()
    assert (cfg.epochs, cfg.batch_size, cfg.momentum, cfg.weight_decay) == (50, 64, 0.9, 5e-4)
    assert math.isclose(cfg.gamma, (1e-5 / 1e-3) ** (1 / 50))
    assert cfg.lr_at_epoch(0) == 1e-3
    assert math.isclose(cfg.lr_at_epoch(50), 1e-5, rel_tol=1e-9)
    assert SiamFCTrainConfig.from_json(cfg.to_json()) == cfg
    with pytest.raises(ValueError):
        SiamFCTrainConfig(search_size=240)


def test_train_subcommand_parses() -> None:
    from htnn.commands import train as cmd

    parser = argparse.ArgumentParser()
    cmd.register(parser.add_subparsers(dest="command"))
    args = parser.parse_args(
        "train siamfc --data D --out O --dataset otb --epochs 3 --batch-size 16 --lr-start 0.01 "
        "--lr-end 0.001 --max-iterations 7 --pairs-per-epoch 99 --bf16 --seed 5 --resume --init w.pth "
        "--workers 2".split()
    )
    cfg = config_from_args(SiamFCTrainConfig, args)
    assert (cfg.data, cfg.out, cfg.dataset, cfg.epochs, cfg.batch_size) == ("D", "O", "otb", 3, 16)
    assert (cfg.lr_start, cfg.lr_end, cfg.max_iterations, cfg.pairs_per_epoch) == (0.01, 0.001, 7, 99)
    assert cfg.bf16 and cfg.resume and cfg.seed == 5
    assert cfg.init_checkpoint == "w.pth" and cfg.num_workers == 2
    args = parser.parse_args("train siamfc --data D --out O --no-bf16".split())
    assert not config_from_args(SiamFCTrainConfig, args).bf16
    assert parser.parse_args(["train"]).func(None) == 2
