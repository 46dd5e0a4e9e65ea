"""Hostile input and hostile timing for ``htnn eval``: nothing written outside ``--out``, one run per
folder, kill and resume, clean interrupts, one-line errors; all on the tiny fake OTB-style dataset."""

from __future__ import annotations

import json
import os
import random
import re
import signal
import subprocess
import sys
import tempfile
import threading
import time
import zipfile
from pathlib import Path

import numpy as np
import pytest

from htnn.cli import main
from htnn.evaluation import testing as T
from htnn.evaluation.runner import (
    ConfigMismatchError,
    DatasetSpec,
    OutputBusyError,
    TrackerSpec,
    UnsafeNameError,
    run_evaluation,
)
from htnn.evaluation.specs import check_plain_name, parse_value
from htnn.evaluation.store import (
    LOCK_FILE,
    OutputLock,
    ResultStore,
    TrackerResults,
    config_hash,
    is_stale_temporary,
    remove_stale_temporaries,
    tracker_config,
)

SRC = Path(__file__).resolve().parents[1] / "src"
LOADER = "htnn.evaluation.testing:load_fake_dataset"
ORACLE = "htnn.evaluation.testing:oracle"


@pytest.fixture()
def data(tmp_path) -> Path:
    root = tmp_path / "data"
    T.make_fake_otb(root)
    return root


def _dataset(root: Path, **kw) -> DatasetSpec:
    return DatasetSpec("fake", str(root), {}, 1, LOADER, **kw)


def _trackers(**params) -> list[TrackerSpec]:
    return [TrackerSpec("oracle", ORACLE, dict(params)), TrackerSpec("constant", T.constant, dict(params))]


def _files(folder: Path) -> dict[str, bytes]:
    """Every file under ``folder`` (relative path -> bytes)."""
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def _boxes(out: Path) -> dict[str, bytes]:
    """The boxes files of a run (per-frame times differ between runs, boxes never)."""
    return {k: v for k, v in _files(out / "results").items() if k.endswith(".txt") and "/times/" not in k}


def _env() -> dict[str, str]:
    return {**os.environ, "PYTHONPATH": str(SRC), "PYTHONUNBUFFERED": "1"}


def _eval_command(data: Path, out: Path, *extra: str) -> list[str]:
    return [sys.executable, "-m", "htnn.cli", "eval", "--dataset", "fake", "--root", str(data), "--loader",
            LOADER, "--out", str(out), "--no-progress", *extra]  # fmt: skip


def _one_line_error(capsys, argv: list[str], *fragments: str) -> str:
    """Run the CLI; it must exit 2 with exactly one stderr line holding every fragment."""
    capsys.readouterr()
    try:
        code = main(argv)
    except SystemExit as exc:  # argparse's usage errors
        code = exc.code
    assert code == 2, argv
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    for f in fragments:
        assert f in lines[0], (f, lines[0])
    return lines[0]


# ----------------------------------------------------------------------------- file formats


def test_configuration_hash_is_unchanged():
    """The hash of a configuration is what older versions wrote, so existing result folders resume."""
    d = DatasetSpec("fake", "/nonexistent", {}, 1, LOADER)
    assert config_hash(tracker_config(TrackerSpec("oracle", ORACLE, {}), d, 0, None)) == "25f34c71beef4126"
    other = DatasetSpec("fake", "/elsewhere", {"subset": "val"}, 3, LOADER, stride_offset=1)
    spec = TrackerSpec("constant", T.constant, {"counter_file": "/x/c.log"})
    assert config_hash(tracker_config(spec, other, 7, "ab" * 32)) == "0ee5510177e4f61f"
    spec = TrackerSpec("oracle", ORACLE, {"dx": 1.0, "flag": True, "n": None})
    assert (
        config_hash(tracker_config(spec, DatasetSpec("got10k", "/r", {}, 2), 0, None)) == "b5dff2e13ce870b3"
    )


# ----------------------------------------------------------------------------- names


