"""Start training from an exported model: the weights of an assist ONNX file back into torch.

Only the ONNX file of a finished run is kept (checkpoints are not), so continuing from a shipped
model (`init: {weights: config/models/default.onnx}` in a recipe) must read its weights back.
The export folded every batch norm that directly follows a convolution into that convolution
(W' = W * gamma / sigma, b' = beta - gamma * mu / sigma), and gave the folded tensors generated
names (`onnx::Conv_123`); the rest keep their parameter names.

How the tensors are found again, without relying on generated names: the same architecture is
exported once more from `model` itself, with every parameter set to distinct random values and
every batch norm to the identity, so each folded convolution weight equals its torch weight. The
two graphs must have the same nodes in the same order; each initializer of the file then belongs
to the torch tensor that its counterpart in the reference graph equals (by value, within float
rounding), and a folded bias to the batch norm paired with its convolution.

A folded pair is loaded as convolution W' and a batch norm that is the identity on W' x + b'
in eval mode. So that it also behaves so in training mode, where a batch norm divides by the
statistics of each batch, `recalibrate` later sets each such norm's running mean and variance to
the statistics of its input on training batches and its scale and shift to match: in eval mode
that is exactly the same function, and in training mode about the same. Before returning, the
loaded model is checked against the file itself in onnxruntime (`assist.export.parity`).
"""

from __future__ import annotations

import io
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, cast

import numpy as np
import torch
from torch import nn

from assist.models.stats import probe
from assist.runtime import ModelError, ModelMeta
from devices.labels import LabelSet


class ReimportError(ModelError):
    """An ONNX file whose weights cannot be read back into the model."""


@dataclass
class Reimported:
    """What `load_onnx_weights` did: the batch norms it rebuilt from folded convolutions."""

    folded: list[nn.BatchNorm2d] = field(default_factory=list)
    tensors: int = 0  # torch tensors loaded from the file


def _load(path: Path) -> Any:
    """The ONNX file, or a ReimportError naming it."""
    import onnx

    if not path.is_file():
        raise ReimportError(f"{path}: ONNX model not found")
    try:
        return onnx.load(str(path))
    except Exception as exc:  # onnx raises DecodeError and others for a bad file
        raise ReimportError(f"{path}: not a readable ONNX model ({type(exc).__name__})") from None


def restore_prelus(proto: Any) -> None:
    """Undo, in place, what `assist.export.fast_prelus` did at export (the nodes it named with
    `PRELU_TAG`): each LeakyRelu, each x + (1 - a) Relu(-x) of depthwise convolutions, and each
    Mul and Max / Min of the exports before those, becomes again the PRelu torch traces, a
    LeakyRelu's slope an initializer of the shape torch's exporter gives a single slope, so the
    graph matches the reference export."""
    from onnx import helper, numpy_helper

    from assist.export import PRELU_TAG, drop_unused

    nodes = []
    slopes: dict[str, str] = {}  # PRelu name -> its slope: the Sub's 1 - a, or an older Mul's a x
    inputs: dict[str, str] = {}  # PRelu name -> its input, from the convolution of -x
    for k, node in enumerate(proto.graph.node):
        name, tag, rest = node.name.rpartition(PRELU_TAG)
        if not tag or rest not in ("", "_1ma", "_w", "_neg", "_rn", "_ax"):
            nodes.append(node)
            continue
        if rest == "_1ma" or (rest == "_ax" and node.op_type == "Mul"):
            slopes[name] = node.input[1]
        elif rest == "_neg":
            inputs[name] = node.input[0]
        if rest:
            continue
        if node.op_type == "LeakyRelu":
            alpha = next((a.f for a in node.attribute if a.name == "alpha"), 0.01)
            slope = numpy_helper.from_array(
                np.full((1, 1, 1), alpha, np.float32), f"assist::prelu_slope_{k}"
            )
            proto.graph.initializer.append(slope)
            slope_name = slope.name
        else:
            slope_name = slopes.pop(name)
        x = inputs.pop(name, node.input[0])
        nodes.append(helper.make_node("PRelu", [x, slope_name], list(node.output), name))
    del proto.graph.node[:]
    proto.graph.node.extend(nodes)
    drop_unused(proto.graph)


def _meta(proto: Any, path: Path) -> ModelMeta:
    return ModelMeta.from_props({p.key: p.value for p in proto.metadata_props}, str(path))


