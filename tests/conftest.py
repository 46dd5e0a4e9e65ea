"""Shared fixtures: the development data and weights of ../shared, skipped cleanly where absent."""

from __future__ import annotations

import os
from collections.abc import Iterator
from pathlib import Path

import pytest

os.environ.setdefault("MPLBACKEND", "Agg")

SHARED = Path(__file__).resolve().parents[1].parent / "shared"
WEIGHTS = SHARED / "weights" / "siamfc_original" / "siamfc_alexnet_original.pth"
DATA = SHARED / "data"

needs_weights = pytest.mark.skipif(
    not WEIGHTS.is_file(), reason="../shared/weights not present (a fresh clone has no shared weights)"
)
needs_data = pytest.mark.skipif(
    not DATA.is_dir(), reason="../shared/data not present (a fresh clone has no shared data)"
)


@pytest.fixture(scope="session")
def original_weights() -> Path:
    if not WEIGHTS.is_file():
        pytest.skip("../shared/weights not present (a fresh clone has no shared weights)")
    return WEIGHTS


#: Where the pinned training digests below were recorded: the float kernels of other torch versions or CPU
#: capabilities (AVX-512, AMX) round differently, so there a digest is not expected to match.
DIGEST_PLATFORM = ("2.13.0", "AVX2")


def check_pinned_digest(digest: str, expected: str) -> None:
    """``digest`` (of weights trained with a fixed seed, one thread) equals the one recorded from the code
    before training moved to ``htnn.training``; skips on a platform other than :data:`DIGEST_PLATFORM`."""
    import torch

    platform = (torch.__version__.split("+")[0], torch.backends.cpu.get_cpu_capability())
    if platform != DIGEST_PLATFORM:
        pytest.skip(f"training digests were recorded on torch {DIGEST_PLATFORM}, this is {platform}")
    assert digest == expected


@pytest.fixture(scope="module")
def one_torch_thread() -> Iterator[None]:
    """One intra-op torch thread for a test module (``pytest.mark.usefixtures``): on a shared 2-core
    machine more threads contend and run slower."""
    import torch

    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)
