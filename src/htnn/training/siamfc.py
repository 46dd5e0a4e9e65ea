"""Training the SiamFC branch on exemplar-search pairs (paper appendix, after siamfc-pytorch).

Defaults are the paper's (:class:`~htnn.training.config.SiamFCTrainConfig`): 50 epochs, batch 64, SGD
(momentum 0.9, weight decay 5e-4), learning rate decaying exponentially per epoch from 1e-3 towards 1e-5
(``gamma = (1e-5 / 1e-3) ** (1 / epochs)``), class-balanced logistic loss (:mod:`htnn.training.losses`)
on the 15 x 15 responses of 127 / 239 crops (:mod:`htnn.training.transforms`).

Outputs in ``out``:

- ``siamfc_e{epoch}.pth`` after every epoch (1-based), the SiamNet state_dict in the siamfc-pytorch key
  layout, with the head sidecar ``siamfc_e{epoch}.head.json`` (``out_scale`` 1e-3, ``out_bias`` 0: the
  head has no learned bias); ``siamfc_last.pth`` (+ sidecar) when training stops. All load with
  :func:`htnn.siamfc.checkpoints.load_siamfc`.
- ``train_state.pt``: model, optimizer, scheduler, epoch, batch within the epoch, iteration and generator
  states, replaced atomically after every epoch, every ``state_every`` iterations, on Ctrl-C and at
  ``max_iterations``. ``resume=True`` continues from it; since every training pair is a pure function of
  ``(seed, epoch, index)``, a resumed run reproduces the uninterrupted one.
- ``config.json`` (the exact config) and ``log.csv`` (one row per iteration).

Distributed: launched by ``torchrun`` (``WORLD_SIZE > 1``) each process joins the process group (nccl on
CUDA, gloo on CPU), reads its share of every epoch's permutation, trains a DDP model (``batch_size`` is
the global batch, split evenly) and only rank 0 writes files; ``resume`` needs ``out`` on a filesystem
all processes see. Entry point (or ``-m htnn.cli train siamfc``)::

    torchrun --nproc_per_node 4 -m htnn.training.siamfc --data GOT10K_ROOT --out runs/siamfc
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import json
import logging
import sys
from collections.abc import Sequence as SequenceABC
from pathlib import Path
from typing import Any

import torch
import torch.distributed as dist
from torch import nn

from htnn.datasets.base import Sequence
from htnn.files import atomic_torch_save, atomic_write_text
from htnn.siamfc.checkpoints import head_sidecar_path, load_siamfc
from htnn.siamfc.head import SiamFCHead
from htnn.siamfc.network import SiamNet
from htnn.training.cli import add_config_arguments, config_from_args, run_and_report
from htnn.training.config import SiamFCTrainConfig
from htnn.training.device import Distributed, pick_device, setup_distributed
from htnn.training.losses import BalancedLoss
from htnn.training.pairs import PairDataset, pair_dataset
from htnn.training.resume import STATE_NAME, module_state, open_run, save_train_state, seed_everything
from htnn.training.sampling import EpochSampler, distributed_permutation, make_loader
from htnn.training.scaffold import (
    CONFIG_NAME,
    EPOCH_LOG_FIELDS,
    LOG_NAME,
    CsvLog,
    EpochHooks,
    Position,
    StepLog,
    TrainResult,
    parameter_digest,
    resume_position,
    run_epochs,
    saved_on_interrupt,
)
from htnn.training.transforms import SiamFCTrainTransform

__all__ = ["SiamFCTrainConfig", "train_siamfc", "init_weights", "build_dataset", "main"]

log = logging.getLogger(__name__)


def init_weights(net: nn.Module, scheme: str = "xavier") -> None:
    """siamfc-pytorch's ``ops.init_weights`` (Xavier-uniform convs, zero biases, BN 1/0); ``kaiming``
    uses Kaiming-normal (fan_out, ReLU) conv weights instead."""
    for m in net.modules():
        if isinstance(m, (nn.Conv2d, nn.Linear)):
            if scheme == "kaiming":
                nn.init.kaiming_normal_(m.weight, mode="fan_out", nonlinearity="relu")
            else:
                nn.init.xavier_uniform_(m.weight, 1.0)
            if m.bias is not None:
                nn.init.zeros_(m.bias)
        elif isinstance(m, nn.BatchNorm2d):
            nn.init.ones_(m.weight)
            nn.init.zeros_(m.bias)


def build_dataset(cfg: SiamFCTrainConfig, sequences: SequenceABC[Sequence] | None = None) -> PairDataset:
    """The pair dataset of ``cfg`` with SiamFC's augmentation (sequences loaded from ``cfg.data`` unless
    given)."""
    transform = SiamFCTrainTransform(
        exemplar_size=cfg.exemplar_size,
        search_size=cfg.search_size,
        crop_margin=cfg.crop_margin,
        context=cfg.context,
        max_stretch=cfg.max_stretch,
    )
    return pair_dataset(cfg, transform, sequences)


def _save_weights(net: nn.Module, path: Path, out_scale: float) -> None:
    atomic_torch_save(module_state(net), path)
    atomic_write_text(head_sidecar_path(path), json.dumps({"out_scale": out_scale, "out_bias": 0.0}) + "\n")


def train_siamfc(cfg: SiamFCTrainConfig, sequences: SequenceABC[Sequence] | None = None) -> TrainResult:
    """Run (or resume) the training described by ``cfg``; see the module docstring for the outputs."""
    device = pick_device(cfg.device)
    ctx = setup_distributed(device)
    try:
        return _train(cfg, sequences, device, ctx)
    finally:
        ctx.close()


def _check_same_position(pos: Position, ctx: Distributed, device: torch.device, out: Path) -> None:
    """Every process reads the resume state itself: they must all have found the same one."""
    here = torch.tensor([pos.epoch, pos.batch, pos.iteration], dtype=torch.int64, device=device)
    there = here.clone()
    dist.broadcast(there, src=0)
    if not torch.equal(here, there):
        raise RuntimeError(
            f"rank {ctx.rank} resumes at (epoch, batch, iteration) {here.tolist()} but rank 0 at "
            f"{there.tolist()}: {out} must be one folder shared by all processes"
        )


def _train(
    cfg: SiamFCTrainConfig, sequences: SequenceABC[Sequence] | None, device: torch.device, ctx: Distributed
) -> TrainResult:
    out = open_run(cfg, main=ctx.main)
    state_path = out / STATE_NAME
    if cfg.batch_size % ctx.world:
        raise ValueError(f"batch_size {cfg.batch_size} is not divisible by the {ctx.world} processes")
    per_rank = cfg.batch_size // ctx.world

    seed_everything(cfg.seed)
    dataset = build_dataset(cfg, sequences)
    sampler = EpochSampler(len(dataset), distributed_permutation(dataset, ctx.world, ctx.rank, cfg.seed))
    batches_per_epoch = len(sampler) // per_rank
    if batches_per_epoch < 1:
        raise ValueError(
            f"an epoch of {len(dataset)} pairs over {ctx.world} process(es) gives no full batch of "
            f"{per_rank}; raise pairs_per_epoch or lower batch_size"
        )

    net = SiamNet(head=SiamFCHead(out_scale=cfg.out_scale, out_bias=0.0))
    init_weights(net, cfg.init)
    if cfg.init_checkpoint:
        net.load_state_dict(load_siamfc(cfg.init_checkpoint).state_dict(), strict=True)
    net.to(device)
    optimizer = torch.optim.SGD(
        net.parameters(), lr=cfg.lr_start, momentum=cfg.momentum, weight_decay=cfg.weight_decay
    )
    scheduler = torch.optim.lr_scheduler.ExponentialLR(optimizer, gamma=cfg.gamma)
    criterion = BalancedLoss(cfg.r_pos, cfg.r_neg)

    pos, state = resume_position(cfg, state_path, net, optimizer, announce=ctx.main)
    if state is not None:
        scheduler.load_state_dict(state["scheduler"])
    if ctx.world > 1:
        _check_same_position(pos, ctx, device, out)
    # The schedule follows this run's epochs (a resumed run may extend the schedule).
    scheduler.gamma = cfg.gamma
    scheduler.base_lrs = [cfg.lr_start for _ in optimizer.param_groups]
    for group in optimizer.param_groups:
        group["lr"] = cfg.lr_at_epoch(pos.epoch)
        group["initial_lr"] = cfg.lr_start
    scheduler.last_epoch = pos.epoch
    scheduler._last_lr = [g["lr"] for g in optimizer.param_groups]  # noqa: SLF001

    model: nn.Module = net
    if ctx.world > 1:
        model = nn.parallel.DistributedDataParallel(
            net, device_ids=[device.index] if device.type == "cuda" else None
        )
    csv_log = None
    if ctx.main:
        atomic_write_text(out / CONFIG_NAME, cfg.to_json() + "\n")
        csv_log = CsvLog(out / LOG_NAME, EPOCH_LOG_FIELDS, pos.iteration)

    def save_state() -> None:
        if ctx.main:
            entries = dataclasses.asdict(pos)  # epoch, batch, iteration
            save_train_state(
                state_path,
                net,
                optimizer,
                cfg,
                scheduler=scheduler.state_dict(),
                **entries,
                world_size=ctx.world,
            )

    autocast: Any = (
        (lambda: torch.autocast(device.type, dtype=torch.bfloat16)) if cfg.bf16 else contextlib.nullcontext
    )

    def step(batch: tuple[torch.Tensor, torch.Tensor]) -> float:
        z = batch[0].to(device, non_blocking=True)
        x = batch[1].to(device, non_blocking=True)
        with autocast():
            responses = model(z, x)
        loss = criterion(responses)
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        optimizer.step()
        return ctx.mean(loss.detach())

    def end_epoch(done: int) -> None:
        scheduler.step()
        if ctx.main:
            _save_weights(net, out / f"siamfc_e{done}.pth", cfg.out_scale)
            log.info(
                "epoch %d done (iteration %d), checkpoint %s",
                done,
                pos.iteration,
                out / f"siamfc_e{done}.pth",
            )

    loader = make_loader(dataset, per_rank, sampler, cfg.num_workers, device)
    hooks = EpochHooks(lambda epoch: optimizer.param_groups[0]["lr"], step, end_epoch, save_state)
    net.train()
    with StepLog(csv_log) as steps, saved_on_interrupt(save_state, state_path, ctx.main):
        run_epochs(cfg, loader, sampler, pos, steps, per_rank, hooks, progress=cfg.progress and ctx.main)

    final = out / "siamfc_last.pth"
    ctx.broadcast_buffers(net)
    if ctx.main:
        _save_weights(net, final, cfg.out_scale)
    if cfg.param_digest_dir:
        ddir = Path(cfg.param_digest_dir)
        ddir.mkdir(parents=True, exist_ok=True)
        text = f"parameters {parameter_digest(net, buffers=False)}\nall {parameter_digest(net)}\n"
        (ddir / f"rank{ctx.rank}.sha256").write_text(text)
    if ctx.world > 1:
        dist.barrier()
    return steps.result(out, pos.epoch, pos.iteration, final)


def main(argv: list[str] | None = None) -> int:
    """``python -m htnn.training.siamfc`` (the torchrun entry point): the flags of ``htnn train siamfc``."""
    parser = argparse.ArgumentParser(
        prog="python -m htnn.training.siamfc", description=__doc__.splitlines()[0]
    )
    add_config_arguments(parser, SiamFCTrainConfig)
    return run_and_report(train_siamfc, config_from_args(SiamFCTrainConfig, parser.parse_args(argv)))


if __name__ == "__main__":
    sys.exit(main())