def read_meta(path: Path) -> ModelMeta:
    """The assist metadata of the ONNX file `path`."""
    return _meta(_load(path), path)


def model_from_onnx(path: Path | str) -> tuple[nn.Module, ModelMeta]:
    """The torch model of the assist ONNX export `path` with its weights read back
    (`load_onnx_weights`), in eval mode, and the file's metadata."""
    from assist.models import create_model

    path = Path(path)
    meta = read_meta(path)
    model = create_model(meta.model, len(meta.label_set.classes))
    load_onnx_weights(model, path, meta.label_set, meta.model)
    return model.eval(), meta


def _norm(bn: nn.BatchNorm2d) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
    """A batch norm's scale, shift, running mean and running variance."""
    parts = (bn.weight, bn.bias, bn.running_mean, bn.running_var)
    if any(t is None for t in parts):
        raise ReimportError("only batch norms with a scale, a shift and running statistics fold")
    return cast(tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor], parts)


def _paired_norms(model: nn.Module, width: int, height: int) -> dict[nn.Conv2d, nn.BatchNorm2d]:
    """Each batch norm whose input is exactly a convolution's output, by that convolution."""
    # the outputs are kept alive for the pass, so an id is never reused by another tensor
    produced: dict[int, tuple[nn.Conv2d, torch.Tensor]] = {}
    pairs: dict[nn.Conv2d, nn.BatchNorm2d] = {}
    hooks = []
    for m in model.modules():
        if isinstance(m, nn.Conv2d):

            def made(mod: nn.Module, _inp: tuple[torch.Tensor, ...], out: torch.Tensor) -> None:
                produced[id(out)] = (mod, out)  # type: ignore[assignment]

            hooks.append(m.register_forward_hook(made))
        elif isinstance(m, nn.BatchNorm2d):

            def seen(mod: nn.Module, inp: tuple[torch.Tensor, ...]) -> None:
                entry = produced.get(id(inp[0]))
                if entry is not None and entry[1] is inp[0]:
                    pairs[entry[0]] = mod  # type: ignore[assignment]

            hooks.append(m.register_forward_pre_hook(seen))
    probe(model, hooks, width, height)
    return pairs


def _unused(model: nn.Module, width: int, height: int) -> set[str]:
    """The parameters no output depends on (an ERF-PSPNet's encoder-only head, the activation
    of an ESPNetv2 block that downsamples), which an export leaves out."""
    model.zero_grad(set_to_none=True)
    model(torch.zeros(1, 3, height, width)).sum().backward()
    out = {k for k, p in model.named_parameters() if p.grad is None}
    model.zero_grad(set_to_none=True)
    return out


def _export_proto(model: nn.Module, width: int, height: int, opset: int) -> object:
    import onnx

    from assist.export import trace_onnx

    buf = io.BytesIO()
    trace_onnx(model, width, height, buf, opset)
    return onnx.load_from_string(buf.getvalue())


def _nodes(proto: object) -> list[tuple[str, list[str]]]:
    """The graph's nodes as (op type, input names), without Identity nodes: an input that an
    Identity passes on is named by what it passes (the exporter adds them where it merges equal
    tensors)."""
    alias: dict[str, str] = {}
    out = []
    for n in proto.graph.node:  # type: ignore[attr-defined]
        inputs = [alias.get(i, i) for i in n.input]
        if n.op_type == "Identity":
            alias[n.output[0]] = inputs[0]
        else:
            out.append((n.op_type, inputs))
    return out


def _initializers(proto: object) -> dict[str, np.ndarray]:
    from onnx import numpy_helper

    return {t.name: numpy_helper.to_array(t) for t in proto.graph.initializer}  # type: ignore[attr-defined]


