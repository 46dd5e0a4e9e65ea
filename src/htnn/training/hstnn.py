"""Training the HSTNN temporal head on a frozen SiamFC (paper appendix, "Training details for HSTNN").

Each sample is a contiguous ``segment_len``-frame segment (8) with valid boxes. The template is the first
frame's exemplar crop; at step t = 1 .. segment_len - 1 the three SiamFC search scales are cropped around
the previous ground-truth box (search side from the previous box with SiamFC's context), the responses are
upsampled bicubically to the 85 x 85 grid, penalised, the best scale selected and min-max normalised - as
the tracker does - and fed through the head, whose state starts at zero for every segment. The target is a
normalised Gaussian (sigma 2 cells) at the true displacement of the current ground truth on the grid
(clamped to the grid). Loss per step: cross-entropy between the target and the softmax of the refined map
plus 0.1 times a smooth-L1 (in cells) between the soft-argmax centre and the true displacement; averaged
over steps and the batch. AdamW (lr 1e-3, weight decay 1e-4), gradient norm clipped at 10, batch 4,
200 iterations (:class:`~htnn.training.config.HSTNNTrainConfig`). Only the head is optimised; the SiamFC
network is frozen (eval mode, no gradients).

Outputs in ``out``: ``hstnn_it{N}.pth`` every ``save_every`` iterations and ``hstnn_last.pth`` (head state,
config, SiamFC path + sha256; load with :func:`htnn.trackers.hstnn.load_hstnn_head`), ``train_state.pt``
(resume: sample ``i`` is a pure function of ``(seed, i)``, so a resumed run reproduces an uninterrupted
one), ``config.json`` and ``log.csv``.
"""

from __future__ import annotations

import contextlib
import dataclasses
import logging
import time
from collections.abc import Sequence as SequenceABC
from pathlib import Path
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F
from torch.utils.data import Dataset

from htnn.datasets.base import Sequence
from htnn.files import atomic_write_text, sha256_file
from htnn.siamfc.checkpoints import load_siamfc
from htnn.siamfc.crops import context_size, crop_and_resize
from htnn.siamfc.network import SiamNet
from htnn.trackers.hstnn import HSTNNConfig, HSTNNHead, minmax_normalise, save_hstnn_head
from htnn.training.config import HSTNNTrainConfig
from htnn.training.device import pick_device
from htnn.training.pairs import item_rng, valid_frame_mask
from htnn.training.resume import STATE_NAME, open_run, restore_train_state, save_train_state, seed_everything
from htnn.training.sampling import EpochSampler, in_order, make_loader
from htnn.training.scaffold import (
    CONFIG_NAME,
    LOG_NAME,
    CsvLog,
    StepLog,
    TrainResult,
    progress_bar,
    saved_on_interrupt,
)
from htnn.training.sequences import training_sequences
from htnn.training.transforms import box_center_yx

__all__ = [
    "HSTNNTrainConfig",
    "SegmentDataset",
    "gaussian_target",
    "select_responses",
    "temporal_loss",
    "head_config",
    "train_hstnn",
]

log = logging.getLogger(__name__)

#: The columns of the HSTNN run's ``log.csv``.
LOG_FIELDS = ("iteration", "loss", "ce", "center", "lr", "seconds")


def head_config(cfg: HSTNNTrainConfig) -> HSTNNConfig:
    """The temporal head that ``cfg`` trains."""
    return HSTNNConfig(
        hidden=cfg.hidden, decay=cfg.decay, threshold=cfg.threshold, surrogate_slope=cfg.surrogate_slope
    )


