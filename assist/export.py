"""Checkpoints, ONNX export (with the assist metadata) and int8 static quantisation."""

from __future__ import annotations

import warnings
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from assist.models import create_model
from assist.runtime import ModelError, ModelMeta
from devices.labels import load_label_set

OPSET = 17
CHECKPOINT_FORMAT = "assist-checkpoint/1"


@dataclass
class Checkpoint:
    model: nn.Module
    meta: ModelMeta
    state: dict[str, Any]  # training state (epoch, optimiser, ...) when present


def _check_classes(model: nn.Module, meta: ModelMeta) -> None:
    """The model's output channels must match the label set it is described with."""
    was = model.training
    model.eval()
    with torch.inference_mode():
        channels = int(model(torch.zeros(1, 3, 64, 64)).shape[1])
    model.train(was)
    n = len(meta.label_set.classes)
    if channels != n:
        raise ModelError(
            f"model '{meta.model}' outputs {channels} classes but label set '{meta.label_set.name}' has {n}"
        )


def save_checkpoint(path: Path | str, model: nn.Module, meta: ModelMeta, **state: Any) -> None:
    """A torch checkpoint that `load_checkpoint` can read with weights_only=True."""
    torch.save(
        {
            "format": CHECKPOINT_FORMAT,
            "model": meta.model,
            "label_set": meta.label_set.name,
            "num_classes": len(meta.label_set.classes),
            "input": [meta.width, meta.height],
            "mean": list(meta.mean),
            "std": list(meta.std),
            "state_dict": model.state_dict(),
            "state": state,
        },
        str(path),
    )


def torch_load(path: Path, error: type[Exception], what: str) -> Any:
    """torch.load, safely (weights_only: tensors and plain values, never pickled code); a
    missing or unreadable file is one `error` naming it as `what`."""
    if not path.is_file():
        raise error(f"{path}: {what} not found")
    try:
        return torch.load(str(path), map_location="cpu", weights_only=True)
    except Exception as exc:  # torch raises many types for bad files
        raise error(f"{path}: not a readable {what} ({type(exc).__name__})") from None


def load_checkpoint(path: Path | str) -> Checkpoint:
    """Load safely (weights_only): tensors and plain values only, never pickled code."""
    path = Path(path)
    raw = torch_load(path, ModelError, "torch checkpoint")
    if not isinstance(raw, dict) or raw.get("format") != CHECKPOINT_FORMAT:
        raise ModelError(f"{path}: not an assist checkpoint (expected format {CHECKPOINT_FORMAT})")
    labels = load_label_set(raw["label_set"])
    model = create_model(raw["model"], raw["num_classes"])
    try:
        model.load_state_dict(raw["state_dict"])
    except RuntimeError as exc:
        raise ModelError(
            f"{path}: weights do not fit model '{raw['model']}': {str(exc)[:300]}"
        ) from None
    w, h = raw["input"]
    meta = ModelMeta(
        model=raw["model"],
        label_set=labels,
        width=int(w),
        height=int(h),
        mean=tuple(raw["mean"]),
        std=tuple(raw["std"]),
    )
    return Checkpoint(model=model.eval(), meta=meta, state=raw.get("state", {}))


@dataclass(frozen=True)
class Parity:
    max_diff: float  # largest |onnxruntime - torch| of any logit
    scale: float  # the logits' range (at least 1)
    agree: float  # share of pixels whose class agrees
    outside: float  # share of logits outside rtol 1e-3 / atol 1e-5 (reported, not judged)
    ok: bool


def parity(ref: np.ndarray, got: np.ndarray) -> Parity:
    """Whether an export's logits (`got`, NxKxHxW) match torch's (`ref`): no logit off by more
    than 0.01 % of the logits' range (float32 sums over a deep network differ near zero
    crossings, where an element-wise relative tolerance means nothing; an export bug is off by
    whole percent), and every pixel's class the same wherever its two best classes are further
    apart than twice that (a tie within the tolerance may fall either way)."""
    scale = max(1.0, float(np.abs(ref).max()))
    tol = 1e-4 * scale
    err = float(np.abs(got - ref).max())
    same = got.argmax(1) == ref.argmax(1)
    top2 = np.sort(ref, axis=1)[:, -2:]
    decided = top2[:, 1] - top2[:, 0] > 2 * tol
    outside = float((np.abs(got - ref) > 1e-5 + 1e-3 * np.abs(ref)).mean())
    ok = bool(same[decided].all()) and err <= tol
    return Parity(err, scale, float(same.mean()), outside, ok)