def load_onnx_weights(
    model: nn.Module, path: Path | str, labels: LabelSet, name: str
) -> Reimported:
    """Load the weights of the assist ONNX export `path` into `model` (built as `name` for
    `labels`), every trainable tensor strictly; raises ReimportError naming what does not fit."""
    from assist.export import OPSET

    path = Path(path)
    proto = _load(path)
    restore_prelus(proto)
    meta = _meta(proto, path)
    if "tta" in meta.extra:
        raise ReimportError(
            f"init.weights: {path} is a test-time-augmented teacher (assist export --tta), "
            "several runs of the model in one graph; start from the checkpoint or the plain "
            "export it was made from"
        )
    if meta.model != name or [c.name for c in meta.label_set.classes] != [
        c.name for c in labels.classes
    ]:
        raise ReimportError(
            f"init.weights: {path} is a {meta.model} export for label set "
            f"'{meta.label_set.name}'; the recipe trains {name} for '{labels.name}'"
        )
    opset = next((o.version for o in proto.opset_import if o.domain in ("", "ai.onnx")), OPSET)
    w, h = meta.width, meta.height
    model.eval()
    pairs = _paired_norms(model, w, h)
    initial = {k: v.clone() for k, v in model.state_dict().items()}
    unused = _unused(model, w, h)
    gen = torch.Generator().manual_seed(0)

    def rand(t: torch.Tensor, lo: float, hi: float) -> None:
        t.copy_(torch.rand(t.shape, generator=gen) * (hi - lo) + lo)

    with torch.no_grad():  # distinct values everywhere, so the export merges no two tensors
        for p in model.parameters():
            rand(p, -1.0, 1.0)
        for m in model.modules():
            if isinstance(m, nn.BatchNorm2d):
                gamma, _, mu, var = _norm(m)
                rand(gamma, 0.5, 1.5)
                rand(var, 0.5, 1.5)
                rand(mu, -1.0, 1.0)
    ref = _export_proto(model, w, h, opset)
    got_nodes, ref_nodes = _nodes(proto), _nodes(ref)
    if [n[0] for n in got_nodes] != [n[0] for n in ref_nodes]:
        raise ReimportError(
            f"{path}: its graph ({len(got_nodes)} nodes) is not what this version of {name} "
            f"exports ({len(ref_nodes)} nodes); it was exported from other model code or by "
            f"another exporter (the file's: {proto.producer_name} {proto.producer_version}; "
            f"here: {ref.producer_name} {ref.producer_version})"  # type: ignore[attr-defined]
        )
    got_init, ref_init = _initializers(proto), _initializers(ref)
    named: dict[str, torch.Tensor] = dict(model.named_parameters())
    named.update({k: v for k, v in model.named_buffers() if not k.endswith("num_batches_tracked")})
    # what each reference initializer can be: a tensor as it is, or a folded pair's weight or bias
    candidates: dict[int, list[tuple[str, object, np.ndarray]]] = {}

    def offer(kind: str, what: object, value: torch.Tensor) -> None:
        v = value.detach().double().numpy().ravel()
        candidates.setdefault(v.size, []).append((kind, what, v))

    for k, t in named.items():
        offer("tensor", k, t)
    for conv, bn in pairs.items():
        gamma, beta, mu, var = (t.double() for t in _norm(bn))
        scale = gamma / torch.sqrt(var + bn.eps)
        offer("weight", conv, conv.weight.double() * scale.reshape(-1, 1, 1, 1))
        bias = beta - mu * scale
        if conv.bias is not None:
            bias = bias + conv.bias.double() * scale
        offer("bias", conv, bias)
    loaded: dict[str, torch.Tensor] = {}
    fused: dict[nn.Conv2d, dict[str, np.ndarray]] = {}
    seen: set[str] = set()
    for (_, g_in), (_, r_in) in zip(got_nodes, ref_nodes, strict=True):
        for gi, ri in zip(g_in, r_in, strict=False):
            if ri in seen or ri not in ref_init or gi not in got_init:
                continue
            seen.add(ri)
            value, target = ref_init[ri], got_init[gi]
            if not np.issubdtype(value.dtype, np.floating):
                continue
            tol = 1e-5 * max(1e-6, float(np.abs(value).max()))
            match = [
                (kind, what)
                for kind, what, v in candidates.get(value.size, [])
                if np.abs(v - value.ravel()).max() <= tol
            ]
            if not match:
                if np.array_equal(target, value):
                    continue  # a constant of the architecture, the same in both
                raise ReimportError(
                    f"{path}: initializer {gi} (shape {list(target.shape)}) is none of the "
                    f"tensors of {name}; cannot tell where it belongs"
                )
            if len(match) > 1:
                raise ReimportError(
                    f"{path}: initializer {gi} (shape {list(target.shape)}) fits "
                    f"{len(match)} tensors of {name}; cannot tell which"
                )
            kind, what = match[0]
            if kind == "tensor":
                key = str(what)
                loaded[key] = torch.from_numpy(target.astype(np.float32)).reshape(named[key].shape)
            else:
                fused.setdefault(what, {})[kind] = target  # type: ignore[arg-type]
    names = {id(m): k for k, m in model.named_modules()}
    folded: list[nn.BatchNorm2d] = []
    for conv, parts in fused.items():
        bn = pairs[conv]
        if set(parts) != {"weight", "bias"}:
            raise ReimportError(
                f"{path}: the folded {names[id(conv)]} + {names[id(bn)]} lacks its "
                f"{'bias' if 'weight' in parts else 'weight'}"
            )
        c, b = names[id(conv)], names[id(bn)]
        loaded[f"{c}.weight"] = torch.from_numpy(parts["weight"].astype(np.float32)).reshape(
            conv.weight.shape
        )
        if conv.bias is not None:
            loaded[f"{c}.bias"] = torch.zeros(conv.out_channels)
        loaded[f"{b}.weight"] = torch.ones(bn.num_features)
        loaded[f"{b}.bias"] = torch.from_numpy(parts["bias"].astype(np.float32).ravel())
        loaded[f"{b}.running_mean"] = torch.zeros(bn.num_features)
        loaded[f"{b}.running_var"] = torch.full((bn.num_features,), 1.0 - bn.eps)
        folded.append(bn)
    for key in unused - set(loaded):  # no part of the output: as the model starts them
        loaded[key] = initial[key]
    missing = sorted(set(named) - set(loaded))
    if missing:
        raise ReimportError(
            f"{path}: no weights found for {len(missing)} tensors of {name}: {', '.join(missing[:5])}"
        )
    state = model.state_dict()
    state.update(loaded)
    model.load_state_dict(state, strict=True)
    _check_against_file(model, path, w, h)
    return Reimported(folded=folded, tensors=len(loaded))


