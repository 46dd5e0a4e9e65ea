"""Trackers by name: ``build_tracker("htnn", weights="net.pth", lam=0.9, tau_c=0.7)``.

Flat parameter names (as on the command line, ``--set NAME=VALUE``) are routed to the dataclass that owns
them; the paper's symbols are accepted as aliases (``tau_c``, ``L``, ``lambda``, ``N`` is derived).
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Callable, Mapping
from typing import Any

from htnn.adaptive.params import AdaptiveParams
from htnn.cann import CANNParams
from htnn.fusion import FusionParams
from htnn.nanotrack.params import NanoTrackParams
from htnn.siamfc.branch import SiamFCBranch, SiamFCParams
from htnn.trackers.base import Tracker
from htnn.trackers.hybrid import HybridConfig, HybridTracker
from htnn.trackers.names import ADAPTIVE_VARIANTS, NANOTRACK_VARIANTS, VARIANTS
from htnn.weights import resolve_weights

__all__ = [
    "TRACKERS",
    "VARIANTS",
    "PARAMETER_ALIASES",
    "build_tracker",
    "register",
    "make_config",
    "tracker_names",
    "ADAPTIVE_VARIANTS",
    "resolved_parameters",
    "parameter_default",
    "describe_run",
]

#: The paper's symbols -> our field names.
PARAMETER_ALIASES = {"tau_c": "tau", "L": "steps", "lambda": "lam", "lambda_": "lam"}

Factory = Callable[..., Tracker]
TRACKERS: dict[str, Factory] = {}


def register(name: str, factory: Factory) -> None:
    """Add a tracker factory ``factory(weights=None, **params) -> Tracker`` under ``name``."""
    TRACKERS[name] = factory


def tracker_names() -> list[str]:
    return sorted(TRACKERS)


def _fields(cls: type) -> set[str]:
    return {f.name for f in dataclasses.fields(cls)}


def branch_params_class(variant: str) -> type:
    """The ANN branch's parameter dataclass of a family variant: NanoTrack's or SiamFC's."""
    return NanoTrackParams if variant in NANOTRACK_VARIANTS else SiamFCParams


def make_config(variant: str, **params: Any) -> HybridConfig:
    """A :class:`HybridConfig` for ``variant`` with flat parameter overrides; unknown names raise."""
    if variant not in VARIANTS:
        raise KeyError(f"unknown HTNN variant {variant!r}; known: {', '.join(VARIANTS)}")
    drive, decode = VARIANTS[variant]
    groups: dict[str, dict[str, Any]] = {"ann": {}, "cann": {}, "fusion": {}, "adaptive": {}}
    top: dict[str, Any] = {}
    branch_cls = branch_params_class(variant)
    owners = (
        ("cann", _fields(CANNParams) - {"n"}),
        ("fusion", _fields(FusionParams)),
        ("ann", _fields(branch_cls)),
        *((("adaptive", _fields(AdaptiveParams)),) if variant in ADAPTIVE_VARIANTS else ()),
    )
    for raw_name, value in params.items():
        name = PARAMETER_ALIASES.get(raw_name, raw_name)
        if name in ("seed", "drive", "decode"):
            top[name] = value
            continue
        for group, names in owners:
            if name in names:
                groups[group][name] = value
                break
        else:
            known = sorted(set().union(*(n for _, n in owners)) | set(PARAMETER_ALIASES) | {"seed"})
            raise KeyError(f"unknown tracker parameter {raw_name!r}; known: {', '.join(known)}")
    top.setdefault("drive", drive)
    top.setdefault("decode", decode)
    ann = branch_cls(**groups["ann"])
    cann = CANNParams(**{"n": ann.grid, **groups["cann"]})
    if variant in ADAPTIVE_VARIANTS:
        top["adaptive"] = AdaptiveParams(**groups["adaptive"])
    return HybridConfig(ann=ann, cann=cann, fusion=FusionParams(**groups["fusion"]), **top)


