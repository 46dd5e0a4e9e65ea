"""Fine-tuning the NanoTrack v2 branch from its checkpoint on exemplar-search pairs (the published recipe).

The network is :class:`htnn.nanotrack.network.NanoTrackV2`, the module the inference port folds, loaded
from the bundled ``nanotrackv2.pth`` (or ``init_checkpoint``) with its batch norms kept. Pairs come from
the shared :class:`htnn.training.pairs.PairDataset` (``negative_pairs`` of them negative), cropped and
labelled by :class:`htnn.training.nanotrack_targets.NanoTrackPairTransform`; the loss is
:func:`htnn.training.nanotrack_losses.nanotrack_loss`. The loop is the scaffold's :func:`run_epochs`
(seeded, resumable mid-epoch, ``log.csv``, progress bar); defaults follow ``configv2.yaml`` and the
published training code (:class:`~htnn.training.config.NanoTrackTrainConfig`):

- SGD, momentum 0.9, weight decay 1e-4, the gradient norm clipped at 10; per-epoch learning rate
  :meth:`NanoTrackTrainConfig.lr_at_epoch` (warm-up, then log-linear decay);
- the backbone frozen, its batch norms in eval mode (their statistics stay the checkpoint's), the head's in
  training mode; with ``train_layers`` = N > 0 the backbone's last N blocks train from epoch
  ``train_layers_epoch`` on, at ``backbone_lr_factor`` times the head's rate, their batch norms in training
  mode (the published recipe: all nine blocks from epoch 10 at a tenth of the rate).

Outputs in ``out``, laid out like the published folder so that ``htnn track --tracker nanotrack --weights
OUT`` runs the fine-tuned network in every engine:

- ``nanotrackv2.pth`` at the end and ``nanotrack_e{epoch}.pth`` after every epoch (1-based): the published
  key layout (:func:`htnn.nanotrack.export.save_checkpoint`; the unused ``neck`` tensors carried over from
  the starting checkpoint);
- ``nanotrack_backbone_sim.onnx`` and ``nanotrack_head_sim.onnx`` exported from the final checkpoint
  (:func:`htnn.nanotrack.export.export_onnx`), checked against the torch port through ``cv2.dnn``;
- ``train_state.pt`` (resume: every pair is a pure function of ``(seed, epoch, index)``, so a resumed run
  reproduces the uninterrupted one bit for bit), ``config.json`` and ``log.csv``.

One process (no torchrun); ``device`` cuda trains on one GPU.
"""

from __future__ import annotations

import dataclasses
import logging
from collections.abc import Sequence as SequenceABC
from pathlib import Path

import torch
from torch import nn

from htnn.datasets.base import Sequence
from htnn.nanotrack.export import export_error, export_onnx, save_checkpoint
from htnn.nanotrack.network import NanoTrackV2, network_state, read_checkpoint
from htnn.nanotrack.weights import bundled_weights, weights_in
from htnn.training.config import NanoTrackTrainConfig
from htnn.training.nanotrack_losses import nanotrack_loss
from htnn.training.nanotrack_targets import NanoTrackPairTransform
from htnn.training.pairs import PairDataset, pair_dataset
from htnn.training.resume import module_state, save_train_state
from htnn.training.sampling import seeded_sampler
from htnn.training.scaffold import (
    EpochHooks,
    TrainResult,
    resume_position,
    run_single_process,
    start_run,
)

__all__ = [
    "NanoTrackTrainConfig",
    "EXPORT_TOLERANCE",
    "build_nanotrack_dataset",
    "starting_state",
    "set_trainable",
    "published_state",
    "batch_loss",
    "mean_loss",
    "train_nanotrack",
]

log = logging.getLogger(__name__)

#: The largest relative difference allowed between the exported graphs (under cv2.dnn) and the torch port.
EXPORT_TOLERANCE = 1e-4

Batch = tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]


def build_nanotrack_dataset(
    cfg: NanoTrackTrainConfig, sequences: SequenceABC[Sequence] | None = None
) -> PairDataset:
    """The pair dataset of ``cfg`` (sequences loaded from ``cfg.data`` unless given)."""
    return pair_dataset(cfg, NanoTrackPairTransform(cfg), sequences, negative_fraction=cfg.negative_pairs)


def starting_state(cfg: NanoTrackTrainConfig) -> dict[str, torch.Tensor]:
    """Every tensor of the checkpoint the run starts from (``init_checkpoint``, else the bundled one)."""
    return read_checkpoint(cfg.init_checkpoint or bundled_weights().checkpoint)


def _trained_blocks(net: NanoTrackV2, count: int) -> list[nn.Module]:
    """The backbone's last ``count`` blocks (of the nine in ``backbone.features``)."""
    blocks = list(net.backbone.features)
    return blocks[len(blocks) - count :] if count else []


def set_trainable(net: NanoTrackV2, backbone_blocks: int) -> None:
    """Training mode for the head; the backbone frozen with its batch norms in eval mode, except its last
    ``backbone_blocks`` blocks, which train (batch norms in training mode)."""
    net.train()
    net.backbone.eval()
    net.backbone.requires_grad_(False)
    for block in _trained_blocks(net, backbone_blocks):
        block.train()
        block.requires_grad_(True)


