"""An exported model's weights read back into torch (assist/models/reimport.py), so a recipe can
continue from a shipped ONNX file."""

from __future__ import annotations

import copy
from pathlib import Path

import numpy as np
import onnx
import pytest
import torch
import yaml
from torch import nn

from app.cli import main
from assist.export import export_onnx, load_checkpoint
from assist.models import create_model
from assist.models.espnetv2 import share_slopes
from assist.models.reimport import ReimportError, load_onnx_weights, read_meta, recalibrate
from assist.runtime import ModelMeta
from assist.train import _init, load_config, tie_step, train
from devices.labels import load_label_set
from devices.schema import ConfigError
from tests.test_curbs import write_camvid

LABELS = load_label_set("assist")
W, H = 64, 48


def trained_like(name: str, seed: int = 0) -> nn.Module:
    """A model whose batch norms are far from the identity, as after training."""
    torch.manual_seed(seed)
    model = create_model(name, len(LABELS.classes))
    with torch.no_grad():
        for m in model.modules():
            if isinstance(m, nn.BatchNorm2d):
                m.weight.uniform_(0.5, 2.0)
                m.bias.uniform_(-0.5, 0.5)
                m.running_mean.uniform_(-0.3, 0.3)
                m.running_var.uniform_(0.2, 3.0)
        # slopes of every kind the export rewrites: all <= 1, all >= 1, both, one per layer
        ranges = [(-0.5, 0.5), (1.0, 1.5), (-0.5, 1.5)]
        for i, m in enumerate(x for x in model.modules() if isinstance(x, nn.PReLU)):
            m.weight.uniform_(*ranges[i % 3])
    return model.eval()


def export(model: nn.Module, name: str, path: Path) -> Path:
    return export_onnx(model, ModelMeta(model=name, label_set=LABELS, width=W, height=H), path)


@pytest.mark.parametrize("name", ["erfpsp-seq", "espnetv2-s1", "espnetv2-s2-ls"])
def test_an_export_reads_back_into_the_same_model(name: str, tmp_path: Path) -> None:
    source = trained_like(name)
    path = export(source, name, tmp_path / "m.onnx")
    model = create_model(name, len(LABELS.classes))
    own = {k: v.clone() for k, v in model.state_dict().items()}
    done = load_onnx_weights(model, path, LABELS, name)
    norms = [m for m in model.modules() if isinstance(m, nn.BatchNorm2d)]
    assert 0 < len(done.folded) <= len(norms)
    x = torch.randn(2, 3, H, W, generator=torch.Generator().manual_seed(3))
    with torch.inference_mode():
        ref, got = source(x).numpy(), model.eval()(x).numpy()
    assert np.abs(got - ref).max() <= 1e-4 * np.abs(ref).max()
    # a tensor no output depends on (not in the file) keeps the model's own value
    unused = (
        "encoder_head.weight"
        if name == "erfpsp-seq"
        else "base_net.level2_0.eesp.module_act.weight"
    )
    assert torch.equal(model.state_dict()[unused], own[unused])
    head = "decoder.classifier.weight" if name == "erfpsp-seq" else "bu_dec_l4.merge_layer.3.weight"
    assert not torch.equal(model.state_dict()[head], own[head])


def test_recalibration_keeps_eval_and_steadies_training_mode(tmp_path: Path) -> None:
    name = "erfpsp-seq"
    path = export(trained_like(name), name, tmp_path / "m.onnx")
    model = create_model(name, len(LABELS.classes))
    done = load_onnx_weights(model, path, LABELS, name)
    x = torch.randn(8, 3, H, W, generator=torch.Generator().manual_seed(4))

    folded = {k for k, m in model.named_modules() if any(m is f for f in done.folded)}
    # the three downsamplers' norms follow a concatenation: not folded, read back as they are
    assert len(folded) == sum(isinstance(m, nn.BatchNorm2d) for m in model.modules()) - 3

    def training_mode(m: nn.Module) -> np.ndarray:
        """The folded norms on batch statistics, the rest (dropout, other norms) as in eval."""
        m = copy.deepcopy(m).eval()
        for k, d in m.named_modules():
            if k in folded:
                d.train()
        with torch.inference_mode():
            return m(x).numpy()

    with torch.inference_mode():
        before = model.eval()(x).numpy()
    drift_before = np.abs(training_mode(model) - before).max()
    assert recalibrate(model, done.folded, [x[:4], x[4:]]) == 8
    with torch.inference_mode():
        after = model.eval()(x).numpy()
    scale = np.abs(before).max()
    assert np.abs(after - before).max() <= 1e-4 * scale  # the same function in eval mode
    drift_after = np.abs(training_mode(model) - before).max()
    # on the batch the norms were calibrated on, their batch statistics are their running ones
    assert drift_after <= 1e-3 * scale < drift_before