class SegmentDataset(Dataset):
    """Contiguous segments with valid boxes; item ``i`` draws its sequence and start from
    :func:`htnn.training.pairs.item_rng` ``(seed, 0, i)`` (any non-negative ``i``).

    An item is ``(z, x, x_sz, disp)``: the template ``3 x E x E`` from the first frame, the search crops
    ``T-1 x S x 3 x I x I`` around the previous ground truth, their sides ``T-1 x S`` in image pixels
    and the ground-truth displacements ``T-1 x 2`` (dy, dx) in image pixels. Crops are padded with the
    first frame's mean colour, as the tracker does.
    """

    def __init__(
        self, sequences: SequenceABC[Sequence], cfg: HSTNNTrainConfig, length: int | None = None
    ) -> None:
        super().__init__()
        self.sequences, self.cfg = sequences, cfg
        self.length = int(length) if length is not None else max(1, cfg.iterations * cfg.batch_size)
        self._usable: list[int] = []
        self._starts: list[np.ndarray] = []
        t = cfg.segment_len
        for i in range(len(sequences)):
            valid = valid_frame_mask(sequences[i]).astype(np.int64)
            if len(valid) < t:
                continue
            runs = np.convolve(valid, np.ones(t, dtype=np.int64), mode="valid")
            starts = np.flatnonzero(runs == t)
            if len(starts):
                self._usable.append(i)
                self._starts.append(starts)
        if not self._usable:
            raise ValueError(
                f"none of the {len(sequences)} sequences has {t} consecutive frames with valid boxes"
            )

    @property
    def num_sequences(self) -> int:
        return len(self._usable)

    def __len__(self) -> int:
        return self.length

    def segment(self, index: int) -> tuple[int, int]:
        """(sequence index, first frame) of item ``index``."""
        rng = item_rng(self.cfg.seed, 0, int(index))
        k = int(rng.integers(len(self._usable)))
        starts = self._starts[k]
        return self._usable[k], int(starts[rng.integers(len(starts))])

    def __getitem__(self, index: int) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
        cfg = self.cfg
        s, f0 = self.segment(index)
        seq = self.sequences[s]
        frames = [seq.frame(f0 + k) for k in range(cfg.segment_len)]
        boxes = np.asarray(seq.boxes[f0 : f0 + cfg.segment_len], dtype=np.float64)
        avg = tuple(float(v) for v in frames[0].reshape(-1, frames[0].shape[-1]).mean(axis=0))
        centres = np.stack([box_center_yx(b) for b in boxes])
        z_sz = context_size((boxes[0, 3], boxes[0, 2]), cfg.context)
        z = crop_and_resize(frames[0], centres[0], z_sz, cfg.exemplar_sz, avg)
        xs, sizes = [], []
        for t in range(1, cfg.segment_len):
            base = (
                context_size((boxes[t - 1, 3], boxes[t - 1, 2]), cfg.context)
                * cfg.instance_sz
                / cfg.exemplar_sz
            )
            side = base * cfg.scale_factors
            sizes.append(side)
            xs.append(
                np.stack(
                    [crop_and_resize(frames[t], centres[t - 1], sz, cfg.instance_sz, avg) for sz in side]
                )
            )
        x = torch.from_numpy(np.stack(xs)).permute(0, 1, 4, 2, 3).contiguous()
        return (
            torch.from_numpy(z).permute(2, 0, 1).contiguous(),
            x,
            torch.from_numpy(np.stack(sizes).astype(np.float32)),
            torch.from_numpy(np.diff(centres, axis=0).astype(np.float32)),
        )


# --- the objective ----------------------------------------------------------------------------------


def gaussian_target(pos: torch.Tensor, n: int, sigma: float) -> torch.Tensor:
    """``B x n x n`` Gaussians of std ``sigma`` cells at ``pos`` (``B x 2``, row/col cells), unit sum."""
    idx = torch.arange(n, dtype=pos.dtype, device=pos.device)
    gy = torch.exp(-((idx[None, :] - pos[:, :1]) ** 2) / (2 * sigma**2))
    gx = torch.exp(-((idx[None, :] - pos[:, 1:]) ** 2) / (2 * sigma**2))
    g = gy[:, :, None] * gx[:, None, :]
    return g / g.sum(dim=(1, 2), keepdim=True).clamp_min(1e-30)


@torch.no_grad()
def select_responses(
    net: SiamNet,
    z: torch.Tensor,
    x: torch.Tensor,
    cfg: HSTNNTrainConfig,
    autocast: Any = contextlib.nullcontext,
) -> tuple[torch.Tensor, torch.Tensor]:
    """SiamFC's selected-scale responses of a batch: (``B x T x N x N`` min-max normalised maps,
    ``B x T`` chosen scale indices). ``z`` is ``B x 3 x E x E``, ``x`` is ``B x T x S x 3 x I x I``."""
    b, t, s = x.shape[:3]
    with autocast():
        zf = net.backbone(z)
        xf = net.backbone(x.flatten(0, 2))
    zf = zf.float().repeat_interleave(t * s, dim=0)
    resp = net.head(zf, xf.float())
    n = cfg.grid
    up = F.interpolate(resp, size=(n, n), mode="bicubic", align_corners=False).reshape(b, t, s, n, n)
    up = up * torch.as_tensor(cfg.penalties, dtype=up.dtype, device=up.device)[None, None, :, None, None]
    scale_id = up.flatten(3).amax(dim=-1).argmax(dim=-1)
    chosen = torch.take_along_dim(up, scale_id[:, :, None, None, None], dim=2)[:, :, 0]
    return minmax_normalise(chosen), scale_id


