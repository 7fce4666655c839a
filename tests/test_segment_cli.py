import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from app.cli import main
from assist.export import save_checkpoint
from assist.models import create_model
from assist.runtime import ModelMeta
from devices.labels import load_label_set

N = len(load_label_set().classes)


@pytest.fixture(scope="module")
def checkpoint(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("ckpt") / "enet.pt"
    save_checkpoint(
        path,
        create_model("enet", N),
        ModelMeta(model="enet", label_set=load_label_set(), width=96, height=72),
    )
    return path


def test_export_then_segment_a_folder(tmp_path: Path, checkpoint: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    assert main(["export", str(checkpoint), "--out", str(tmp_path / "m.onnx")]) == 0
    assert "max |diff|" in capsys.readouterr().out
    images = tmp_path / "imgs"
    images.mkdir()
    rng = np.random.default_rng(0)
    cv2.imwrite(str(images / "a.png"), rng.integers(0, 255, (90, 130, 3), dtype=np.uint8))
    cv2.imwrite(str(images / "b.jpg"), rng.integers(0, 255, (50, 70, 3), dtype=np.uint8))
    (images / "notes.txt").write_text("not an image")
    assert (
        main(
            [
                "segment",
                str(images),
                "--out",
                str(tmp_path / "out"),
                "--model",
                str(tmp_path / "m.onnx"),
                "-q",
            ]
        )
        == 0
    )
    a = cv2.imread(str(tmp_path / "out" / "a.png"), cv2.IMREAD_UNCHANGED)
    assert a.shape == (90, 130) and a.dtype == np.uint8 and a.max() < N
    assert cv2.imread(str(tmp_path / "out" / "b.png"), cv2.IMREAD_UNCHANGED).shape == (50, 70)
    assert (tmp_path / "out" / "a_overlay.jpg").exists()
    classes = json.loads((tmp_path / "out" / "classes.json").read_text())
    assert classes[1] == {
        "id": 1,
        "name": "sidewalk",
        "color": [244, 35, 232],
        "role": "traversable",
    }


def test_segment_errors(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    assert (
        main(
            [
                "segment",
                str(tmp_path / "nothing.png"),
                "--out",
                str(tmp_path / "o"),
                "--model",
                "x.onnx",
            ]
        )
        == 2
    )
    assert "no such file or folder" in capsys.readouterr().err
    img = tmp_path / "i.png"
    cv2.imwrite(str(img), np.zeros((8, 8, 3), np.uint8))
    assert (
        main(
            [
                "segment",
                str(img),
                "--out",
                str(tmp_path / "o"),
                "--model",
                str(tmp_path / "missing.onnx"),
            ]
        )
        == 2
    )
    assert "model file not found" in capsys.readouterr().err


def test_models_command(capsys) -> None:  # type: ignore[no-untyped-def]
    assert main(["models"]) == 0
    out = capsys.readouterr().out
    assert "erfpsp-seq" in out and "2.488" in out and "linknet" in out


def test_export_int8_calibrated_on_images(tmp_path: Path, checkpoint: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    images = tmp_path / "calib"
    images.mkdir()
    rng = np.random.default_rng(1)
    for k in range(3):
        cv2.imwrite(str(images / f"{k}.png"), rng.integers(0, 255, (72, 96, 3), dtype=np.uint8))
    assert (
        main(
            [
                "export",
                str(checkpoint),
                "--out",
                str(tmp_path / "m.onnx"),
                "--int8",
                "--calibration",
                str(images),
            ]
        )
        == 0
    )
    assert "calibrated on 3 images" in capsys.readouterr().out
    from assist.runtime import Segmenter

    q = Segmenter(tmp_path / "m-int8.onnx")
    assert q.meta.model == "enet" and q.segment_image(
        np.zeros((72, 96, 3), np.uint8)
    ).classes.shape == (72, 96)
    assert (
        main(["export", str(checkpoint), "--out", str(tmp_path / "n.onnx"), "--int8"]) == 2
    )  # no calibration
