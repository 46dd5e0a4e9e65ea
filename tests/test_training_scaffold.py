"""The shared training pieces: safe resume states, generator states, mid-epoch sampling, the log."""

from __future__ import annotations

import random
import re
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
import torch

from htnn.datasets.base import Sequence
from htnn.siamfc.network import SiamNet
from htnn.training.config import FlyNetTrainConfig, HSTNNTrainConfig, NanoTrackTrainConfig, SiamFCTrainConfig
from htnn.training.flynet import train_flynet
from htnn.training.hstnn import train_hstnn
from htnn.training.nanotrack import train_nanotrack
from htnn.training.resume import STATE_NAME, TrainStateError, load_train_state, rng_states, set_rng_states
from htnn.training.sampling import EpochSampler, in_order, seeded_permutation
from htnn.training.scaffold import CsvLog
from htnn.training.siamfc import train_siamfc

UNPICKLED: list[str] = []


def _record_unpickling() -> str:
    UNPICKLED.append("ran")
    return "payload"


class Payload:
    """An object whose unpickling runs a function: what a hostile checkpoint would do."""

    def __reduce__(self) -> tuple[Callable[[], str], tuple[()]]:
        return _record_unpickling, ()


def _hostile_state(path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    torch.save({"model": {}, "optimizer": {}, "rng": {}, "payload": Payload()}, path)
    return path


def _sequences(n: int = 2, frames: int = 10) -> list[Sequence]:
    """Sequences whose frames are never read: the trainers stop at the resume state, before any item."""
    boxes = np.tile([40.0, 40.0, 30.0, 30.0], (frames, 1))
    return [
        Sequence(f"s{i}", [Path(f"/nonexistent/s{i}/{k}.jpg") for k in range(frames)], boxes)
        for i in range(n)
    ]


def test_a_pickled_object_is_refused_naming_the_file(tmp_path: Path) -> None:
    path = _hostile_state(tmp_path / STATE_NAME)
    with pytest.raises(TrainStateError, match=re.escape(str(path))) as err:
        load_train_state(path)
    assert "refused" in str(err.value) and "_record_unpickling" in str(err.value)
    assert not UNPICKLED
    (tmp_path / "junk.pt").write_bytes(b"not a checkpoint")
    with pytest.raises(TrainStateError, match="junk.pt: cannot be read"):
        load_train_state(tmp_path / "junk.pt")


@pytest.mark.parametrize("trainer", ["siamfc", "flynet", "nanotrack", "hstnn"])
def test_every_trainer_refuses_a_pickled_object_on_resume(trainer: str, tmp_path: Path) -> None:
    out = tmp_path / "run"
    path = _hostile_state(out / STATE_NAME)
    common = dict(out=str(out), resume=True, progress=False, device="cpu", seed=0)
    with pytest.raises(TrainStateError, match=re.escape(str(path))):
        if trainer == "siamfc":
            cfg = SiamFCTrainConfig(batch_size=2, pairs_per_epoch=4, noise_filter=False, **common)
            train_siamfc(cfg, _sequences())
        elif trainer == "flynet":
            train_flynet(
                FlyNetTrainConfig(batch_size=2, pairs_per_epoch=4, noise_filter=False, **common), _sequences()
            )
        elif trainer == "nanotrack":
            cfg = NanoTrackTrainConfig(batch_size=2, pairs_per_epoch=4, noise_filter=False, **common)
            train_nanotrack(cfg, _sequences())
        else:
            siamfc = tmp_path / "siamfc.pth"
            torch.save(SiamNet().state_dict(), siamfc)
            train_hstnn(
                HSTNNTrainConfig(siamfc=str(siamfc), iterations=1, segment_len=3, **common), _sequences()
            )
    assert not UNPICKLED


def test_generator_states_survive_a_weights_only_round_trip(tmp_path: Path) -> None:
    random.seed(1)
    np.random.seed(2)
    torch.manual_seed(3)
    np.random.standard_normal()  # leaves a cached Gaussian in numpy's state
    torch.save(rng_states(), tmp_path / "rng.pt")
    expected = (random.random(), np.random.standard_normal(3).tolist(), torch.rand(3).tolist())
    set_rng_states(torch.load(tmp_path / "rng.pt", weights_only=True))
    assert (random.random(), np.random.standard_normal(3).tolist(), torch.rand(3).tolist()) == expected


def test_epoch_sampler_resumes_mid_epoch() -> None:
    sampler = EpochSampler(10, seeded_permutation(10, seed=4))
    sampler.set(2)
    whole = list(sampler)
    assert sorted(i - 20 for i in whole) == list(range(10)) and len(sampler) == 10
    sampler.set(2, skip=6)
    assert list(sampler) == whole[6:] and len(sampler) == 4 and sampler.items_per_epoch == 10
    sampler.set(3)
    assert list(sampler) != [i + 10 for i in whole]  # a new permutation per epoch
    straight = EpochSampler(8, in_order(8))
    straight.set(0, skip=5)
    assert list(straight) == [5, 6, 7]


def test_log_drops_rows_past_the_resume_point(tmp_path: Path) -> None:
    path = tmp_path / "log.csv"
    log = CsvLog(path, ("iteration", "loss"), 0)
    for i in range(1, 6):
        log.write(i, f"{i / 10:.1f}")
    log.close()
    log = CsvLog(path, ("iteration", "loss"), 3)
    log.write(4, "0.9")
    log.close()
    assert path.read_text().splitlines() == ["iteration,loss", "1,0.1", "2,0.2", "3,0.3", "4,0.9"]
