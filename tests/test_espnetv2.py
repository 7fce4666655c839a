"""ESPNetv2: the published weights' contract, exact pooling, export, the label mapping."""

from pathlib import Path

import numpy as np
import pytest
import torch
import torch.nn.functional as F

from assist.models import create_model
from assist.models.espnetv2 import ESPNetv2, adaptive_average, branch_dilations
from assist.models.pretrained import (
    CITYSCAPES_TRAIN,
    PretrainedError,
    channel_sources,
    load_pretrained,
)
from devices.labels import load_label_set
from tests.conftest import SHARED

LABELS = load_label_set("assist")
WEIGHTS = SHARED / "weights" / "espnetv2-cityscapes"
needs_weights = pytest.mark.skipif(
    not WEIGHTS.is_dir(), reason=f"the Cityscapes ESPNetv2 weights are not at {WEIGHTS}"
)


@needs_weights
def test_names_and_shapes_are_the_published_contract() -> None:
    contract = {}
    for line in (WEIGHTS / "keys_s2.0.txt").read_text().splitlines():
        name, shape = line.split("\t")
        contract[name] = tuple(int(v) for v in shape.strip("()").split(",") if v.strip())
    ours = {k: tuple(v.shape) for k, v in ESPNetv2(20, 2.0).state_dict().items()}
    assert ours == contract


@needs_weights
@pytest.mark.parametrize("scale", ["2.0", "1.0"])
def test_published_weights_load_strictly(scale: str) -> None:
    state = torch.load(
        WEIGHTS / f"espnetv2_s_{scale}_city_1024x512.pth", map_location="cpu", weights_only=True
    )
    model = ESPNetv2(20, float(scale))
    model.load_state_dict(state, strict=True)
    with torch.inference_mode():
        assert model.eval()(torch.zeros(1, 3, 97, 131)).shape == (1, 20, 97, 131)


@needs_weights
def test_mismatched_weights_are_one_clear_error() -> None:
    model = create_model("espnetv2-s2", len(LABELS.classes))
    with pytest.raises(PretrainedError, match=r"espnetv2_s_1.0_city_1024x512.pth.*shape"):
        load_pretrained(model, WEIGHTS / "espnetv2_s_1.0_city_1024x512.pth", LABELS)
    with pytest.raises(PretrainedError, match=r"missing\.pth: torch state dict not found"):
        load_pretrained(model, WEIGHTS / "missing.pth", LABELS)


@pytest.mark.parametrize(
    ("h", "w", "size"), [(17, 23, (5, 5)), (17, 23, (26, 35)), (30, 40, (15, 20)), (9, 12, (2, 3))]
)
def test_adaptive_average_is_adaptive_pooling(h: int, w: int, size: tuple[int, int]) -> None:
    x = torch.randn(2, 3, h, w)
    torch.testing.assert_close(adaptive_average(x, size), F.adaptive_avg_pool2d(x, size))


def test_branch_dilations_follow_the_receptive_limits() -> None:
    assert branch_dilations(4, 13) == [1, 2, 3, 4]
    assert branch_dilations(4, 9) == [1, 2, 3, 4]
    assert branch_dilations(4, 7) == [1, 1, 2, 3]  # 9 > 7 falls back to 3x3, sorted first
    assert branch_dilations(4, 5) == [1, 1, 1, 2]


def test_cityscapes_channels_map_onto_the_assist_set() -> None:
    src = dict(zip(LABELS.names, channel_sources(LABELS), strict=True))
    assert src["road"] == CITYSCAPES_TRAIN.index("road")
    assert src["sidewalk"] == CITYSCAPES_TRAIN.index("sidewalk")
    assert src["vehicle"] == CITYSCAPES_TRAIN.index("car")
    assert src["terrain"] == CITYSCAPES_TRAIN.index("terrain")
    assert src["rider"] == CITYSCAPES_TRAIN.index("rider")
    assert src["curb"] is None and src["crosswalk"] is None  # Cityscapes has neither


def test_pretrained_classifier_is_mapped_and_fresh_rows_stay_below(tmp_path: Path) -> None:
    torch.manual_seed(0)
    city = ESPNetv2(20, 1.0).eval()
    for m in city.modules():  # non-trivial statistics so a dropped tensor would show
        if isinstance(m, torch.nn.BatchNorm2d):
            m.running_mean.uniform_(-0.2, 0.2)
            m.running_var.uniform_(0.5, 1.5)
    path = tmp_path / "city.pth"
    torch.save(city.state_dict(), path)
    ours = create_model("espnetv2-s1", len(LABELS.classes))
    fresh = load_pretrained(ours, path, LABELS)
    assert {"curb", "crosswalk"} <= set(fresh)
    x = torch.randn(1, 3, 64, 80)
    with torch.inference_mode():
        a, b = city(x), ours.eval()(x)
    for row, src in enumerate(channel_sources(LABELS)):
        if src is not None:
            torch.testing.assert_close(b[:, row], a[:, src])
    fresh_rows = [LABELS.names.index(n) for n in fresh]
    kept = [r for r in range(len(LABELS.classes)) if r not in fresh_rows]
    assert (b[:, fresh_rows].amax(1) < b[:, kept].amax(1)).all()


def test_a_file_of_another_kind_is_refused(tmp_path: Path) -> None:
    bad = tmp_path / "bad.pth"
    bad.write_bytes(b"not a state dict")
    with pytest.raises(PretrainedError, match=r"bad.pth: not a readable torch state dict"):
        load_pretrained(create_model("espnetv2-s1", 15), bad, LABELS)
    other = tmp_path / "other.pth"
    torch.save(create_model("erfpsp-seq", 20).state_dict(), other)
    with pytest.raises(PretrainedError, match=r"no classifier tensors|does not fit"):
        load_pretrained(create_model("espnetv2-s1", 15), other, LABELS)


def test_odd_sizes_reach_the_input_size() -> None:
    model = create_model("espnetv2-s1", 15).eval()
    with torch.inference_mode():
        out = model(torch.randn(1, 3, 61, 83))
    assert out.shape == (1, 15, 61, 83)
    assert np.isfinite(out.numpy()).all()
