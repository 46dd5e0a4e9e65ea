"""``htnn eval``: run trackers over a benchmark, resumably and in parallel, and report the metrics."""

from __future__ import annotations

import argparse
import math
import signal
import sys

from htnn.commands import add_no_progress, add_repeated

__all__ = [
    "register",
    "run",
    "parse_trackers",
    "add_backend_arguments",
    "add_dataset_options",
    "cluster_address",
    "finite_float",
]


def _csv_list(text: str) -> list[str]:
    return [t.strip() for t in text.split(",") if t.strip()]


def parse_trackers(
    tokens: list[str], params: dict, weights: str | None, variants: list[str] | None = None
) -> list:
    """Tracker tokens: a registry name (``htnn``), an import path (``pkg.mod:factory``) or
    ``LABEL=TARGET`` to name the result directory; every tracker gets the same ``params`` and ``weights``,
    except NanoTrack's trackers: they take a weights folder only (a SiamFC checkpoint file is not
    theirs, so they keep their bundled network) and not SiamFC's own parameters (``precision``, ...).
    ``variants`` (``LABEL=NAME:P=V,...``, see ``parse_variant``) add registry trackers under their own
    labels, their parameters over ``params`` (``run_evaluation`` refuses a label given twice)."""
    from htnn.evaluation.specs import TrackerSpec, parse_variant

    specs = []
    for text in variants or ():
        label, name, own = parse_variant(text)
        shared, branch_weights = _for_branch(name, params, weights)
        specs.append(TrackerSpec(label, None, {**shared, **own}, branch_weights, base=name))
    for tok in tokens:
        label, sep, target = tok.partition("=")
        if not sep:
            label, target = "", tok
        if ":" in target:
            specs.append(TrackerSpec(label or target.rsplit(":", 1)[1], target, dict(params), weights))
        elif label:
            raise ValueError(f"a tracker label needs an import path target 'mod:factory', got {tok!r}")
        else:
            shared, branch_weights = _for_branch(target, params, weights)
            specs.append(TrackerSpec(target, None, shared, branch_weights))
    return specs


def _for_branch(name: str, params: dict, weights: str | None) -> tuple[dict, str | None]:
    """The shared ``--set`` parameters and ``--weights`` as the registry tracker ``name`` takes them."""
    import dataclasses
    from pathlib import Path

    from htnn.trackers.names import ANN_TRACKERS, NANOTRACK_VARIANTS

    if name not in NANOTRACK_VARIANTS and name not in ANN_TRACKERS:
        return dict(params), weights
    from htnn.nanotrack.params import NanoTrackParams
    from htnn.siamfc.branch import SiamFCParams

    siamfc_only = {f.name for f in dataclasses.fields(SiamFCParams)}
    siamfc_only -= {f.name for f in dataclasses.fields(NanoTrackParams)}
    own = {k: v for k, v in params.items() if k not in siamfc_only}
    return own, weights if weights is not None and Path(weights).is_dir() else None


FORCE_HELP = (
    "when OUT/results/LABEL/ holds results of another configuration of tracker LABEL (or results without "
    "a config.json), delete that one folder whole (every sequence in it, all of the replaced "
    "configuration) and track afresh; without --force such a run is refused. Folders whose configuration "
    "matches are kept and resumed; other trackers' folders, other files of OUT and anything outside OUT "
    "are never touched"
)
BACKEND_HELP = (
    "where the sequences are tracked: local (this machine: in-process with --workers 1, else a process "
    "pool), dask (a local cluster of --workers processes on 127.0.0.1, or the cluster at --scheduler) or "
    "ray (a local Ray instance of --workers CPUs, or the cluster at --ray-address). Workers of a remote "
    "cluster must have htnn installed and see --root and --out under the same paths (shared file "
    "system): they read the frames and write the results themselves"
)


