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
from htnn.siamfc.branch import SiamFCBranch, SiamFCParams
from htnn.trackers.base import Tracker
from htnn.trackers.hybrid import HybridConfig, HybridTracker
from htnn.trackers.names import ADAPTIVE_VARIANTS, VARIANTS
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


def make_config(variant: str, **params: Any) -> HybridConfig:
    """A :class:`HybridConfig` for ``variant`` with flat parameter overrides; unknown names raise."""
    if variant not in VARIANTS:
        raise KeyError(f"unknown HTNN variant {variant!r}; known: {', '.join(VARIANTS)}")
    drive, decode = VARIANTS[variant]
    groups: dict[str, dict[str, Any]] = {"siamfc": {}, "cann": {}, "fusion": {}, "adaptive": {}}
    top: dict[str, Any] = {}
    owners = (
        ("cann", _fields(CANNParams) - {"n"}),
        ("fusion", _fields(FusionParams)),
        ("siamfc", _fields(SiamFCParams)),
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
    siamfc = SiamFCParams(**groups["siamfc"])
    cann = CANNParams(**{"n": siamfc.grid, **groups["cann"]})
    if variant in ADAPTIVE_VARIANTS:
        top["adaptive"] = AdaptiveParams(**groups["adaptive"])
    return HybridConfig(siamfc=siamfc, cann=cann, fusion=FusionParams(**groups["fusion"]), **top)


def parameter_default(name: str, variant: str = "htnn") -> Any:
    """The default of the flat parameter ``name`` (a field or one of the paper's symbols) in ``variant``."""
    config = make_config(variant)
    field_name = PARAMETER_ALIASES.get(name, name)
    for group in (config.cann, config.fusion, config.siamfc, config.adaptive):
        if group is not None and field_name in _fields(type(group)):
            return getattr(group, field_name)
    if field_name in ("seed", "drive", "decode"):
        return getattr(config, field_name)
    raise KeyError(f"unknown tracker parameter {name!r} of {variant!r}")


#: Keyword arguments of the hybrid factories that are not :class:`HybridConfig` fields.
_HYBRID_FACTORY_KEYWORDS = ("out_bias", "out_scale")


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
            return {"config": make_config(name, **rest).to_dict(), **extra}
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


def _hybrid_factory(variant: str) -> Factory:
    def factory(
        weights: str | os.PathLike | None = None,
        record: bool = False,
        out_bias: float | None = None,
        out_scale: float | None = None,
        **params: Any,
    ) -> Tracker:
        from htnn.siamfc.checkpoints import load_siamfc

        config = make_config(variant, **params)
        net = load_siamfc(resolve_weights(weights), out_scale=out_scale, out_bias=out_bias)
        branch = SiamFCBranch(net, config.siamfc)
        if variant in ADAPTIVE_VARIANTS:
            from htnn.adaptive.tracker import AdaptiveTracker

            return AdaptiveTracker(branch, config, name=variant, record=record)
        return HybridTracker(branch, config, name=variant, record=record)

    factory.__doc__ = f"Build the {variant!r} tracker of the HTNN family."
    return factory


for _variant in VARIANTS:
    register(_variant, _hybrid_factory(_variant))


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

    config = getattr(tracker, "config", None)
    siamfc = getattr(config, "siamfc", None) or getattr(tracker, "params", None)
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