def published_state(net: NanoTrackV2, start: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
    """``net``'s tensors in the key layout (and order) of the starting checkpoint ``start``: its backbone
    and head replaced by ``net``'s, the rest (the unused ``neck``) kept."""
    trained = module_state(net)
    unknown = sorted(set(trained) - set(start))
    if unknown:
        raise KeyError(f"the network has tensors the starting checkpoint lacks: {unknown[:5]}")
    return {k: trained.get(k, v) for k, v in start.items()}


def batch_loss(
    net: nn.Module, batch: Batch, cfg: NanoTrackTrainConfig, device: torch.device
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """(total, classification, regression) loss of ``net`` on one collated batch of pairs."""
    z, x, labels, targets = (t.to(device) for t in batch)
    logits, distances = net(z, x)
    return nanotrack_loss(logits, distances, labels, targets, cfg.cls_weight, cfg.loc_weight)


@torch.no_grad()
def mean_loss(
    net: nn.Module,
    dataset: PairDataset,
    cfg: NanoTrackTrainConfig,
    count: int,
    epoch: int = 0,
    device: torch.device | str = "cpu",
) -> tuple[float, float, float]:
    """(total, classification, regression) loss in eval mode on the first ``count`` pairs of ``epoch``,
    in batches of ``cfg.batch_size`` (the mean of the batches' losses): a fixed yardstick for comparing
    two networks on the same pairs. ``net``'s mode is restored afterwards."""
    modes = {m: m.training for m in net.modules()}
    net.eval()
    totals = torch.zeros(3, dtype=torch.float64)
    starts = range(0, count, cfg.batch_size)
    for start in starts:
        items = [
            dataset[dataset.global_index(epoch, i)] for i in range(start, min(count, start + cfg.batch_size))
        ]
        batch = tuple(torch.stack(column) for column in zip(*items, strict=True))
        totals += torch.tensor([float(v) for v in batch_loss(net, batch, cfg, torch.device(device))])
    for module, training in modes.items():
        module.training = training
    return tuple(float(v) for v in totals / max(1, len(starts)))  # type: ignore[return-value]


def _optimizer(net: NanoTrackV2, cfg: NanoTrackTrainConfig) -> torch.optim.SGD:
    """SGD over the head and the backbone blocks that may train (their rate set per epoch)."""
    groups = [{"params": list(net.ban_head.parameters())}]
    blocks = _trained_blocks(net, cfg.train_layers)
    if blocks:
        groups.append({"params": [p for block in blocks for p in block.parameters()]})
    return torch.optim.SGD(groups, lr=cfg.lr_start, momentum=cfg.momentum, weight_decay=cfg.weight_decay)


def _set_learning_rates(optimizer: torch.optim.Optimizer, cfg: NanoTrackTrainConfig, epoch: int) -> float:
    """Set the head's rate of ``epoch`` (and the backbone blocks', ``backbone_lr_factor`` times it); return
    the head's."""
    lr = cfg.lr_at_epoch(epoch)
    optimizer.param_groups[0]["lr"] = lr
    for group in optimizer.param_groups[1:]:
        group["lr"] = lr * cfg.backbone_lr_factor
    return lr


def train_nanotrack(cfg: NanoTrackTrainConfig, sequences: SequenceABC[Sequence] | None = None) -> TrainResult:
    """Run (or resume) the fine-tuning described by ``cfg``; see the module docstring for the outputs."""
    device, out, state_path = start_run(cfg)
    dataset = build_nanotrack_dataset(cfg, sequences)
    sampler = seeded_sampler(len(dataset), cfg.batch_size, cfg.seed)
    if cfg.train_layers and cfg.train_layers_epoch >= cfg.epochs:
        log.warning(
            "train_layers %d never trains: train_layers_epoch %d is past the last epoch (%d epochs)",
            cfg.train_layers,
            cfg.train_layers_epoch,
            cfg.epochs,
        )

    start = starting_state(cfg)
    net = NanoTrackV2()
    net.load_state_dict(network_state(start), strict=True)
    net.to(device)
    optimizer = _optimizer(net, cfg)
    pos, _ = resume_position(cfg, state_path, net, optimizer)

    def save_state() -> None:
        save_train_state(state_path, net, optimizer, cfg, **dataclasses.asdict(pos))

    def start_epoch(epoch: int) -> float:
        set_trainable(net, cfg.train_layers if epoch >= cfg.train_layers_epoch else 0)
        return _set_learning_rates(optimizer, cfg, epoch)

    def step(batch: Batch) -> float:
        loss, _, _ = batch_loss(net, batch, cfg, device)
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        if cfg.clip > 0:
            params = [p for group in optimizer.param_groups for p in group["params"]]
            torch.nn.utils.clip_grad_norm_(params, cfg.clip)
        optimizer.step()
        return float(loss.detach())

    def end_epoch(done: int) -> None:
        path = save_checkpoint(published_state(net, start), out / f"nanotrack_e{done}.pth", done)
        log.info("epoch %d done (iteration %d), checkpoint %s", done, pos.iteration, path)

    hooks = EpochHooks(start_epoch, step, end_epoch, save_state)
    steps = run_single_process(cfg, dataset, sampler, pos, hooks, device, out, "nanotrack epoch")

    final = _write_weights_folder(net, start, out, pos.epoch)
    return steps.result(out, pos.epoch, pos.iteration, final)


def _write_weights_folder(net: NanoTrackV2, start: dict[str, torch.Tensor], out: Path, epoch: int) -> Path:
    """The published folder layout in ``out``: the final checkpoint and the ONNX pair exported from it,
    checked against the torch port under cv2.dnn (the default engine)."""
    weights = weights_in(out)
    save_checkpoint(published_state(net, start), weights.checkpoint, epoch)
    export_onnx(weights)
    error = export_error(weights, "opencv")
    if error > EXPORT_TOLERANCE:
        raise RuntimeError(
            f"the exported ONNX graphs in {out} differ from the torch network by {error:.2e} (relative), "
            f"more than {EXPORT_TOLERANCE:.0e}"
        )
    log.info("weights folder %s: checkpoint and ONNX pair (largest relative difference %.1e)", out, error)
    return weights.checkpoint