def test_plain_names():
    for good in ("Dudek", "GOT-10k_Test_000001", "a..b", "car 1", "Jogging-2"):
        assert check_plain_name(good, "name") == good
    for bad in (
        "",
        " ",
        ".",
        "..",
        "../x",
        "a/b",
        "/abs",
        "a\\b",
        ".hidden",
        "a\x00b",
        "tab\tname",
        "x" * 201,
    ):
        with pytest.raises(UnsafeNameError):
            check_plain_name(bad, "sequence name")


@pytest.mark.parametrize("line", ["../elsewhere/x", "ABSOLUTE"])
def test_sequence_names_from_a_listing_cannot_leave_out(tmp_path, capsys, line):
    """A ``list.txt`` line that is a path (relative with ``..`` or absolute) naming an existing folder is
    refused before anything is written, naming the line and the listing file."""
    root, elsewhere = tmp_path / "vot", tmp_path / "elsewhere" / "x"
    (root / "good").mkdir(parents=True)
    elsewhere.mkdir(parents=True)
    line = str(elsewhere) if line == "ABSOLUTE" else line
    (root / "list.txt").write_text(f"good\n{line}\n")
    out = tmp_path / "out"
    with pytest.raises(UnsafeNameError, match="list.txt") as info:
        run_evaluation(DatasetSpec("vot2015", str(root)), _trackers(), out, progress=False)
    assert repr(line) in str(info.value)
    assert not out.exists() and list(elsewhere.iterdir()) == []
    argv = ["eval", "--dataset", "vot2015", "--root", str(root), "--out", str(out), "--trackers", ORACLE]
    _one_line_error(capsys, argv, repr(line), str(root / "list.txt"), "cannot be used as a file name")
    assert not out.exists() and list(elsewhere.iterdir()) == []


def test_tracker_labels_cannot_leave_out(data, tmp_path, capsys):
    out = tmp_path / "out"
    base = ["eval", "--dataset", "fake", "--root", str(data), "--loader", LOADER, "--out", str(out)]
    _one_line_error(capsys, base + ["--variant", "../..=siamfc"], "'../..'", "variant label")
    _one_line_error(capsys, base + ["--trackers", f"../x={ORACLE}"], "'../x'", "tracker label")
    _one_line_error(capsys, base + ["--trackers", f".hidden={ORACLE}"], "'.hidden'")
    with pytest.raises(UnsafeNameError):
        run_evaluation(_dataset(data), [TrackerSpec("..", ORACLE)], out, progress=False)
    with pytest.raises(UnsafeNameError):
        ResultStore(out).tracker("a/b")
    assert not out.exists()


# ----------------------------------------------------------------------------- --force


def test_force_removes_only_the_replaced_tracker_directory(data, tmp_path):
    out = tmp_path / "out"
    beside = tmp_path / "beside.txt"
    beside.write_text("not ours")
    run_evaluation(_dataset(data), _trackers(), out, progress=False, plots=False)
    (out / "notes.txt").write_text("the user's")
    (out / "results" / "other").mkdir()
    (out / "results" / "other" / "keep.txt").write_text("another tracker's results")
    constant_before = _files(out / "results" / "constant")
    changed = [TrackerSpec("oracle", ORACLE, {"dx": 1.0}), _trackers()[1]]
    with pytest.raises(ConfigMismatchError):
        run_evaluation(_dataset(data), changed, out, progress=False, plots=False)
    run_evaluation(_dataset(data), changed, out, sequences=["diag"], progress=False, plots=False, force=True)
    oracle = sorted(p.name for p in (out / "results" / "oracle").glob("*.txt"))
    assert oracle == ["diag.txt"]  # the old configuration's other sequences went with its folder
    assert _files(out / "results" / "constant") == constant_before
    assert (out / "notes.txt").read_text() == "the user's" and beside.read_text() == "not ours"
    assert (out / "results" / "other" / "keep.txt").is_file()


