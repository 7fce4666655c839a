"""Test-time augmentation (`assist export --tta`): the wrapper's arithmetic and its export."""

from pathlib import Path

import numpy as np
import pytest
import torch
import torch.nn.functional as F
from torch import nn

from app.cli import main
from assist.export import save_checkpoint
from assist.models import create_model
from assist.models.reimport import ReimportError, load_onnx_weights
from assist.models.tta import ViewAveraged, view_size
from assist.runtime import ModelMeta, Segmenter
from devices.labels import load_label_set

LABELS = load_label_set()
N = len(LABELS.classes)


class Lopsided(nn.Module):
    """Logits that depend on the column and the image size, so a mirror or a rescale shows."""

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        h, w = x.shape[-2:]
        col = torch.linspace(0.0, 1.0, int(w)).expand(1, 1, int(h), int(w))
        return torch.cat([x[:, :1] * 3 + col * 4, x[:, 1:2] - col, x[:, 2:3] * 0 + w / 50], 1)


def test_views_are_rounded_to_whole_strides() -> None:
    assert view_size(480, 640, 1.0) == (480, 640)
    assert view_size(480, 640, 1.25) == (600, 800)
    assert view_size(72, 96, 0.75) == (56, 72)  # 54 -> 56
    assert view_size(40, 40, 0.1) == (8, 8)  # at least one step
    assert view_size(30, 50, 1.0) == (30, 50)  # the input itself


def test_one_view_keeps_the_models_distribution() -> None:
    x = torch.randn(1, 3, 24, 40)
    m = Lopsided()
    got = ViewAveraged(m, [1.0], flip=False)(x)
    assert torch.allclose(got.softmax(1), m(x).softmax(1), atol=1e-6)


def test_views_average_probabilities_back_in_the_inputs_frame() -> None:
    x = torch.randn(1, 3, 24, 40)
    m = Lopsided()
    want = m(x).softmax(1) + m(x.flip(-1)).flip(-1).softmax(1)
    half = F.interpolate(x, size=(16, 24), mode="bilinear", align_corners=False)
    for view in (half, half.flip(-1)):
        y = m(view)
        y = y.flip(-1) if view is not half else y
        want = want + F.interpolate(y, size=(24, 40), mode="bilinear").softmax(1)
    got = ViewAveraged(m, [1.0, 0.6])(x)  # 0.6: 14.4 x 24 -> 16 x 24
    assert torch.allclose(got.exp(), want / 4, atol=1e-6)
    # mirrored input, mirrored answer: the views are symmetric
    again = ViewAveraged(m, [1.0, 0.6])(x.flip(-1))
    assert torch.allclose(again.flip(-1), got, atol=1e-5)


def test_a_certain_model_still_gives_finite_logits() -> None:
    class Certain(nn.Module):
        def forward(self, x: torch.Tensor) -> torch.Tensor:
            return torch.cat([x[:, :1] * 0 + 500.0, x[:, 1:2] * 0 - 500.0], 1)

    out = ViewAveraged(Certain(), [1.0])(torch.zeros(1, 3, 8, 8))
    assert torch.isfinite(out).all() and (out.argmax(1) == 0).all()


def test_no_scales_is_refused() -> None:
    with pytest.raises(ValueError, match="positive"):
        ViewAveraged(Lopsided(), [])
    with pytest.raises(ValueError, match="positive"):
        ViewAveraged(Lopsided(), [1.0, 0.0])


def test_export_tta_writes_one_model_that_the_runtime_runs(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    ck = tmp_path / "enet.pt"
    torch.manual_seed(0)
    model = create_model("enet", N).eval()
    save_checkpoint(ck, model, ModelMeta(model="enet", label_set=LABELS, width=96, height=72))
    out = tmp_path / "t.onnx"
    assert main(["export", str(ck), "--out", str(out), "--tta", "0.75", "1"]) == 0
    assert "at scales [0.75, 1.0] and mirrored" in capsys.readouterr().out
    seg = Segmenter(out)
    assert seg.meta.extra["tta"] == {"scales": [0.75, 1.0], "flip": True}
    x = np.random.default_rng(3).standard_normal((1, 3, 72, 96)).astype(np.float32)
    with torch.inference_mode():
        want = ViewAveraged(model, [0.75, 1.0])(torch.from_numpy(x)).exp().numpy()
        plain = model(torch.from_numpy(x)).softmax(1).numpy()
    got = np.exp(seg.logits(x))
    assert np.allclose(got, want, atol=1e-4)
    assert not np.allclose(got, plain, atol=1e-3)  # the views did change the answer
    # several runs of the model in one graph: not a file to continue training from
    with pytest.raises(ReimportError, match="test-time-augmented"):
        load_onnx_weights(create_model("enet", N), out, LABELS, "enet")
    # nor to wrap again; a plain export is read back and wrapped like its checkpoint
    assert main(["export", str(out), "--out", str(tmp_path / "u.onnx"), "--tta", "1"]) == 2
    plain_file = tmp_path / "p.onnx"
    assert main(["export", str(ck), "--out", str(plain_file)]) == 0
    again = tmp_path / "again.onnx"
    assert main(["export", str(plain_file), "--out", str(again), "--tta", "0.75", "1"]) == 0
    assert np.allclose(np.exp(Segmenter(again).logits(x)), want, atol=1e-4)