def temporal_loss(
    head: HSTNNHead, r: torch.Tensor, pos: torch.Tensor, sigma: float = 2.0, center_weight: float = 0.1
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """(total, cross-entropy, centre) losses of the head over ``B x T x N x N`` inputs ``r`` with target
    positions ``pos`` (``B x T x 2`` cells), each averaged over steps and the batch."""
    b, t, n, _ = r.shape
    idx = torch.arange(n, dtype=r.dtype, device=r.device)
    state = None
    ce_sum = r.new_zeros(())
    center_sum = r.new_zeros(())
    for k in range(t):
        out, state = head(r[:, k : k + 1], state)
        logp = F.log_softmax(out.flatten(1), dim=1)
        target = gaussian_target(pos[:, k], n, sigma).flatten(1)
        ce_sum = ce_sum + -(target * logp).sum(dim=1).mean()
        p = logp.exp().reshape(b, n, n)
        soft = torch.stack([(p.sum(dim=2) * idx).sum(dim=1), (p.sum(dim=1) * idx).sum(dim=1)], dim=1)
        center_sum = center_sum + F.smooth_l1_loss(soft, pos[:, k], reduction="mean")
    ce, center = ce_sum / t, center_sum / t
    return ce + center_weight * center, ce, center


def train_hstnn(cfg: HSTNNTrainConfig, sequences: SequenceABC[Sequence] | None = None) -> TrainResult:
    """Run (or resume) HSTNN head training; see the module docstring for the recipe and outputs."""
    if not cfg.siamfc:
        raise ValueError("no SiamFC checkpoint: set HSTNNTrainConfig.siamfc (--siamfc FILE.pth)")
    siamfc_path = Path(cfg.siamfc)
    if not siamfc_path.is_file():
        raise FileNotFoundError(f"SiamFC checkpoint not found: {siamfc_path}")
    device = pick_device(cfg.device)
    out = open_run(cfg)
    state_path = out / STATE_NAME

    seed_everything(cfg.seed)
    dataset = SegmentDataset(training_sequences(cfg, sequences), cfg)
    siamfc_sha = sha256_file(siamfc_path)
    net = load_siamfc(siamfc_path).to(device).eval()
    for p in net.parameters():
        p.requires_grad_(False)
    head = HSTNNHead(head_config(cfg)).to(device)
    optimizer = torch.optim.AdamW(head.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)

    iteration = 0
    if cfg.resume and state_path.is_file():
        state = restore_train_state(state_path, cfg, head, optimizer)
        if state.get("siamfc_sha256") not in (None, siamfc_sha):
            log.warning("resuming with a different SiamFC checkpoint than the run started with")
        iteration = int(state["iteration"])
        log.info("resuming %s at iteration %d", out, iteration)

    atomic_write_text(out / CONFIG_NAME, cfg.to_json() + "\n")

    def save_state() -> None:
        save_train_state(state_path, head, optimizer, cfg, iteration=iteration, siamfc_sha256=siamfc_sha)

    def save_head(path: Path) -> Path:
        extra = {"iteration": iteration, "train_config": dataclasses.asdict(cfg)}
        return save_hstnn_head(head, path, siamfc_path, siamfc_sha, extra=extra)

    autocast: Any = (
        (lambda: torch.autocast(device.type, dtype=torch.bfloat16)) if cfg.bf16 else contextlib.nullcontext
    )
    b = cfg.batch_size
    sampler = EpochSampler(cfg.iterations * b, in_order(cfg.iterations * b))
    sampler.set(0, skip=iteration * b)
    loader = make_loader(dataset, b, sampler, cfg.num_workers, device)
    head.train()
    centre = (cfg.grid - 1) / 2.0
    csv_log = CsvLog(out / LOG_NAME, LOG_FIELDS, iteration)
    with StepLog(csv_log) as steps, saved_on_interrupt(save_state, state_path):
        steps.bar = progress_bar(cfg.iterations, iteration, "hstnn", cfg.progress)
        for z, x, x_sz, disp in loader:
            t0 = time.perf_counter()
            z, x, x_sz, disp = (v.to(device) for v in (z, x, x_sz, disp))
            r, scale_id = select_responses(net, z, x, cfg, autocast)
            chosen_sz = torch.take_along_dim(x_sz, scale_id[..., None], dim=2)  # B x T x 1
            pos = centre + disp * cfg.instance_sz / (chosen_sz * cfg.cell_pixels)
            pos = pos.clamp(0.0, cfg.grid - 1.0)
            loss, ce, center = temporal_loss(head, r, pos, cfg.sigma, cfg.center_weight)
            optimizer.zero_grad(set_to_none=True)
            loss.backward()
            torch.nn.utils.clip_grad_norm_(head.parameters(), cfg.clip)
            optimizer.step()
            value = float(loss.detach())
            iteration += 1
            dt = time.perf_counter() - t0
            terms = f"{float(ce.detach()):.6f}", f"{float(center.detach()):.6f}"
            row = (iteration, f"{value:.6f}", *terms, f"{cfg.lr:.6g}", f"{dt:.4f}")
            steps.add(value, dt, row, f"iteration {iteration}")
            if cfg.save_every and iteration % cfg.save_every == 0:
                save_head(out / f"hstnn_it{iteration}.pth")
                save_state()
    save_state()
    final = save_head(out / "hstnn_last.pth")
    return steps.result(out, None, iteration, final)
