"""int8 backbone (post-training static quantisation) against the float network it was made from."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch
import torch.nn.functional as F

from htnn.siamfc import AlexNetV1, SiamNet
from htnn.siamfc.quantize import calibration_crops, quantize_backbone


def test_calibration_crops_are_deterministic_and_sized() -> None:
    z, x = calibration_crops()
    z2, x2 = calibration_crops()
    assert z.shape[1:] == (3, 127, 127) and x.shape[1:] == (3, 255, 255) and len(z) == len(x) >= 8
    assert torch.equal(z, z2) and torch.equal(x, x2)
    assert 0 <= float(x.min()) and float(x.max()) <= 255 and float(x.std()) > 20  # real photographs
    assert not torch.equal(calibration_crops(seed=1)[1], x)


def test_int8_features_match_float_features_on_unseen_crops() -> None:
    torch.manual_seed(0)
    backbone = AlexNetV1().eval()
    q = quantize_backbone(backbone)
    z, x = calibration_crops(seed=1)  # crops the calibration did not see
    with torch.inference_mode():
        for batch, shape in ((z, (256, 6, 6)), (x, (256, 22, 22))):
            ref = backbone(batch)
            got = q(batch.contiguous(memory_format=torch.channels_last))
            assert got.shape[1:] == shape and got.dtype == torch.float32
            cos = F.cosine_similarity(got.flatten(1), ref.flatten(1))
            assert float(cos.min()) >= 0.99, cos


def test_int8_mode_leaves_the_checkpoint_layout_and_float_path_alone(tmp_path: Path) -> None:
    torch.manual_seed(1)
    net = SiamNet()
    keys = list(net.state_dict())
    net.prepare_inference("int8")
    assert list(net.state_dict()) == keys  # the int8 copy is not a submodule
    torch.save(net.state_dict(), tmp_path / "n.pth")
    x = calibration_crops(seed=2)[1][:2]
    int8 = net.features(x)
    net.prepare_inference("fp32")
    fp32 = net.features(x)
    assert not torch.equal(int8, fp32)  # really two arithmetics
    assert float(F.cosine_similarity(int8.flatten(1), fp32.flatten(1)).min()) >= 0.99
    with pytest.raises(ValueError, match="int4"):
        net.prepare_inference("int4")


@pytest.mark.slow
def test_int8_siamfc_tracks_like_fp32_on_a_generated_sequence(tmp_path: Path) -> None:
    """Bundled weights, first generated test sequence: int8 and fp32 trajectories agree (mean IoU >= 0.9)
    and both follow the ground truth."""
    from htnn.datasets.generator import generate_benchmark, preset, with_overrides
    from htnn.datasets.registry import load_dataset
    from htnn.evaluation.metrics import evaluate_sequence, iou
    from htnn.trackers.registry import build_tracker

    generate_benchmark(tmp_path, with_overrides(preset("demo"), n_sequences=3), progress=False)
    seq = load_dataset("got10k", tmp_path, subset="test")[2]  # scale variation + deformation
    frames = [seq.frame(i) for i in range(len(seq))]
    runs = {p: build_tracker("siamfc", precision=p).track(frames, seq.boxes[0])[0] for p in ("fp32", "int8")}
    assert float(np.mean(iou(runs["int8"], runs["fp32"]))) >= 0.9
    for boxes in runs.values():
        assert evaluate_sequence(boxes, seq.boxes, skip_first=True).precision >= 0.9