def finite_float(text: str) -> float:
    """argparse type: a finite float (``inf``, ``nan``, ``1e309`` refused)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}")
    return value


def add_backend_arguments(p: argparse.ArgumentParser | argparse._ArgumentGroup) -> None:
    """``--workers``, ``--batch``, ``--backend``, ``--scheduler`` and ``--ray-address`` (``htnn eval`` and
    ``htnn experiment``)."""
    p.add_argument("--workers", type=int, default=1, help="parallel workers (1 = in-process)")
    p.add_argument(
        "--batch",
        type=int,
        default=1,
        metavar="K",
        help="sequences of a tracker each worker steps in lock-step, their SiamFC search crops through the "
        "network in one batch (the same boxes; other trackers run one at a time); default 1",
    )
    p.add_argument("--backend", choices=("local", "dask", "ray"), default="local", help=BACKEND_HELP)
    p.add_argument(
        "--scheduler",
        default=None,
        metavar="ADDRESS",
        help="dask backend: the scheduler of an existing cluster, e.g. tcp://host:8786 (started there with "
        "`dask scheduler` and `dask worker tcp://host:8786`); default: a local cluster",
    )
    p.add_argument(
        "--ray-address",
        default=None,
        metavar="ADDRESS",
        help="ray backend: an existing cluster, e.g. ray://host:10001 or auto (one started with "
        "`ray start --head`); default: a local instance",
    )


def add_dataset_options(
    p: argparse.ArgumentParser | argparse._ArgumentGroup,
    which: str,
    flag: str = "--dataset-opt",
    dest: str = "dataset_opts",
) -> None:
    """The repeatable ``KEY=VALUE`` loader-option flag of the subcommands that open a benchmark; ``which``
    names the benchmark(s) it applies to in the help."""
    help = f"loader option of {which} (e.g. subset=test for GOT-10k's test split), repeatable"
    add_repeated(p, flag, "KEY=VALUE", dest=dest, help=help)


def cluster_address(args: argparse.Namespace) -> str | None:
    """The cluster address of ``--scheduler`` / ``--ray-address``; ValueError when it does not match
    ``--backend``."""
    if args.scheduler is not None and args.backend != "dask":
        raise ValueError(f"--scheduler {args.scheduler} needs --backend dask (got {args.backend})")
    if args.ray_address is not None and args.backend != "ray":
        raise ValueError(f"--ray-address {args.ray_address} needs --backend ray (got {args.backend})")
    return args.scheduler if args.backend == "dask" else args.ray_address


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "eval",
        help="evaluate trackers on a benchmark (Pr, SR, AUC, VNE; resumable, parallel)",
        description=(
            "Track every sequence of a benchmark with each tracker, writing got10k-toolkit result files "
            "under OUT/results, then OUT/summary.json, per_sequence.csv, per_attribute.csv, drift.json, "
            "precision/success plots and, where ANN^SiamFC (siamfc) or ANN^NanoTrack ran beside other "
            "trackers, paired_differences.md/.csv (printed too). Rerunning the same command resumes; "
            "finished sequences are kept. "
            "One run at a time per OUT: a second run on a folder in use is refused (OUT/.htnn.lock names "
            "the running one's PID). Ctrl-C stops cleanly (exit 130); a killed run resumes where it was."
        ),
    )
    p.add_argument("--dataset", required=True, help="benchmark name (htnn.datasets.registry)")
    p.add_argument("--root", required=True, help="benchmark root folder")
    p.add_argument(
        "--trackers",
        default=[],
        type=_csv_list,
        help="comma-separated tracker names, import paths 'mod:factory', or LABEL=mod:factory",
    )
    add_repeated(
        p,
        "--variant",
        "LABEL=NAME:P=V,...",
        dest="variants",
        help="a registry tracker under its own label with its own parameters (over --set), repeatable: "
        "e.g. --variant steps=htnn_adaptive:adapt_steps=true runs beside --trackers htnn_adaptive",
    )
    p.add_argument(
        "--weights",
        default=None,
        help="SiamFC checkpoint (.pth) for the SiamFC-based trackers (default: the bundled one); a folder of "
        "NanoTrack files for the NanoTrack trackers (default: the bundled network)",
    )
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--sequences", type=_csv_list, default=None, help="comma-separated subset of sequences")
    add_backend_arguments(p)
    add_repeated(
        p, "--set", "PARAM=VALUE", dest="params", help="tracker parameter (int/float/bool/str), repeatable"
    )
    add_dataset_options(p, "the benchmark")
    p.add_argument("--stride", type=int, default=1, help="use every K-th frame (frame-rate subsampling)")
    p.add_argument(
        "--stride-offset",
        type=int,
        default=0,
        help="first frame of the subsampling, 0..K-1 (its phase; `htnn compare --average` pools phases)",
    )
    p.add_argument(
        "--seed",
        type=int,
        default=0,
        help="random seed set before each sequence is tracked (part of the results' configuration; "
        "default 0)",
    )
    p.add_argument("--force", action="store_true", help=FORCE_HELP)
    p.add_argument(
        "--export",
        choices=("got10k", "trackingnet"),
        default=None,
        help="also write server submission zips under OUT/export/ (every sequence of the split must be "
        "tracked: refused with --sequences or when the root lacks a listed sequence)",
    )
    first = p.add_mutually_exclusive_group()
    first.add_argument(
        "--skip-first",
        dest="skip_first",
        action="store_true",
        default=None,
        help="exclude frame 0 from Pr/SR/AUC (default: only for GOT-10k)",
    )
    first.add_argument(
        "--keep-first",
        dest="skip_first",
        action="store_false",
        help="score frame 0 too (the given initial box), also on GOT-10k",
    )
    p.add_argument("--loader", default=None, help=argparse.SUPPRESS)  # 'mod:func' dataset loader (tests)
    add_no_progress(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Run ``htnn eval``. Bad input raises typed errors (ValueError, KeyError, OSError, RuntimeError),
    which :func:`htnn.cli.main` reports as one line with exit code 2; Ctrl-C returns 130."""
    from htnn.evaluation.runner import DatasetSpec, parse_assignments, run_evaluation

    params = parse_assignments(args.params)
    options = parse_assignments(args.dataset_opts)
    if args.stride < 1 or args.workers < 1 or args.batch < 1:
        raise ValueError("--stride, --workers and --batch must be >= 1")
    if not 0 <= args.stride_offset < args.stride:
        raise ValueError(f"--stride-offset must be in [0, {args.stride})")
    address = cluster_address(args)
    trackers = parse_trackers(args.trackers, params, args.weights, args.variants)
    dataset = DatasetSpec(args.dataset, args.root, options, args.stride, args.loader, args.stride_offset)
    try:
        summary = run_evaluation(
            dataset,
            trackers,
            args.out,
            sequences=args.sequences,
            workers=args.workers,
            backend=args.backend,
            seed=args.seed,
            force=args.force,
            skip_first=args.skip_first,
            progress=not args.no_progress,
            export=args.export,
            address=address,
            batch=args.batch,
        )
    except KeyboardInterrupt:
        signal.signal(signal.SIGINT, signal.SIG_IGN)  # one message, even if Ctrl-C is pressed again
        after_bar = "\n" if sys.stderr.isatty() and not args.no_progress else ""  # end the bar's line
        print(
            f"{after_bar}htnn eval: interrupted; finished sequences are saved under {args.out}/results; "
            "rerun the same command to resume",
            file=sys.stderr,
        )
        return 130
    for name, s in summary["trackers"].items():
        vals = " ".join(
            f"{k}={s[k]:.3f}" if s[k] is not None else f"{k}=n/a"
            for k in ("precision", "success_rate", "auc", "vne", "fps")
        )
        print(f"{name}: {s['sequences']} sequences, {s['frames']} frames, {vals}")
    from htnn.experiments.paired import evaluation_differences

    differences = evaluation_differences(args.out, args.seed)
    if differences:
        print(differences)
    print(f"results in {args.out}")
    return 0