def test_force_refuses_a_symlinked_tracker_directory(data, tmp_path):
    out, target = tmp_path / "out", tmp_path / "precious"
    target.mkdir()
    (target / "seq.txt").write_text("1,2,3,4\n")
    (out / "results").mkdir(parents=True)
    (out / "results" / "oracle").symlink_to(target)
    with pytest.raises(OSError, match="symbolic link"):
        run_evaluation(_dataset(data), _trackers()[:1], out, progress=False, force=True)
    assert (target / "seq.txt").read_text() == "1,2,3,4\n"


# ----------------------------------------------------------------------------- export


def test_export_never_drops_a_sequence(data, tmp_path):
    out = tmp_path / "out"
    with pytest.raises(ValueError, match="leaves out 1"):
        run_evaluation(_dataset(data), _trackers(), out, sequences=["diag", "still"], export="got10k")

    def with_a_missing_sequence(root):
        ds = T.load_fake_dataset(root)
        ds.missing = ["gone"]
        return ds

    spec = DatasetSpec("fake", str(data), {}, 1, with_a_missing_sequence)
    with pytest.raises(ValueError, match="gone"):
        run_evaluation(spec, _trackers(), out, export="got10k", progress=False)
    run_evaluation(_dataset(data), _trackers(), out, export="got10k", progress=False, plots=False)
    with zipfile.ZipFile(out / "export" / "got10k" / "oracle.zip") as z:
        assert {n.split("/")[0] for n in z.namelist()} == {"diag", "still", "zigzag"}
    from htnn.evaluation.export import export_results

    (out / "results" / "oracle" / "still.txt").unlink()
    with pytest.raises(FileNotFoundError, match="still"):
        export_results("got10k", out / "results" / "oracle", tmp_path / "x", ["diag", "still"])


# ----------------------------------------------------------------------------- the lock