def test_another_model_or_graph_is_refused(tmp_path: Path) -> None:
    path = export(trained_like("erfpsp-seq"), "erfpsp-seq", tmp_path / "m.onnx")
    with pytest.raises(ReimportError, match=r"is a erfpsp-seq export.*trains espnetv2-s1"):
        load_onnx_weights(create_model("espnetv2-s1", 15), path, LABELS, "espnetv2-s1")
    proto = onnx.load(str(path))
    for p in proto.metadata_props:
        if p.key == "assist.model":
            p.value = "erfpsp-hier4x2"
    onnx.save(proto, str(tmp_path / "claims.onnx"))
    with pytest.raises(ReimportError, match="exported from other model code"):
        load_onnx_weights(
            create_model("erfpsp-hier4x2", 15), tmp_path / "claims.onnx", LABELS, "erfpsp-hier4x2"
        )
    with pytest.raises(ReimportError, match="not found"):
        load_onnx_weights(create_model("erfpsp-seq", 15), tmp_path / "no.onnx", LABELS, "x")


def tiny_recipe(model: str, camvid: Path, start: Path, epochs: int = 1) -> dict[str, object]:
    """A recipe of a few 64x48 CamVid-like images, starting from the export `start`."""
    return {
        "model": model,
        "width": W,
        "height": H,
        "batch_size": 2,
        "samples_per_epoch": 4,
        "workers": 0,
        "init": {"weights": str(start)},
        "train": [{"kind": "camvid", "root": str(camvid)}],
        "val": [{"kind": "camvid", "root": str(camvid)}],
        "loss": {"kind": "ce"},
        "stages": [{"name": "full", "epochs": epochs}],
    }


def test_a_recipe_continues_from_an_onnx_export(tmp_path: Path) -> None:
    camvid = write_camvid(tmp_path / "camvid", n=4)
    name = "espnetv2-s1"
    start = export(trained_like(name), name, tmp_path / "start.onnx")
    cfg = tiny_recipe(name, camvid, start)
    recipe = tmp_path / "r.yaml"
    recipe.write_text(yaml.safe_dump(cfg))
    last = train(load_config(recipe), tmp_path / "run", progress=False)
    assert last["global_epoch"] == 1 and np.isfinite(last["loss"])
    # a variant starts from its base model's export: the weights pass through its conversion
    variant = copy.deepcopy(cfg)
    variant["model"] = "espnetv2-s2-ls"
    base = trained_like("espnetv2-s2")
    variant["init"] = {"weights": str(export(base, "espnetv2-s2", tmp_path / "s2.onnx"))}
    recipe.write_text(yaml.safe_dump(variant))
    cfg_v = load_config(recipe)
    data = [(torch.rand(3, H, W), torch.zeros(H, W, dtype=torch.long))] * 4
    model = create_model("espnetv2-s2-ls", len(LABELS.classes))
    assert _init(model, cfg_v, LABELS, data) == []  # type: ignore[arg-type]
    slopes = {k: float(v) for k, v in model.state_dict().items() if k.endswith("act.weight")}
    want = dict(base.named_modules())
    key = "base_net.level1.act.weight"
    assert slopes[key] == pytest.approx(float(want["base_net.level1.act"].weight.detach().mean()))
    x = torch.rand(2, 3, H, W, generator=torch.Generator().manual_seed(5))
    with torch.inference_mode():  # the base's function with each layer's mean slope
        ref, got = share_slopes(copy.deepcopy(base)).eval()(x), model.eval()(x)
    assert torch.allclose(got, ref, atol=1e-4 * float(ref.abs().max()))
    # an export of another model is refused with one line, naming both
    cfg["init"] = {
        "weights": str(export(trained_like("erfpsp-seq"), "erfpsp-seq", tmp_path / "o.onnx"))
    }
    recipe.write_text(yaml.safe_dump(cfg))
    assert main(["train", "--config", str(recipe), "--out", str(tmp_path / "r2"), "-q"]) == 2


