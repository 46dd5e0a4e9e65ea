"""Lock-step evaluation: several sequences stepped together, their network calls batched.

The batcher is checked against the calls made one at a time; the runner's boxes against the
one-at-a-time path's, to the last written digit, in fp32 (bundled weights on generated sequences here,
the original weights on real sequences in the slow test)."""

from __future__ import annotations

import threading
from pathlib import Path

import numpy as np
import pytest
import torch

from htnn.evaluation import testing as T
from htnn.evaluation.backends import lockstep_units
from htnn.evaluation.lockstep import Lockstep
from htnn.evaluation.runner import DatasetSpec, TrackerSpec, run_evaluation
from htnn.evaluation.specs import WorkItem

from conftest import DATA, needs_data

LOADER = "htnn.evaluation.testing:load_fake_dataset"


def _row_function(calls: list[int]):
    """A per-row function (each image's output depends on that image alone) that records batch sizes."""

    def fn(x: torch.Tensor) -> torch.Tensor:
        calls.append(len(x))
        return x.sum(dim=(1, 2, 3), keepdim=True) * 2.0 + torch.arange(1, x.shape[-1] + 1).sum()

    return fn


def _participate(lockstep: Lockstep, inputs: list[torch.Tensor], out: list, errors: list) -> None:
    try:
        for x in inputs:
            out.append(lockstep(x))
    except BaseException as exc:
        errors.append(exc)
    finally:
        lockstep.leave()


def _run_threads(lockstep: Lockstep, per_thread: list[list[torch.Tensor]]) -> tuple[list[list], list]:
    outs: list[list] = [[] for _ in per_thread]
    errors: list = []
    threads = [
        threading.Thread(target=_participate, args=(lockstep, inputs, outs[i], errors))
        for i, inputs in enumerate(per_thread)
    ]
    for _ in threads:
        lockstep.join()
    for t in threads:
        t.start()
    for t in threads:
        t.join(timeout=30)
    assert not any(t.is_alive() for t in threads), "a participant never got its result"
    return outs, errors


def test_lockstep_gives_each_caller_its_own_rows_one_network_call_per_round_and_size():
    calls: list[int] = []
    fn = _row_function(calls)
    gen = torch.Generator().manual_seed(0)
    # Three participants; the third leaves after two calls; the first call of the second is a template
    # (another image size), as when a sequence starts while the others track.
    per_thread = [
        [torch.rand(3, 3, 8, 8, generator=gen) for _ in range(4)],
        [torch.rand(1, 3, 4, 4, generator=gen)] + [torch.rand(3, 3, 8, 8, generator=gen) for _ in range(3)],
        [torch.rand(3, 3, 8, 8, generator=gen) for _ in range(2)],
    ]
    lockstep = Lockstep(fn)
    outs, errors = _run_threads(lockstep, per_thread)
    assert not errors
    for inputs, got in zip(per_thread, outs, strict=True):
        assert len(got) == len(inputs)
        for x, y in zip(inputs, got, strict=True):
            assert torch.equal(y, fn(x))  # the same rows as a call on its own
    del calls[sum(len(i) for i in per_thread) :]  # the reference calls above appended too
    # Round 1: two 8x8 callers batched (6 rows) + the 4x4 template alone; round 2: three callers (9 rows);
    # round 3: the third has left, two callers; round 4: two callers.
    assert lockstep.rounds == 5
    assert calls[: lockstep.rounds] == [6, 1, 9, 6, 6]


def test_lockstep_hands_a_failing_call_to_each_caller_of_its_group():
    def fn(x: torch.Tensor) -> torch.Tensor:
        if x.shape[-1] == 4:
            raise RuntimeError("no 4x4 images")
        return x * 1.0

    lockstep = Lockstep(fn)
    per_thread = [[torch.ones(1, 1, 4, 4)], [torch.ones(1, 1, 4, 4)], [torch.ones(2, 1, 8, 8)] * 2]
    outs, errors = _run_threads(lockstep, per_thread)
    assert len(errors) == 2 and all("no 4x4 images" in str(e) for e in errors)
    assert [len(o) for o in outs] == [0, 0, 2]  # the 8x8 caller carried on after the others failed


def test_units_hold_one_trackers_items_longest_first():
    def item(tracker: str, name: str, frames: int) -> WorkItem:
        return WorkItem(TrackerSpec(tracker), None, name, f"/out/{tracker}", 0, frames)  # type: ignore[arg-type]

    items = [item("a", "s1", 10), item("a", "s2", 50), item("b", "s3", 30), item("a", "s4", 40)]
    assert lockstep_units(items, 1) == [[i] for i in items]
    units = lockstep_units(items, 2)
    assert [[i.sequence for i in u] for u in units] == [["s2", "s4"], ["s3"], ["s1"]]


