"""SiamFC training end to end on tiny generated GOT-10k-layout data: loss, outputs, resume, DDP."""

from __future__ import annotations

import csv
import json
import os
import socket
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import cv2
import numpy as np
import pytest
import torch

from htnn.siamfc.checkpoints import load_siamfc
from htnn.siamfc.network import cpu_has_fast_bf16
from htnn.training.config import SiamFCTrainConfig
from htnn.training.scaffold import parameter_digest
from htnn.training.siamfc import train_siamfc

from conftest import check_pinned_digest

# Small crops keep the runs cheap: 127 / 159 crops give 5 x 5 responses, 95 / 127 crops too (2 x 2
# exemplar features), at a third of the cost.
FAST = dict(search_size=159, progress=False, num_workers=0)
TINY = dict(exemplar_size=95, search_size=127, progress=False, num_workers=0)


def make_got10k(root: Path, n_seq: int = 4, n_frames: int = 20, size: int = 160, seed: int = 0) -> Path:
    """A textured object moving over a smooth random background, in the GOT-10k train layout."""
    rng = np.random.default_rng(seed)
    base = root / "train"
    base.mkdir(parents=True, exist_ok=True)
    names = []
    for s in range(n_seq):
        name = f"GOT-10k_Train_{s + 1:06d}"
        names.append(name)
        d = base / name
        d.mkdir(exist_ok=True)
        bg = cv2.GaussianBlur(rng.uniform(0, 255, (size, size, 3)).astype(np.float32), (0, 0), 6)
        bg = cv2.normalize(bg, None, 40, 160, cv2.NORM_MINMAX)
        w, h = int(rng.integers(28, 40)), int(rng.integers(28, 40))
        obj = cv2.resize(rng.uniform(0, 255, (h // 4 + 1, w // 4 + 1, 3)).astype(np.float32), (w, h),
                         interpolation=cv2.INTER_NEAREST)  # fmt: skip
        obj[:, :, s % 3] = 255
        x0, y0 = rng.uniform(10, size - 50, 2)
        vx, vy = rng.uniform(-3, 3, 2)
        lines = []
        for f in range(n_frames):
            xi = int(round(np.clip(x0 + vx * f, 2, size - w - 2)))
            yi = int(round(np.clip(y0 + vy * f, 2, size - h - 2)))
            img = bg.copy()
            img[yi : yi + h, xi : xi + w] = obj
            cv2.imwrite(str(d / f"{f + 1:08d}.jpg"), cv2.cvtColor(img.astype(np.uint8), cv2.COLOR_RGB2BGR))
            lines.append(f"{xi + 1},{yi + 1},{w},{h}")  # 1-based x,y,w,h
        (d / "groundtruth.txt").write_text("\n".join(lines) + "\n")
    (base / "list.txt").write_text("\n".join(names) + "\n")
    return root


@pytest.fixture(autouse=True)
def one_thread() -> Iterator[None]:
    """One intra-op thread: on a shared 2-core machine two threads contend and run ~3x slower."""
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


@pytest.fixture(scope="module")
def data(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return make_got10k(tmp_path_factory.mktemp("got10k"))


def _log_rows(out: Path) -> list[dict[str, str]]:
    with (out / "log.csv").open(newline="") as f:
        return list(csv.DictReader(f))


def _state(path: Path) -> dict[str, torch.Tensor]:
    return torch.load(path, map_location="cpu", weights_only=True)


@pytest.mark.slow
def test_loss_falls_and_outputs(data: Path, tmp_path: Path) -> None:
    # lr 1e-2 (siamfc-pytorch's initial lr) so that 30 iterations make visible progress. bf16 only where the
    # CPU runs it natively: emulated (AVX2 only) these 30 iterations took 454 s against about 30 s.
    cfg = SiamFCTrainConfig(data=str(data), out=str(tmp_path / "run"), epochs=1, batch_size=8,
                            pairs_per_epoch=240, lr_start=1e-2, lr_end=1e-3, bf16=cpu_has_fast_bf16(), seed=0,
                            **FAST)  # fmt: skip
    result = train_siamfc(cfg)
    losses = np.array(result.losses)
    assert len(losses) == 30 and result.iteration == 30 and result.epoch == 1
    assert np.isfinite(losses).all()
    assert losses[-5:].mean() < 0.8 * losses[:5].mean(), losses.round(3)

    out = Path(cfg.out)
    assert SiamFCTrainConfig.from_json((out / "config.json").read_text()) == cfg
    rows = _log_rows(out)
    assert [int(r["iteration"]) for r in rows] == list(range(1, 31))
    assert np.allclose([float(r["loss"]) for r in rows], losses, atol=1e-5)
    for name in ("siamfc_e1", "siamfc_last"):
        assert json.loads((out / f"{name}.head.json").read_text()) == {"out_scale": 0.001, "out_bias": 0.0}
        net = load_siamfc(out / f"{name}.pth")  # strict siamfc-pytorch key layout
        assert net.head.out_scale == 1e-3 and net.head.out_bias == 0.0
    keys = set(_state(out / "siamfc_e1.pth"))
    assert "backbone.conv1.0.weight" in keys and all(k.startswith("backbone.conv") for k in keys)
    state = torch.load(out / "train_state.pt", map_location="cpu", weights_only=True)
    assert (state["epoch"], state["batch"], state["iteration"]) == (1, 0, 30)
    assert {"optimizer", "scheduler", "rng", "model", "config"} <= set(state)


def test_bf16_training_step_matches_fp32(data: Path, tmp_path: Path) -> None:
    # The bf16 autocast path on every CPU: one iteration on the same pairs (same seed), so the first loss
    # is the same batch through the same initial weights; bf16 keeps about 3 significant digits.
    losses = {}
    for bf16 in (False, True):
        cfg = SiamFCTrainConfig(data=str(data), out=str(tmp_path / f"bf16_{bf16}"), epochs=1, batch_size=4,
                                pairs_per_epoch=4, bf16=bf16, seed=3, **TINY)  # fmt: skip
        losses[bf16] = train_siamfc(cfg).losses
    assert len(losses[True]) == len(losses[False]) == 1
    assert np.isfinite(losses[True]).all()
    assert abs(losses[True][0] - losses[False][0]) < 0.02 * abs(losses[False][0]), losses


def test_resume_reproduces_uninterrupted_run(data: Path, tmp_path: Path) -> None:
    common = dict(data=str(data), batch_size=4, pairs_per_epoch=8, lr_start=1e-2, lr_end=1e-4, seed=3, **TINY)
    # uninterrupted: 2 epochs x 2 iterations
    full = train_siamfc(SiamFCTrainConfig(out=str(tmp_path / "full"), epochs=2, **common))
    assert full.iteration == 4
    # interrupted: 1 epoch, then resumed with epochs=2 but stopped mid-epoch, then resumed to the end
    part = tmp_path / "part"
    r1 = train_siamfc(SiamFCTrainConfig(out=str(part), epochs=1, **common))
    assert (r1.epoch, r1.iteration) == (1, 2)
    with pytest.raises(FileExistsError):
        train_siamfc(SiamFCTrainConfig(out=str(part), epochs=2, **common))
    r2 = train_siamfc(SiamFCTrainConfig(out=str(part), epochs=2, max_iterations=3, resume=True, **common))
    assert (r2.start_iteration, r2.iteration, r2.epoch) == (2, 3, 1)
    st = torch.load(part / "train_state.pt", map_location="cpu", weights_only=True)
    assert (st["epoch"], st["batch"], st["iteration"]) == (1, 1, 3)
    assert not (part / "siamfc_e2.pth").exists()
    r3 = train_siamfc(SiamFCTrainConfig(out=str(part), epochs=2, resume=True, **common))
    assert (r3.start_iteration, r3.iteration, r3.epoch) == (3, 4, 2)

    np.testing.assert_allclose(r1.losses + r2.losses + r3.losses, full.losses, rtol=1e-6)
    assert [r["loss"] for r in _log_rows(part)] == [r["loss"] for r in _log_rows(tmp_path / "full")]
    assert [r["lr"] for r in _log_rows(part)] == [r["lr"] for r in _log_rows(tmp_path / "full")]
    a, b = _state(tmp_path / "full" / "siamfc_e2.pth"), _state(part / "siamfc_e2.pth")
    assert a.keys() == b.keys()
    for k in a:
        torch.testing.assert_close(a[k], b[k], rtol=1e-6, atol=1e-7, msg=k)
    # epoch 1 used lr_start, epoch 2 lr_start * gamma with gamma from the 2-epoch schedule
    lrs = [float(r["lr"]) for r in _log_rows(part)]
    assert lrs[:2] == [1e-2, 1e-2] and np.allclose(lrs[2:], 1e-3)
    # bit for bit: the resumed run's final weights are the uninterrupted run's, and those of the code
    # before training had its own package
    digest = parameter_digest(load_siamfc(tmp_path / "full" / "siamfc_last.pth"))
    assert parameter_digest(load_siamfc(part / "siamfc_last.pth")) == digest
    check_pinned_digest(digest, "17591d2192345d194dc6b09f800f2cacb5b334898896036d4cd5c449136135ee")


def test_cli_train_siamfc(data: Path, tmp_path: Path) -> None:
    import argparse

    from htnn.commands import train as cmd

    parser = argparse.ArgumentParser()
    cmd.register(parser.add_subparsers(dest="command"))
    out = tmp_path / "cli"
    args = parser.parse_args(
        f"train siamfc --data {data} --out {out} --dataset got10k --epochs 1 --batch-size 2 "
        "--pairs-per-epoch 4 --max-iterations 1 --exemplar-size 95 --search-size 127 --no-progress "
        "--seed 1".split()
    )
    assert args.func(args) == 0
    assert len(_log_rows(out)) == 1
    assert (out / "siamfc_last.pth").is_file() and not (out / "siamfc_e1.pth").exists()
    # --init: start from those weights
    args = parser.parse_args(
        f"train siamfc --data {data} --out {tmp_path / 'cli2'} --epochs 1 --batch-size 2 --pairs-per-epoch 2 "
        f"--max-iterations 0 --no-progress --init {out / 'siamfc_last.pth'}".split()
    )
    assert args.func(args) == 0
    assert parameter_digest(load_siamfc(tmp_path / "cli2" / "siamfc_last.pth")) == parameter_digest(
        load_siamfc(out / "siamfc_last.pth")
    )


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@pytest.mark.slow
def test_ddp_two_cpu_processes_stay_in_sync(data: Path, tmp_path: Path) -> None:
    out, digests = tmp_path / "ddp", tmp_path / "digests"
    env = dict(os.environ, OMP_NUM_THREADS="1", GLOO_SOCKET_IFNAME="lo", PYTHONWARNINGS="ignore")
    cmd = [
        sys.executable, "-m", "torch.distributed.run", "--nproc_per_node", "2", "--master_addr", "127.0.0.1",
        "--master_port", str(_free_port()), "-m", "htnn.training.siamfc", "--data", str(data),
        "--out", str(out), "--epochs", "1", "--batch-size", "4", "--pairs-per-epoch", "16",
        "--max-iterations", "2", "--exemplar-size", "95", "--search-size", "127", "--device", "cpu",
        "--no-progress", "--seed", "2", "--param-digest-dir", str(digests),
    ]  # fmt: skip
    proc = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=240)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    d0, d1 = (digests / "rank0.sha256").read_text(), (digests / "rank1.sha256").read_text()
    assert d0 == d1  # parameters and BN statistics
    digest = d0.split()[-1]
    assert len(digest) == 64
    rows = _log_rows(out)  # rank 0 only: one row per iteration, not per process
    assert [int(r["iteration"]) for r in rows] == [1, 2]
    assert parameter_digest(load_siamfc(out / "siamfc_last.pth")) == digest
    # the weights moved away from the seed's initialisation
    init = train_siamfc(SiamFCTrainConfig(data=str(data), out=str(tmp_path / "init"), batch_size=4,
                                          pairs_per_epoch=4, max_iterations=0, seed=2, **TINY))  # fmt: skip
    assert init.iteration == 0
    assert parameter_digest(load_siamfc(tmp_path / "init" / "siamfc_last.pth")) != digest


def test_registry_and_fallback_reader_agree(data: Path) -> None:
    from htnn.training.sequences import _got10k_fallback, load_sequences

    seqs = load_sequences("got10k", data, "train")
    fallback = _got10k_fallback(data, "train")
    assert len(seqs) == len(fallback) == 4
    for a, b in zip(seqs, fallback, strict=True):
        assert a.name == b.name and len(a) == len(b) == 20
        np.testing.assert_array_equal(a.boxes, b.boxes)
