"""``htnn train MODEL ...``: train the SiamFC branch or the FlyNet / HSTNN baselines, fine-tune NanoTrack.

Each model's flags are built from its config dataclass (:mod:`htnn.training.config`); torch and the
trainer are imported only when a training command runs, so building the parser stays cheap.
"""

from __future__ import annotations

import argparse
import functools
import importlib
from dataclasses import dataclass

from htnn.training.cli import add_config_arguments, config_from_args, run_and_report
from htnn.training.config import (
    FlyNetTrainConfig,
    HSTNNTrainConfig,
    NanoTrackTrainConfig,
    RunConfig,
    SiamFCTrainConfig,
)

__all__ = ["register", "TRAINERS", "Trainer"]


@dataclass(frozen=True)
class Trainer:
    """A ``htnn train`` model: its config, the function that trains it (imported when it runs), its help."""

    config: type[RunConfig]
    function: str  # "module:function"
    help: str
    description: str


#: The models of ``htnn train``, in help order.
TRAINERS: dict[str, Trainer] = {
    "siamfc": Trainer(
        SiamFCTrainConfig,
        "htnn.training.siamfc:train_siamfc",
        "train the SiamFC feature branch on exemplar-search pairs",
        "Train SiamFC (paper appendix, siamfc-pytorch recipe): SGD with momentum 0.9, weight decay 5e-4, "
        "lr 1e-3 decaying exponentially towards 1e-5, batch 64, class-balanced logistic loss. Writes "
        "OUT/siamfc_e{epoch}.pth (+ .head.json), OUT/siamfc_last.pth, OUT/train_state.pt, OUT/config.json, "
        "OUT/log.csv. For several processes: torchrun --nproc_per_node N -m htnn.training.siamfc ...",
    ),
    "flynet": Trainer(
        FlyNetTrainConfig,
        "htnn.training.flynet:train_flynet",
        "train the FlyNet feature branch (paper appendix)",
        "Train FlyNet (sparse projection + winner-take-all + MLP): random translations of the search crop, "
        "labels at the displaced target, class-balanced BCE, SGD momentum 0.9, weight decay 5e-4, "
        "lr 1e-3 -> 1e-5 exponential, batch 64, 10 epochs. Writes OUT/flynet_e{epoch}.pth (+ .json), "
        "OUT/flynet_last.pth, OUT/train_state.pt, OUT/config.json, OUT/log.csv.",
    ),
    "nanotrack": Trainer(
        NanoTrackTrainConfig,
        "htnn.training.nanotrack:train_nanotrack",
        "fine-tune the NanoTrack v2 branch from its checkpoint",
        "Fine-tune NanoTrack v2 from the bundled nanotrackv2.pth (or --init FILE) with the published recipe: "
        "point labels (positive in the target's central ellipse), cross-entropy + linear IoU loss, SGD "
        "momentum 0.9, weight decay 1e-4, clipping 10, warm-up 0.001 -> 0.005 then log decay to 0.0005, "
        "batch 32, 20% negative pairs; the backbone frozen unless --train-layers N. Writes a folder laid out "
        "like the published one (OUT/nanotrackv2.pth, OUT/nanotrack_backbone_sim.onnx, "
        "OUT/nanotrack_head_sim.onnx: htnn track --tracker nanotrack --weights OUT), "
        "OUT/nanotrack_e{epoch}.pth, OUT/train_state.pt, OUT/config.json, OUT/log.csv.",
    ),
    "hstnn": Trainer(
        HSTNNTrainConfig,
        "htnn.training.hstnn:train_hstnn",
        "train the HSTNN temporal head on a frozen SiamFC (paper appendix)",
        "Train the HSTNN temporal head (ConvGRU + ConvLIF, 1x1 fusion) on contiguous 8-frame segments with "
        "a frozen SiamFC: Gaussian targets (sigma 2 cells) on the 85 x 85 grid, cross-entropy + 0.1 x "
        "soft-argmax centre loss, AdamW lr 1e-3, weight decay 1e-4, clipping 10, batch 4, 200 iterations. "
        "Writes OUT/hstnn_it{N}.pth, OUT/hstnn_last.pth, OUT/train_state.pt, OUT/config.json, OUT/log.csv.",
    ),
}


def _run(trainer: Trainer, args: argparse.Namespace) -> int:
    module, function = trainer.function.split(":")
    train = getattr(importlib.import_module(module), function)
    return run_and_report(train, config_from_args(trainer.config, args))


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add ``train`` with one sub-subcommand per entry of :data:`TRAINERS`."""
    parser = subparsers.add_parser(
        "train", help=f"train a model ({', '.join(TRAINERS)})", description=__doc__.splitlines()[0]
    )
    models = parser.add_subparsers(dest="model", metavar="MODEL")
    for name, trainer in TRAINERS.items():
        p = models.add_parser(name, help=trainer.help, description=trainer.description)
        add_config_arguments(p, trainer.config)
        p.set_defaults(func=functools.partial(_run, trainer))

    def _no_model(_: argparse.Namespace) -> int:
        parser.print_help()
        return 2

    parser.set_defaults(func=_no_model)