def trace_onnx(model: nn.Module, width: int, height: int, dest: Any, opset: int = OPSET) -> None:
    """The graph of `model` (in eval mode) at a fixed `width` x `height`, written to `dest` (a
    path or a binary file object): every export, and the reference graph that
    assist/models/reimport.py matches an export against, is made here, with the same settings."""
    dummy = torch.zeros(1, 3, height, width)
    with torch.inference_mode(), warnings.catch_warnings():
        # sizes are fixed at export by design (the runtime resizes to the model's input)
        warnings.simplefilter("ignore", torch.jit.TracerWarning)
        warnings.filterwarnings("ignore", message="Constant folding")
        torch.onnx.export(
            model,
            (dummy,),
            dest,
            input_names=["image"],
            output_names=["logits"],
            opset_version=opset,
            dynamo=False,
            do_constant_folding=True,
        )


#: The name suffix of the nodes `fast_prelus` writes, by which the reimport finds them again.
PRELU_TAG = "::prelu"


def fast_prelus(proto: Any) -> dict[str, int]:
    """Rewrite, in place, the PRelu nodes of the ONNX graph `proto` as equal operations that
    onnxruntime runs faster; returns how many became each. onnxruntime runs a per-channel PRelu
    (and the element-wise Max and Min that could stand for it) as a pass of its own between
    reorders out of and back into its blocked memory layout, which its convolutions keep
    (docs/training.md has the profile and the timings).
    - a single slope a: LeakyRelu(alpha=a), which onnxruntime fuses into the convolution before
      it (a model with one slope per layer, `assist.models.espnetv2.share_slopes`): the same
      values bit for bit;
    - one slope per channel of an image (slope shape C x 1 x 1): x + (1 - a) Relu(-x), as two
      depthwise 1x1 convolutions (weights -1, then 1 - a, the Relu and the Add fused into them)
      that stay in the blocked layout; PRelu's value rounded once more (1 - a is computed in
      the graph from the slope itself, which the file keeps);
    - any other slope: left a PRelu.
    The new nodes are named after the PRelu with `PRELU_TAG`, so assist/models/reimport.py can
    turn them back into the PRelu that torch traces."""
    from onnx import helper, numpy_helper, shape_inference

    graph = proto.graph
    inits = {i.name: i for i in graph.initializer}
    # the exporter shares equal tensors, passing one initializer on through Identity nodes
    for node in graph.node:
        if node.op_type == "Identity" and node.input[0] in inits:
            inits[node.output[0]] = inits[node.input[0]]
    inferred = shape_inference.infer_shapes(proto).graph
    ranks = {
        v.name: len(v.type.tensor_type.shape.dim)
        for v in [*inferred.value_info, *inferred.input]
        if v.type.tensor_type.HasField("shape")
    }
    counts = {"LeakyRelu": 0, "depthwise": 0, "PRelu": 0}
    one, axis = "assist::prelu_one", "assist::prelu_axis1"
    nodes = []
    for node in graph.node:
        slope = inits.get(node.input[1]) if node.op_type == "PRelu" else None
        if slope is None:
            nodes.append(node)
            continue
        a = numpy_helper.to_array(slope)
        x, out, name = node.input[0], list(node.output), node.name + PRELU_TAG
        if a.size == 1:
            leaky = helper.make_node("LeakyRelu", [x], out, name=name)
            leaky.attribute.append(helper.make_attribute("alpha", float(a.reshape(()))))
            nodes.append(leaky)
            counts["LeakyRelu"] += 1
        elif a.shape == (a.size, 1, 1) and ranks.get(x) == 4:
            if not counts["depthwise"]:
                graph.initializer.append(numpy_helper.from_array(np.ones((), a.dtype), one))
                graph.initializer.append(numpy_helper.from_array(np.array([1], np.int64), axis))
            c = a.size
            flip = f"assist::prelu_minus_ones_{c}"
            if flip not in inits:
                inits[flip] = numpy_helper.from_array(-np.ones((c, 1, 1, 1), a.dtype), flip)
                graph.initializer.append(inits[flip])
            complement, weight, neg, pos, scaled = (
                name + tag for tag in ("_1ma", "_w", "_neg", "_rn", "_ax")
            )
            nodes += [
                helper.make_node("Sub", [one, node.input[1]], [complement], name=complement),
                helper.make_node("Unsqueeze", [complement, axis], [weight], name=weight),
                helper.make_node("Conv", [x, flip], [neg], name=neg, group=c, kernel_shape=[1, 1]),
                helper.make_node("Relu", [neg], [pos], name=pos),
                helper.make_node(
                    "Conv", [pos, weight], [scaled], name=scaled, group=c, kernel_shape=[1, 1]
                ),
                helper.make_node("Add", [x, scaled], out, name=name),
            ]
            counts["depthwise"] += 1
        else:
            nodes.append(node)
            counts["PRelu"] += 1
    del graph.node[:]
    graph.node.extend(nodes)
    drop_unused(graph)
    return counts