def test_tied_slopes_train_into_the_one_slope_variant(tmp_path: Path) -> None:
    camvid = write_camvid(tmp_path / "camvid", n=4)
    start = export(trained_like("espnetv2-s2"), "espnetv2-s2", tmp_path / "s.onnx")
    cfg = tiny_recipe("espnetv2-s2", camvid, start, epochs=2)
    cfg["tie_slopes"] = {"epochs": 1, "variant": "espnetv2-s2-ls"}
    recipe = tmp_path / "r.yaml"
    recipe.write_text(yaml.safe_dump(cfg))
    train(load_config(recipe), tmp_path / "run", progress=False)
    last, best = (load_checkpoint(tmp_path / "run" / f) for f in ("last.pt", "best.pt"))
    assert last.meta.model == "espnetv2-s2" and best.meta.model == "espnetv2-s2-ls"
    for m in last.model.modules():  # tied: each layer's slopes one value
        if isinstance(m, nn.PReLU):
            assert float(m.weight.detach().max() - m.weight.detach().min()) == 0.0
    x = torch.rand(1, 3, H, W, generator=torch.Generator().manual_seed(6))
    if best.state["epoch"] == 2:  # the last epoch was the best: the same function
        with torch.inference_mode():
            assert torch.allclose(best.model.eval()(x), last.model.eval()(x), atol=1e-5)
    # half way, the spread of each layer's slopes is half what it was
    model = trained_like("espnetv2-s2")
    act = model.base_net.level1.act.weight
    spread = float(act.detach().max() - act.detach().min())
    for step in range(1, 3):
        tie_step(model, step, 4)
    assert float(act.detach().max() - act.detach().min()) == pytest.approx(spread / 2, rel=1e-5)
    cfg["tie_slopes"] = {"epochs": 1, "variant": "espnetv2-s1"}
    recipe.write_text(yaml.safe_dump(cfg))
    with pytest.raises(ConfigError, match="not a one-slope variant of espnetv2-s2"):
        train(load_config(recipe), tmp_path / "r3", progress=False)


def test_the_shipped_default_reads_back() -> None:
    """config/models/default.onnx, the start of the next recipe that continues from it."""
    path = Path(__file__).resolve().parents[1] / "config" / "models" / "default.onnx"
    name = read_meta(path).model
    model = create_model(name, len(LABELS.classes))
    done = load_onnx_weights(model, path, LABELS, name)  # checked against the file inside
    assert done.folded and done.tensors > 100


def test_an_export_is_exported_anew_at_another_size(tmp_path: Path) -> None:
    from assist.models.reimport import model_from_onnx
    from assist.runtime import Segmenter

    source = trained_like("espnetv2-s1")
    path = export(source, "espnetv2-s1", tmp_path / "m.onnx")
    model, meta = model_from_onnx(path)
    assert meta.model == "espnetv2-s1" and not model.training
    big = tmp_path / "big.onnx"
    assert main(["export", str(path), "--out", str(big), "--size", "96x72"]) == 0
    seg = Segmenter(big)
    assert (seg.meta.width, seg.meta.height) == (96, 72)
    x = torch.rand(1, 3, 72, 96, generator=torch.Generator().manual_seed(2)) * 4 - 2
    with torch.inference_mode():
        ref = source(x).numpy()
    assert np.abs(seg.logits(x.numpy()) - ref).max() <= 1e-4 * np.abs(ref).max()