def _check_against_file(model: nn.Module, path: Path, w: int, h: int) -> None:
    import onnxruntime as ort

    from assist.export import parity

    x = torch.rand(1, 3, h, w, generator=torch.Generator().manual_seed(1)) * 4 - 2
    with torch.inference_mode():
        ref = model.eval()(x).numpy()
    sess = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    got = sess.run(None, {sess.get_inputs()[0].name: x.numpy()})[0]
    check = parity(ref, got)
    if not check.ok:
        raise ReimportError(
            f"{path}: the weights read back do not reproduce the file (largest logit difference "
            f"{check.max_diff:.3g} of a range of {check.scale:.3g}; classes agree on "
            f"{100 * check.agree:.2f} % of pixels)"
        )


def recalibrate(
    model: nn.Module, norms: list[nn.BatchNorm2d], batches: Iterable[torch.Tensor]
) -> int:
    """Give each batch norm rebuilt from a folded convolution the statistics of its input on
    `batches` (NCHW image tensors), keeping the eval-mode function unchanged: running mean m and
    variance v of its input, scale sqrt(v + eps), shift b + m. Returns the images used."""
    if not norms:
        return 0
    sums: dict[nn.BatchNorm2d, list[torch.Tensor]] = {bn: [] for bn in norms}
    hooks = []
    for bn in norms:

        def seen(mod: nn.Module, inp: tuple[torch.Tensor, ...]) -> None:
            x = inp[0].double()
            sums[mod].append(  # type: ignore[index]
                torch.stack([x.mean((0, 2, 3)), (x * x).mean((0, 2, 3))]) * x.shape[0]
            )

        hooks.append(bn.register_forward_pre_hook(seen))
    images = 0
    was = model.training
    model.eval()
    try:
        with torch.inference_mode():
            for x in batches:
                model(x)
                images += int(x.shape[0])
    finally:
        for hk in hooks:
            hk.remove()
        model.train(was)
    if images == 0:
        raise ReimportError("recalibrate: no batches to measure the batch norms' inputs on")
    with torch.no_grad():
        for bn in norms:
            s = torch.stack(sums[bn]).sum(0) / images
            mean, var = s[0], (s[1] - s[0] * s[0]).clamp_min(0.0)
            gamma, beta, mu, running_var = _norm(bn)
            mu.copy_(mean.float())
            running_var.copy_(var.float())
            beta.add_(mean.float())
            gamma.copy_(torch.sqrt(var + bn.eps).float())
    return images
