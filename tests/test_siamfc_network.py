"""SiamFC backbone, head, crops and checkpoints against independent references."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch
import torch.nn.functional as F

from htnn.siamfc import AlexNetV1, CheckpointError, SiamFCHead, SiamNet, load_siamfc
from htnn.siamfc.crops import context_size, crop_and_resize
from htnn.siamfc.head import cross_correlation

from conftest import SHARED, needs_weights


def test_backbone_shapes_match_the_paper_table() -> None:
    net = AlexNetV1().eval()
    with torch.no_grad():
        assert net(torch.zeros(1, 3, 127, 127)).shape == (1, 256, 6, 6)
        assert net(torch.zeros(2, 3, 255, 255)).shape == (2, 256, 22, 22)
    convs = [m for m in net.modules() if isinstance(m, torch.nn.Conv2d)]
    assert [(c.in_channels, c.out_channels, c.kernel_size[0], c.stride[0], c.groups) for c in convs] == [
        (3, 96, 11, 2, 1),
        (96, 256, 5, 1, 2),
        (256, 384, 3, 1, 1),
        (384, 384, 3, 1, 2),
        (384, 256, 3, 1, 2),
    ]


def test_grouped_cross_correlation_equals_per_pair_loop() -> None:
    gen = torch.Generator().manual_seed(0)
    z = torch.randn(3, 8, 6, 6, generator=gen)
    x = torch.randn(3, 8, 22, 22, generator=gen)
    out = cross_correlation(z, x)
    for b in range(3):
        ref = F.conv2d(x[b : b + 1], z[b : b + 1])
        assert torch.allclose(out[b : b + 1], ref, atol=1e-4)
    assert out.shape == (3, 1, 17, 17)
    head = SiamFCHead(out_scale=1e-3, out_bias=-2.0)
    assert torch.allclose(head(z, x), out * 1e-3 - 2.0)


def test_crop_centre_mapping_and_mean_padding() -> None:
    img = np.zeros((50, 60, 3), np.uint8)
    img[20, 30] = (255, 0, 0)
    out = crop_and_resize(img, (20.0, 30.0), 11.0, 11, border_value=(9, 9, 9))
    assert out.shape == (11, 11, 3) and out.dtype == np.float32
    assert tuple(out[5, 5]) == (255.0, 0.0, 0.0)  # the centre pixel lands on the crop centre
    corner = crop_and_resize(img, (0.0, 0.0), 21.0, 21, border_value=(9, 9, 9))
    assert tuple(corner[0, 0]) == (9.0, 9.0, 9.0)  # outside the image: the border colour
    assert context_size((10, 30)) == pytest.approx(np.sqrt((30 + 20) * (10 + 20)))


def _save(tmp: Path, state: dict, name: str = "net.pth") -> Path:
    p = tmp / name
    torch.save(state, p)
    return p


def test_checkpoint_errors_name_the_keys(tmp_path: Path) -> None:
    state = SiamNet().state_dict()
    good = _save(tmp_path, state)
    assert isinstance(load_siamfc(good), SiamNet)

    missing = dict(state)
    del missing["backbone.conv3.0.weight"]
    with pytest.raises(CheckpointError, match=r"missing keys: backbone\.conv3\.0\.weight"):
        load_siamfc(_save(tmp_path, missing, "m.pth"))

    extra = dict(state, **{"head.weight": torch.zeros(1)})
    with pytest.raises(CheckpointError, match=r"unexpected keys: head\.weight"):
        load_siamfc(_save(tmp_path, extra, "u.pth"))

    shaped = dict(state, **{"backbone.conv5.0.bias": torch.zeros(7)})
    with pytest.raises(CheckpointError, match=r"backbone\.conv5\.0\.bias: checkpoint \(7,\)"):
        load_siamfc(_save(tmp_path, shaped, "s.pth"))

    nan = dict(state, **{"backbone.conv1.0.bias": torch.full((96,), float("nan"))})
    with pytest.raises(CheckpointError, match="non-finite"):
        load_siamfc(_save(tmp_path, nan, "n.pth"))

    corrupt = tmp_path / "corrupt.pth"
    corrupt.write_bytes(b"not a checkpoint")
    with pytest.raises(CheckpointError, match="corrupt.pth"):
        load_siamfc(corrupt)
    with pytest.raises(CheckpointError, match="not found"):
        load_siamfc(tmp_path / "absent.pth")


def test_head_sidecar_is_read_and_arguments_override(tmp_path: Path) -> None:
    p = _save(tmp_path, SiamNet().state_dict())
    (tmp_path / "net.head.json").write_text(json.dumps({"out_scale": 0.002, "out_bias": -1.5}))
    net = load_siamfc(p)
    assert (net.head.out_scale, net.head.out_bias) == (0.002, -1.5)
    assert load_siamfc(p, out_bias=0.0).head.out_bias == 0.0
    (tmp_path / "net.head.json").write_text("{broken")
    with pytest.raises(CheckpointError, match="net.head.json"):
        load_siamfc(p)


@needs_weights
@pytest.mark.parametrize("precision", ["fp32", "bf16", "int8"])
def test_parity_with_original_matlab_features(original_weights: Path, precision: str) -> None:
    import scipy.io

    from htnn.datasets import read_frame

    fixture = SHARED / "weights" / "siamfc_original" / "parity_matconvnet"
    ref = scipy.io.loadmat(fixture / "result.mat")["r"][0, 0]["z_features"]  # 35 x 50 x 256 (H, W, C)
    img = read_frame(fixture / "01.jpg")
    net = load_siamfc(original_weights).prepare_inference(precision)
    assert net.head.out_bias == pytest.approx(-2.14836)  # read from the sidecar
    feats = net.features(torch.from_numpy(img).permute(2, 0, 1)[None].float())[0].permute(1, 2, 0).numpy()
    assert feats.shape == ref.shape
    cosine = float((feats * ref).sum() / np.linalg.norm(feats) / np.linalg.norm(ref))
    from htnn.siamfc.quantize import cpu_has_vnni

    # int8 keeps the 0.999 with full-range activations (VNNI); the 7-bit fallback measured 0.998.
    assert cosine >= (0.998 if precision == "int8" and not cpu_has_vnni() else 0.999), cosine


def test_auto_precision_is_bf16_only_where_the_cpu_runs_it_natively(monkeypatch) -> None:
    """``precision="auto"`` (the default) resolves on construction, so configs and results record what ran:
    bf16 on CPUs with native bf16 convolutions, fp32 elsewhere (emulated bf16 measured 8x slower than
    fp32 on an AVX2-only CPU); explicit choices are kept and unknown ones are refused by name."""
    from htnn.siamfc import network
    from htnn.siamfc.branch import SiamFCParams

    for native, expected in ((True, "bf16"), (False, "fp32")):
        monkeypatch.setattr(network, "cpu_has_fast_bf16", lambda native=native: native)
        assert SiamFCParams().precision == SiamFCParams(precision="auto").precision == expected
        assert SiamNet().prepare_inference("auto").precision == expected
        assert {p: SiamFCParams(precision=p).precision for p in network.PRECISIONS} == {
            p: p for p in network.PRECISIONS
        }
    with pytest.raises(ValueError, match="'fp16'"):
        SiamFCParams(precision="fp16")
