"""The curb teacher: its cache (real photos only, resumable, checked), the relabel rule, training
from it, and the real OpenVINO teacher where it and ../shared are present."""

from __future__ import annotations

import importlib.util
import json
import os
from pathlib import Path

import cv2
import numpy as np
import pytest
import torch
import yaml

from app.cli import main
from assist.curbs import CurbCache, CurbTeacherError, relabel_curbs, teach_curbs
from assist.data.datasets import Mixture, SourceConfig, open_source
from assist.export import save_checkpoint
from assist.models import create_model
from assist.runtime import ModelMeta
from assist.train import TrainConfig, TrainSet, load_config, soft_curb_loss, train
from devices.labels import load_label_set
from tests.conftest import write_synthetic_walk

LABELS = load_label_set("assist")
IDS = {c.name: c.id for c in LABELS.classes}
CAMVID = {c.name: c.id for c in load_label_set("camvid").classes}
TEACHER = Path("../shared/weights/road-segmentation-adas-0001/road-segmentation-adas-0001.xml")


def write_camvid(root: Path, n: int = 3, size: tuple[int, int] = (96, 72)) -> Path:
    """A CamVid-layout folder: the lower half sidewalk (where its curbs hide), the upper sky."""
    (root / "train").mkdir(parents=True)
    (root / "trainannot").mkdir()
    w, h = size
    lines = []
    rng = np.random.default_rng(0)
    for k in range(n):
        img = rng.integers(0, 255, (h, w, 3), dtype=np.uint8)
        lab = np.full((h, w), CAMVID["Sky"], np.uint8)
        lab[h // 2 :] = CAMVID["Pavement"]
        cv2.imwrite(str(root / "train" / f"{k}.png"), img)
        cv2.imwrite(str(root / "trainannot" / f"{k}.png"), lab)
        lines.append(f"train/{k}.png trainannot/{k}.png")
    (root / "train.txt").write_text("\n".join(lines) + "\n")
    return root


class BandTeacher:
    """Says curb with probability 0.9 on one row band across the image, else 0.1."""

    path = "band-teacher"

    def __init__(self) -> None:
        self.calls = 0

    def __call__(self, rgb: np.ndarray) -> np.ndarray:
        self.calls += 1
        h = rgb.shape[0]
        p = np.full(rgb.shape[:2], 0.1, np.float32)
        p[int(0.4 * h) : int(0.6 * h)] = 0.9
        return p


def test_relabel_turns_only_confident_sidewalk_or_road_into_curb() -> None:
    labels = np.array([[IDS["sidewalk"], IDS["road"], IDS["sky"], IDS["sidewalk"]]], np.uint8)
    prob = np.array([[200, 130, 255, 100]], np.uint8)  # 0.78, 0.51, 1.0, 0.39
    out = relabel_curbs(labels, prob, IDS["curb"], [IDS["sidewalk"], IDS["road"]], 0.5)
    assert out.tolist() == [[IDS["curb"], IDS["curb"], IDS["sky"], IDS["sidewalk"]]]


def test_the_cache_covers_real_photos_resumes_and_is_checked(tmp_path: Path) -> None:
    camvid = write_camvid(tmp_path / "camvid")
    write_synthetic_walk(tmp_path / "walks" / "a", frames=2, profile="d435", seed=1, size=(96, 72))
    sources = [
        SourceConfig(kind="camvid", root=str(camvid)),
        SourceConfig(kind="walks", root=str(tmp_path / "walks")),
    ]
    datasets = [open_source(s, LABELS) for s in sources]
    out = tmp_path / "curbs"
    teacher = BandTeacher()
    info = teach_curbs(sources, datasets, teacher, out, progress=False)
    assert [s["taught"] for s in info["sources"]] == [True, False]  # walks have curb labels
    assert teacher.calls == 3 and not (out / "1").exists()
    cache = CurbCache.open(out, sources, datasets, LABELS, ["sidewalk", "road"], 0.5)
    _, lab = datasets[0].load(0)
    got = cache.apply(0, 0, lab)
    band = got == IDS["curb"]
    assert band[36:43].all() and not band[:28].any() and not band[44:].any()  # 0.4-0.6 of 72
    assert (got[~band] == lab[~band]).all()  # every other label as it was
    _, wl = datasets[1].load(0)
    assert (cache.apply(1, 0, wl) == wl).all()  # a walk is left alone
    # resume: only the missing image is labelled again
    files = sorted((out / "0").glob("*.png"))
    files[1].unlink()
    os.utime(files[0], (1, 1))
    teach_curbs(sources, datasets, teacher, out, progress=False)
    assert teacher.calls == 4 and files[1].exists() and files[0].stat().st_mtime == 1
    # another recipe's sources, an incomplete cache, a missing one: refused with a reason
    with pytest.raises(CurbTeacherError, match="made for other training sources"):
        CurbCache.open(out, sources[:1], datasets[:1], LABELS, ["sidewalk"], 0.5)
    info = json.loads((out / "cache.json").read_text())
    (out / "cache.json").write_text(json.dumps({**info, "complete": False}))
    with pytest.raises(CurbTeacherError, match="incomplete; resume it"):
        CurbCache.open(out, sources, datasets, LABELS, ["sidewalk"], 0.5)
    with pytest.raises(CurbTeacherError, match="no curb cache"):
        CurbCache.open(tmp_path / "none", sources, datasets, LABELS, ["sidewalk"], 0.5)


def test_a_recipe_fine_tunes_a_checkpoint_with_the_teacher_s_curbs(tmp_path: Path) -> None:
    camvid = write_camvid(tmp_path / "camvid", n=4)
    sources = [SourceConfig(kind="camvid", root=str(camvid))]
    datasets = [open_source(s, LABELS) for s in sources]
    teach_curbs(sources, datasets, BandTeacher(), tmp_path / "curbs", progress=False)
    torch.manual_seed(0)
    model = create_model("espnetv2-s1", len(LABELS.classes))
    meta = ModelMeta(model="espnetv2-s1", label_set=LABELS, width=64, height=48)
    start = tmp_path / "start.pt"
    save_checkpoint(start, model, meta)
    cfg = {
        "model": "espnetv2-s1",
        "width": 64,
        "height": 48,
        "batch_size": 2,
        "samples_per_epoch": 4,
        "init": {"weights": str(start)},
        "curbs": {"cache": str(tmp_path / "curbs"), "confident": 0.5, "soft": 1.0},
        "train": [{"kind": "camvid", "root": str(camvid)}],
        "val": [{"kind": "camvid", "root": str(camvid)}],
        "loss": {"kind": "ce"},
        "stages": [{"name": "full", "epochs": 1}],
    }
    recipe = tmp_path / "r.yaml"
    recipe.write_text(yaml.safe_dump(cfg))
    last = train(load_config(recipe), tmp_path / "run", progress=False)
    assert last["global_epoch"] == 1 and np.isfinite(last["loss"])
    # a checkpoint of another model is refused, naming both
    other = create_model("erfpsp-seq", len(LABELS.classes))
    meta2 = ModelMeta(model="erfpsp-seq", label_set=LABELS, width=64, height=48)
    save_checkpoint(tmp_path / "o.pt", other, meta2)
    cfg["init"] = {"weights": str(tmp_path / "o.pt")}
    recipe.write_text(yaml.safe_dump(cfg))
    assert main(["train", "--config", str(recipe), "--out", str(tmp_path / "r2"), "-q"]) == 2
    # without its cache the recipe is refused with one line
    (tmp_path / "curbs" / "cache.json").unlink()
    cfg["init"] = {"weights": str(start)}
    recipe.write_text(yaml.safe_dump(cfg))
    assert main(["train", "--config", str(recipe), "--out", str(tmp_path / "r3"), "-q"]) == 2


def test_the_curb_teacher_needs_its_extra_or_names_a_missing_file(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    camvid = write_camvid(tmp_path / "camvid")
    recipe = tmp_path / "r.yaml"
    recipe.write_text(
        yaml.safe_dump(
            {
                "model": "espnetv2-s1",
                "curbs": {"cache": str(tmp_path / "c")},
                "train": [{"kind": "camvid", "root": str(camvid)}],
                "val": [{"kind": "camvid", "root": str(camvid)}],
                "stages": [{"name": "full", "epochs": 1}],
            }
        )
    )
    code = main(["teach", "--config", str(recipe), "--curb-teacher", str(tmp_path / "no.xml")])
    err = capsys.readouterr().err
    assert code == 2
    if importlib.util.find_spec("openvino") is None:
        assert "pip install -e '.[curbteacher]'" in err
    else:
        assert "no.xml: curb teacher not found (an OpenVINO .xml file)" in err


def test_the_real_curb_teacher_finds_a_curb_edge() -> None:
    pytest.importorskip("openvino", reason="the curbteacher extra (openvino) is not installed")
    if not TEACHER.is_file():
        pytest.skip(f"{TEACHER} is absent (../shared not mounted)")
    from assist.curbs import CurbTeacher

    img = next(iter(sorted(Path("../shared/data/camvid/train").glob("*.png"))), None)
    if img is None:
        pytest.skip("../shared/data/camvid is absent")
    rgb = cv2.cvtColor(cv2.imread(str(img)), cv2.COLOR_BGR2RGB)
    prob = CurbTeacher(TEACHER, threads=1)(rgb)
    assert prob.shape == rgb.shape[:2] and prob.min() >= 0.0 and prob.max() <= 1.0
    assert 0.0005 < float((prob > 0.5).mean()) < 0.1  # a thin band, not nothing, not everything


def test_eval_s_curb_labeller_relabels_as_training_does() -> None:
    pytest.importorskip("openvino", reason="the curbteacher extra (openvino) is not installed")
    camvid = Path("../shared/data/camvid")
    if not TEACHER.is_file() or not (camvid / "val.txt").is_file():
        pytest.skip(f"{TEACHER} or {camvid} is absent (../shared not mounted)")
    from assist.curbs import CurbTeacher, curb_labeller, probability_u8

    ds = open_source(SourceConfig(kind="camvid", root=str(camvid), split="val"), LABELS)
    rgb, lab = ds.load(0)
    out = curb_labeller(TEACHER, LABELS)(rgb, lab)
    changed = out != lab
    assert changed.any()  # a street photo has curbs the labels fold into the sidewalk
    assert (out[changed] == IDS["curb"]).all()  # and curb is all that changes...
    assert np.isin(lab[changed], [IDS["sidewalk"], IDS["road"]]).all()  # ...where they were
    want = relabel_curbs(
        lab,
        probability_u8(CurbTeacher(TEACHER), rgb),
        IDS["curb"],
        [IDS["sidewalk"], IDS["road"]],
        0.5,
    )
    assert (out == want).all()  # the rule training uses, at the recipe's default confidence


def test_the_soft_curb_target_is_the_teacher_s_probability_on_sidewalk_and_road_only(
    tmp_path: Path,
) -> None:
    camvid = write_camvid(tmp_path / "camvid", n=2)
    sources = [SourceConfig(kind="camvid", root=str(camvid))]
    datasets = [open_source(s, LABELS) for s in sources]
    teach_curbs(sources, datasets, BandTeacher(), tmp_path / "curbs", progress=False)
    cfg = load_config_dict(
        tmp_path,
        {
            "model": "espnetv2-s1",
            "width": 96,
            "height": 72,
            "batch_size": 1,
            "samples_per_epoch": 2,
            "curbs": {"cache": str(tmp_path / "curbs"), "confident": 0.5, "soft": 1.0},
            "train": [{"kind": "camvid", "root": str(camvid)}],
            "augment": {"flip": False, "scale": False, "rotate": False},
            "stages": [{"name": "full", "epochs": 1}],
        },
    )
    assert cfg.curbs is not None
    cache = CurbCache.open(
        tmp_path / "curbs", cfg.train, datasets, LABELS, ["sidewalk", "road"], 0.5
    )
    data = TrainSet(Mixture(datasets, [1.0], 2, 0), cfg, LABELS.ignore_index, None, cache)
    _, lab, target = data[0]
    h = lab.shape[0]
    lower_band = slice(h // 2, int(0.6 * h) - 1)  # the teacher's band over the sidewalk
    assert (lab[lower_band] == IDS["curb"]).all()  # confident: relabelled
    assert torch.allclose(target[lower_band], torch.tensor(0.9), atol=0.01)
    assert torch.allclose(target[int(0.7 * h) :], torch.tensor(0.1), atol=0.01)  # still taught
    # the sky, the band over it included, has no curb target though the teacher spoke there
    assert (target[: h // 2] == -1).all()


def test_the_soft_curb_loss_is_least_where_the_student_agrees_with_the_teacher() -> None:
    curb = IDS["curb"]
    target = torch.tensor([[[0.3, -1.0]]])  # one taught pixel, one without a target

    def loss_at(q: float, other_pixel: float = 0.0) -> float:
        logits = torch.zeros(1, len(LABELS.classes), 1, 2)
        rest = len(LABELS.classes) - 1  # the others share 1 - q equally
        logits[0, curb, 0, 0] = float(np.log(q / ((1 - q) / rest)))
        logits[0, curb, 0, 1] = other_pixel
        return float(soft_curb_loss(logits, target, curb))

    expected = -(0.3 * np.log(0.3) + 0.7 * np.log(0.7))
    assert loss_at(0.3) == pytest.approx(expected, rel=1e-5)
    assert loss_at(0.3) < loss_at(0.2) and loss_at(0.3) < loss_at(0.45)
    assert loss_at(0.3, other_pixel=5.0) == pytest.approx(loss_at(0.3))  # -1: not heard
    assert float(soft_curb_loss(torch.zeros(1, 3, 1, 2), torch.full((1, 1, 2), -1.0), 1)) == 0.0


def load_config_dict(tmp_path: Path, cfg: dict[str, object]) -> TrainConfig:
    recipe = tmp_path / "recipe.yaml"
    recipe.write_text(yaml.safe_dump(cfg))
    return load_config(recipe)
