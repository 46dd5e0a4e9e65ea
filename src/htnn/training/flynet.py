"""Training FlyNet (paper appendix, "Training details for feature branches").

Recipe: random exemplar/search pairs from GOT-10k-train (:class:`htnn.training.pairs.PairDataset`); the
exemplar is the 127-pixel context crop of the target (SiamFC context 0.5), the search crop (255 pixels, 2x
the exemplar's context side) is randomly translated by up to ``max_translation`` search-crop pixels per
axis and stretched by ``1 + U(-max_stretch, max_stretch)``; the label is SiamFC's logistic label (positive
within an L1 radius ``r_pos`` / 8 cells) centred at the displaced target on the 17 x 17 map; the loss is
SiamFC's class-balanced BCE (:func:`htnn.training.losses.balanced_bce_loss`). SGD, momentum 0.9, weight
decay 5e-4, lr 1e-3 decaying exponentially per epoch towards 1e-5 (``lr_start * gamma ** epoch``), batch
64, 10 epochs (:class:`~htnn.training.config.FlyNetTrainConfig`).

Outputs in ``out`` (as SiamFC training): ``flynet_e{epoch}.pth`` + ``.json`` after every epoch,
``flynet_last.pth`` + ``.json`` at the end (load with :func:`htnn.trackers.flynet.load_flynet`),
``train_state.pt`` (resume; every item is a pure function of ``(seed, epoch, index)``, so a resumed run
reproduces the uninterrupted one), ``config.json`` and ``log.csv``.
"""

from __future__ import annotations

import dataclasses
import logging
from collections.abc import Sequence as SequenceABC

import numpy as np
import torch
from numpy.random import Generator

from htnn.datasets.base import Sequence
from htnn.siamfc.branch import SiamFCParams
from htnn.siamfc.crops import context_size, crop_and_resize
from htnn.trackers.flynet import FlyNet, FlyNetConfig, load_flynet, pair_vectors, save_flynet
from htnn.training.config import FlyNetTrainConfig
from htnn.training.losses import balanced_bce_loss, logistic_labels
from htnn.training.pairs import PairDataset, pair_dataset
from htnn.training.resume import save_train_state
from htnn.training.sampling import seeded_sampler
from htnn.training.scaffold import (
    EpochHooks,
    TrainResult,
    resume_position,
    run_single_process,
    start_run,
)
from htnn.training.transforms import Box, Image, box_center_yx

__all__ = ["FlyNetTrainConfig", "FlyNetPairTransform", "build_flynet_dataset", "train_flynet"]

log = logging.getLogger(__name__)


class FlyNetPairTransform:
    """Pair transform ``(rng, image_z, image_x, box_z, box_x) -> (pair vector, label map)`` of a run config
    (its context, stretch, translation, label radii and projection seed).

    The exemplar is the context crop of ``box_z`` resized to 127; the search crop of side
    ``x_sz * stretch`` (x_sz = 255/127 of the exemplar's context side for ``box_x``) is centred
    ``t`` search-crop pixels away from the target, ``t ~ U(-max_translation, max_translation)^2``, so the
    target sits at ``-t / stretch`` pixels, i.e. ``-t / (stretch * 8)`` cells, from the map centre.
    """

    def __init__(self, cfg: FlyNetTrainConfig) -> None:
        self.cfg = cfg
        self.net_config = FlyNetConfig(seed=cfg.projection_seed)
        self.total_stride = SiamFCParams().total_stride  # what FlyNetTracker decodes the map with (8)

    def __call__(
        self, rng: Generator | None, image_z: Image, image_x: Image, box_z: Box, box_x: Box
    ) -> tuple[torch.Tensor, torch.Tensor]:
        rng = rng if rng is not None else np.random.default_rng()
        run, c = self.cfg, self.net_config
        cz = box_center_yx(box_z)
        z_sz = context_size((float(box_z[3]), float(box_z[2])), run.context)
        z = crop_and_resize(image_z, cz, z_sz, c.exemplar_sz)
        cx = box_center_yx(box_x)
        x_sz = context_size((float(box_x[3]), float(box_x[2])), run.context) * c.instance_sz / c.exemplar_sz
        t = rng.uniform(-run.max_translation, run.max_translation, 2)  # search-crop pixels
        stretch = 1.0 + rng.uniform(-run.max_stretch, run.max_stretch)
        centre = cx + t * x_sz / c.instance_sz
        x = crop_and_resize(image_x, centre, x_sz * stretch, c.instance_sz)
        vec = pair_vectors(z, x[None], c)[0]
        shift = -t / (stretch * self.total_stride)
        labels = logistic_labels(
            c.response_sz, c.response_sz, run.r_pos, run.r_neg, self.total_stride,
            center=(float(shift[0]), float(shift[1])),
        )  # fmt: skip
        return torch.from_numpy(vec), labels[None]


def build_flynet_dataset(
    cfg: FlyNetTrainConfig, sequences: SequenceABC[Sequence] | None = None
) -> PairDataset:
    """The pair dataset of ``cfg`` with FlyNet's translated search crops (sequences loaded from
    ``cfg.data`` unless given)."""
    return pair_dataset(cfg, FlyNetPairTransform(cfg), sequences)


def train_flynet(cfg: FlyNetTrainConfig, sequences: SequenceABC[Sequence] | None = None) -> TrainResult:
    """Run (or resume) FlyNet training (paper appendix); see the module docstring for the outputs."""
    device, out, state_path = start_run(cfg)
    dataset = build_flynet_dataset(cfg, sequences)
    sampler = seeded_sampler(len(dataset), cfg.batch_size, cfg.seed)

    net = (
        load_flynet(cfg.init_checkpoint)
        if cfg.init_checkpoint
        else FlyNet(FlyNetConfig(seed=cfg.projection_seed))
    )
    net.to(device)
    optimizer = torch.optim.SGD(
        net.parameters(), lr=cfg.lr_start, momentum=cfg.momentum, weight_decay=cfg.weight_decay
    )
    pos, _ = resume_position(cfg, state_path, net, optimizer)

    def save_state() -> None:
        save_train_state(state_path, net, optimizer, cfg, **dataclasses.asdict(pos))

    def start_epoch(epoch: int) -> float:
        lr = cfg.lr_at_epoch(epoch)
        for group in optimizer.param_groups:
            group["lr"] = lr
        return lr

    def step(batch: tuple[torch.Tensor, torch.Tensor]) -> float:
        logits = net(batch[0].to(device))
        loss = balanced_bce_loss(logits, batch[1].to(device))
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        optimizer.step()
        return float(loss.detach())

    def end_epoch(done: int) -> None:
        path = save_flynet(net, out / f"flynet_e{done}.pth", {"epoch": done, "iteration": pos.iteration})
        log.info("epoch %d done (iteration %d), checkpoint %s", done, pos.iteration, path)

    hooks = EpochHooks(start_epoch, step, end_epoch, save_state)
    net.train()
    steps = run_single_process(cfg, dataset, sampler, pos, hooks, device, out, "flynet epoch")

    final = save_flynet(net, out / "flynet_last.pth", {"epoch": pos.epoch, "iteration": pos.iteration})
    return steps.result(out, pos.epoch, pos.iteration, final)
