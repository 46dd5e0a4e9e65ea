"""Running work items: in this process, in a local process pool, on a Dask or on a Ray cluster.

Every backend runs :func:`run_item` on each :class:`~htnn.evaluation.specs.WorkItem`; the worker tracks
the sequence and writes its result files itself, so results are the same bytes whichever backend ran
them, and a finished sequence is on disk even if the run is interrupted right after.

* ``local`` with one worker tracks in this process; with more, a pool of spawned processes. The workers
  ignore SIGINT (Ctrl-C stops the parent, which then kills them: no worker prints a traceback) and die with
  the parent (``PR_SET_PDEATHSIG`` on Linux, a thread watching the parent's PID elsewhere), so a killed
  run leaves no process behind.
* ``dask``: a ``LocalCluster`` on the loopback interface with ``workers`` worker processes, or the
  cluster whose scheduler is at ``address`` (``tcp://host:8786``).
* ``ray``: a local Ray instance with ``workers`` CPUs, or the cluster at ``address`` (``ray://host:10001``
  or ``auto``).

On a remote cluster every worker must import the same ``htnn`` and reach the dataset root and the output
folder under the same paths (a shared file system): workers read frames and write results themselves.
"""

from __future__ import annotations

import contextlib
import multiprocessing
import os
import random
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterator
from typing import Any

import numpy as np

from htnn.evaluation.specs import WorkItem
from htnn.evaluation.store import TrackerResults

__all__ = [
    "BACKENDS",
    "BackendUnavailableError",
    "TrackingError",
    "run_item",
    "run_unit",
    "lockstep_units",
    "execute",
]

BACKENDS = ("local", "dask", "ray")
#: What every backend calls, in this process, with the summary of each finished item (``run_item``'s).
ItemFinished = Callable[[dict[str, Any]], None]
_THREAD_VARIABLES = ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS")


class BackendUnavailableError(ImportError):
    """An optional parallel backend is not installed."""


class TrackingError(RuntimeError):
    """Tracking one sequence failed; the message names the tracker, the sequence and the cause."""


def _seed_everything(seed: int) -> None:
    random.seed(seed)
    np.random.seed(seed % (2**32))
    torch = sys.modules.get("torch")
    if torch is not None:
        torch.manual_seed(seed)


def _tracking_error(item: WorkItem, exc: BaseException) -> TrackingError:
    message = exc.args[0] if isinstance(exc, KeyError) and exc.args else exc
    return TrackingError(
        f"tracker {item.tracker.name!r} on sequence {item.sequence!r} of {item.dataset.name}: "
        f"{type(exc).__name__}: {message}"
    )


def _track_and_save(item: WorkItem, seq: Any, tracker: Any) -> dict[str, Any]:
    """Track ``seq`` with the built ``tracker``, check the result's length and save it atomically."""
    try:
        boxes, times = tracker.track(iter(seq), seq.init_box)
        boxes = np.asarray(boxes, dtype=np.float64).reshape(-1, 4)
        times = np.asarray(times, dtype=np.float64).reshape(-1)
    except Exception as exc:
        raise _tracking_error(item, exc) from exc
    if len(boxes) != len(seq) or len(times) != len(seq):
        raise TrackingError(
            f"tracker {item.tracker.name!r} returned {len(boxes)} boxes / {len(times)} times "
            f"for {len(seq)} frames of {item.sequence!r}"
        )
    TrackerResults(item.tracker_dir).save(item.sequence, boxes, times)
    return {
        "tracker": item.tracker.name,
        "sequence": item.sequence,
        "frames": len(seq),
        "seconds": float(times.sum()),
        "pid": os.getpid(),
    }


def _load_and_build(item: WorkItem) -> tuple[Any, Any]:
    """The item's sequence and its freshly built tracker (the RNGs seeded before the build)."""
    try:
        seq = item.dataset.sequence(item.sequence)
        _seed_everything(item.seed)
        return seq, item.tracker.build()
    except Exception as exc:
        raise _tracking_error(item, exc) from exc


def run_item(item: WorkItem) -> dict[str, Any]:
    """Track one sequence and write its result files atomically (runs in any worker).

    Any failure is raised as :class:`TrackingError` naming the tracker and the sequence (the original
    exception is its cause), so a bad parameter or a broken tracker reaches the user as one line whichever
    process it happened in.
    """
    return _track_seeded(item, *_load_and_build(item))


def _track_seeded(item: WorkItem, seq: Any, tracker: Any) -> dict[str, Any]:
    """Reseed the RNGs (a built tracker may have drawn from them), then track and save the item."""
    _seed_everything(item.seed)
    return _track_and_save(item, seq, tracker)


