"""Start a model from published weights: load a plain state dict strictly and map its classifier
onto another label set.

The Cityscapes-trained ESPNetv2 files (`../shared/weights/espnetv2-cityscapes/`) predict the 19
Cityscapes train ids plus background. `CITYSCAPES_TRAIN` names those 20 channels; the assist set's
`cityscapes` mapping (config/labels/assist.yaml) says which assist class each one becomes. A model
for the assist set keeps every pretrained tensor but the classifier, whose rows are copied from the
first Cityscapes channel that maps onto each assist class. Classes no channel maps onto (curb,
crosswalk, obstacle) get fresh rows seeded from a related channel (`FRESH_SEEDS`: a curb is the
sidewalk's edge, a crosswalk lies on the road) with a little noise and a bias one logit lower, so
before training they never win the argmax and the mapped classes keep their zero-shot
predictions, yet a short fine-tuning can move them: a row started from near zero with a bias
far below the others (the first version) did not learn curbs in 300 Adam steps at 2e-4.
"""

from __future__ import annotations

from pathlib import Path

import torch
from torch import nn

from devices.labels import LabelSet

# The 20 output channels of the Cityscapes models, in order (train ids 0-18, then background).
CITYSCAPES_TRAIN = (
    "road",
    "sidewalk",
    "building",
    "wall",
    "fence",
    "pole",
    "traffic light",
    "traffic sign",
    "vegetation",
    "terrain",
    "sky",
    "person",
    "rider",
    "car",
    "truck",
    "bus",
    "train",
    "motorcycle",
    "bicycle",
    "background",
)
# Which Cityscapes channel a class without one starts from, and how far below it (logits).
FRESH_SEEDS = {"curb": "sidewalk", "crosswalk": "road", "obstacle": "background"}
FRESH_BIAS_MARGIN = 1.0
FRESH_NOISE = 0.01


class PretrainedError(ValueError):
    """A weight file is missing, unreadable or does not fit the model."""


def channel_sources(
    target: LabelSet, source: tuple[str, ...] = CITYSCAPES_TRAIN
) -> list[int | None]:
    """For each class of `target`, the first `source` channel mapped onto it (None: fresh)."""
    mapping = target.mappings.get("cityscapes", {})
    out: list[int | None] = []
    for cls in target.classes:
        out.append(
            next((i for i, name in enumerate(source) if mapping.get(name) == cls.name), None)
        )
    return out


def read_state_dict(path: Path | str) -> dict[str, torch.Tensor]:
    """A plain state dict of tensors, loaded safely (weights_only)."""
    from assist.export import torch_load

    raw = torch_load(Path(path), PretrainedError, "torch state dict")
    if isinstance(raw, dict) and "state_dict" in raw and isinstance(raw["state_dict"], dict):
        raw = raw["state_dict"]
    if not isinstance(raw, dict) or not all(isinstance(v, torch.Tensor) for v in raw.values()):
        raise PretrainedError(f"{path}: expected a state dict of tensors")
    return dict(raw)


def load_pretrained(model: nn.Module, path: Path | str, target: LabelSet) -> list[str]:
    """Load Cityscapes weights into `model` (built for `target`'s classes), every tensor strictly
    except the classifier, which is mapped with `channel_sources`. Returns the fresh classes."""
    state = read_state_dict(path)
    classifier = getattr(model, "classifier", None)
    if not isinstance(classifier, nn.Conv2d) or classifier.bias is None:
        raise PretrainedError(f"{type(model).__name__} has no mappable classifier")
    names = {id(p): n for n, p in model.named_parameters()}
    w_key, b_key = names[id(classifier.weight)], names[id(classifier.bias)]
    if w_key not in state or b_key not in state:
        raise PretrainedError(f"{path}: no classifier tensors '{w_key}', '{b_key}'")
    src_w, src_b = state.pop(w_key), state.pop(b_key)
    if src_w.shape[0] != len(CITYSCAPES_TRAIN):
        raise PretrainedError(
            f"{path}: classifier has {src_w.shape[0]} outputs, expected {len(CITYSCAPES_TRAIN)} (Cityscapes)"
        )
    body = {k: v for k, v in model.state_dict().items() if k not in (w_key, b_key)}
    missing = sorted(set(body) - set(state))
    unexpected = sorted(set(state) - set(body))
    if missing or unexpected:
        raise PretrainedError(
            f"{path}: does not fit {type(model).__name__}: missing {missing[:5]}, unexpected {unexpected[:5]}"
        )
    for k, v in state.items():
        if body[k].shape != v.shape:
            raise PretrainedError(
                f"{path}: '{k}' has shape {tuple(v.shape)}, the model expects {tuple(body[k].shape)}"
            )
    model.load_state_dict({**state, w_key: classifier.weight, b_key: classifier.bias}, strict=True)
    sources = channel_sources(target)
    fresh = []
    gen = torch.Generator().manual_seed(0)
    with torch.no_grad():
        for row, src in enumerate(sources):
            if src is None:
                name = target.classes[row].name
                fresh.append(name)
                seed = CITYSCAPES_TRAIN.index(FRESH_SEEDS.get(name, "background"))
                noise = FRESH_NOISE * torch.randn(classifier.weight.shape[1:], generator=gen)
                classifier.weight[row] = src_w[seed] + noise
                classifier.bias[row] = src_b[seed] - FRESH_BIAS_MARGIN
            else:
                classifier.weight[row] = src_w[src]
                classifier.bias[row] = src_b[src]
    return fresh