def _fake_sequences(root: Path) -> None:
    """Four generated sequences, two of them shorter, so the lock-step rounds shrink as they end."""
    for k, frames in enumerate((9, 5, 9, 6)):
        t = np.arange(frames, dtype=float)
        gt = np.stack([3 + t + k, np.full(frames, 4.0 + k), np.full(frames, 5.0), np.full(frames, 6.0)], 1)
        T.write_fake_sequence(root, f"seq{k}", gt)


def _result_files(out: Path) -> dict[str, bytes]:
    return {str(p.relative_to(out)): p.read_bytes() for p in sorted((out / "results").glob("*/*.txt"))}


def test_lockstep_evaluation_writes_the_one_at_a_time_boxes(tmp_path):
    data = tmp_path / "data"
    _fake_sequences(data)
    dataset = DatasetSpec("fake", str(data), {}, 1, LOADER)
    # htnn_adaptive also runs the network on ANN^SiamFC's own track on some frames: two rounds a frame.
    trackers = [TrackerSpec("htnn_adaptive", params={"precision": "fp32"})]
    one = run_evaluation(dataset, trackers, tmp_path / "one", progress=False, plots=False)
    batched = run_evaluation(dataset, trackers, tmp_path / "batched", progress=False, plots=False, batch=3)
    files = _result_files(tmp_path / "one")
    assert len(files) == 4
    assert _result_files(tmp_path / "batched") == files
    assert batched["trackers"]["htnn_adaptive"]["frames"] == one["trackers"]["htnn_adaptive"]["frames"] == 29


def test_lockstep_falls_back_to_one_at_a_time_without_a_siamfc_network(tmp_path):
    data = tmp_path / "data"
    T.make_fake_otb(data)
    dataset = DatasetSpec("fake", str(data), {}, 1, LOADER)
    trackers = [TrackerSpec("oracle", "htnn.evaluation.testing:oracle", {})]
    summary = run_evaluation(dataset, trackers, tmp_path / "out", progress=False, plots=False, batch=3)
    assert summary["trackers"]["oracle"]["precision"] == 1.0


def test_batch_below_one_is_refused(tmp_path):
    data = tmp_path / "data"
    T.make_fake_otb(data)
    dataset = DatasetSpec("fake", str(data), {}, 1, LOADER)
    with pytest.raises(ValueError, match="batch must be >= 1"):
        run_evaluation(
            dataset, [TrackerSpec("oracle", "htnn.evaluation.testing:oracle", {})], tmp_path / "o", batch=0
        )


@pytest.mark.slow
@needs_data
def test_lockstep_boxes_equal_one_at_a_time_on_real_sequences(tmp_path, original_weights):
    """siamfc, htnn and htnn_adaptive with the original weights in fp32 on three real sequences."""
    dataset = DatasetSpec("dev", str(DATA), {}, 6)
    trackers = [
        TrackerSpec(name, params={"precision": "fp32"}, weights=str(original_weights))
        for name in ("siamfc", "htnn", "htnn_adaptive")
    ]
    names = ["Bird2", "DragonBaby", "Crossing"]
    run_evaluation(dataset, trackers, tmp_path / "one", sequences=names, progress=False, plots=False)
    run_evaluation(
        dataset, trackers, tmp_path / "batched", sequences=names, progress=False, plots=False, batch=3
    )
    files = _result_files(tmp_path / "one")
    assert len(files) == 9
    assert _result_files(tmp_path / "batched") == files


def test_experiment_cache_tracks_in_lock_step_with_the_same_boxes(tmp_path):
    from htnn.experiments.cache import ResultCache, Selection

    data = tmp_path / "data"
    _fake_sequences(data)
    dataset = DatasetSpec("fake", str(data), {}, 2, LOADER)
    spec = TrackerSpec("htnn", params={"precision": "fp32"})
    run_evaluation(dataset, [spec], tmp_path / "one", progress=False, plots=False)
    cache = ResultCache(tmp_path / "cache", batch=4)
    assert cache.ensure([(spec, Selection(dataset))]) == 4
    cached = {p.name: p.read_bytes() for p in cache.results(spec, dataset).directory.glob("*.txt")}
    assert cached == {p.name: p.read_bytes() for p in (tmp_path / "one" / "results" / "htnn").glob("*.txt")}