def parameter_default(name: str, variant: str = "htnn") -> Any:
    """The default of the flat parameter ``name`` (a field or one of the paper's symbols) in ``variant``."""
    config = make_config(variant)
    field_name = PARAMETER_ALIASES.get(name, name)
    for group in (config.cann, config.fusion, config.ann, config.adaptive):
        if group is not None and field_name in _fields(type(group)):
            return getattr(group, field_name)
    if field_name in ("seed", "drive", "decode"):
        return getattr(config, field_name)
    raise KeyError(f"unknown tracker parameter {name!r} of {variant!r}")


#: Keyword arguments of the hybrid factories that are not :class:`HybridConfig` fields.
_HYBRID_FACTORY_KEYWORDS = ("out_bias", "out_scale", "engine")


def resolved_parameters(name: str, params: Mapping[str, Any]) -> dict[str, Any] | None:
    """Every setting the registry tracker ``name`` runs with under ``params``, defaults resolved.

    The result cache hashes this (:mod:`htnn.evaluation.runner`), so results tracked under an older
    default are never reused after the default changes in the code, and ``{"tau_c": 0.71}`` (the default
    given explicitly) hits the same results as ``{}``. ``record`` is left out (it changes no box). None
    for a name outside the registry's families or parameters its factory would reject (the build then
    raises with the factory's own message).
    """
    rest = {k: v for k, v in params.items() if k != "record"}
    try:
        if name in VARIANTS:
            extra = {k: rest.pop(k) for k in _HYBRID_FACTORY_KEYWORDS if k in rest}
            if name in NANOTRACK_VARIANTS:
                extra.setdefault("engine", NANOTRACK_ENGINE)
            return {"config": make_config(name, **rest).to_dict(), **extra}
        if name == "nanotrack":
            engine = rest.pop("engine", NANOTRACK_ENGINE)
            return {"nanotrack": dataclasses.asdict(NanoTrackParams(**rest)), "engine": engine}
        if name in ("flynet", "hstnn"):
            siamfc_names = _fields(SiamFCParams)
            siamfc = SiamFCParams(**{k: v for k, v in rest.items() if k in siamfc_names})
            other = {k: v for k, v in rest.items() if k not in siamfc_names}
            if name == "flynet":
                other.setdefault("response", "sigmoid")
            return {"siamfc": dataclasses.asdict(siamfc), **other}
    except (KeyError, TypeError, ValueError):
        return None
    return None


#: The NanoTrack network's default engine: cv2.dnn, bit-identical to OpenCV's cv2.TrackerNano.
NANOTRACK_ENGINE = "opencv"


def _nanotrack_network(weights: str | os.PathLike | None, engine: str) -> Any:
    """The NanoTrack network: the bundled v2 files, or those of a folder laid out like the published one."""
    from htnn.nanotrack.network import load_network
    from htnn.nanotrack.weights import weights_in

    files = None
    if weights is not None:
        folder = os.fspath(weights)
        if not os.path.isdir(folder):
            raise FileNotFoundError(f"NanoTrack weights: {folder} is not a folder of the published files")
        files = weights_in(folder)
        if files.missing():
            raise FileNotFoundError(
                f"NanoTrack weights in {folder}: missing {', '.join(map(str, files.missing()))}"
            )
    return load_network(engine, files, threads=1)


def _hybrid_factory(variant: str) -> Factory:
    def factory(
        weights: str | os.PathLike | None = None,
        record: bool = False,
        out_bias: float | None = None,
        out_scale: float | None = None,
        engine: str = NANOTRACK_ENGINE,
        **params: Any,
    ) -> Tracker:
        config = make_config(variant, **params)
        if variant in NANOTRACK_VARIANTS:
            from htnn.nanotrack.grid import NanoGridBranch

            if out_bias is not None or out_scale is not None:
                raise KeyError("out_bias and out_scale are SiamFC's head settings; NanoTrack has logit_scale")
            branch = NanoGridBranch(_nanotrack_network(weights, engine), config.ann)
        else:
            from htnn.siamfc.checkpoints import shared_siamfc

            net = shared_siamfc(resolve_weights(weights), out_scale, out_bias, config.ann.precision)
            branch = SiamFCBranch(net, config.ann)
        if variant in ADAPTIVE_VARIANTS:
            from htnn.adaptive.tracker import AdaptiveTracker

            return AdaptiveTracker(branch, config, name=variant, record=record)
        return HybridTracker(branch, config, name=variant, record=record)

    branch = "NanoTrack" if variant in NANOTRACK_VARIANTS else "SiamFC"
    factory.__doc__ = f"Build the {variant!r} tracker of the HTNN family over {branch}."
    return factory


