"""What defines a training run: one dataclass per trainer, written to the run's ``config.json``.

Every field is declared once with :func:`htnn.training.cli.option`, which keeps its default and its help
text together; the ``htnn train`` flags are built from these declarations. Fields shared by the trainers
live in the base classes: :class:`RunConfig` (data, output, seed, device, ...) and :class:`PairRunConfig`
(epochs of exemplar-search pairs, SGD with momentum, a learning rate decaying exponentially per epoch:
SiamFC, FlyNet and NanoTrack, the last after a warm-up). This module imports neither torch nor the
trainers, so that building the command line costs nothing.
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, ClassVar, Literal, TypeVar

from htnn.training.cli import option

if TYPE_CHECKING:
    import numpy as np

__all__ = [
    "RunConfig",
    "PairRunConfig",
    "LogisticPairRunConfig",
    "SiamFCTrainConfig",
    "FlyNetTrainConfig",
    "NanoTrackTrainConfig",
    "HSTNNTrainConfig",
]

R = TypeVar("R", bound="RunConfig")

OUT_HELP = "output folder: checkpoints, train_state.pt (resume), config.json, log.csv"
EPOCHS_HELP = "epochs in the whole schedule (the learning-rate decay spans them)"


@dataclass
class RunConfig:
    """The fields of every training run: where the data is and goes, the seed, the device."""

    #: Fields that may change between a run and its resumption without changing what is computed.
    RESUME_FREE: ClassVar[frozenset[str]] = frozenset(
        {"epochs", "max_iterations", "resume", "num_workers", "progress", "state_every", "out", "data"}
    )

    data: str = option("", "dataset root (GOT-10k: the folder holding train/)", required=True, metavar="DIR")
    out: str = option("", OUT_HELP, required=True, metavar="DIR")
    dataset: str = option("got10k", "dataset name in the dataset registry (got10k, otb, lasot, ...)")
    subset: str | None = option("train", "split passed to split-aware loaders (GOT-10k: train, val, test)")
    seed: int = option(
        0,
        "seeds the initial weights, the sampling and the augmentation (each training item is a pure "
        "function of the seed and its index, so a resumed run repeats an uninterrupted one)",
    )
    num_workers: int = option(0, "DataLoader worker processes (per training process)", flag="--workers")
    resume: bool = option(False, "continue from OUT/train_state.pt where it exists")
    device: Literal["auto", "cpu", "cuda"] = option("auto", "where to train (auto: CUDA when available)")
    progress: bool = option(True, "show tqdm progress bars")

    def to_json(self) -> str:
        """The config as sorted, indented JSON (the run's ``config.json``)."""
        return json.dumps(dataclasses.asdict(self), indent=2, sort_keys=True)

    @classmethod
    def from_json(cls: type[R], text: str) -> R:
        """The config of a ``config.json``; keys this class does not know are ignored."""
        data: dict[str, Any] = json.loads(text)
        names = {f.name for f in dataclasses.fields(cls)}
        return cls(**{k: v for k, v in data.items() if k in names})


@dataclass
class PairRunConfig(RunConfig):
    """Epochs of random exemplar/search pairs (:class:`htnn.training.pairs.PairDataset`), SGD with
    momentum, the learning rate of epoch ``e`` (0-based) ``lr_start * gamma ** e`` with
    ``gamma = (lr_end / lr_start) ** (1 / epochs)``."""

    epochs: int = option(50, EPOCHS_HELP)
    batch_size: int = option(
        64, "pairs per optimizer step (under torchrun the global batch, split evenly over the processes)"
    )
    lr_start: float = option(1e-3, "learning rate of the first epoch")
    lr_end: float = option(1e-5, "learning rate the exponential per-epoch decay heads to")
    momentum: float = option(0.9, "SGD momentum")
    weight_decay: float = option(5e-4, "SGD weight decay")
    max_frame_gap: int = option(100, "largest frame distance between the two frames of a pair")
    pairs_per_seq: int = option(1, "pairs per sequence per epoch (the epoch length unless --pairs-per-epoch)")
    pairs_per_epoch: int | None = option(
        None, "epoch length in pairs, overriding --pairs-per-seq (unset: pairs-per-seq x sequences)"
    )
    noise_filter: bool = option(
        True, "drop siamfc-pytorch's noisy frames: tiny, huge, extreme-aspect or mostly occluded boxes"
    )
    max_stretch: float = option(0.05, "random scale jitter: crops are stretched by 1 + U(-s, s)")
    context: float = option(0.5, "SiamFC context amount p = context (w + h) around the target")
    max_iterations: int | None = option(
        None, "stop after this many optimizer steps in total (unset: run every epoch)"
    )
    init_checkpoint: str | None = option(
        None, "start from the weights in this checkpoint instead of a fresh initialisation", flag="--init",
        metavar="FILE",
    )  # fmt: skip
    state_every: int = option(0, "also write the resume state every N iterations (0: after each epoch only)")

    def __post_init__(self) -> None:
        if self.epochs < 1 or self.batch_size < 1:
            raise ValueError(f"epochs and batch_size must be >= 1, got {self.epochs}, {self.batch_size}")
        if not (self.lr_start > 0 and self.lr_end > 0):
            raise ValueError(f"learning rates must be positive, got {self.lr_start} -> {self.lr_end}")
        if self.max_stretch < 0:
            raise ValueError(f"max_stretch must be non-negative, got {self.max_stretch}")
        if self.max_iterations is not None and self.max_iterations < 0:
            raise ValueError(f"max_iterations must be >= 0, got {self.max_iterations}")

    @property
    def gamma(self) -> float:
        """Per-epoch learning-rate factor: (lr_end / lr_start) ** (1 / epochs)."""
        return (self.lr_end / self.lr_start) ** (1.0 / self.epochs)

    def lr_at_epoch(self, epoch: int) -> float:
        """Learning rate of 0-based ``epoch``: lr_start * gamma ** epoch."""
        return self.lr_start * self.gamma**epoch


@dataclass
class LogisticPairRunConfig(PairRunConfig):
    """Pairs labelled with SiamFC's logistic response map: positive within ``r_pos`` of the target, ignored up
    to ``r_neg`` (:func:`htnn.training.losses.logistic_labels`): SiamFC and FlyNet."""

    r_pos: float = option(16.0, "label radius in search-crop pixels: positive within this L1 distance")
    r_neg: float = option(0.0, "label radius in search-crop pixels: ignored (0.5) up to this distance")


@dataclass
class SiamFCTrainConfig(LogisticPairRunConfig):
    """A SiamFC training run (paper appendix, siamfc-pytorch's recipe): 50 epochs of batch 64, class-balanced
    logistic loss on the 15 x 15 responses of 127 / 239 crops (:mod:`htnn.training.transforms`)."""

    out: str = option("runs/siamfc", OUT_HELP, required=True, metavar="DIR")
    exemplar_size: int = option(127, "exemplar crop side in pixels")
    search_size: int = option(239, "search crop side in pixels (239: 15 x 15 responses, 255: 17 x 17)")
    crop_margin: int = option(8, "slack of the centre and random crops; translation jitter +-margin/2 px")
    out_scale: float = option(1e-3, "factor of the head's cross-correlation output")
    bf16: bool = option(False, "bfloat16 autocast of the forward passes (the loss stays float32)")
    init: Literal["xavier", "kaiming"] = option(
        "xavier", "weight initialisation: xavier (siamfc-pytorch) or kaiming (normal, fan-out)",
        flag="--init-scheme",
    )  # fmt: skip
    param_digest_dir: str | None = option(
        None, "every process writes rank{r}.sha256 of its final parameters here (checks DDP processes agree)",
        metavar="DIR",
    )  # fmt: skip

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.init not in ("xavier", "kaiming"):
            raise ValueError(f"init must be 'xavier' or 'kaiming', got {self.init!r}")
        if (self.search_size - self.exemplar_size) % 8:
            raise ValueError(
                f"search_size - exemplar_size must be a multiple of the stride 8, "
                f"got {self.search_size} - {self.exemplar_size}"
            )


@dataclass
class FlyNetTrainConfig(LogisticPairRunConfig):
    """A FlyNet training run (paper appendix, "Training details for feature branches"): 10 epochs of batch
    64; the search crop is translated by up to ``max_translation`` pixels and the label follows it."""

    out: str = option("runs/flynet", OUT_HELP, required=True, metavar="DIR")
    epochs: int = option(10, EPOCHS_HELP)
    projection_seed: int = option(0, "seed of the fixed sparse binary projection (saved with the model)")
    max_translation: float = option(
        48.0, "largest random translation of the search crop per axis, in search-crop pixels (6 cells)"
    )

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.max_translation < 0:
            raise ValueError(f"max_translation must be non-negative, got {self.max_translation}")


@dataclass
class NanoTrackTrainConfig(PairRunConfig):
    """A NanoTrack v2 fine-tuning run from its checkpoint, with the published recipe's settings
    (``configv2.yaml`` and the published training code): batch 32, SGD (momentum 0.9, weight decay 1e-4,
    gradient norm clipped at 10), 5 warm-up epochs rising from 0.001 towards 0.005, then a log-linear decay
    from 0.005 to 0.0005 at the last epoch; 20 % negative pairs; search crops shifted by up to 64 pixels and
    scaled by up to 18 % per axis. The backbone stays frozen unless ``train_layers`` > 0 (the published
    recipe trains the whole backbone, at a tenth of the head's rate, from epoch 10)."""

    out: str = option("runs/nanotrack", OUT_HELP, required=True, metavar="DIR")
    batch_size: int = option(32, "pairs per optimizer step")
    lr_start: float = option(5e-3, "the head's learning rate after the warm-up (the published BASE_LR)")
    lr_end: float = option(
        5e-4, "the head's learning rate in the last epoch (log-linear decay from lr-start)"
    )
    weight_decay: float = option(1e-4, "SGD weight decay")
    max_stretch: float = option(
        0.18, "search scale jitter: each side of the search region is scaled by 1 + U(-s, s)"
    )
    init_checkpoint: str | None = option(
        None, "start from this NanoTrack v2 checkpoint (nanotrackv2.pth layout) instead of the bundled one",
        flag="--init", metavar="FILE",
    )  # fmt: skip
    warmup_epochs: int = option(
        5, "warm-up epochs: the rate rises geometrically from warmup-lr towards lr-start"
    )
    warmup_lr: float = option(1e-3, "the head's learning rate in the first warm-up epoch")
    max_shift: float = option(
        64.0, "search shift jitter: the target moves by U(-s, s) search-crop pixels per axis"
    )
    exemplar_shift: float = option(4.0, "exemplar shift jitter in exemplar-crop pixels per axis")
    exemplar_stretch: float = option(0.05, "exemplar scale jitter: each side is scaled by 1 + U(-s, s)")
    negative_pairs: float = option(
        0.2, "fraction of pairs whose search frame shows another sequence's target (background around it)"
    )
    max_positives: int = option(16, "positive cells kept per pair at most (drawn at random)")
    max_negatives: int = option(48, "negative cells kept per positive pair at most (drawn at random)")
    negative_pair_cells: int = option(16, "negative cells kept per negative pair at most (near its centre)")
    cls_weight: float = option(1.0, "weight of the classification loss (CLS_WEIGHT)")
    loc_weight: float = option(1.0, "weight of the IoU regression loss (LOC_WEIGHT)")
    clip: float = option(10.0, "gradient-norm clipping threshold (0: none)")
    train_layers: int = option(0, "last backbone blocks to train, 0 to 9 (0: the backbone stays frozen)")
    train_layers_epoch: int = option(
        10, "0-based epoch from which the train-layers blocks train (TRAIN_EPOCH)"
    )
    backbone_lr_factor: float = option(0.1, "learning rate of the trained backbone blocks over the head's")
    bgr_input: bool = option(
        False, "feed the network BGR crops, as the published training does; off: RGB, what the default "
        "engine feeds (as cv2.TrackerNano)",
    )  # fmt: skip

    def __post_init__(self) -> None:
        super().__post_init__()
        if not self.warmup_lr > 0 or self.warmup_epochs < 0:
            raise ValueError(
                f"warmup_lr must be > 0 and warmup_epochs >= 0, got {self.warmup_lr}, {self.warmup_epochs}"
            )
        if not 0.0 <= self.negative_pairs <= 1.0:
            raise ValueError(f"negative_pairs must lie in [0, 1], got {self.negative_pairs}")
        if not 0 <= self.train_layers <= 9:
            raise ValueError(
                f"train_layers must lie in 0..9 (the backbone's blocks), got {self.train_layers}"
            )
        counts = (self.max_positives, self.max_negatives, self.negative_pair_cells, self.train_layers_epoch)
        if min(counts) < 0 or min(self.max_shift, self.exemplar_shift, self.exemplar_stretch, self.clip) < 0:
            raise ValueError("cell counts, train_layers_epoch, shifts, stretches and clip must be >= 0")
        if not (self.max_stretch < 1 and self.exemplar_stretch < 1):
            raise ValueError("scale jitters must be below 1 (a side cannot shrink to nothing)")

    def lr_at_epoch(self, epoch: int) -> float:
        """The head's learning rate of 0-based ``epoch``: the published warm-up then log-linear decay.

        Warm-up epoch e < W: ``warmup_lr * (lr_start / warmup_lr) ** (e / W)``; after it, epoch W + k of
        the remaining n: ``lr_start * (lr_end / lr_start) ** (k / (n - 1))``, so the last epoch runs at
        ``lr_end``.
        """
        warmup = self.warmup_epochs
        if epoch < warmup:
            return self.warmup_lr * (self.lr_start / self.warmup_lr) ** (epoch / warmup)
        remaining = self.epochs - warmup
        if remaining <= 1:
            return self.lr_start
        return self.lr_start * (self.lr_end / self.lr_start) ** ((epoch - warmup) / (remaining - 1))


@dataclass
class HSTNNTrainConfig(RunConfig):
    """An HSTNN temporal-head training run on a frozen SiamFC (paper appendix, "Training details for HSTNN"):
    AdamW, batch 4 segments of 8 frames, 200 iterations, SiamFC's inference constants for the crops."""

    RESUME_FREE: ClassVar[frozenset[str]] = frozenset(
        {"iterations", "resume", "num_workers", "progress", "save_every", "out", "data", "siamfc", "device"}
    )

    siamfc: str = option("", "the SiamFC checkpoint to freeze (its .head.json sidecar is read)",
                         required=True, metavar="FILE")  # fmt: skip
    out: str = option("runs/hstnn", OUT_HELP, required=True, metavar="DIR")
    iterations: int = option(200, "optimizer steps in the whole run")
    batch_size: int = option(4, "segments per optimizer step")
    segment_len: int = option(8, "frames per segment: one template frame, then segment_len - 1 tracked steps")
    lr: float = option(1e-3, "AdamW learning rate")
    weight_decay: float = option(1e-4, "AdamW weight decay")
    clip: float = option(10.0, "gradient-norm clipping threshold")
    sigma: float = option(2.0, "standard deviation of the Gaussian target, in grid cells")
    center_weight: float = option(0.1, "weight of the soft-argmax centre loss beside the cross-entropy")
    hidden: int = option(16, "channels of the GRU state and of the LIF layer")
    decay: float = option(0.85, "lambda, the LIF membrane decay")
    threshold: float = option(1.0, "theta, the LIF firing threshold")
    surrogate_slope: float = option(10.0, "slope of the spike's fast-sigmoid surrogate gradient")
    exemplar_sz: int = option(127, "SiamFC exemplar crop side in pixels")
    instance_sz: int = option(255, "SiamFC search crop side in pixels")
    context: float = option(0.5, "SiamFC context amount")
    scale_num: int = option(3, "SiamFC search scales (odd)")
    scale_step: float = option(1.0375, "ratio between neighbouring search scales")
    scale_penalty: float = option(0.9745, "factor on the responses of the scales other than the middle one")
    response_up: int = option(5, "upsampling of the responses onto the grid (17 x 5 = 85 cells a side)")
    bf16: bool = option(False, "bfloat16 autocast of the frozen SiamFC forward")
    save_every: int = option(
        50, "write hstnn_itN.pth and the resume state every N iterations (0: at the end)"
    )

    def __post_init__(self) -> None:
        if self.iterations < 0 or self.batch_size < 1:
            raise ValueError(
                f"iterations must be >= 0 and batch_size >= 1, got {self.iterations}, {self.batch_size}"
            )
        if self.segment_len < 2:
            raise ValueError(
                f"segment_len must be >= 2 (a template frame and a step), got {self.segment_len}"
            )
        if (self.instance_sz - self.exemplar_sz) % 8:
            raise ValueError("instance_sz - exemplar_sz must be a multiple of the stride 8")
        if self.scale_num < 1 or self.scale_num % 2 == 0:
            raise ValueError(f"scale_num must be odd, got {self.scale_num}")

    @property
    def response_sz(self) -> int:
        """Side of SiamFC's response map: (instance_sz - exemplar_sz) / 8 + 1 (17)."""
        return (self.instance_sz - self.exemplar_sz) // 8 + 1

    @property
    def grid(self) -> int:
        """N: cells per side of the upsampled grid (85)."""
        return self.response_sz * self.response_up

    @property
    def cell_pixels(self) -> float:
        """Search-crop pixels per grid cell: the stride 8 over the upsampling."""
        return 8.0 / self.response_up

    @property
    def scale_factors(self) -> np.ndarray:
        """The search scales ``scale_step ** k``, k = -(S-1)/2 .. (S-1)/2."""
        import numpy as np

        half = (self.scale_num - 1) / 2
        return self.scale_step ** np.linspace(-half, half, self.scale_num)

    @property
    def penalties(self) -> np.ndarray:
        """Per-scale factor on the responses: 1 for the middle scale, ``scale_penalty`` for the others."""
        import numpy as np

        return np.where(np.arange(self.scale_num) == self.scale_num // 2, 1.0, self.scale_penalty)