def run_unit(unit: list[WorkItem]) -> list[dict[str, Any]]:
    """Track a unit of items: one item as :func:`run_item`; several items of one tracker in lock-step
    (:mod:`htnn.evaluation.lockstep`: their network calls batched), each saved as soon as it ends.

    A failing sequence leaves the round; the others finish and are saved before its error is raised.
    """
    if len(unit) == 1:
        return [run_item(unit[0])]
    from htnn.evaluation.lockstep import batched_network

    built = [_load_and_build(item) for item in unit]
    lockstep = batched_network([tracker for _, tracker in built])
    if lockstep is None:  # no shared SiamFC network to batch: one after another, as run_item would
        return [_track_seeded(item, *pair) for item, pair in zip(unit, built, strict=True)]
    records: list[dict[str, Any] | None] = [None] * len(unit)
    errors: list[BaseException] = []

    def track(i: int) -> None:
        try:
            records[i] = _track_and_save(unit[i], *built[i])
        except BaseException as exc:
            errors.append(exc)
        finally:
            lockstep.leave()

    _seed_everything(unit[0].seed)
    threads = [
        threading.Thread(target=track, args=(i,), name=f"htnn-lockstep-{i}", daemon=True)
        for i in range(len(unit))
    ]
    for _ in threads:  # every participant joins before the first round can run
        lockstep.join()
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    if errors:
        raise errors[0]
    return [r for r in records if r is not None]


def lockstep_units(items: list[WorkItem], batch: int) -> list[list[WorkItem]]:
    """Units of work for ``batch`` sequences in lock-step: each tracker's items (same tracker folder and
    seed) longest first, in chunks of ``batch``, so a chunk's sequences end at about the same time and
    the longest chunks start first."""
    if batch <= 1:
        return [[item] for item in items]
    groups: dict[tuple[str, int], list[WorkItem]] = {}
    for item in items:
        groups.setdefault((item.tracker_dir, item.seed), []).append(item)
    units = []
    for group in groups.values():
        group = sorted(group, key=lambda it: -it.frames)
        units += [group[i : i + batch] for i in range(0, len(group), batch)]
    return sorted(units, key=lambda u: -max(it.frames for it in u))


# ----------------------------------------------------------------------------- worker set-up


def _die_with_parent(parent_pid: int | None = None) -> None:
    """End this process when its parent dies: ``PR_SET_PDEATHSIG`` (SIGKILL) on Linux, else a daemon
    thread polling the parent's PID. Exits at once when the parent is already gone."""
    parent = os.getppid() if parent_pid is None else parent_pid
    armed = False
    if sys.platform.startswith("linux"):
        try:
            import ctypes

            libc = ctypes.CDLL(None, use_errno=True)
            armed = libc.prctl(1, signal.SIGKILL, 0, 0, 0) == 0  # 1 = PR_SET_PDEATHSIG
        except (OSError, AttributeError):
            armed = False
    if os.getppid() != parent:
        os._exit(1)
    if not armed:

        def watch() -> None:
            while os.getppid() == parent:
                time.sleep(0.5)
            os._exit(1)

        threading.Thread(target=watch, name="htnn-parent-watch", daemon=True).start()


def _limit_threads(threads: int) -> None:
    """Cap this process's BLAS/OpenMP/torch threads (the variables reach libraries not yet imported)."""
    for var in _THREAD_VARIABLES:
        os.environ[var] = str(threads)
    torch = sys.modules.get("torch")
    if torch is not None:
        torch.set_num_threads(threads)


def _local_worker_setup(parent_pid: int, threads: int) -> None:
    _die_with_parent(parent_pid)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    _limit_threads(threads)


@contextlib.contextmanager
def _thread_environment(threads: int) -> Iterator[None]:
    """The thread-count variables set while worker processes start (they read them at import)."""
    saved = {var: os.environ.get(var) for var in _THREAD_VARIABLES}
    os.environ.update({var: str(threads) for var in _THREAD_VARIABLES})
    try:
        yield
    finally:
        for var, value in saved.items():
            if value is None:
                os.environ.pop(var, None)
            else:
                os.environ[var] = value


# ----------------------------------------------------------------------------- backends


