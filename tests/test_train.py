import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch
import yaml

from assist.data.augment import AugmentConfig, augment
from assist.data.datasets import DatasetError, Mixture, SourceConfig, camvid, open_source
from assist.export import load_checkpoint
from assist.train import (
    dice_loss,
    focal_loss,
    load_config,
    param_groups,
    selection_score,
    train,
)
from devices.labels import load_label_set
from tests.conftest import SHARED, write_synthetic_walk

LABELS = load_label_set("assist")
ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def walks(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("train_walks")
    write_synthetic_walk(root / "a", frames=8, profile="d435", seed=1, size=(96, 72))
    write_synthetic_walk(root / "b", frames=8, profile="glasses", seed=2, size=(96, 72))
    return root


def small_config(tmp: Path, walks: Path, **changes: object) -> Path:
    cfg = {
        "model": "erfpsp-hier3x3",
        "width": 96,
        "height": 72,
        "batch_size": 4,
        "samples_per_epoch": 8,
        "seed": 0,
        "train": [{"kind": "walks", "root": str(walks)}],
        "val": [{"kind": "walks", "root": str(walks / "a")}],
        "augment": {"scale": False, "rotate": False},
        "optim": {"lr": 2e-3, "lr_decay": 0.95},
        "stages": [{"name": "encoder", "epochs": 1}, {"name": "full", "epochs": 4}],
    }
    cfg.update(changes)
    path = tmp / "cfg.yaml"
    path.write_text(yaml.safe_dump(cfg))
    return path


def test_focal_loss_is_the_papers_eq5() -> None:
    logits = torch.tensor([[[[2.0]], [[0.0]], [[-1.0]]]])  # one pixel, three classes
    target = torch.tensor([[[0]]])
    p = torch.softmax(logits[0, :, 0, 0], 0)[0]
    expected = -((1 - p) ** 2) * torch.log(p)
    assert torch.isclose(focal_loss(logits, target, 2.0, None, 255), expected)
    assert torch.isclose(focal_loss(logits, target, 0.0, None, 255), -torch.log(p))  # gamma 0 = CE
    ignored = torch.tensor([[[255]]])
    assert torch.isnan(focal_loss(logits, ignored, 2.0, None, 255))  # nothing labelled


def test_dice_loss_scores_the_overlap_of_each_named_class() -> None:
    target = torch.tensor([[[0, 0, 2, 2], [0, 0, 2, 255]]])  # 1x2x4, one pixel unlabelled

    def logits_for(classes: torch.Tensor) -> torch.Tensor:
        return torch.nn.functional.one_hot(classes.clamp(max=2), 3).permute(0, 3, 1, 2) * 50.0

    right = logits_for(target)
    assert dice_loss(right, target, [2], 255) == pytest.approx(0.0, abs=1e-6)
    wrong = logits_for(torch.where(target == 2, 0, 2))  # curb everywhere but on the curb
    # no overlap: 1 - 1 / (|p| + |g| + 1), with 4 predicted and 3 true labelled pixels
    assert dice_loss(wrong, target, [2], 255) == pytest.approx(1 - 1 / 8, abs=1e-4)
    # the unlabelled pixel counts for nothing, whatever is predicted there
    half = right.clone()
    half[0, :, 1, 3] = torch.tensor([50.0, 0.0, 0.0])
    assert dice_loss(half, target, [2], 255) == pytest.approx(0.0, abs=1e-6)
    # a class neither labelled nor predicted costs nothing; classes are averaged
    assert dice_loss(right, target, [1], 255) == pytest.approx(0.0, abs=1e-6)
    both = dice_loss(wrong, target, [1, 2], 255)
    assert both == pytest.approx((0.0 + (1 - 1 / 8)) / 2, abs=1e-4)
    # it has a gradient that raises the curb where the curb is
    x = torch.zeros(1, 3, 2, 4, requires_grad=True)
    dice_loss(x, target, [2], 255).backward()
    assert x.grad is not None and float(x.grad[0, 2, 0, 2]) < 0.0


def test_a_run_with_the_dice_term_adds_it_to_the_loss(tmp_path: Path, walks: Path) -> None:
    runs = {}
    for weight in (0.0, 1.0):
        cfg = small_config(
            tmp_path,
            walks,
            model="espnetv2-s1",
            loss={"dice_weight": weight, "dice_classes": ["curb", "obstacle"]},
            stages=[{"name": "full", "epochs": 1}],
            samples_per_epoch=4,
        )
        train(load_config(cfg), tmp_path / f"run{weight}", progress=False)
        log = (tmp_path / f"run{weight}" / "log.jsonl").read_text().splitlines()
        runs[weight] = json.loads(log[0])["loss"]
    # the same seed and samples: the run with the term logs the focal loss plus the term
    assert np.isfinite(runs[1.0]) and runs[1.0] > runs[0.0] + 0.1


def test_augmentations_keep_labels_aligned() -> None:
    rng = np.random.default_rng(0)
    h, w = 60, 80
    lab = np.zeros((h, w), np.uint8)
    lab[:, w // 2 :] = 1
    rgb = np.zeros((h, w, 3), np.uint8)
    rgb[:, w // 2 :] = 255
    for seed in range(10):
        out, ol = augment(
            rgb,
            lab,
            (40, 30),
            AugmentConfig(color=False, hue=False, sharpness=False),
            np.random.default_rng(seed),
        )
        assert out.shape == (30, 40, 3) and ol.shape == (30, 40)
        valid = ol != 255
        bright = out[..., 0] > 127
        # colour follows the labels except on the one-pixel boundary of interpolation
        assert np.mean(bright[valid] == (ol[valid] == 1)) > 0.93
    off = AugmentConfig(
        flip=False, scale=False, rotate=False, color=False, hue=False, sharpness=False
    )
    same, same_l = augment(rgb, lab, (w, h), off, rng)
    assert np.array_equal(same, rgb) and np.array_equal(same_l, lab)
    rot = AugmentConfig(
        flip=False, scale=False, rotate=True, color=False, hue=False, sharpness=False
    )
    _, rl = augment(rgb, lab, (w, h), rot, np.random.default_rng(3))
    assert rl.shape == (h, w)  # the canvas is kept: nothing is cropped away
    assert (rl == 255).any()  # rotated-in corners are ignore, not a class


def test_mixture_follows_weights(walks: Path) -> None:
    a = open_source(SourceConfig(kind="walks", root=str(walks / "a")), LABELS)
    b = open_source(SourceConfig(kind="walks", root=str(walks / "b")), LABELS)
    mix = Mixture([a, b], [3.0, 1.0], 4000, seed=1)
    share = np.mean([d == 0 for d, _ in mix.index])
    assert 0.72 < share < 0.78
    rgb, lab = mix.load(0)
    assert rgb.dtype == np.uint8 and lab.max() < len(LABELS.classes)


def test_train_small_config_loss_falls_and_resumes(tmp_path: Path, walks: Path) -> None:
    cfg_path = small_config(tmp_path, walks)
    out = tmp_path / "run"
    train(load_config(cfg_path), out, progress=False)
    log = [json.loads(line) for line in (out / "log.jsonl").read_text().splitlines()]
    assert [e["stage"] for e in log] == ["encoder", "full", "full", "full", "full"]
    full = [e["loss"] for e in log if e["stage"] == "full"]
    assert full[-1] < full[0]
    assert "miou" in log[-1]["val"]["walks(1)"]
    assert (out / "curves.png").stat().st_size > 1000 and (out / "best.pt").exists()
    ck = load_checkpoint(out / "last.pt")
    assert (ck.state["stage"], ck.state["epoch"]) == (1, 4) and ck.meta.width == 96
    # one more epoch on top of the finished run, from last.pt
    more = yaml.safe_load(cfg_path.read_text())
    more["stages"][1]["epochs"] = 5
    cfg_path.write_text(yaml.safe_dump(more))
    train(load_config(cfg_path), out, resume=True, progress=False)
    log2 = [json.loads(line) for line in (out / "log.jsonl").read_text().splitlines()]
    assert len(log2) == 6 and log2[-1]["global_epoch"] == 6


def test_distributed_training_with_two_gloo_processes(tmp_path: Path, walks: Path) -> None:
    cfg_path = small_config(
        tmp_path, walks, stages=[{"name": "full", "epochs": 1}], samples_per_epoch=8
    )
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    out = subprocess.run(
        [
            sys.executable,
            "-m",
            "torch.distributed.run",
            "--nproc_per_node",
            "2",
            "--master_port",
            "29517",
            "-m",
            "app.cli",
            "train",
            "--config",
            str(cfg_path),
            "--out",
            str(tmp_path / "ddp"),
            "-q",
        ],
        capture_output=True,
        text=True,
        timeout=300,
        cwd=ROOT,
        env=env,
    )
    assert out.returncode == 0, out.stderr[-3000:]
    log = [json.loads(line) for line in (tmp_path / "ddp" / "log.jsonl").read_text().splitlines()]
    assert len(log) == 1 and log[0]["world"] == 2
    # two processes split the 8 samples: one batch of 4 each
    assert log[0]["steps"] == 1


def test_config_errors_name_the_field(tmp_path: Path, walks: Path) -> None:
    from devices.schema import ConfigError

    bad = small_config(tmp_path, walks, optim={"lr": 5.0})
    with pytest.raises(ConfigError, match=r"'optim.lr' = 5.0 is out of range"):
        load_config(bad)
    no_class = small_config(tmp_path, walks, loss={"dice_weight": 0.5, "dice_classes": ["kerb"]})
    with pytest.raises(ConfigError, match=r"loss\.dice_classes: kerb not in label set 'assist'"):
        train(load_config(no_class), tmp_path / "run", progress=False)
    unnamed = small_config(tmp_path, walks, loss={"dice_weight": 0.5})
    with pytest.raises(ConfigError, match=r"loss\.dice_weight is set but loss\.dice_classes"):
        train(load_config(unnamed), tmp_path / "run", progress=False)
    with pytest.raises(DatasetError, match="dataset folder not found"):
        open_source(SourceConfig(kind="camvid", root=str(tmp_path / "nope")), LABELS)


CAMVID = SHARED / "data" / "camvid"


@pytest.mark.skipif(
    not CAMVID.exists(), reason="../shared/data/camvid is not present on this machine"
)
def test_camvid_loader_maps_onto_the_product_labels() -> None:
    ds = camvid(CAMVID, "val", LABELS)
    assert len(ds) == 101
    rgb, lab = ds.load(0)
    assert rgb.shape == (360, 480, 3) and lab.shape == (360, 480)
    present = set(np.unique(lab).tolist())
    assert LABELS.id_of("road") in present and present <= set(range(len(LABELS.classes))) | {255}
    assert LABELS.id_of("curb") not in present  # CamVid has no curb class


def test_precision_auto_takes_bf16_only_where_the_cpu_has_it(tmp_path: Path) -> None:
    from assist.train import native_bf16, resolve_precision

    amx, avx2 = tmp_path / "amx", tmp_path / "avx2"
    amx.write_text("flags\t\t: fpu sse avx2 avx512f amx_bf16 amx_tile\n")
    avx2.write_text("flags\t\t: fpu sse avx2 fma\n")
    assert native_bf16(amx) and not native_bf16(avx2)
    assert not native_bf16(tmp_path / "missing")
    assert resolve_precision("fp32") == "fp32" and resolve_precision("bf16") == "bf16"
    assert resolve_precision("auto") == ("bf16" if native_bf16() else "fp32")


def test_the_classifier_learns_at_its_own_rate() -> None:
    from assist.models import create_model
    from devices.schema import ConfigError

    model = create_model("espnetv2-s1", len(LABELS.classes))
    body, head = param_groups(model, 20.0)
    assert head["lr_scale"] == 20.0 and body["lr_scale"] == 1.0
    assert {id(p) for p in head["params"]} == {id(p) for p in model.classifier.parameters()}
    assert len(body["params"]) + len(head["params"]) == len(list(model.parameters()))
    (whole,) = param_groups(model, 1.0)
    assert len(whole["params"]) == len(list(model.parameters()))
    with pytest.raises(ConfigError, match="head_lr_scale: ERFPSPNet has no classifier"):
        param_groups(create_model("erfpsp-hier3x3", len(LABELS.classes)), 20.0)


def test_a_head_rate_run_steps_the_classifier_faster_and_resumes(
    tmp_path: Path, walks: Path
) -> None:
    cfg_path = small_config(
        tmp_path,
        walks,
        model="espnetv2-s1",
        optim={"lr": 1e-4, "lr_decay": 0.5, "head_lr_scale": 50.0},
        stages=[{"name": "full", "epochs": 1}],
        samples_per_epoch=4,
    )
    out = tmp_path / "run"
    train(load_config(cfg_path), out, progress=False)
    ck = load_checkpoint(out / "last.pt")
    groups = ck.state["optimizer"]["param_groups"]
    assert [g["lr"] for g in groups] == pytest.approx([0.5e-4, 25e-4])
    log = [json.loads(line) for line in (out / "log.jsonl").read_text().splitlines()]
    assert log[0]["lr"] == pytest.approx(0.5e-4)  # the recipe's rate, not the head's
    more = yaml.safe_load(cfg_path.read_text())
    more["stages"][0]["epochs"] = 2
    cfg_path.write_text(yaml.safe_dump(more))
    train(load_config(cfg_path), out, resume=True, progress=False)
    groups = load_checkpoint(out / "last.pt").state["optimizer"]["param_groups"]
    assert [g["lr"] for g in groups] == pytest.approx([0.25e-4, 12.5e-4])


def test_the_best_checkpoint_can_weigh_every_validation_source() -> None:
    entry = {"loss": 0.5, "val": {"camvid": {"miou": 0.6}, "walks(3)": {"miou": 0.4}}}
    assert selection_score(entry, ["camvid", "walks(3)"], "first") == pytest.approx(0.6)
    assert selection_score(entry, ["camvid", "walks(3)"], "mean") == pytest.approx(0.5)
    assert selection_score(entry, [], "mean") == pytest.approx(-0.5)


@pytest.mark.parametrize(
    "recipe", sorted(p.name for p in (ROOT / "config" / "train").glob("*.yaml"))
)
def test_every_shipped_recipe_is_a_valid_config(recipe: str) -> None:
    cfg = load_config(ROOT / "config" / "train" / recipe)
    assert cfg.stages and cfg.train