for _variant in VARIANTS:
    register(_variant, _hybrid_factory(_variant))


def _nanotrack(
    weights: str | os.PathLike | None = None, engine: str = NANOTRACK_ENGINE, **params: Any
) -> Tracker:
    """NanoTrack alone, as OpenCV's ``cv2.TrackerNano`` runs it; ``weights``: a folder of the published
    files (default: the bundled v2 network)."""
    from htnn.nanotrack.tracker import NanoTrackTracker

    params.pop("record", None)
    unknown = sorted(set(params) - _fields(NanoTrackParams))
    if unknown:
        known = ", ".join(sorted(_fields(NanoTrackParams)))
        raise KeyError(f"unknown nanotrack parameter(s) {', '.join(unknown)}; known: {known}")
    return NanoTrackTracker(_nanotrack_network(weights, engine), NanoTrackParams(**params))


register("nanotrack", _nanotrack)


def build_tracker(name: str, weights: str | os.PathLike | None = None, **params: Any) -> Tracker:
    """Build a registered tracker by name."""
    if name not in TRACKERS:
        raise KeyError(f"unknown tracker {name!r}; known: {', '.join(tracker_names())}")
    return TRACKERS[name](weights=weights, **params)


def _register_baselines() -> None:
    """FlyNet and HSTNN (paper appendix); their modules are imported only when a tracker is built."""

    def flynet(weights: str | os.PathLike | None = None, **params: Any) -> Tracker:
        """The FlyNet baseline; ``weights`` is the FlyNet checkpoint (``htnn train flynet``; default: the
        bundled one)."""
        from htnn.trackers.flynet import build_flynet_tracker

        return build_flynet_tracker(weights=resolve_weights(weights, "flynet"), **params)

    def hstnn(
        weights: str | os.PathLike | None = None, head: str | os.PathLike | None = None, **params: Any
    ) -> Tracker:
        """The HSTNN baseline; ``weights`` the SiamFC checkpoint, ``head`` the HSTNN head checkpoint
        (default: the bundled head, trained on the bundled SiamFC)."""
        from htnn.trackers.hstnn import build_hstnn_tracker

        return build_hstnn_tracker(weights=weights, head=resolve_weights(head, "hstnn_head"), **params)

    register("flynet", flynet)
    register("hstnn", hstnn)


_register_baselines()


def describe_run(tracker: Tracker, name: str, weights: str | os.PathLike | None) -> dict[str, Any]:
    """What a built tracker runs with, for the record of a run: name, weights (path, or the bundled
    checkpoint with its caution), arithmetic and device."""
    from htnn.weights import describe_weights

    if name == "nanotrack" or name in NANOTRACK_VARIANTS:
        branch = getattr(tracker, "branch", None)
        network = getattr(getattr(branch, "nano", branch), "network", None)
        where = "bundled: NanoTrack v2 (Apache-2.0, assets/nanotrack)" if weights is None else str(weights)
        engine = getattr(network, "engine", "?")
        return {"tracker": name, "weights": where, "precision": f"fp32 ({engine})", "device": "cpu"}
    config = getattr(tracker, "config", None)
    siamfc = getattr(config, "ann", None) or getattr(tracker, "params", None)
    precision = getattr(siamfc, "precision", None)
    if precision is None:
        branch = getattr(tracker, "branch", None)
        precision = getattr(getattr(branch, "params", None), "precision", "fp32")
    role = "flynet" if name == "flynet" else "siamfc"
    return {
        "tracker": name,
        "weights": describe_weights(resolve_weights(weights, role)),
        "precision": precision,
        "device": "cpu",
    }