def execute(
    items: list[WorkItem],
    backend: str,
    workers: int,
    bar: Any,
    threads_per_worker: int = 1,
    address: str | None = None,
    batch: int = 1,
) -> list[dict[str, Any]]:
    """Run every item on ``backend``; returns the items' records in completion order.

    ``bar`` is updated once per finished item. ``address`` is the Dask scheduler or Ray cluster to use
    instead of a local one. ``batch`` > 1 tracks up to that many sequences of a tracker in lock-step per
    worker (:func:`run_unit`). The first failing item's error is raised after the items already running
    have finished (their results are kept); an interrupt stops at once.
    """
    if backend not in BACKENDS:
        raise ValueError(f"unknown backend {backend!r}; choose one of {', '.join(BACKENDS)}")
    if address is not None and backend == "local":
        raise ValueError(f"a cluster address ({address}) needs the dask or ray backend, not local")
    done: list[dict[str, Any]] = []

    def finished(info: dict[str, Any]) -> None:
        done.append(info)
        bar.set_postfix_str(f"{info['tracker']}/{info['sequence']}", refresh=False)
        bar.update(1)

    if batch < 1:
        raise ValueError(f"batch must be >= 1, got {batch}")
    if not items:
        return done
    units = lockstep_units(items, batch)
    workers = max(1, min(workers, len(units)))
    if backend == "local" and workers == 1:
        for unit in units:
            for info in run_unit(unit):
                finished(info)
    elif backend == "local":
        _run_local_pool(units, workers, threads_per_worker, finished)
    elif backend == "dask":
        _run_dask(units, workers, threads_per_worker, address, finished)
    else:
        _run_ray(units, workers, threads_per_worker, address, finished)
    return done


def _run_local_pool(units: list[list[WorkItem]], workers: int, threads: int, finished: ItemFinished) -> None:
    from concurrent.futures import ProcessPoolExecutor, as_completed

    before = set(multiprocessing.active_children())
    with _thread_environment(threads):
        pool = ProcessPoolExecutor(
            max_workers=workers,
            mp_context=multiprocessing.get_context("spawn"),
            initializer=_local_worker_setup,
            initargs=(os.getpid(), threads),
        )
        futures = [pool.submit(run_unit, unit) for unit in units]
    pool_processes = [p for p in multiprocessing.active_children() if p not in before]
    try:
        for fut in as_completed(futures):
            for info in fut.result():
                finished(info)
    except Exception:  # a failed item: let the running ones finish and save, start no other
        pool.shutdown(wait=True, cancel_futures=True)
        raise
    except BaseException:  # KeyboardInterrupt, SystemExit: stop now
        pool.shutdown(wait=False, cancel_futures=True)
        for p in pool_processes:
            p.kill()
        for p in pool_processes:
            p.join(timeout=5)
        raise
    pool.shutdown(wait=True)


def _run_dask(
    units: list[list[WorkItem]], workers: int, threads: int, address: str | None, finished: ItemFinished
) -> None:
    try:
        from distributed import Client, LocalCluster
        from distributed import as_completed as dask_completed
    except ImportError as exc:
        raise BackendUnavailableError(
            "the dask backend needs dask.distributed: pip install 'htnn[dask]'"
        ) from exc
    with contextlib.ExitStack() as stack:
        if address is None:
            cluster = stack.enter_context(
                LocalCluster(
                    host="127.0.0.1",
                    processes=True,
                    n_workers=workers,
                    threads_per_worker=1,
                    dashboard_address=None,
                    env={var: str(threads) for var in _THREAD_VARIABLES},
                )
            )
            client = stack.enter_context(Client(cluster))
            client.run(_die_with_parent, nanny=True)  # nannies are our children, workers theirs
            client.run(_die_with_parent)
        else:
            try:
                client = stack.enter_context(Client(address, timeout=30))
            except OSError as exc:
                raise OSError(f"cannot reach the dask scheduler at {address}: {exc}") from None
        client.run(_limit_threads, threads)
        futures = client.map(run_unit, units, pure=False)
        try:
            for fut in dask_completed(futures):
                for info in fut.result():
                    finished(info)
        except BaseException:
            client.cancel(futures)
            raise


def _ray_unit(unit: list[WorkItem], threads: int) -> list[dict[str, Any]]:
    _limit_threads(threads)
    return run_unit(unit)


def _run_ray(
    units: list[list[WorkItem]], workers: int, threads: int, address: str | None, finished: ItemFinished
) -> None:
    os.environ.setdefault("RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER", "0")
    os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
    try:
        import ray
    except ImportError as exc:
        raise BackendUnavailableError("the ray backend needs ray: pip install 'htnn[ray]'") from exc
    started = not ray.is_initialized()
    if started and address is None:
        ray.init(
            num_cpus=workers,
            include_dashboard=False,
            log_to_driver=False,
            _node_ip_address="127.0.0.1",  # a local instance listens on the loopback interface only
            runtime_env={"env_vars": {var: str(threads) for var in _THREAD_VARIABLES}},
        )
    elif started:
        try:
            ray.init(address=address, log_to_driver=False)
        except ConnectionError as exc:
            raise OSError(f"cannot reach the ray cluster at {address}: {exc}") from None
    try:
        remote = ray.remote(num_cpus=1)(_ray_unit)
        pending = [remote.remote(unit, threads) for unit in units]
        try:
            while pending:
                ready, pending = ray.wait(pending, num_returns=1)
                for info in ray.get(ready[0]):
                    finished(info)
        except BaseException:
            for ref in pending:
                ray.cancel(ref, force=True)
            raise
    finally:
        if started:
            ray.shutdown()