def drop_unused(graph: Any) -> None:
    """Remove, in place, the Identity nodes and initializers that no node or output of the ONNX
    `graph` reads any more (after a rewrite of its nodes)."""
    while True:
        read = {name for node in graph.node for name in node.input}
        read.update(o.name for o in graph.output)
        dead = [n for n in graph.node if n.op_type == "Identity" and n.output[0] not in read]
        if not dead:
            break
        for node in dead:
            graph.node.remove(node)
    keep = [i for i in graph.initializer if i.name in read]
    del graph.initializer[:]
    graph.initializer.extend(keep)


def export_onnx(model: nn.Module, meta: ModelMeta, out: Path | str, opset: int = OPSET) -> Path:
    """Export at the metadata's input size (NCHW float32 `image` -> `logits`), metadata inside."""
    import onnx

    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    model = model.eval()
    _check_classes(model, meta)
    trace_onnx(model, meta.width, meta.height, str(out), opset)
    proto = onnx.load(str(out))
    fast_prelus(proto)
    for key, value in meta.to_props().items():
        entry = proto.metadata_props.add()
        entry.key, entry.value = key, value
    onnx.checker.check_model(proto)
    onnx.save(proto, str(out))
    return out


class _Calibration:
    """onnxruntime CalibrationDataReader over preprocessed images."""

    def __init__(self, name: str, batches: Iterable[np.ndarray]) -> None:
        self.name = name
        self.it = iter(batches)

    def get_next(self) -> dict[str, np.ndarray] | None:
        x = next(self.it, None)
        return None if x is None else {self.name: x}


def quantize_int8(
    onnx_in: Path | str, onnx_out: Path | str, calibration: Iterable[np.ndarray]
) -> Path:
    """Static int8 quantisation (QDQ, per-channel weights) calibrated on preprocessed images."""
    import onnx
    from onnxruntime.quantization import CalibrationMethod, QuantFormat, QuantType, quantize_static

    onnx_out = Path(onnx_out)
    quantize_static(
        str(onnx_in),
        str(onnx_out),
        _Calibration("image", calibration),
        quant_format=QuantFormat.QDQ,
        per_channel=True,
        activation_type=QuantType.QUInt8,
        weight_type=QuantType.QInt8,
        calibrate_method=CalibrationMethod.MinMax,
    )
    # keep the assist metadata on the quantised model
    src, dst = onnx.load(str(onnx_in)), onnx.load(str(onnx_out))
    del dst.metadata_props[:]
    for p in src.metadata_props:
        e = dst.metadata_props.add()
        e.key, e.value = p.key, p.value
    onnx.save(dst, str(onnx_out))
    return onnx_out
