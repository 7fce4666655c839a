"""Segmentation models (torch): the ERF-PSPNet family, the paper's baselines and ESPNetv2.

`create_model(name, num_classes)` is the one way to build one; a typo lists the valid names.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from torch import nn

from assist.models.enet import ENet
from assist.models.erfpspnet import ERFPSPNet
from assist.models.espnetv2 import ESPNetv2, share_slopes
from assist.models.linknet import LinkNet


@dataclass(frozen=True)
class ModelSpec:
    build: Callable[[int], nn.Module]
    summary: str
    # a variant made from another model: its name, and the conversion that makes this one from
    # it (so a recipe can start a variant from that model's weights, see assist/train.py)
    base: str | None = None
    convert: Callable[[nn.Module], nn.Module] | None = None


REGISTRY: dict[str, ModelSpec] = {
    "erfpsp-seq": ModelSpec(
        lambda n: ERFPSPNet(n, "sequential"), "ERF-PSPNet, sequential dilations 2x(2,4,8,16)"
    ),
    "erfpsp-hier4x2": ModelSpec(
        lambda n: ERFPSPNet(n, "hier4x2"), "ERF-PSPNet, 2 hierarchical blocks of 4 branches"
    ),
    "erfpsp-hier3x3": ModelSpec(
        lambda n: ERFPSPNet(n, "hier3x3"), "ERF-PSPNet, 3 hierarchical blocks of 3 branches"
    ),
    "enet": ModelSpec(ENet, "ENet baseline (Paszke et al. 2016)"),
    "linknet": ModelSpec(LinkNet, "LinkNet baseline, ResNet-18 style encoder, no pretraining"),
    "espnetv2-s2": ModelSpec(
        lambda n: ESPNetv2(n, 2.0), "ESPNetv2, width scale 2.0 (Cityscapes weights in shared/)"
    ),
    "espnetv2-s2-ls": ModelSpec(
        lambda n: share_slopes(ESPNetv2(n, 2.0)),
        "ESPNetv2, width scale 2.0, one PReLU slope per layer (fused by onnxruntime)",
        base="espnetv2-s2",
        convert=share_slopes,
    ),
    "espnetv2-s1": ModelSpec(
        lambda n: ESPNetv2(n, 1.0), "ESPNetv2, width scale 1.0 (Cityscapes weights in shared/)"
    ),
}


def model_names() -> list[str]:
    return list(REGISTRY)


def create_model(name: str, num_classes: int) -> nn.Module:
    """Build model `name` with `num_classes` outputs (randomly initialised)."""
    try:
        spec = REGISTRY[name]
    except KeyError:
        raise ValueError(f"unknown model '{name}'; valid names: {', '.join(REGISTRY)}") from None
    if num_classes < 1:
        raise ValueError(f"num_classes must be at least 1, got {num_classes}")
    return spec.build(num_classes)
