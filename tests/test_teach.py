"""Teachers: the soft-label cache (write, resume, checks), the merge rule, distillation."""

import json
import os
from pathlib import Path

import numpy as np
import pytest
import torch
import torch.nn.functional as F
import yaml

from app.cli import main
from assist.data.augment import AugmentConfig, augment_soft
from assist.data.datasets import SourceConfig, open_source
from assist.export import export_onnx
from assist.models import create_model
from assist.runtime import ModelMeta
from assist.teach import TeacherCache, TeacherError, merge_labels, teach
from assist.train import class_ids, distill_loss, load_config, train
from devices.labels import load_label_set
from devices.schema import ConfigError
from tests.conftest import write_synthetic_walk

LABELS = load_label_set("assist")
K = len(LABELS.classes)


@pytest.fixture(scope="module")
def walks(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("teach_walks")
    write_synthetic_walk(root / "a", frames=4, profile="d435", seed=1, size=(96, 72))
    write_synthetic_walk(root / "b", frames=4, profile="glasses", seed=2, size=(96, 72))
    return root


@pytest.fixture(scope="module")
def teacher(tmp_path_factory: pytest.TempPathFactory) -> Path:
    torch.manual_seed(0)
    model = create_model("espnetv2-s1", K).eval()
    meta = ModelMeta(model="espnetv2-s1", label_set=LABELS, width=64, height=48)
    return export_onnx(model, meta, tmp_path_factory.mktemp("teacher") / "t.onnx")


def test_cache_is_complete_resumable_and_checked(
    walks: Path, teacher: Path, tmp_path: Path
) -> None:
    sources = [SourceConfig(kind="walks", root=str(walks), every=2)]
    datasets = [open_source(s, LABELS) for s in sources]
    out = tmp_path / "cache"
    info = teach(sources, datasets, LABELS, teacher, out, stride=2, progress=False)
    assert info["complete"] and info["sources"][0]["images"] == len(datasets[0]) == 4
    files = sorted((out / "0").glob("*.npy"))
    assert len(files) == 4
    soft = np.load(files[0])
    assert soft.dtype == np.uint8 and soft.shape == (36, 48, K)  # 96x72 labels / stride 2
    assert np.all(np.abs(soft.astype(int).sum(axis=2) - 255) <= K)  # probabilities x 255
    cache = TeacherCache.open(out, sources, datasets, LABELS)
    np.testing.assert_array_equal(cache.load(0, 0), soft)
    # resume: only the missing image is labelled again
    files[2].unlink()
    os.utime(files[0], (1, 1))
    teach(sources, datasets, LABELS, teacher, out, stride=2, progress=False)
    assert files[2].exists() and files[0].stat().st_mtime == 1
    # another recipe's sources, or an incomplete cache, are refused with a reason
    other = [SourceConfig(kind="walks", root=str(walks), every=1)]
    with pytest.raises(TeacherError, match="made for other training sources"):
        TeacherCache.open(out, other, [open_source(other[0], LABELS)], LABELS)
    info = json.loads((out / "cache.json").read_text())
    (out / "cache.json").write_text(json.dumps({**info, "complete": False}))
    with pytest.raises(TeacherError, match="incomplete; resume it"):
        TeacherCache.open(out, sources, datasets, LABELS)
    with pytest.raises(TeacherError, match="no teacher cache"):
        TeacherCache.open(tmp_path / "none", sources, datasets, LABELS)


def test_merge_keeps_ground_truth_and_fills_only_where_confident() -> None:
    labels = np.array([[0, 255, 255, 255]], np.uint8)
    soft = np.zeros((1, 4, K), np.uint8)
    soft[0, 0, 5] = 255  # confident, but ground truth exists: ground truth stays
    soft[0, 1, 2] = 230  # 0.9: fills
    soft[0, 2, 3] = 150  # 0.59: stays unlabelled
    merged = merge_labels(labels, soft, 255, 0.8)
    assert merged.tolist() == [[0, 2, 255, 255]]


def test_distill_loss_is_cross_entropy_to_the_teacher() -> None:
    torch.manual_seed(0)
    logits = torch.randn(2, K, 8, 10)
    target = torch.randint(0, K, (2, 8, 10))
    onehot = F.one_hot(target, K).permute(0, 3, 1, 2).float()
    torch.testing.assert_close(distill_loss(logits, onehot, 1.0), F.cross_entropy(logits, target))
    onehot[0] = 0  # the teacher saw nothing of the first image: only the second counts
    torch.testing.assert_close(
        distill_loss(logits, onehot, 1.0), F.cross_entropy(logits[1:], target[1:])
    )
    assert float(distill_loss(logits, torch.zeros_like(onehot), 2.0)) == 0.0


def test_the_teacher_is_not_heard_against_the_ground_truth() -> None:
    torch.manual_seed(0)
    logits = torch.randn(1, K, 4, 4)
    teacher = torch.zeros(1, 4, 4, dtype=torch.long)  # says road everywhere
    soft = F.one_hot(teacher, K).permute(0, 3, 1, 2).float()
    truth = torch.full((1, 4, 4), 255)
    truth[0, 0] = 2  # the top row is labelled curb: the teacher contradicts it there
    truth[0, 1] = 0  # the second row is labelled road: the teacher agrees
    got = distill_loss(logits, soft, 1.0, truth, 255)
    heard = torch.ones(1, 4, 4, dtype=torch.bool)
    heard[0, 0] = False
    want = F.cross_entropy(logits, teacher, reduction="none")[heard].mean()
    torch.testing.assert_close(got, want)


def test_skipped_classes_are_taught_by_the_ground_truth_alone() -> None:
    torch.manual_seed(0)
    logits = torch.randn(1, K, 4, 4)
    curb = LABELS.id_of("curb")
    soft = torch.zeros(1, K, 4, 4)
    soft[:, 0], soft[:, 1], soft[:, curb] = 0.5, 0.3, 0.2  # an untrained curb guess everywhere
    got = distill_loss(logits, soft, 1.0, skip=[curb])
    want = soft.clone()
    want[:, 0], want[:, 1], want[:, curb] = 0.625, 0.375, 0.0  # the rest rescaled to sum 1
    torch.testing.assert_close(got, distill_loss(logits, want, 1.0))
    assert float(got) != pytest.approx(float(distill_loss(logits, soft, 1.0)))
    # a pixel the teacher saw nothing of stays unseen
    soft[..., 0, :] = 0.0
    want[..., 0, :] = 0.0
    torch.testing.assert_close(
        distill_loss(logits, soft, 1.0, skip=[curb]), distill_loss(logits, want, 1.0)
    )
    # a pixel the teacher gave wholly to a skipped class is unseen too, not a zero in the mean
    soft[..., 1, :] = 0.0
    soft[:, curb, 1, :] = 1.0
    want[..., 1, :] = 0.0
    torch.testing.assert_close(
        distill_loss(logits, soft, 1.0, skip=[curb]), distill_loss(logits, want, 1.0)
    )
    assert class_ids(LABELS, ["curb", "obstacle"], "distill.skip") == [curb, 11]
    with pytest.raises(ConfigError, match=r"distill\.skip: kerb not in label set 'assist'"):
        class_ids(LABELS, ["kerb"], "distill.skip")


def test_soft_labels_follow_the_geometry() -> None:
    rng = np.random.default_rng(0)
    labels = np.repeat(np.repeat(rng.integers(0, K, (4, 6)), 24, 0), 24, 1).astype(np.uint8)
    rgb = rng.integers(0, 255, (96, 144, 3), dtype=np.uint8)
    soft = (np.eye(K, dtype=np.uint8)[labels] * 255)[::2, ::2]  # at half resolution
    cfg = AugmentConfig(rotate=True, color=False, hue=False, sharpness=False)
    _, lab, out = augment_soft(rgb, labels, (64, 48), cfg, np.random.default_rng(3), soft=soft)
    assert out is not None and out.shape == (48, 64, K)
    seen = (out.sum(axis=2) > 128) & (lab != 255)
    assert seen.mean() > 0.6
    assert (out.argmax(axis=2)[seen] == lab[seen]).mean() > 0.9


def test_a_recipe_starts_from_weights_and_distils(
    walks: Path, teacher: Path, tmp_path: Path
) -> None:
    torch.manual_seed(1)
    init = tmp_path / "city.pth"
    from assist.models.espnetv2 import ESPNetv2

    torch.save(ESPNetv2(20, 1.0).state_dict(), init)
    cfg = {
        "model": "espnetv2-s1",
        "width": 64,
        "height": 48,
        "base_scale": 1.5,
        "batch_size": 2,
        "samples_per_epoch": 4,
        "precision": "bf16",
        "channels_last": True,
        "init": {"weights": str(init)},
        "distill": {"cache": str(tmp_path / "cache"), "weight": 0.5},
        "train": [{"kind": "walks", "root": str(walks), "every": 2}],
        "val": [{"kind": "walks", "root": str(walks / "a")}],
        "loss": {"kind": "ce"},
        "stages": [{"name": "full", "epochs": 2}],
    }
    recipe = tmp_path / "r.yaml"
    recipe.write_text(yaml.safe_dump(cfg))
    assert main(["teach", "--config", str(recipe), "--teacher", str(teacher), "-q"]) == 0
    last = train(load_config(recipe), tmp_path / "run", progress=False)
    assert last["global_epoch"] == 2 and np.isfinite(last["loss"])
    # the distillation term is part of the loss: without the cache the recipe is refused
    (tmp_path / "cache" / "cache.json").unlink()
    assert main(["train", "--config", str(recipe), "--out", str(tmp_path / "run2"), "-q"]) == 2