def test_output_lock_is_exclusive_between_processes_and_reentrant_within_one(tmp_path):
    holder = subprocess.Popen(
        [sys.executable, "-c", "import sys, time; from htnn.evaluation.store import OutputLock; "
         "OutputLock(sys.argv[1]).acquire(); print('locked', flush=True); time.sleep(60)", str(tmp_path)],
        env=_env(), stdout=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        assert holder.stdout.readline().strip() == "locked"
        with pytest.raises(OutputBusyError, match=rf"{re.escape(str(tmp_path))}.*PID {holder.pid}\b"):
            OutputLock(tmp_path).acquire()
    finally:
        holder.kill()
        holder.wait()
    with OutputLock(tmp_path), OutputLock(tmp_path):  # the holder is dead: free, and nests
        assert (tmp_path / LOCK_FILE).read_text().split("\n")[0] == str(os.getpid())


def test_a_second_run_on_a_busy_folder_is_refused_and_cannot_force(data, tmp_path, capsys):
    """While one ``htnn eval`` runs, a second one on the same ``--out`` (with ``--force`` and another
    configuration even) is refused naming the folder and the first run's PID; the first run completes
    with exactly the results of an undisturbed run."""
    out = tmp_path / "out"
    first = subprocess.Popen(
        _eval_command(data, out, "--trackers", ORACLE, "--set", "delay=0.15"),
        env=_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        lock = out / LOCK_FILE
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and not (lock.is_file() and lock.read_text().strip()):
            time.sleep(0.05)
        argv = ["eval", "--dataset", "fake", "--root", str(data), "--loader", LOADER, "--out", str(out),
                "--trackers", ORACLE, "--set", "delay=0.0", "--force", "--no-progress"]  # fmt: skip
        if first.poll() is None:
            _one_line_error(capsys, argv, str(out), f"PID {first.pid}", "in use by another htnn run")
        assert first.wait(timeout=120) == 0, first.stderr.read()
    finally:
        first.kill()
        first.wait()
    reference = tmp_path / "reference"
    run_evaluation(_dataset(data), [TrackerSpec("oracle", ORACLE, {})], reference, progress=False)
    assert _boxes(out) == _boxes(reference)


def test_concurrent_plots_of_one_path_all_succeed(tmp_path):
    """Plots go through a unique temporary file each: many writers of one path never collide."""
    from htnn.evaluation.metrics import CE_THRESHOLDS
    from htnn.evaluation.reports import curves_figure, save_curves

    path = tmp_path / "precision_plots.png"
    curves = {"a": (np.linspace(0, 1, len(CE_THRESHOLDS)), 0.5)}
    errors: list[BaseException] = []

    def plot() -> None:
        try:
            save_curves(curves_figure(CE_THRESHOLDS, curves, "x", "y", "t", "Pr@20px"), path)
        except BaseException as exc:  # collected: the test reports every failure
            errors.append(exc)

    threads = [threading.Thread(target=plot) for _ in range(16)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert errors == []
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and [p.name for p in tmp_path.iterdir()] == [
        path.name
    ]


# ----------------------------------------------------------------------------- temporary files


def test_stale_temporary_files_are_removed_at_the_start_of_a_run(data, tmp_path):
    out = tmp_path / "out"
    run_evaluation(_dataset(data), _trackers(), out, progress=False, plots=False)
    tdir = out / "results" / "oracle"
    # what htnn.files.atomic_write leaves when killed between mkstemp and the rename
    stale = [
        Path(tempfile.mkstemp(prefix=f".{name}.", suffix=".tmp", dir=folder)[1])
        for name, folder in (("diag.txt", tdir), ("diag_time.txt", tdir / "times"), ("summary.json", out))
    ]
    assert all(is_stale_temporary(p) for p in stale)
    kept = [out / ".notes.tmp", out / "mine.abcdefgh.tmp", out / "other" / ".x.txt.abcdefgh.tmp"]
    for p in kept:
        p.parent.mkdir(exist_ok=True)
        p.write_text("the user's")
    run_evaluation(_dataset(data), _trackers(), out, progress=False, plots=False)
    assert not any(p.exists() for p in stale) and all(p.exists() for p in kept)
    assert remove_stale_temporaries([out]) == []


# ----------------------------------------------------------------------------- processes


def _children(pid: int) -> list[int]:
    """Live (not zombie) child processes of ``pid``, from /proc."""
    found = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid and fields[0] != "Z":
            found.append(int(stat.parent.name))
    return found


def _workers(pid: int) -> list[int]:
    """Child processes of ``pid`` that are multiprocessing workers (not its resource tracker)."""
    found = []
    for child in _children(pid):
        try:
            if b"spawn_main" in Path(f"/proc/{child}/cmdline").read_bytes():
                found.append(child)
        except OSError:
            continue
    return found


def _alive(pid: int) -> bool:
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


def _wait_for(predicate, timeout: float = 60.0) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(0.05)
    return False


needs_proc = pytest.mark.skipif(not Path("/proc/self/stat").is_file(), reason="needs Linux /proc")


@needs_proc
def test_workers_die_with_a_killed_parent(tmp_path):
    data = tmp_path / "data"
    T.make_moving_sequences(data, 4, frames=6)
    run = subprocess.Popen(
        _eval_command(data, tmp_path / "out", "--trackers", ORACLE, "--set", "delay=0.5", "--workers", "2"),
        env=_env(), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
    )  # fmt: skip
    try:
        assert _wait_for(lambda: len(_workers(run.pid)) == 2), "the workers did not start"
        workers = _children(run.pid)
        run.send_signal(signal.SIGKILL)
        run.wait()
        assert _wait_for(lambda: not any(_alive(p) for p in workers), timeout=20), (
            "workers outlived the parent"
        )
    finally:
        run.kill()
        run.wait()


@needs_proc
def test_ctrl_c_stops_cleanly_with_one_message(tmp_path):
    data = tmp_path / "data"
    T.make_moving_sequences(data, 4, frames=6)
    out = tmp_path / "out"
    # SIGINT at its default in the run, as in a terminal: a suite started in the background (``cmd &``)
    # inherits it ignored, and a Python process started with SIGINT ignored never sees Ctrl-C
    run = subprocess.Popen(
        _eval_command(data, out, "--trackers", ORACLE, "--set", "delay=0.3", "--workers", "2"),
        env=_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )  # fmt: skip
    try:
        assert _wait_for(lambda: any((out / "results" / "oracle").glob("*.txt"))), "nothing tracked"
        workers = _children(run.pid)
        os.killpg(run.pid, signal.SIGINT)  # what Ctrl-C does: the whole foreground process group
        _, err = run.communicate(timeout=60)
    finally:
        run.kill()
        run.wait()
    assert run.returncode == 130
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "interrupted" in lines[0] and "Traceback" not in err, err
    assert _wait_for(lambda: not any(_alive(p) for p in workers), timeout=20)
    assert not [p for p in out.rglob("*") if is_stale_temporary(p)]


@needs_proc
@pytest.mark.slow
def test_killed_runs_resume_to_the_results_of_an_uninterrupted_run(tmp_path):
    """SIGKILL ``htnn eval --workers 2`` at random moments (at least three kills that land while it
    runs), rerun it to the end: the boxes are byte-identical to an uninterrupted run's, every sequence has
    its times, and no temporary or half-written file is left."""
    data = tmp_path / "data"
    names = T.make_moving_sequences(data, 8, frames=6)
    out = tmp_path / "out"
    command = _eval_command(data, out, "--trackers", f"{ORACLE},htnn.evaluation.testing:constant",
                            "--set", "delay=0.1", "--workers", "2")  # fmt: skip
    total = 2 * len(names)

    def finished() -> int:
        return len([p for p in (out / "results").glob("*/*.txt")]) if (out / "results").is_dir() else 0

    rng = random.Random(20240611)
    kills, moments = 0, []
    while kills < 3 and finished() < total - 1:
        # a random moment: once a random number of sequences is done, plus a random fraction of one
        done = finished()
        target = done + rng.randrange(0, max(1, (total - done) // 3))
        run = subprocess.Popen(command, env=_env(), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        _wait_for(lambda: finished() >= target or run.poll() is not None, timeout=120)  # noqa: B023
        time.sleep(rng.uniform(0.0, 0.4))
        if run.poll() is None:
            run.send_signal(signal.SIGKILL)
            kills += 1
            moments.append(finished())
        run.wait()
    assert kills >= 3, f"only {kills} kills landed (sequences done at each: {moments})"
    print(f"killed {kills} times, with {moments} of {total} sequences done")
    assert subprocess.run(command, env=_env(), capture_output=True).returncode == 0
    reference = tmp_path / "reference"
    trackers = [
        TrackerSpec("oracle", ORACLE, {"delay": 0.1}),
        TrackerSpec("constant", T.constant, {"delay": 0.1}),
    ]
    run_evaluation(_dataset(data), trackers, reference, progress=False)
    assert _boxes(out) == _boxes(reference) and len(_boxes(out)) == 2 * len(names)
    for label in ("oracle", "constant"):
        results = TrackerResults(out / "results" / label)
        assert all(results.is_complete(n, 6) for n in names)
    assert not [p for p in out.rglob("*") if is_stale_temporary(p) or p.suffix in (".partial", ".tmp")]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["trackers"]["oracle"]["precision"] == 1.0


# ----------------------------------------------------------------------------- bad input


def test_parse_value_refuses_non_finite_numbers():
    for text in ("inf", "-inf", "1e309", "nan", "NaN", "Infinity"):
        with pytest.raises(ValueError, match="not a finite number"):
            parse_value(text)
    assert parse_value("1e308") == 1e308 and parse_value("infinite") == "infinite"


def test_bad_eval_input_is_one_line_with_exit_code_2(data, tmp_path, capsys):
    a_file = tmp_path / "a_file"
    a_file.write_text("")
    empty = tmp_path / "empty"
    empty.mkdir()
    out = str(tmp_path / "out")

    def argv(*extra, root=str(data), dataset="fake", loader=LOADER, trackers=ORACLE):
        return ["eval", "--dataset", dataset, "--root", root, "--loader", loader, "--out", out,
                "--trackers", trackers, "--no-progress", *extra]  # fmt: skip

    cases = [
        (argv("--out", str(a_file / "sub")), [str(a_file)]),
        (argv(root=str(tmp_path / "missing")), ["does not exist", "missing"]),
        (argv(root=str(empty)), ["holds no sequence", str(empty)]),
        (
            ["eval", "--dataset", "nosuch", "--root", str(data), "--out", out, "--trackers", ORACLE],
            ["unknown dataset 'nosuch'"],
        ),
        (argv("--set", "oops"), ["expected PARAM=VALUE", "'oops'"]),
        (argv("--set", "dx=inf"), ["'dx'", "not a finite number"]),
        (argv("--set", "dx=1e309"), ["'dx'", "not a finite number"]),
        (argv("--set", "dx=nan"), ["'dx'", "not a finite number"]),
        (argv("--variant", "x=htnn:lambda=inf"), ["variant 'x'", "not a finite number"]),
        (argv("--variant", "nolabel"), ["expected a variant LABEL=NAME"]),
        (argv("--dataset-opt", "bogus=1"), ["refused the dataset options", "bogus=1"]),
        (argv(loader="no.such.module:load"), ["cannot import 'no.such.module:load'"]),
        (argv(trackers="no.such.module:factory"), ["cannot import 'no.such.module:factory'"]),
        (argv("--weights", str(tmp_path / "none.pth")), ["weights file", "none.pth"]),
        (argv("--seed", str(2**64)), ["seed must be a 64-bit integer"]),
        (argv("--scheduler", "tcp://127.0.0.1:1"), ["--scheduler", "needs --backend dask"]),
        (argv("--set", "bogus=1"), ["tracker 'oracle' on sequence", "bogus"]),
        (argv("--workers", "x"), ["--workers", "invalid int value"]),
        (argv("--stride", "0"), ["--stride"]),
    ]
    for args, fragments in cases:
        _one_line_error(capsys, args, *fragments)


def test_bad_compare_and_experiment_input_is_one_line_with_exit_code_2(data, tmp_path, capsys):
    run_evaluation(_dataset(data), _trackers(), tmp_path / "run", progress=False, plots=False)
    run = str(tmp_path / "run")
    compare = ["compare", run, "--tracker", "oracle", "--baseline", "constant"]
    _one_line_error(capsys, ["compare", str(tmp_path / "nope"), "--tracker", "a", "--baseline", "b"],
                    "no per_sequence.csv")  # fmt: skip
    _one_line_error(capsys, ["compare", run, "--tracker", "zzz", "--baseline", "constant"], "'zzz'")
    _one_line_error(capsys, [*compare, "--confidence", "nan"], "--confidence", "finite")
    _one_line_error(capsys, [*compare, "--resamples", "0"], "--resamples")
    _one_line_error(capsys, [*compare, "--attributes", str(tmp_path / "none.csv")], "none.csv")
    _one_line_error(capsys, [*compare, "--dataset", "nosuch", "--root", str(data)], "unknown dataset")
    base = ["experiment", "overall", "--dataset", "fake", "--loader", LOADER, "--out", str(tmp_path / "e"),
            "--no-progress"]  # fmt: skip
    _one_line_error(capsys, [*base, "--root", str(tmp_path / "missing")], "does not exist")
    _one_line_error(capsys, [*base, "--root", str(data), "--set", "lambda=1e309"], "not a finite number")
    _one_line_error(capsys, [*base, "--root", str(data), "--sequences", "nope"], "no sequence(s) nope")
    _one_line_error(capsys, [*base, "--root", str(data), "--ray-address", "auto"], "needs --backend ray")
